"""What skipping pose-graph optimisation costs, on an evaluation recorded with --save-frames.

    explorenav eval --task noise --agent frontier_tuned --noise 0.04,0.10 --runs 1 --episodes 20 --save-frames --out E
    explorenav map study E --out results/slam/frontier_tuned

For each episode of E with η > 0 (at η = 0 dead reckoning is the truth), `reconstruct` runs with the
true, dead-reckoned and pose-graph-optimised poses; the episode's row (ATE, aligned ATE, heading errors,
closures proposed / accepted / accepted but wrong, map IoUs of the open3d cloud and of the env's own map
builder) goes to OUT/rows/ETA_runR_epNNN.json, keyed by the frames file's SHA-256 so that a killed study
resumes and a re-recorded episode is redone. OUT/episodes.csv has one line per episode and
OUT/summary.json the medians per η. The clouds and maps themselves are not kept (a few MB an episode):
`explorenav map reconstruct` writes them for one episode.
"""

from __future__ import annotations

import csv
import io
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

from explorenav.errors import ExploreNavError
from explorenav.io import file_sha256, read_json_object, write_json_atomic, write_text_atomic

POSE_KINDS = ("true", "estimated", "optimized")
MAP_KINDS = ("cloud", "occupancy")  # the open3d cloud's 2D map, and the env's own map builder fed the same frames
ROWS_DIR = "rows"


def study_episodes(eval_out: Path) -> list[Path]:
    """The episode files of an evaluation folder (eta_E/runR/epNNN.json) with η > 0; a one-line error when
    there are none or when one has no frames."""
    eval_out = Path(eval_out)
    if not eval_out.is_dir():
        raise ExploreNavError(f"{eval_out}: no such evaluation folder")
    episodes = sorted(p for p in eval_out.glob("eta_*/run*/ep*.json") if float(p.parts[-3].removeprefix("eta_")) > 0)
    if not episodes:
        raise ExploreNavError(f"{eval_out}: no episodes with η > 0 (eval --task noise ... --save-frames --out {eval_out})")
    missing = [p for p in episodes if not p.with_suffix(".frames.npz").is_file()]
    if missing:
        raise ExploreNavError(f"{eval_out}: {len(missing)} of {len(episodes)} episodes have no frames (first: {missing[0]}); re-run the eval with --save-frames")
    return episodes


def episode_row(episode: Path) -> dict:
    """Reconstruct one episode three ways: its pose-graph scores and map IoUs, flat (one CSV line)."""
    from explorenav.slam.frames import load_frames
    from explorenav.slam.reconstruct import reconstruct

    frames = load_frames(episode)
    eta_dir, run_dir = episode.parts[-3], episode.parts[-2]
    row: dict = {"eta": f"{frames.noise_eta:.2f}", "run": int(run_dir.removeprefix("run")), "episode": episode.stem, "house_id": frames.house_id}
    if eta_dir != f"eta_{row['eta']}":
        raise ExploreNavError(f"{episode}: recorded at η = {row['eta']}, but it lies under {eta_dir}")
    with tempfile.TemporaryDirectory(prefix="slam-study-") as tmp:
        reports = {kind: reconstruct(frames, kind, Path(tmp) / kind) for kind in POSE_KINDS}
    pg = reports["optimized"]["posegraph"]
    for pose_key in ("dead_reckoning", "optimized"):
        row[f"ate_{pose_key}_m"] = pg["ate_rmse_m"][pose_key]
        row[f"aligned_ate_{pose_key}_m"] = pg["aligned_ate_rmse_m"][pose_key]
        row[f"final_heading_err_{pose_key}_deg"] = pg["final_heading_error_deg"][pose_key]
        row[f"heading_rmse_{pose_key}_deg"] = pg["heading_rmse_deg"][pose_key]
    row.update({f"closures_{k}": pg["closures"][k] for k in ("proposed", "accepted", "accepted_wrong")})
    row["optimize_s"] = pg["seconds"]["total"]
    for kind in POSE_KINDS:
        for m in MAP_KINDS:
            scores = reports[kind]["map"][m]
            if scores is None:
                raise ExploreNavError(f"{episode}: house {frames.house_id!r} not found, so no map IoU")
            row[f"iou_free_{m}_{kind}"], row[f"iou_occ_{m}_{kind}"] = scores["iou_free"], scores["iou_occupied"]
    row["points_true"], row["voxels_true"] = reports["true"]["points"], reports["true"]["voxels"]
    return row


