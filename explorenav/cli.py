"""The `explorenav` command line."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from explorenav.config import DEFAULT_HOUSE_ROOT
from explorenav.errors import ExploreNavError


def _usage_name(arg) -> str:
    """Usage lines show a required argument as RUN, an optional one as [RUN] (typer 0.29 writes {RUN})."""
    name = arg.display_name_raw if arg.required else f"[{arg.display_name_raw}]"
    return name + ("..." if arg.nargs != 1 else "")


typer.core.TyperArgument._usage_display_name = _usage_name
app = typer.Typer(no_args_is_help=True, add_completion=False, rich_markup_mode=None, help="ExploreNav: learned exploration for indoor navigation.")
houses_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Generate, summarise and draw procedural houses.")
bench_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Measure throughput (benchmarks, not tests).")
app.add_typer(houses_app, name="houses")
demos_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Demonstrations: generate, record, import, replay into a dataset.")
app.add_typer(bench_app, name="bench")
app.add_typer(demos_app, name="demos")
study_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="The whole reproduction as one resumable plan of jobs: see what it costs, then run it here or on Ray.")
app.add_typer(study_app, name="study")
map_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Offline SLAM on episodes recorded with --save-frames: pose graph and 3D reconstruction.")
app.add_typer(map_app, name="map")
console = Console()
progress_console = Console(stderr=True)  # progress and status lines: stdout stays data under --json


def _fail(msg: str) -> None:
    raise ExploreNavError(msg)


def _check_out(out: Path | None, kind: str, option: str = "--out") -> None:
    """Before any work: `out` must be able to become a `kind` ("folder" or "file")."""
    if out is None:
        return
    if kind == "folder" and out.exists() and not out.is_dir():
        _fail(f"{option} {out}: exists and is not a folder")
    if kind == "file" and out.is_dir():
        _fail(f"{option} {out}: is a folder, not a file")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                _fail(f"{option} {out}: {parent} is a file, not a folder")
            break


# -- houses ----------------------------------------------------------------------------------------
@houses_app.command("generate")
def houses_generate(
    split: str = typer.Option(..., help="train or test"),
    count: int = typer.Option(20, help="number of houses"),
    seed: int = typer.Option(0, help="base seed; house k of a split always gets the same house"),
    out: Optional[Path] = typer.Option(None, help=f"output folder [default: {DEFAULT_HOUSE_ROOT}/SPLIT]"),
) -> None:
    """Write one JSON file per house; the same arguments always give byte-identical files."""
    from rich.progress import track

    from explorenav.houses.generate import SPLITS, generate_house
    from explorenav.io import canonical_json, write_text_atomic

    if split not in SPLITS:
        _fail(f"--split must be one of {', '.join(SPLITS)}, got {split!r}")
    if count < 1:
        _fail(f"--count must be at least 1, got {count}")
    if seed < 0:
        _fail(f"--seed must be non-negative, got {seed}")
    out = out or Path(DEFAULT_HOUSE_ROOT) / split
    _check_out(out, "folder")
    areas = []
    for i in track(range(count), description=f"generating {split} houses", console=progress_console, transient=True):
        house = generate_house(split, i, seed)
        write_text_atomic(out / f"{house.id}.json", canonical_json(house.to_json_dict()))
        areas.append(house.meta.traversable_area_m2)
    console.print(f"wrote {count} {split} houses to {out} (mean traversable area {sum(areas) / count:.1f} m²)")


def _house_stats(directory: Path) -> dict:
    """Areas measured from each house's geometry (the simulator's raster), not read from its file."""
    from explorenav.houses.raster import house_raster
    from explorenav.houses.schema import house_files, load_house

    houses = [load_house(p) for p in house_files(directory)]
    areas = [round(house_raster(h).traversable_area_m2(), 2) for h in houses]
    rooms = [len(h.rooms) for h in houses]
    return {
        "dir": str(directory),
        "count": len(houses),
        "area_mean_m2": round(sum(areas) / len(areas), 2),
        "area_min_m2": min(areas),
        "area_max_m2": max(areas),
        "rooms_mean": round(sum(rooms) / len(rooms), 2),
        "rooms_min": min(rooms),
        "rooms_max": max(rooms),
        "houses": {h.id: {"area_m2": a, "rooms": len(h.rooms), "furniture": len(h.furniture)} for h, a in zip(houses, areas)},
    }


@houses_app.command("stats")
def houses_stats(directory: Path = typer.Argument(..., metavar="DIRECTORY", help="folder of house files"), as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Count, traversable area and rooms per house of a folder."""
    stats = _house_stats(directory)
    if as_json:
        print(json.dumps(stats, indent=1))
        return
    t = Table(title=f"houses in {directory}")
    for col in ("count", "mean area m²", "min area m²", "max area m²", "rooms (mean, min–max)"):
        t.add_column(col)
    t.add_row(
        str(stats["count"]),
        f"{stats['area_mean_m2']:.1f}",
        f"{stats['area_min_m2']:.1f}",
        f"{stats['area_max_m2']:.1f}",
        f"{stats['rooms_mean']:.1f} ({stats['rooms_min']}–{stats['rooms_max']})",
    )
    console.print(t)


