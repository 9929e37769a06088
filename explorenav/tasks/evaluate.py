"""Coverage evaluation (`explorenav eval --task coverage|noise|affordance`).

Protocol (paper §4.2): every agent runs the same benchmark episodes (20 test
houses x 5 starts), `runs` times with different seeds; a run is one pass over
the episodes. Coverage is always scored on the true map (true poses); under
noise the agent acts on its own estimated map.

Results directory layout (all JSON/CSV, written atomically):

  OUT/eta_0.00/run0/ep000.json   one episode: per-step arrays
        {"house_id", "start_pose", "seed", "steps", "noise_eta", "door_mode",
         "true_coverage_m2": [steps+1], "coverage_m2": [steps+1],
         "collisions": [steps+1] (cumulative), "trajectory": [[x, y, yaw], ...] (true)}
  OUT/eta_0.00/run0/ep000.frames.npz  with --save-frames: the episode's depth,
                                 RGB, true and estimated poses (explorenav.slam.frames),
                                 written before ep000.json
  OUT/summary.json               per eta: final and checkpoint coverage, mean
                                 with min-max over runs, and the mean curve
  OUT/curve.csv                  eta, step, mean, min, max (m², over runs)
  OUT/parts/eta_0.00_run0.json   a finished pass's aggregate (`part_from_episodes`), all
                                 the summary needs of its episodes: commit it and an
                                 unfinished evaluation resumes on a fresh checkout with
                                 the passes left; removed when summary.json is written

Which results are current, and what a rerun reuses, is explorenav.tasks.results
(fingerprints, part files, the shared eta = 0 row). Here: the jobs of an
evaluation (`plan_evaluation`), running those whose episode files are not
theirs (`run_jobs`: a missing, unreadable or stale file is run again, and it
says how many and why; so is a damaged one under a current summary,
`repair_episodes`), and the summary (`summarise`). A learned agent plays a
house's starts side by side (`job_groups`, POLICY_BATCH), one forward pass a
step for all of them. With --save-frames the episodes that have no frames file
are run again too. Episodes of frontier_pg also record the cost of its
pose-graph rounds ("posegraph_cost", PoseGraphFrontierAgent.episode_extras).
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from pathlib import Path

import numpy as np

from explorenav.constants import NOISE_SWEEP_ETAS
from explorenav.io import append_jsonl, write_json_atomic, write_text_atomic
from explorenav.procs import run_each, sigterm_interrupts
from explorenav.progress import LiveProgress
from explorenav.tasks.results import (CHECKPOINT_STEPS, PARTS_DIR, RESULTS_FORMAT, EvalJob, agent_identity, check_results_owner, current_part,
                                      episode_digest, eta_digests, job_fingerprint, jobs_digest, jobs_to_run, part_from_episodes, part_path, passes)  # fmt: skip


def episode_seed(run: int, index: int) -> int:
    """The same for every agent and noise level, so comparisons are paired."""
    return 10_000 * (run + 1) + index


def episode_file(out: Path, eta: float, run: int, index: int) -> Path:
    return out / f"eta_{eta:.2f}" / f"run{run}" / f"ep{index:03d}.json"


def plan_jobs(
    agent: str, episodes: list[dict], out: Path, runs: int, steps: int, etas: tuple[float, ...], door_mode: str,
    save_frames: bool = False, task: str = "coverage",
) -> list[EvalJob]:  # fmt: skip
    from explorenav.io import canonical_json

    identity = agent_identity(agent)
    digests = {ep["index"]: episode_digest(ep) for ep in episodes}
    return [
        EvalJob(
            agent=agent,
            house_file=ep["house_file"],
            start_pose=tuple(ep["start_pose"]),
            house_id=ep["house_id"],
            index=ep["index"],
            run=run,
            seed=episode_seed(run, ep["index"]),
            steps=steps,
            noise_eta=eta,
            door_mode=door_mode,
            path=str(episode_file(out, eta, run, ep["index"])),
            save_frames=save_frames,
            fingerprint=canonical_json(job_fingerprint(task, identity, steps, eta, door_mode, digests[ep["index"]], run, episode_seed(run, ep["index"]))),
        )
        for eta in etas
        for run in range(runs)
        for ep in episodes
    ]


TASK_DOORS = {"coverage": "open", "noise": "open", "affordance": "passable"}  # door mode of each coverage task


def task_etas(task: str, noise: tuple[float, ...] | None = None) -> tuple[float, ...]:
    """The noise levels a coverage task runs at: `noise` if given, else the paper's sweep for `noise`, 0 for the others."""
    if noise is not None:
        return tuple(noise)
    return NOISE_SWEEP_ETAS if task == "noise" else (0.0,)