def _median(values) -> float:
    return round(float(np.median(values)), 4)


def summarise(rows: list[dict]) -> dict:
    """Medians per η over the episodes' rows, and the counts behind them."""
    out = {}
    for eta in sorted({r["eta"] for r in rows}):
        rs = [r for r in rows if r["eta"] == eta]
        dead, opt = np.array([r["ate_dead_reckoning_m"] for r in rs]), np.array([r["ate_optimized_m"] for r in rs])
        both = lambda key: {p: _median([r[key.format(p)] for r in rs]) for p in ("dead_reckoning", "optimized")}  # noqa: E731
        out[eta] = {
            "episodes": len(rs),
            "ate_median_m": both("ate_{}_m"),
            "ate_reduction_median": _median(1 - opt / np.maximum(dead, 1e-9)),
            "optimized_better": int(np.sum(opt < dead)),
            "optimized_worse": int(np.sum(opt > dead)),
            "aligned_ate_median_m": both("aligned_ate_{}_m"),
            "heading_rmse_median_deg": both("heading_rmse_{}_deg"),
            "final_heading_err_median_deg": both("final_heading_err_{}_deg"),
            "closures": {k: int(sum(r[f"closures_{k}"] for r in rs)) for k in ("proposed", "accepted", "accepted_wrong")},
            "episodes_with_wrong_closure": [r["episode"] for r in rs if r["closures_accepted_wrong"]],
            "iou_median": {
                m: {kind: {"free": _median([r[f"iou_free_{m}_{kind}"] for r in rs]), "occupied": _median([r[f"iou_occ_{m}_{kind}"] for r in rs])} for kind in POSE_KINDS}
                for m in MAP_KINDS
            },
            "iou_order_true_ge_opt_ge_dead_cloud_free": sum(
                r["iou_free_cloud_true"] >= r["iou_free_cloud_optimized"] >= r["iou_free_cloud_estimated"] for r in rs
            ),
            "optimize_s_median": _median([r["optimize_s"] for r in rs]),
        }
    return out


def row_file(out: Path, episode: Path) -> Path:
    """Where the study keeps an episode's row: OUT/rows/eta_E_runR_epNNN.json."""
    return Path(out) / ROWS_DIR / f"{episode.parts[-3]}_{episode.parts[-2]}_{episode.stem}.json"


def cached_row(out: Path, episode: Path) -> dict | None:
    """The episode's kept row, if it was made from the frames recorded beside it now."""
    cached = read_json_object(row_file(out, episode))
    return None if cached is None else cached.get("row") if cached.get("frames_sha256") == file_sha256(episode.with_suffix(".frames.npz")) else None


def run_study(eval_out: Path, out: Path, progress: Callable[[int, int], None] | None = None) -> dict:
    """Rows of every η > 0 episode of `eval_out` (reusing OUT/rows/ files made from the same frames), then
    OUT/episodes.csv and OUT/summary.json; returns the summary. `progress(done, total)` after each episode."""
    episodes = study_episodes(eval_out)
    rows = []
    for k, episode in enumerate(episodes, 1):
        row = cached_row(out, episode)
        if row is None:
            row = episode_row(episode)
            write_json_atomic(row_file(out, episode), {"frames_sha256": file_sha256(episode.with_suffix(".frames.npz")), "row": row})
        rows.append(row)
        if progress is not None:
            progress(k, len(episodes))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(Path(out) / "episodes.csv", buf.getvalue())
    summary = {"source": str(eval_out), "command": f"explorenav map study {eval_out} --out {out}", "by_eta": summarise(rows)}
    write_json_atomic(Path(out) / "summary.json", summary)
    return summary