@houses_app.command("show")
def houses_show(house: Path = typer.Argument(..., metavar="HOUSE", help="house file"), out: Path = typer.Option(..., help="PNG to write")) -> None:
    """Draw the top-down layout: white traversable, black occupied."""
    from explorenav.houses.draw import layout_image, write_png
    from explorenav.houses.schema import load_house

    _check_out(out, "file")
    write_png(out, layout_image(load_house(house)))
    console.print(f"wrote {out}")


# -- rollout ---------------------------------------------------------------------------------------
@app.command("rollout")
def rollout(
    house: Path = typer.Option(..., help="house file"),
    agent: str = typer.Option("random", help="baseline name or a checkpoint PATH.pt[#argmax]"),
    steps: int = typer.Option(500, help="episode length"),
    seed: int = typer.Option(0, help="seed of the start pose, the agent and the noise"),
    noise: float = typer.Option(0.0, help="odometry noise eta (0.1 = 10%)"),
    door_mode: str = typer.Option("open", help="open, passable or closed"),
    out: Path = typer.Option(Path("runs/rollout"), help="output folder"),
    save_frames: bool = typer.Option(False, "--save-frames", help="also write frames.npz (depth, RGB, true and estimated poses; ~0.5 MB per 1000 steps) for `explorenav map`"),
    video: Optional[Path] = typer.Option(None, help="also write the episode as an .mp4: the RGB view beside the agent's map, its path and the coverage so far"),
) -> None:
    """Run one episode; write trajectory.csv, map.png and summary.json (and frames.npz with --save-frames, a video with --video)."""
    from explorenav.tasks.agents import make_agent
    from explorenav.config import EnvConfig, validated
    from explorenav.env.explore_env import ExploreNavEnv
    from explorenav.houses.schema import load_house
    from explorenav.seeding import agent_seed
    from explorenav.tasks.rollout import RecorderGroup, run_episode, write_rollout

    if steps < 1:
        _fail(f"--steps must be at least 1, got {steps}")
    if seed < 0:
        _fail(f"--seed must be non-negative, got {seed}")
    _check_out(out, "folder")
    if video is not None:
        if video.suffix != ".mp4":
            _fail(f"--video {video}: write an .mp4 file")
        _check_out(video, "file", "--video")
    layout = load_house(house)  # a bad file fails here, before anything is written
    cfg = validated(EnvConfig, {"houses": (str(house),), "noise_eta": noise, "door_mode": door_mode, "max_steps": steps}, "rollout settings")
    the_agent = make_agent(agent, agent_seed(seed), house=layout, door_mode=door_mode, noise_eta=noise)
    env = ExploreNavEnv(**cfg.model_dump())
    recorder = None
    if save_frames:
        from explorenav.slam.frames import FrameRecorder

        recorder = FrameRecorder(noise_eta=noise, house_file=house, door_mode=door_mode)
    clip = None
    if video is not None:
        from explorenav.agents import agent_label
        from explorenav.tasks.video import VideoRecorder

        clip = VideoRecorder(env, video, agent_label(agent))
    try:
        record = run_episode(env, the_agent, steps, seed, recorder=RecorderGroup(recorder, clip))
    except BaseException:
        if clip is not None:
            clip.discard()
        raise
    if clip is not None:
        clip.close()
    final = record.final
    summary = {
        "house": str(house),
        "house_id": record.house_id,
        "agent": agent,
        "steps": steps,
        "seed": seed,
        "noise_eta": noise,
        "door_mode": door_mode,
        "true_coverage_m2": round(final["true_coverage_m2"], 4),
        "coverage_m2": round(final["coverage_m2"], 4),
        "collisions": sum(r[8] for r in record.rows),
    }
    if recorder is not None:
        recorder.save(out)  # before summary.json, so a finished rollout always has its frames
    write_rollout(out, env, record, summary)
    env.close()
    console.print(f"{agent} on {record.house_id}: {summary['true_coverage_m2']:.1f} m² covered in {steps} steps, {summary['collisions']} collisions → {out}"
                  + (f" (video {video})" if video is not None else ""))