def plan_evaluation(
    task: str, agent: str, steps: int, runs: int, etas: tuple[float, ...], episodes: int | None, out: Path | None,
    episodes_file: Path, house_dir: Path, rotate_deg: float | None = None, save_frames: bool = False, write: bool = True,
) -> tuple[Path, list[EvalJob]]:  # fmt: skip
    """The results folder and episode jobs of `explorenav eval --task coverage|noise|affordance`.

    Default folder: results/TASK/LABEL (TASK coverage_rotated_DEG with `rotate_deg`). write=False
    builds a missing episode set (and rotated houses) in memory only, for `explorenav study plan`.
    One-line errors for an episode count beyond the set and for a folder another agent owns.
    """
    from explorenav.agents import agent_label
    from explorenav.errors import ExploreNavError
    from explorenav.tasks.episodes import ensure_episode_set, load_episode_set, make_episode_set

    if write or Path(episodes_file).exists():
        eps = ensure_episode_set(episodes_file, house_dir) if write else load_episode_set(episodes_file)
    else:
        eps = make_episode_set(house_dir)["episodes"]
    if episodes is not None and episodes > len(eps):
        raise ExploreNavError(f"--episodes {episodes}: the episode set {episodes_file} has only {len(eps)}")
    eps = eps[:episodes] if episodes else eps
    results_task = task
    if rotate_deg is not None:
        from explorenav.config import DEFAULT_HOUSE_ROOT
        from explorenav.tasks.episodes import rotated_episode_set

        results_task = f"coverage_rotated_{rotate_deg:g}"
        eps = rotated_episode_set(eps, rotate_deg, Path(DEFAULT_HOUSE_ROOT) / f"test_rotated_{rotate_deg:g}")
    out = Path(out) if out is not None else Path("results") / results_task / agent_label(agent)
    check_results_owner(out, agent_identity(agent))
    return out, plan_jobs(agent, eps, out, runs, steps, etas, TASK_DOORS[task], save_frames=save_frames, task=results_task)


_ENVS: dict = {}  # per worker process: the envs of one (house, door mode, eta)
POLICY_BATCH = 5  # a learned agent plays up to this many episodes of one house side by side (one forward pass a step)


def job_groups(jobs: list[EvalJob]) -> list[tuple[EvalJob, ...]]:
    """What one worker call runs: for a checkpoint agent, consecutive jobs of one house, door mode, eta and
    run, up to POLICY_BATCH of them (a house's starts); one job each for a baseline."""
    from explorenav.agents.spec import is_checkpoint_spec

    groups: list[list[EvalJob]] = []
    for j in jobs:
        last = groups[-1] if groups else None
        same = last is not None and is_checkpoint_spec(j.agent) and len(last) < POLICY_BATCH and \
            (last[0].agent, last[0].house_file, last[0].door_mode, last[0].noise_eta, last[0].run) == (j.agent, j.house_file, j.door_mode, j.noise_eta, j.run)
        if same:
            last.append(j)
        else:
            groups.append([j])
    return [tuple(g) for g in groups]


def _worker_envs(job: EvalJob, n: int) -> list:
    from explorenav.env.explore_env import ExploreNavEnv

    key = (job.house_file, job.door_mode, job.noise_eta)
    if key not in _ENVS:
        for envs in _ENVS.values():
            for env in envs:
                env.close()
        _ENVS.clear()
        _ENVS[key] = []
    envs = _ENVS[key]
    while len(envs) < n:
        envs.append(ExploreNavEnv(houses=(job.house_file,), door_mode=job.door_mode, noise_eta=job.noise_eta, max_steps=job.steps))
    return envs[:n]


