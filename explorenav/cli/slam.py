"""`explorenav map`: offline SLAM on recorded episodes (pose graph, 3D reconstruction)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from explorenav.cli.common import check_out, console, fail, progress_console

map_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Offline SLAM on episodes recorded with --save-frames: pose graph and 3D reconstruction.")


EPISODE_HELP = "a rollout folder (or its summary.json), an eval episode epNNN.json, or a frames .npz, recorded with --save-frames"


def _iou_cells(m: dict | None) -> tuple[str, str]:
    return ("–", "–") if m is None else (f"{m['iou_free']:.3f}", f"{m['iou_occupied']:.3f}")


@map_app.command("reconstruct")
def map_reconstruct(
    episode: Path = typer.Argument(..., metavar="RUN_OR_EPISODE", help=EPISODE_HELP),
    poses: str = typer.Option("true", help="poses to build from: true, estimated (dead reckoning) or optimized (pose graph)"),
    out: Path = typer.Option(Path("runs/reconstruct"), help="output folder (cloud_P.ply, map_P.png, reconstruct_P.json)"),
    voxel_m: float = typer.Option(0.05, "--voxel-m", help="voxel size of the down-sampled cloud (and the TSDF), metres"),
    tsdf: bool = typer.Option(False, "--tsdf", help="also fuse a TSDF mesh (mesh_P.ply)"),
    house: Optional[Path] = typer.Option(None, help="house file for the IoU [default: the one recorded in the frames]"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
) -> None:
    """World point cloud, optional TSDF mesh and 2D map of a recorded episode; map IoU against the true house map."""
    from explorenav.houses.schema import load_house
    from explorenav.slam.frames import load_frames
    from explorenav.slam.reconstruct import POSE_SOURCES, reconstruct

    if poses not in POSE_SOURCES:
        fail(f"--poses must be one of {', '.join(POSE_SOURCES)}, got {poses!r}")
    if not voxel_m > 0:
        fail(f"--voxel-m must be positive, got {voxel_m}")
    check_out(out, "folder")
    frames = load_frames(episode)  # a missing or bad episode fails here, before anything is written
    if house is not None:
        load_house(house)
    report = reconstruct(frames, poses, out, voxel_m=voxel_m, tsdf=tsdf, house=house)
    if as_json:
        print(json.dumps(report, indent=1))
        return
    t = Table(title=f"reconstruct {frames.house_id} (η={frames.noise_eta:.2f}, {frames.num_frames} frames) from {poses} poses → {out}")
    for col in ("points", f"voxels ({voxel_m:g} m)", "IoU free (cloud)", "IoU occupied (cloud)", "IoU free (env map)", "IoU occupied (env map)"):
        t.add_column(col)
    t.add_row(str(report["points"]), str(report["voxels"]), *_iou_cells(report["map"]["cloud"]), *_iou_cells(report["map"]["occupancy"]))
    console.print(t)
    if "note" in report:
        console.print(report["note"])
    if report["mesh"] is not None:
        console.print(f"TSDF mesh: {report['mesh']['vertices']} vertices, {report['mesh']['triangles']} triangles ({report['mesh']['backend']})")
    if "posegraph" in report:
        _posegraph_table(report["posegraph"])


def _posegraph_table(report: dict) -> None:
    t = Table(title=f"pose graph {report['house_id']} (η={report['noise_eta']:.2f}, {report['frames']} poses, {report['keyframes']} keyframes)")
    for col in ("poses", "ATE RMSE m", "aligned ATE m", "heading RMSE °", "final heading error °"):
        t.add_column(col)
    for key, name in (("dead_reckoning", "dead reckoning"), ("optimized", "optimised")):
        t.add_row(
            name,
            f"{report['ate_rmse_m'][key]:.3f}",
            f"{report['aligned_ate_rmse_m'][key]:.3f}",
            f"{report['heading_rmse_deg'][key]:.2f}",
            f"{report['final_heading_error_deg'][key]:.2f}",
        )
    console.print(t)
    c = report["closures"]
    console.print(
        f"closures: {c['proposed']} proposed, {c['accepted']} accepted ({c['accepted_wrong']} of them wrong: {c['wrong_if']}); "
        f"{report['seconds']['total']:.1f} s"
    )


@map_app.command("optimize")
def map_optimize(
    episode: Path = typer.Argument(..., metavar="RUN_OR_EPISODE", help=EPISODE_HELP),
    out: Optional[Path] = typer.Option(None, help="output folder [default: beside the frames]"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
) -> None:
    """gtsam Pose2 graph (odometry + ICP loop closures, Levenberg-Marquardt): ATE and heading error, dead reckoning vs optimised."""
    from explorenav.slam.frames import resolve_frames_path
    from explorenav.slam.posegraph import optimize_to_files

    frames_file = resolve_frames_path(episode)
    check_out(out, "folder")
    report, paths = optimize_to_files(frames_file, out)
    if as_json:
        print(json.dumps({**report, "files": [str(p) for p in paths]}, indent=1))
        return
    _posegraph_table(report)
    console.print(f"wrote {', '.join(str(p) for p in paths)}")


@map_app.command("study")
def map_study(
    eval_out: Path = typer.Argument(..., metavar="EVAL_OUT", help="an eval --task noise folder recorded with --save-frames"),
    out: Path = typer.Option(..., help="results folder (episodes.csv, summary.json, rows/ for resuming)"),
    as_json: bool = typer.Option(False, "--json", help="print the summary as JSON"),
) -> None:
    """Pose graph and reconstruction with true, dead-reckoned and optimised poses on every η > 0 episode: medians per η."""
    from explorenav.progress import LiveProgress
    from explorenav.tasks.slam_study import run_study, study_episodes

    check_out(out, "folder")
    total = len(study_episodes(eval_out))  # no episodes or missing frames fail here, before anything is written
    progress = LiveProgress(f"map study {eval_out}", total, unit="episodes", console=progress_console)
    try:
        summary = run_study(eval_out, out, progress=lambda done, _: progress.update(done))
    finally:
        progress.close()
    if as_json:
        print(json.dumps(summary, indent=1))
        return
    t = Table(title=f"map study {eval_out} → {out} (medians)")
    for col in ("η", "episodes", "ATE m dead / opt", "optimised better / worse", "closures accepted (wrong)", "IoU free cloud true / opt / dead"):
        t.add_column(col)
    for eta, s in summary["by_eta"].items():
        iou = s["iou_median"]["cloud"]
        t.add_row(eta, str(s["episodes"]), f"{s['ate_median_m']['dead_reckoning']:.3f} / {s['ate_median_m']['optimized']:.3f}",
                  f"{s['optimized_better']} / {s['optimized_worse']}", f"{s['closures']['accepted']} ({s['closures']['accepted_wrong']})",
                  f"{iou['true']['free']:.3f} / {iou['optimized']['free']:.3f} / {iou['estimated']['free']:.3f}")  # fmt: skip
    console.print(t)