# -- demos ---------------------------------------------------------------------------------------
TRAIN_HOUSES = Path(DEFAULT_HOUSE_ROOT) / "train"


def _progress_callback(progress, label: str):
    task = progress.add_task(label, total=None)

    def update(done: int, total: int) -> None:
        progress.update(task, completed=done, total=total)

    return update


def _progress():
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(), console=progress_console)


@demos_app.command("generate")
def demos_generate(
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder to tour"),
    count: int = typer.Option(693, help="number of demos (spread over the houses)"),
    seed: int = typer.Option(0, help="seed; demo i is the same for a given seed whatever the worker count"),
    out: Path = typer.Option(Path("data/demos/oracle_train.jsonl"), help="JSON Lines file to write"),
    workers: int = typer.Option(2, help="worker processes"),
) -> None:
    """Human-like oracle exploration tours of the true layouts (see README)."""
    from explorenav.demos.generate import generate_demos
    from explorenav.demos.schema import write_demos

    if count < 1 or workers < 1:
        _fail("--count and --workers must be at least 1")
    _check_out(out, "file")
    with _progress() as progress:
        demos = generate_demos(houses, count, seed, progress=_progress_callback(progress, "generating demos"), workers=workers)
    write_demos(out, demos)
    steps = sum(len(d) for d in demos)
    console.print(f"wrote {len(demos)} demos ({steps} steps) to {out}")


@demos_app.command("record")
def demos_record(
    house: Path = typer.Option(..., help="house file"),
    out: Path = typer.Option(..., help="JSON Lines file; the demo is appended"),
    seed: int = typer.Option(0, help="seed of the start pose"),
) -> None:
    """Drive the agent from the keyboard: w/s/a/d move, q/e turn, u undo, x save and quit, Esc quit."""
    from explorenav.demos.record import record_demo

    _check_out(out, "file")
    result = record_demo(house, out, seed, console)
    console.print(result["message"])