def episode_result(job: EvalJob, record) -> dict:
    """An episode file's content: the job, its fingerprint and the per-step curves (record: an EpisodeRecord)."""
    return {
        "house_id": job.house_id,
        "index": job.index,
        "run": job.run,
        "start_pose": list(job.start_pose),
        "seed": job.seed,
        "steps": job.steps,
        "noise_eta": job.noise_eta,
        "door_mode": job.door_mode,
        "agent": job.agent,
        "fingerprint": json.loads(job.fingerprint),
        "true_coverage_m2": np.round(record.column("true_coverage_m2"), 4).tolist(),
        "coverage_m2": np.round(record.column("coverage_m2"), 4).tolist(),
        "collisions": np.cumsum(record.column("bump")).astype(int).tolist(),
        "trajectory": np.round(record.poses(), 4).tolist(),
    }


def run_group(jobs: tuple[EvalJob, ...]) -> list[str]:
    """Run a `job_groups` group in this process, its episodes side by side, and write their files; returns the paths."""
    from explorenav.agents.spec import checkpoint_spec, is_checkpoint_spec
    from explorenav.seeding import agent_seed
    from explorenav.tasks.agents import make_agent
    from explorenav.tasks.rollout import OneEpisode, run_episodes

    first = jobs[0]
    envs = _worker_envs(first, len(jobs))
    if is_checkpoint_spec(first.agent):
        from explorenav.learn.agent import PolicyBatch

        path, mode = checkpoint_spec(first.agent)
        agent = PolicyBatch(path, [agent_seed(j.seed) for j in jobs], deterministic=mode == "argmax")
    else:
        world = envs[0].world_at(first.house_file)
        agent = OneEpisode(make_agent(first.agent, seed=agent_seed(first.seed), world=world, noise_eta=first.noise_eta))
    recorders = [None] * len(jobs)
    if first.save_frames:
        from explorenav.slam.frames import FrameRecorder

        recorders = [FrameRecorder(noise_eta=j.noise_eta, house_file=j.house_file, door_mode=j.door_mode) for j in jobs]
    records = run_episodes(envs, agent, first.steps, [j.seed for j in jobs], [{"start_pose": j.start_pose} for j in jobs], recorders)
    for job, record, recorder, extras in zip(jobs, records, recorders, agent.episode_extras()):
        if recorder is not None:
            recorder.save(job.frames_path)  # frames first: a finished episode always has its frames
        write_json_atomic(job.path, {**episode_result(job, record), **extras})
    return [j.path for j in jobs]


TIMING_FILE = "timing.jsonl"  # OUT/timing.jsonl: one line per run that ran episodes (not a result: estimates only)


def _unfinished(jobs: list[EvalJob], by_pass: dict, write_parts: bool) -> tuple[dict[str, int], list[EvalJob], dict[tuple[float, int], int]]:
    """(reasons, todo, pending): why jobs must run ({"missing": n, ...}), those jobs, and how many each pass
    (eta, run) has left. A pass with none left and no part file gets its part now (when `write_parts`)."""
    reasons: dict[str, int] = {}
    todo = []
    candidates = jobs_to_run(jobs, {})  # passes with a current part file are done, episode files or not
    for j in candidates:
        status = j.status()
        if status != "done":
            reasons[status] = reasons.get(status, 0) + 1
            todo.append(j)
    pending: dict[tuple[float, int], int] = {}
    for j in todo:
        pending[(j.noise_eta, j.run)] = pending.get((j.noise_eta, j.run), 0) + 1
    for key in {(j.noise_eta, j.run) for j in candidates} - set(pending) if write_parts else ():  # finished before, no part yet
        write_json_atomic(part_path(by_pass[key][0]), part_from_episodes(by_pass[key]))
    return reasons, todo, pending


