"""Where a result came from, and whether it is current: the results format every task writes.

Every episode file records the FINGERPRINT of the job that made it
(`job_fingerprint`: results format, task, the agent by name or by the
SHA-256 of its policy's config and weights, and its action mode, steps, eta,
door mode, the episode's digest and seed). summary.json records the digest of
all its jobs' fingerprints (`jobs_digest`): it is the shipped result, and a
run whose summary is current runs nothing, episode files or not. A re-run
reuses a file only when its fingerprint matches (`EvalJob.status`), so a killed
evaluation resumes where it stopped. A folder with any episode that another
agent or checkpoint made is refused (`check_results_owner`), and every episode
read into a summary must carry its job's fingerprint (`read_episode`): results
of two agents never mix. An evaluation holds OUT/.eval.lock for its whole run
(`results_folder_lock`). A finished pass leaves OUT/parts/eta_E_runR.json
(`part_from_episodes`) until summary.json holds it. A noise sweep's eta = 0
row is the coverage task's: it is taken from results/coverage/LABEL/summary.json
when that is current (`shared_rows`). `evaluation_status` puts these together:
what `explorenav eval` and `explorenav study` both ask of a results folder.
The downstream tasks (explorenav.tasks.downstream) use the same format version
and agent identities.
"""

from __future__ import annotations

import functools
import json
import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from explorenav.io import canonical_json, read_json_object, write_json_atomic

RESULTS_FORMAT = 2  # 2: episode files carry their job's fingerprint
CHECKPOINT_STEPS = (500, 1000)  # the steps a summary reports coverage at (the paper's), where episodes reach them


@dataclass(frozen=True)
class EvalJob:
    agent: str
    house_file: str
    start_pose: tuple[float, float, float]
    house_id: str
    index: int
    run: int
    seed: int
    steps: int
    noise_eta: float
    door_mode: str
    path: str
    save_frames: bool = False  # record the episode's frames beside its file (frames_path_for)
    fingerprint: str = ""  # canonical JSON of job_fingerprint(...): what made the episode file

    @property
    def frames_path(self) -> str:
        from explorenav.slam.frames import frames_path_for

        return str(frames_path_for(self.path))

    def status(self) -> str:
        """'done' when the episode file is this job's; else why it must run: missing, unreadable, stale, no frames."""
        if not os.path.exists(self.path):
            return "missing"
        if (episode := read_json_object(self.path)) is None:
            return "unreadable"
        found = episode.get("fingerprint")
        if found != json.loads(self.fingerprint):
            return "stale"
        if self.save_frames and not os.path.exists(self.frames_path):
            return "no frames"
        return "done"


def agent_identity(spec: str) -> dict:
    """What an agent spec stands for: a baseline by name; a checkpoint by its policy (SHA-256 of its model
    config and weights, learn.checkpoint.policy_digest) and action mode; an outside agent by its factory,
    arguments and source file's SHA-256 (explorenav.agents.outside.outside_identity)."""
    from explorenav.agents import checkpoint_spec, is_checkpoint_spec
    from explorenav.agents.spec import outside_spec

    if outside_spec(spec) is not None:
        from explorenav.agents.outside import outside_identity

        return outside_identity(spec)
    if not is_checkpoint_spec(spec):
        return {"baseline": spec}
    path, mode = checkpoint_spec(spec)
    return {"policy_sha256": _policy_digest(str(path), path.stat().st_mtime_ns, path.stat().st_size), "action_mode": mode}


@functools.lru_cache(maxsize=64)
def _policy_digest(path: str, mtime_ns: int, size: int) -> str:
    """The policy's digest, after building the policy once: weights that do not fit the model_config, or a
    bad model_config, are a one-line error here, in the process that plans the jobs, not in a worker after
    the progress line."""
    from explorenav.learn.checkpoint import build_policy, load_checkpoint, policy_digest

    build_policy(load_checkpoint(path, "policy checkpoint"), path)
    return policy_digest(path)


def episode_digest(ep: dict) -> str:
    """SHA-256 of a benchmark episode: its house file's hash, start pose and index."""
    import hashlib

    entry = {"house_sha256": ep["house_sha256"], "start_pose": list(ep["start_pose"]), "index": ep["index"]}
    return hashlib.sha256(canonical_json(entry).encode()).hexdigest()


def fingerprint_task(task: str, eta: float) -> str:
    """The task an episode belongs to. A noise sweep's eta = 0 episodes are the coverage task's (same env,
    episodes and seeds, episode_seed): they carry its fingerprint, and the sweep takes their row from the
    coverage results when those are current (`shared_rows`)."""
    return "coverage" if task == "noise" and eta == 0 else task


def job_fingerprint(task: str, identity: dict, steps: int, eta: float, door_mode: str, digest: str, run: int, seed: int) -> dict:
    return {"format": RESULTS_FORMAT, "task": fingerprint_task(task, eta), "agent": identity, "steps": steps, "noise_eta": eta,
            "door_mode": door_mode, "episode": digest, "run": run, "seed": seed}  # fmt: skip