@demos_app.command("import")
def demos_import(
    files: list[Path] = typer.Argument(..., metavar="FILES", help="demo files: ours, or EmbodiedQA-style records"),
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder the demos refer to"),
    out: Path = typer.Option(..., help="JSON Lines file to write (only if something is kept)"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
) -> None:
    """Validate and convert external demos; drop those under 100 steps; report why records were dropped."""
    from explorenav.demos.importer import import_demos

    _check_out(out, "file")
    _, report = import_demos(files, houses, out=out)
    if report["kept"] == 0:
        _fail(f"demos import: kept none of the {report['records']} records ({report['dropped_by_reason']}); nothing written")
    if as_json:
        print(json.dumps(report, indent=1))
        return
    console.print(f"{report['records']} records: {report['kept']} kept, {report['dropped']} dropped {report['dropped_by_reason']}")
    for problem in report["problems"]:
        console.print(f"  {problem['where']}: {problem['message']}", highlight=False)


@demos_app.command("replay")
def demos_replay(
    demo_file: Path = typer.Argument(..., metavar="DEMO_FILE", help="demo JSON Lines file"),
    out: Path = typer.Option(Path("data/demos/dataset"), help="dataset folder to create"),
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder the demos refer to"),
    workers: int = typer.Option(2, help="worker processes"),
    overwrite: bool = typer.Option(False, help="replace an existing dataset"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
) -> None:
    """Re-simulate demos into a compressed, streamable dataset; demos whose poses diverge are dropped."""
    from explorenav.demos.replay import replay_demos

    _check_out(out, "folder")
    with _progress() as progress:
        report = replay_demos(demo_file, houses, out, workers=workers, overwrite=overwrite, progress=_progress_callback(progress, "replaying demos"))
    if as_json:
        print(json.dumps(report, indent=1))
        return
    console.print_json(data=report)


@demos_app.command("show")
def demos_show(
    demo_file: Path = typer.Argument(..., metavar="DEMO_FILE", help="demo JSON Lines file"),
    index: int = typer.Option(0, help="demo index (0-based)"),
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder"),
    out: Path = typer.Option(..., help="PNG to write"),
) -> None:
    """Draw a demo's path over its house layout."""
    from explorenav.demos.tools import draw_demo

    _check_out(out, "file")
    draw_demo(demo_file, index, houses, out)
    console.print(f"wrote {out}")


@demos_app.command("stats")
def demos_stats(demo_file: Path = typer.Argument(..., metavar="DEMO_FILE", help="demo JSON Lines file"), as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Count, length distribution and action histogram of a demo file."""
    from explorenav.demos.tools import demo_stats

    stats = demo_stats(demo_file)
    if as_json:
        print(json.dumps(stats, indent=1))
        return
    console.print_json(data=stats)


# -- eval ----------------------------------------------------------------------------------------
COVERAGE_TASKS = ("coverage", "noise", "affordance")
DOWNSTREAM_TASKS = ("localization", "spl")
DEFAULT_NOISE = "0,0.02,0.04,0.06,0.08,0.10"


def _parse_noise(text: str) -> tuple[float, ...]:
    etas = []
    for part in text.split(","):
        try:
            eta = float(part)
        except ValueError:
            _fail(f"--noise: {part.strip()!r} is not a number (expected a comma-separated list such as {DEFAULT_NOISE})")
        if not 0.0 <= eta <= 1.0:
            _fail(f"--noise: {eta} is outside [0, 1] (0.1 means 10% noise)")
        etas.append(eta)
    if len(set(etas)) != len(etas):
        _fail(f"--noise: {text!r} repeats a value")
    return tuple(etas)


def _downstream_table(task: str, agent: str, summary: dict) -> Table:
    if task == "spl":
        t = Table(title=f"SPL — {agent}: {summary['houses']} houses × {summary['queries']} queries")
        for col in ("map", "radius m", "SPL", "success", "path ratio"):
            t.add_column(col)
        for key, name in (("no_exploration", "no exploration"), ("with_exploration", "with exploration")):
            for radius, v in summary[key]["by_radius"].items():
                t.add_row(name, radius, f"{v['spl']:.3f}", f"{v['success_rate']:.2f}", f"{v['path_ratio_mean']:.2f}")
        return t
    t = Table(title=f"localization — {agent}")
    for col in ("features", "threshold m", "top-1", "top-5"):
        t.add_column(col)
    for feat, v in summary["by_features"].items():
        for thr in ("1.0", "2.0"):
            if thr in v["at"]:
                t.add_row(feat, thr, f"{v['at'][thr]['top1']:.3f}", f"{v['at'][thr]['top5']:.3f}")
    return t


@app.command("eval")
def evaluate(
    task: str = typer.Option(..., help="coverage, noise, affordance, localization or spl"),
    agent: Optional[str] = typer.Option(None, help="baseline name (random, straight, frontier, frontier_pg, oracle) or a checkpoint PATH.pt[#argmax] (sampled actions by default, as the paper)"),
    steps: int = typer.Option(1000, help="steps per episode"),
    runs: int = typer.Option(3, help="passes over the episode set, each with its own seed"),
    noise: Optional[str] = typer.Option(None, help=f"noise task: comma-separated eta values [default: {DEFAULT_NOISE}]"),
    episodes: Optional[int] = typer.Option(None, help="use only the first N episodes of the set"),
    workers: int = typer.Option(2, help="worker processes"),
    out: Optional[Path] = typer.Option(None, help="results folder [default: results/TASK/AGENT]"),
    episodes_file: Path = typer.Option(Path("data/episodes/test_coverage.json"), help="benchmark episode set (made on first use)"),
    house_dir: Path = typer.Option(Path(DEFAULT_HOUSE_ROOT) / "test", help="test houses, used when the episode set is made"),
    houses: Optional[int] = typer.Option(None, help="localization/spl: use only the first N test houses"),
    queries: Optional[int] = typer.Option(None, help="localization/spl: use only the first K queries per house"),
    features: Optional[str] = typer.Option(None, help="localization: colour-layout (default), resnet18-imagenet or resnet18-random"),
    weights: Optional[Path] = typer.Option(None, help="localization: torchvision ResNet-18 ImageNet state dict"),
    save_frames: bool = typer.Option(
        False, "--save-frames", help="coverage/noise/affordance: also write each episode's frames (epNNN.frames.npz, ~0.5 MB per 1000 steps) for `explorenav map`"
    ),
    posegraph: bool = typer.Option(
        False,
        "--posegraph",
        help="noise task: evaluate frontier_pg, frontier exploration whose map is rebuilt from gtsam pose-graph-optimised poses "
        "(a closure round every every_k = 50 steps; ~0.1-0.2 s per round plus ~0.3 s per map rebuild, see README)",
    ),
    rotate_deg: Optional[float] = typer.Option(
        None, help="coverage task: the benchmark houses and starts turned on the floor by this many degrees (data/houses/test_rotated_DEG/)"
    ),
    as_json: bool = typer.Option(False, "--json", help="print the summary as JSON"),
) -> None:
    """Coverage of an agent on the benchmark episodes, or the downstream localization/SPL task; resumes a killed run."""
    from explorenav.tasks.agents import check_agent_spec
    from explorenav.tasks.evaluate import TASK_DOORS, TIMING_FILE, plan_evaluation, run_jobs, summarise, summary_is_current

    _check_out(out, "folder")
    if posegraph:
        if task != "noise":
            _fail("--posegraph applies to --task noise only")
        if agent not in (None, "frontier_tuned", "frontier_pg"):
            _fail(f"--posegraph evaluates frontier_pg (frontier_tuned + pose graph); it cannot be combined with --agent {agent}")
        agent = "frontier_pg"
    if agent is None:
        _fail("--agent is required (a baseline name or a checkpoint .pt; or --task noise --posegraph)")
    if save_frames and task not in COVERAGE_TASKS:
        _fail(f"--save-frames applies to --task {'|'.join(COVERAGE_TASKS)} only")
    if task in DOWNSTREAM_TASKS:
        from explorenav.tasks.downstream import run_localization, run_spl

        ignored = [name for name, value in (("--episodes", episodes), ("--noise", noise), ("--rotate-deg", rotate_deg)) if value is not None]
        if ignored:
            _fail(f"{', '.join(ignored)} apply to the coverage tasks, not --task {task} (use --houses and --queries)")
        check_agent_spec(agent)
        if task == "localization":
            summary = run_localization(agent, out=out, workers=workers, houses=houses, queries=queries, features=features, weights=weights, console=progress_console)
        else:
            if features or weights:
                _fail("--features and --weights apply to --task localization only")
            summary = run_spl(agent, out=out, workers=workers, houses=houses, queries=queries, console=progress_console)
        if as_json:
            print(json.dumps(summary, indent=1))
        else:
            console.print(_downstream_table(task, agent, summary))
        return
    if houses is not None or queries is not None or features or weights:
        _fail("--houses, --queries, --features and --weights apply to --task localization|spl only")
    if task not in COVERAGE_TASKS:
        _fail(f"--task must be one of {', '.join((*COVERAGE_TASKS, *DOWNSTREAM_TASKS))}, got {task!r}")
    if noise is not None and task != "noise":
        _fail("--noise applies to --task noise only")
    if rotate_deg is not None and (task != "coverage" or not math.isfinite(rotate_deg)):
        _fail("--rotate-deg applies to --task coverage only, with a finite angle")
    for name, value in (("--steps", steps), ("--runs", runs), ("--workers", workers), ("--episodes", episodes if episodes is not None else 1)):
        if value < 1:
            _fail(f"{name} must be at least 1, got {value}")
    check_agent_spec(agent)
    if noise is not None and not noise.strip():
        _fail(f"--noise is empty (give comma-separated eta values such as {DEFAULT_NOISE}, or leave it out for that default)")
    etas = _parse_noise(DEFAULT_NOISE if noise is None else noise) if task == "noise" else (0.0,)
    out, jobs = plan_evaluation(task, agent, steps, runs, etas, episodes, out, episodes_file, house_dir, rotate_deg, save_frames)
    _check_out(out, "folder")
    if not save_frames and summary_is_current(out, jobs):  # made from these very jobs (a fresh clone ships no episode files)
        ran, summary = 0, json.loads((out / "summary.json").read_text())
        progress_console.print(f"{out}/summary.json is up to date (made by these {len(jobs)} episode jobs); nothing to run", highlight=False)
    else:
        ran = sum(run_jobs(jobs, workers, f"{task}: {agent}", progress_console, timing=out / TIMING_FILE).values())
        summary = summarise(out, jobs, {"task": task, "agent": agent, "door_mode": TASK_DOORS[task]})
    if as_json:
        slim = {**summary, "by_eta": {k: {kk: vv for kk, vv in v.items() if kk != "curve"} for k, v in summary["by_eta"].items()}}
        print(json.dumps(slim, indent=1))
        return
    t = Table(title=f"{task} — {agent}: {summary['episodes']} episodes × {runs} runs × {steps} steps ({ran} run now) → {out}")
    t.add_column("η")
    checkpoints = [s for s in ("500", "1000") if s in next(iter(summary["by_eta"].values()))["at"]]
    for s in checkpoints:
        t.add_column(f"coverage@{s} m², mean (min–max)")
    t.add_column(f"final @{steps} m²")
    t.add_column("collisions")
    for eta, v in summary["by_eta"].items():
        cells = [f"{v['at'][s]['mean']:.1f} ({v['at'][s]['min']:.1f}–{v['at'][s]['max']:.1f})" for s in checkpoints]
        f = v["final"]
        t.add_row(eta, *cells, f"{f['mean']:.1f} ({f['min']:.1f}–{f['max']:.1f})", f"{v['collisions_mean']:.1f}")
    console.print(t)
    for eta, v in summary["by_eta"].items():
        if "posegraph_cost" in v:
            c = v["posegraph_cost"]
            console.print(
                f"pose graph η={eta}: {c['rounds_per_episode']:.1f} closure rounds/episode, {c['round_s_mean']:.3f} s each (max {c['round_s_max']:.2f}); "
                f"{c['rebuilds_per_episode']:.1f} map rebuilds/episode, {c['rebuild_s_mean']:.3f} s each (max {c['rebuild_s_max']:.2f}); "
                f"{c['closures_accepted_per_episode']:.1f} of {c['closures_tried_per_episode']:.1f} closures accepted/episode"
            )


# -- map -----------------------------------------------------------------------------------------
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
        _fail(f"--poses must be one of {', '.join(POSE_SOURCES)}, got {poses!r}")
    if not voxel_m > 0:
        _fail(f"--voxel-m must be positive, got {voxel_m}")
    _check_out(out, "folder")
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
    _check_out(out, "folder")
    report, paths = optimize_to_files(frames_file, out)
    if as_json:
        print(json.dumps({**report, "files": [str(p) for p in paths]}, indent=1))
        return
    _posegraph_table(report)
    console.print(f"wrote {', '.join(str(p) for p in paths)}")


# -- train ---------------------------------------------------------------------------------------
@app.command("train")
def train_cmd(
    recipe: Path = typer.Option(..., help="YAML recipe (see recipes/)"),
    set_: list[str] = typer.Option(
        [], "--set", help="override a recipe key, the value read as YAML and validated: env.noise_eta=0.1, model.variant=rgb, "
        "ppo.lr=3e-5 or bc.epochs=5 (ppo. and bc. name the recipe's stage of that kind), stages.0.epochs=2; repeatable"
    ),
    out: Optional[Path] = typer.Option(None, help="run folder [default: runs/RECIPE_NAME]"),
    resume: bool = typer.Option(False, help="continue the run in --out from its last checkpoint"),
    device: Optional[str] = typer.Option(None, help="cpu or cuda [default: the recipe's]"),
    imagenet_weights: Optional[Path] = typer.Option(
        None, help="torchvision ResNet-18 ImageNet state dict: loaded into the policy's resnet18 encoders and/or the curiosity features"
    ),
    until: Optional[str] = typer.Option(None, help="stop once this stage (bc or ppo) is done"),
) -> None:
    """Behavioural cloning and/or PPO as a recipe says; checkpoints resume after a kill."""
    from explorenav.learn.train import train

    if device not in (None, "cpu", "cuda"):
        _fail(f"--device must be cpu or cuda, got {device!r}")
    _check_out(out, "folder")
    if until not in (None, "bc", "ppo"):
        _fail(f"--until must be bc or ppo, got {until!r}")
    summary = train(recipe, set_, out, resume, device, imagenet_weights=imagenet_weights, until=until)
    console.print_json(data=summary)


@app.command("card")
def card_cmd(
    run: Path = typer.Argument(..., metavar="RUN", help="training run folder (explorenav train --out)"),
    results: Path = typer.Option(Path("results"), help="results root of `explorenav eval`"),
) -> None:
    """Write RUN/MODEL_CARD.md: recipe, steps, wall time, BC accuracy, training coverage, eval results."""
    from explorenav.learn.card import write_model_card

    console.print(f"wrote {write_model_card(run, results)}")


# -- figures -------------------------------------------------------------------------------------
@app.command("figures")
def figures(
    results: Path = typer.Option(Path("results"), help="results root (results/TASK/AGENT)"),
    houses: Path = typer.Option(Path(DEFAULT_HOUSE_ROOT), help="house root with train/ and test/"),
    runs: list[Path] = typer.Option([Path("checkpoints"), Path("runs")], help="training run roots, searched for */ppo/metrics.csv (the training curve); repeatable"),
    out: Path = typer.Option(Path("paper_figures"), help="output folder"),
) -> None:
    """Regenerate every paper figure (PNG, PDF and CSV) from measured results."""
    from explorenav.figures.paper import make_all

    _check_out(out, "folder")
    t = Table(title=f"figures → {out}")
    t.add_column("figure")
    t.add_column("status")
    from explorenav.figures.downstream import draw_downstream_figures

    drawn = {**make_all(results, houses, runs, out), **draw_downstream_figures(results, out)}
    from explorenav.figures.inputs import INPUTS_FILE, figure_inputs
    from explorenav.io import write_json_atomic

    write_json_atomic(out / INPUTS_FILE, figure_inputs(results, houses, runs))  # last: what these figures were drawn from
    for name, result in drawn.items():
        t.add_row(name, f"[yellow]skipped:[/] {result}" if isinstance(result, str) else f"[green]written[/] ({len(result)} files)")
    console.print(t)


# -- study ---------------------------------------------------------------------------------------
STUDY_HELP = "study file (YAML; the paper's: recipes/study/paper.yaml)"


@study_app.command("plan")
def study_plan(study: Path = typer.Argument(..., metavar="STUDY", help=STUDY_HELP), as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Every job with its state (done, running, ready, waiting, stale, blocked), its command and what the rest costs."""
    from explorenav.study.runner import plan, plan_json
    from explorenav.study.spec import load_study

    spec = load_study(study)
    report = plan_json(plan(spec))
    if as_json:
        print(json.dumps(report, indent=1))
        return
    colour = {"done": "green", "running": "cyan", "ready": "yellow", "waiting": "white", "stale": "magenta", "blocked": "red"}
    t = Table(title=f"study {spec.name} ({study})")
    for col in ("job", "state", "detail", "CPUs", "CPU h left"):
        t.add_column(col, overflow="fold")
    for j in report["jobs"]:
        hours = "–" if j["state"] == "done" else ("unmeasured" if j["cpu_hours"] is None else f"{j['cpu_hours']:.2f}")
        t.add_row(j["id"], f"[{colour[j['state']]}]{j['state']}[/]", j["detail"], str(j["cpus"]), hours)
    console.print(t)
    r = report["remaining"]
    counts = ", ".join(f"{n} {k}" for k, n in report["counts"].items())
    console.print(f"{counts}. Left: {r['jobs']} jobs, {r['cpu_hours']:.1f} CPU hours measured ({r['wall_hours_one_at_a_time']:.1f} h one job at a time)"
                  + (f"; {len(r['jobs_without_estimate'])} jobs never measured: {', '.join(r['jobs_without_estimate'])}" if r["jobs_without_estimate"] else ""),
                  highlight=False)  # fmt: skip


@study_app.command("run")
def study_run(
    study: Path = typer.Argument(..., metavar="STUDY", help=STUDY_HELP),
    jobs: Optional[int] = typer.Option(None, help="jobs at once [default: 1 here; on Ray, what the cluster's CPUs allow]"),
    ray: Optional[str] = typer.Option(None, help="run each job as a Ray task: local (start Ray on this machine, bound to 127.0.0.1) or a cluster ADDRESS (host:port)"),
    only: list[str] = typer.Option([], help="run only the jobs whose id starts with this (e.g. train/il_rl_rgb); repeatable"),
    as_json: bool = typer.Option(False, "--json", help="print the outcome as JSON"),
) -> None:
    """Run what is not done, in dependency order; resumes after a kill; a failed job stops only the jobs that need it."""
    from explorenav.study.runner import run
    from explorenav.study.spec import load_study

    spec = load_study(study)
    say = lambda line: progress_console.print(line, highlight=False, markup=False, soft_wrap=True)  # noqa: E731
    outcome = run(spec, jobs, ray, say=say, only=tuple(only))
    if as_json:
        print(json.dumps(outcome, indent=1))
    else:
        console.print(f"study {spec.name}: {len(outcome['ran'])} ran, {len(outcome['failed'])} failed, {len(outcome['skipped'])} not run; "
                      f"{outcome['done']} of {outcome['jobs']} done", highlight=False)  # fmt: skip
        for jid, why in outcome["skipped"].items():
            console.print(f"  not run: {jid} ({why})", highlight=False, markup=False)
    if outcome["failed"]:
        raise typer.Exit(1)


# -- bench -----------------------------------------------------------------------------------------
@bench_app.command("env")
def bench_env_cmd(
    house: Optional[Path] = typer.Option(None, help=f"house file [default: first of {DEFAULT_HOUSE_ROOT}/test]"),
    steps: int = typer.Option(2000, help="timed steps"),
    image_size: int = typer.Option(80, help="image resolution"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """Render frames/s, full env steps/s and their ratio, on one core."""
    from explorenav.bench import bench_env
    from explorenav.houses.schema import house_files, load_house

    if steps < 1:
        _fail(f"--steps must be at least 1, got {steps}")
    house = house or house_files(Path(DEFAULT_HOUSE_ROOT) / "test")[0]
    load_house(house)
    result = bench_env(house, steps, image_size)
    if as_json:
        print(json.dumps(result))
        return
    t = Table(title=f"env benchmark on {house.name} ({image_size}×{image_size}, {steps} steps)")
    for col in ("render fps", "env steps/s", "ratio", "non-render ms/step"):
        t.add_column(col)
    t.add_row(f"{result['render_fps']:.0f}", f"{result['env_steps_per_s']:.0f}", f"{result['ratio']:.2f}", f"{result['non_render_ms_per_step']:.2f}")
    console.print(t)


@bench_app.command("train")
def bench_train_cmd(
    recipe: Path = typer.Option(..., help="YAML recipe with a ppo stage"),
    set_: list[str] = typer.Option([], "--set", help="override a recipe key (repeatable)"),
    steps: int = typer.Option(4000, help="env steps to time (whole PPO iterations)"),
    device: Optional[str] = typer.Option(None, help="cpu or cuda"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """End-to-end PPO env-steps/s (rollout and update together) and where the time goes."""
    from explorenav.learn.train import bench_train

    result = bench_train(recipe, set_, steps, device)
    if as_json:
        print(json.dumps(result))
        return
    console.print_json(data=result)


@bench_app.command("bc")
def bench_bc_cmd(
    recipe: Path = typer.Option(..., help="YAML recipe with a bc stage"),
    set_: list[str] = typer.Option([], "--set", help="override a recipe key (repeatable)"),
    updates: int = typer.Option(40, help="optimiser steps to time"),
    val_windows: int = typer.Option(32, help="validation windows to time"),
    device: Optional[str] = typer.Option(None, help="cpu or cuda"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """Behavioural-cloning samples/s (demonstrated steps a second) and where the time goes."""
    from explorenav.learn.train import bench_bc

    result = bench_bc(recipe, set_, updates, val_windows, device)
    if as_json:
        print(json.dumps(result))
        return
    console.print_json(data=result)


def main() -> None:
    try:
        app()
    except ExploreNavError as err:
        Console(stderr=True).print(f"[bold red]error:[/] {err}", highlight=False, soft_wrap=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