def run_jobs(jobs: list[EvalJob], workers: int, progress_label: str, console, timing: Path | None = None,
             write_parts: bool = True) -> dict[str, int]:  # fmt: skip
    """Run the jobs whose episode files are not theirs (EvalJob.status) in `workers` processes.

    Returns how many ran, by reason: {"missing": n, "stale": n, ...}; it says so on `console`
    when some reran over files that were there (unreadable, stale, no frames). `timing`: a file
    to append {episodes, steps, workers, wall_s} to when episodes ran (explorenav.study.estimate).
    `write_parts`: False when summary.json already holds every pass (`repair_episodes`).
    First a one-line error when the folder holds another agent's episodes (`check_results_owner`).
    Ctrl-C or SIGTERM ends the run within seconds, its finished episodes kept, and says how many.
    """
    if not jobs:
        return {}
    check_results_owner(Path(jobs[0].path).parents[2], json.loads(jobs[0].fingerprint)["agent"])
    by_pass = passes(jobs)
    reasons, todo, pending = _unfinished(jobs, by_pass, write_parts)

    def finished_group(group: tuple[EvalJob, ...]) -> None:
        """Count a group's episodes off their pass; write the pass's part once it has none left."""
        for j in group:
            key = (j.noise_eta, j.run)
            pending[key] -= 1
            if pending[key] == 0 and write_parts:
                write_json_atomic(part_path(j), part_from_episodes(by_pass[key]))

    if not todo:
        return reasons
    again = {k: v for k, v in reasons.items() if k != "missing"}
    if again:
        why = {"unreadable": "unreadable", "stale": "made by another job (fingerprint differs)", "no frames": "without frames"}
        console.print(f"rerunning {sum(again.values())} episode(s): " + ", ".join(f"{n} {why[k]}" for k, n in again.items()))
    t0 = time.perf_counter()
    progress = LiveProgress(progress_label, len(jobs), len(jobs) - len(todo), unit="episodes", console=console)
    finished = len(jobs) - len(todo)

    def done(group: tuple[EvalJob, ...], paths: list[str]) -> None:
        nonlocal finished
        finished += len(paths)
        finished_group(group)
        progress.update(finished)

    try:
        with sigterm_interrupts():
            run_each(run_group, job_groups(todo), workers, done)  # jobs of one house back to back: each worker reuses its scene
    except KeyboardInterrupt:
        # Workers write an episode file when it is finished, before the parent hears of it: count the files.
        kept = len(jobs) - sum(j.status() != "done" for j in todo)
        progress.update(kept)
        progress.close()
        console.print(f"interrupted: {kept}/{len(jobs)} episodes finished and kept; the same command resumes from them", highlight=False)
        raise
    finally:
        progress.close()
    if timing is not None:
        append_jsonl(timing, {"episodes": len(todo), "steps": todo[0].steps, "workers": workers, "wall_s": round(time.perf_counter() - t0, 2)})
    return reasons


def repair_episodes(jobs: list[EvalJob], workers: int, progress_label: str, console) -> int:
    """Under a current summary.json: rerun the episode files that are there but not their job's (truncated,
    overwritten), so none is left damaged; a missing one stays missing (the summary holds it, and a fresh
    clone has none). The reruns give the same bytes, so the summary stays current. Returns how many reran."""
    present = [j for j in jobs if os.path.exists(j.path)]
    return sum(run_jobs(present, workers, progress_label, console, write_parts=False).values())


def posegraph_cost(costs: list[dict]) -> dict:
    """Pooled pose-graph cost of frontier_pg episodes (each a PoseGraphFrontierAgent.cost_summary())."""
    rounds = sum(c["rounds"] for c in costs)
    rebuilds = sum(c["rebuilds"] for c in costs)
    n = len(costs)
    return {
        "episodes": n,
        "rounds_per_episode": round(rounds / n, 2),
        "round_s_mean": round(sum(c["round_s_mean"] * c["rounds"] for c in costs) / max(rounds, 1), 4),
        "round_s_max": max(c["round_s_max"] for c in costs),
        "rebuilds_per_episode": round(rebuilds / n, 2),
        "rebuild_s_mean": round(sum(c["rebuild_s_mean"] * c["rebuilds"] for c in costs) / max(rebuilds, 1), 4),
        "rebuild_s_max": max(c["rebuild_s_max"] for c in costs),
        "closures_accepted_per_episode": round(sum(c["closures_accepted"] for c in costs) / n, 2),
        "closures_tried_per_episode": round(sum(c["closures_tried"] for c in costs) / n, 2),
    }