def check_results_owner(out: Path, identity: dict) -> None:
    """A one-line error when `out` holds episodes that another agent or checkpoint made (an outside agent's
    edited source is the same agent: its episodes rerun, `owner_key`)."""
    from explorenav.agents.outside import owner_key
    from explorenav.errors import ExploreNavError

    hint = " or --label" if "factory" in identity else ""  # outside agents named alike share a default label
    for path in sorted(Path(out).glob("eta_*/run*/ep*.json")):  # every file: two runs into one folder mixed them
        found = (recorded_fingerprint(path) or {}).get("agent")  # None when unreadable: it will be rerun
        if found is not None and owner_key(found) != owner_key(identity):
            raise ExploreNavError(f"{out} holds episodes of another agent ({path.relative_to(out)}: {found}, not {identity}); choose another --out{hint}")
    # a shipped folder holds only its summary: that is another agent's results too (None: no summary, an
    # unreadable one, or one written before summaries named their agent)
    found = (read_json_object(Path(out) / "summary.json") or {}).get("agent_identity")
    if found is not None and owner_key(found) != owner_key(identity):
        raise ExploreNavError(f"{out} holds the summary of another agent ({found}, not {identity}); choose another --out{hint}")


def recorded_fingerprint(path: Path) -> dict | None:
    """The fingerprint an episode file records, or None (unreadable, or none recorded). Only that object is
    parsed, not the per-step arrays before it (canonical JSON sorts the keys): the owner check reads every
    file of a folder, thousands for a noise sweep."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError):
        return None
    key = '\n "fingerprint": '
    at = text.find(key)
    try:
        found = json.JSONDecoder().raw_decode(text, at + len(key))[0] if at >= 0 else None
    except ValueError:
        return None
    return found if isinstance(found, dict) else None


EVAL_LOCK = ".eval.lock"  # OUT/.eval.lock: held while an evaluation runs in OUT (explorenav.locks)


@contextmanager
def results_folder_lock(out: Path) -> Iterator[None]:
    """Hold OUT/.eval.lock for the block: a second evaluation into OUT is a one-line error naming this one
    (two at once mixed their episodes, and one's summary reported the other's). A folder made only for the
    lock is removed again when nothing was written in it."""
    from explorenav import locks

    with locks.folder_held(out, EVAL_LOCK, f"results folder {out}"):
        yield


def jobs_digest(jobs: list[EvalJob]) -> str:
    """SHA-256 of the jobs' fingerprints, in order: which episodes a summary was made from."""
    import hashlib

    return hashlib.sha256("\n".join(j.fingerprint for j in jobs).encode()).hexdigest()


def episodes_digest(jobs: list[EvalJob]) -> str:
    """SHA-256 of the jobs' fingerprints without their agent, in order: which episodes the jobs ran
    (houses, starts, seeds, runs, steps, noise, doors), whoever played them. Two summary rows with one
    digest can be paired episode by episode."""
    import hashlib

    played = [{k: v for k, v in json.loads(j.fingerprint).items() if k != "agent"} for j in jobs]
    return hashlib.sha256("\n".join(canonical_json(f) for f in played).encode()).hexdigest()


def eta_digests(jobs: list[EvalJob]) -> dict[str, str]:
    """{eta: episodes_digest of that noise level's jobs}, as summary.json's by_eta rows name them."""
    by_eta: dict[str, list[EvalJob]] = {}
    for j in jobs:
        by_eta.setdefault(f"{j.noise_eta:.2f}", []).append(j)
    return {eta: episodes_digest(group) for eta, group in by_eta.items()}


def with_episodes_digest(out: Path, summary: dict, jobs: list[EvalJob]) -> dict:
    """A current summary made before its rows named their episodes: each by_eta row given its digest and
    OUT/summary.json rewritten atomically. Sound because the summary's jobs_digest says it was made from
    exactly `jobs`."""
    if all("episodes_digest" in row for row in summary["by_eta"].values()):
        return summary
    digests = eta_digests(jobs)
    summary = {**summary, "by_eta": {eta: {**row, "episodes_digest": digests[eta]} for eta, row in summary["by_eta"].items()}}
    write_json_atomic(Path(out) / "summary.json", summary)
    return summary


def summary_is_current(out: Path, jobs: list[EvalJob]) -> bool:
    """Whether OUT/summary.json was made from exactly these jobs' episodes (its jobs_digest). The
    summary is what ships: a fresh clone holds no episode files, and its results still count."""
    s = read_json_object(Path(out) / "summary.json")
    return s is not None and s.get("format") == RESULTS_FORMAT and s.get("jobs_digest") == jobs_digest(jobs)