def checkpoint_steps(steps: int) -> list[int]:
    """The steps a summary reports coverage at ("at"): the paper's checkpoints that episodes of `steps` steps reach,
    and their last step, so that a short evaluation names the one it has."""
    return sorted({s for s in CHECKPOINT_STEPS if s <= steps} | {steps})


def _eta_row(parts: list[dict], steps: int, indices: list[int], digest: str) -> tuple[dict, np.ndarray]:
    """One noise level's summary row from its passes' parts (one a run, `part_from_episodes`); with its
    curve unrounded, (3, steps + 1): the mean, min and max over runs of each step's mean over episodes."""
    at_runs = [p.get("at_by_episode") for p in parts]  # each episode's coverage at the earlier checkpoint steps (a part of older code has none)
    costs = [c for p in parts for c in p["posegraph_costs"]]
    per_run = np.array([p["curve"] for p in parts])  # (runs, steps+1): mean over episodes
    mean, lo, hi = per_run.mean(axis=0), per_run.min(axis=0), per_run.max(axis=0)

    def at(step: int) -> dict:
        s = min(step, steps)
        return {"mean": round(float(mean[s]), 2), "min": round(float(lo[s]), 2), "max": round(float(hi[s]), 2)}

    row = {
        "episodes_digest": digest,
        "final": at(steps),
        "at": {str(s): at(s) for s in checkpoint_steps(steps)},
        "collisions_mean": round(float(np.mean([p["collisions_mean"] for p in parts])), 2),
        "final_by_episode": {"index": indices, "runs": [p["finals"] for p in parts]},  # per run, each episode's final coverage (for paired comparisons)
        **({"at_by_episode": {t: [r[t] for r in at_runs] for t in at_runs[0]}} if all(at_runs) and at_runs[0] else {}),
        "curve": {"mean": np.round(mean, 3).tolist(), "min": np.round(lo, 3).tolist(), "max": np.round(hi, 3).tolist()},
    }
    if costs:
        row["posegraph_cost"] = posegraph_cost(costs)
    return row, np.stack([mean, lo, hi])


def summarise(out: Path, jobs: list[EvalJob], meta: dict, shared: dict[str, dict] | None = None) -> dict:
    """Aggregate episode files into summary.json and curve.csv; the rows in `shared` (`shared_rows`) are
    taken as they are instead of from episode files."""
    runs, steps, shared = sorted({j.run for j in jobs}), jobs[0].steps, shared or {}
    by_pass, digests = passes(jobs), eta_digests([j for j in jobs if f"{j.noise_eta:.2f}" not in shared])  # a shared row keeps its own
    by_eta, csv_rows = {}, []
    for eta in sorted({j.noise_eta for j in jobs}):
        key = f"{eta:.2f}"
        if key in shared:
            by_eta[key], curve = shared[key], np.array([shared[key]["curve"][k] for k in ("mean", "min", "max")])
        else:
            parts = [current_part(by_pass[(eta, run)]) or part_from_episodes(by_pass[(eta, run)]) for run in runs]
            by_eta[key], curve = _eta_row(parts, steps, [j.index for j in by_pass[(eta, runs[0])]], digests[key])
        csv_rows += [(key, s, *(f"{v:.3f}" for v in curve[:, s])) for s in range(steps + 1)]
    summary = {**meta, "agent_identity": json.loads(jobs[0].fingerprint)["agent"], "format": RESULTS_FORMAT, "jobs_digest": jobs_digest(jobs), "runs": len(runs), "steps": steps,
               "episodes": len({j.index for j in jobs}), "by_eta": by_eta}  # fmt: skip
    write_json_atomic(out / "summary.json", summary)
    if (out / PARTS_DIR).is_dir():
        import shutil

        shutil.rmtree(out / PARTS_DIR)  # summary.json now holds every pass
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([("eta", "step", "mean_m2", "min_m2", "max_m2"), *csv_rows])
    write_text_atomic(out / "curve.csv", buf.getvalue())
    return summary