def shared_rows(task: str, agent: str, out: Path, jobs: list[EvalJob]) -> dict[str, dict]:
    """The rows of a noise sweep that the coverage results beside it already hold: {"0.00": its by_eta
    entry, with "source"} when OUT/../../coverage/LABEL/summary.json was made from exactly this sweep's
    eta = 0 jobs (same agent, episodes, runs and steps); else {}."""
    from explorenav.agents import agent_label

    zero = [j for j in jobs if j.noise_eta == 0]
    if task != "noise" or not zero:
        return {}
    source = Path(out).parent.parent / "coverage" / agent_label(agent)
    if not summary_is_current(source, zero):
        return {}
    row = json.loads((source / "summary.json").read_text())["by_eta"]["0.00"]
    return {"0.00": {**row, "source": str(source / "summary.json")}}


PARTS_DIR = "parts"  # OUT/parts/eta_0.04_run1.json: one finished pass's aggregate, until summary.json is written


def passes(jobs: list[EvalJob]) -> dict[tuple[float, int], list[EvalJob]]:
    """The jobs by pass: (eta, run) -> that pass's episodes, in order."""
    out: dict[tuple[float, int], list[EvalJob]] = {}
    for j in jobs:
        out.setdefault((j.noise_eta, j.run), []).append(j)
    return out


def part_path(job: EvalJob) -> Path:
    """OUT/parts/eta_E_runR.json of the pass `job` belongs to (OUT: the folder above its eta_* folder)."""
    return Path(job.path).parents[2] / PARTS_DIR / f"eta_{job.noise_eta:.2f}_run{job.run}.json"


def part_from_episodes(jobs: list[EvalJob]) -> dict:
    """One pass's aggregate, from its episode files: all `summarise` needs of them. A part is small and
    not ignored by git, so a sweep's finished passes carry over to a fresh checkout; `summarise` removes
    the parts once summary.json holds them."""
    episodes = [read_episode(j) for j in jobs]
    return {
        "format": RESULTS_FORMAT,
        "jobs_digest": jobs_digest(jobs),
        "noise_eta": jobs[0].noise_eta,
        "run": jobs[0].run,
        "index": [j.index for j in jobs],
        "finals": [round(e["true_coverage_m2"][-1], 3) for e in episodes],
        # each episode's true coverage at the checkpoint steps before its last (the paper's 500 of 1000), for pairing there
        "at_by_episode": {str(t): [round(e["true_coverage_m2"][t], 3) for e in episodes] for t in CHECKPOINT_STEPS if t < jobs[0].steps},
        "curve": np.mean([e["true_coverage_m2"] for e in episodes], axis=0).tolist(),  # mean over episodes, full precision
        "collisions_mean": float(np.mean([e["collisions"][-1] for e in episodes])),
        "posegraph_costs": [e["posegraph_cost"] for e in episodes if "posegraph_cost" in e],
    }


def read_episode(job: EvalJob) -> dict:
    """The episode file of `job`, checked to be that job's (its fingerprint): a one-line error otherwise, as
    a summary must never count an episode that another agent, run or step count made."""
    from explorenav.errors import ExploreNavError

    try:
        ep = json.loads(Path(job.path).read_text())
        found = ep.get("fingerprint")
    except (OSError, ValueError, AttributeError) as err:
        raise ExploreNavError(f"{job.path}: unreadable episode file ({type(err).__name__}); run the evaluation again to rerun it") from None
    if found != json.loads(job.fingerprint):
        raise ExploreNavError(f"{job.path} was made by another job (its fingerprint differs); run the evaluation again to rerun it")
    return ep


def current_part(jobs: list[EvalJob]) -> dict | None:
    """The pass's part file when it was made from exactly these jobs, else None."""
    part = read_json_object(part_path(jobs[0]))
    return part if part is not None and part.get("format") == RESULTS_FORMAT and part.get("jobs_digest") == jobs_digest(jobs) else None


def jobs_to_run(jobs: list[EvalJob], shared: dict[str, dict]) -> list[EvalJob]:
    """The jobs that neither `shared_rows` nor a current part file (`current_part`) supplies. A part does
    not settle jobs that record frames: those need their episode files and frames (EvalJob.status)."""
    settled = {k for k, js in passes(jobs).items() if not any(j.save_frames for j in js) and current_part(js) is not None}
    return [j for j in jobs if f"{j.noise_eta:.2f}" not in shared and (j.noise_eta, j.run) not in settled]


@dataclass(frozen=True)
class EvaluationStatus:
    """Where a coverage evaluation's results folder stands against its jobs.

    current: OUT/summary.json was made from exactly these jobs (nothing to run, episode files or not);
    shared: the rows taken from the coverage results beside it (`shared_rows`);
    todo: the jobs that neither `shared` nor a current part file settles (each still checks its own file)."""

    current: bool
    shared: dict[str, dict]
    todo: list[EvalJob]


def evaluation_status(task: str, agent: str, out: Path, jobs: list[EvalJob], frames: bool = False) -> EvaluationStatus:
    """What is left of `jobs` in `out`. frames=True (the episodes record their frames): only episode files
    with frames settle a job, so neither a current summary nor another task's row counts."""
    if not frames and summary_is_current(out, jobs):
        return EvaluationStatus(True, {}, [])
    shared = {} if frames else shared_rows(task, agent, out, jobs)
    return EvaluationStatus(False, shared, jobs_to_run(jobs, shared))
