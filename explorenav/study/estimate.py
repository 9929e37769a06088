"""What the rest of a study costs, from measured speeds only.

Each job belongs to a rate class (explorenav.study.jobs: a PPO stage of one
input variant and reward, an evaluation of one agent kind...). A class's speed,
in CPU seconds per unit of work, comes from:

1. the study's records (RESULTS/study/NAME/records.jsonl): one line per job the
   study runner finished, with its units of work, wall time and CPUs;
2. else what the jobs' own commands measured, however they were started: the
   training logs (time_s of ppo/metrics.csv, bc/metrics.csv), the evaluations'
   timing.jsonl, the downstream summaries' wall time; for a training stage, also
   the finished logs of the same class of stage in the run folders beside its own
   (a new seed's BC stage takes the shipped BC stage's speed);
3. else the records of the other studies beside it (RESULTS/study/*/records.jsonl)
   finished on this host: a new study's evaluations and BC stages take the
   speed its sibling studies measured for the same class of work.

An evaluation whose agent was itself measured in its rate class (a noise sweep
after the same agent's coverage run) takes that agent's speed instead: agents
of one class differ (a policy that bumps often, a frontier that stays in its
room). A class with no measurement has no estimate; the plan says how many
jobs that leaves out instead of guessing.
"""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

from explorenav.errors import ExploreNavError
from explorenav.io import append_jsonl, is_finite_number, read_json_object
from explorenav.learn.metrics import read_metrics
from explorenav.study.jobs import Job, stage_rate_class


RECORD_NUMBERS = ("units", "wall_s", "cpus")  # what a study record (append_record) holds as numbers, read by the estimates


def read_records(path: Path, numbers: tuple[str, ...] = RECORD_NUMBERS) -> list[dict]:
    """The JSON-object lines of a records file whose keys `numbers` are finite numbers; any other line (a torn
    last line after a kill mid-write, a damaged one) is skipped: an estimate does without it."""
    try:
        lines = Path(path).read_text().splitlines() if Path(path).is_file() else []
    except (OSError, UnicodeDecodeError):
        return []
    out = []
    for line in lines:
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and all(is_finite_number(record.get(k)) for k in numbers):
            out.append(record)
    return out


def append_record(path: Path, job: Job, units: float, wall_s: float, node: str) -> None:
    """One finished job's measured time, appended and synced (one line, so a reader never sees half a record)."""
    from explorenav.learn.checkpoint import code_version

    entry = {"job": job.id, "rate_class": job.rate_class, "units": units, "unit": job.unit, "wall_s": round(wall_s, 1),
             "cpus": job.cpus, "node": node, "host": socket.gethostname(), "code_version": code_version(),
             "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}  # fmt: skip
    append_jsonl(path, entry)


def _metrics_rate(csv_path: Path, unit_column: str) -> tuple[float, float] | None:
    """(units, wall seconds) of a training log: its last row's counter and time_s; None without rows or when
    the log is damaged (an estimate does without it; the job's own state names the file)."""
    try:
        rows = read_metrics(csv_path, required=(unit_column, "time_s"))
    except ExploreNavError:
        return None
    return (float(rows[-1][unit_column]), float(rows[-1]["time_s"])) if rows else None


def _own_measurements(job: Job) -> list[tuple[float, float]]:
    """(units, CPU seconds) measured by the job's own commands, however they were started: a training
    stage's metrics.csv, an evaluation's timing.jsonl, a downstream summary's wall time."""
    out = Path(job.writes[0])
    if job.kind in ("bc", "ppo"):
        found = _metrics_rate(out.parent / "metrics.csv", "steps" if job.kind == "ppo" else "epoch")
        return [(found[0], found[1] * job.cpus)] if found and found[0] > 0 else []
    if job.kind == "eval":
        from explorenav.tasks.evaluate import TIMING_FILE

        return [(t["episodes"] * t["steps"], t["wall_s"] * t["workers"]) for t in read_records(out / TIMING_FILE, ("episodes", "steps", "wall_s", "workers")) if t["episodes"]]
    if job.kind in ("spl", "localization"):
        if (s := read_json_object(out / "summary.json")) is None:
            return []
        return [(s["houses_run_now"], s["wall_seconds"] * job.cpus)] if s.get("houses_run_now") and s.get("wall_seconds") else []
    return []


def _stage_logs_beside(job: Job) -> list[tuple[float, float]]:
    """(units, CPU seconds) of the finished training logs of `job`'s rate class in the run folders beside
    its own (RUNS/*/KIND/metrics.csv, each run's class read from its recipe.resolved.yaml), at the CPUs its
    meta.json records (runs from before it did: the job's); a log from another host is skipped."""
    if job.kind not in ("bc", "ppo"):
        return []
    from explorenav.errors import ExploreNavError
    from explorenav.learn.train import RUN_META_FILE, RUN_RECIPE_FILE, resolve_recipe

    stage_dir = Path(job.writes[0]).parent
    out = []
    for log in sorted(stage_dir.parent.parent.glob(f"*/{job.kind}/metrics.csv")):
        run = log.parent.parent
        if run == stage_dir.parent:
            continue
        try:
            logged = json.loads((run / RUN_META_FILE).read_text())["stages"][job.kind]
            done, cpus = logged["status"] == "done", int(logged.get("cpus", job.cpus))
            recipe = resolve_recipe(run / RUN_RECIPE_FILE)
        except (OSError, ValueError, KeyError, TypeError, ExploreNavError):
            continue
        stage = recipe.stage(job.kind)
        found = _metrics_rate(log, "steps" if job.kind == "ppo" else "epoch")
        elsewhere = logged.get("host", socket.gethostname()) != socket.gethostname()
        if done and not elsewhere and stage is not None and stage_rate_class(recipe, stage) == job.rate_class and found and found[0] > 0:
            out.append((found[0], found[1] * cpus))
    return out


def _agent_key(rate_class: str, agent: str) -> str:
    return f"{rate_class}@{agent}"


def sibling_records(records_path: Path) -> list[dict]:
    """The records of the other studies in `records_path`'s results root (RESULTS/study/*/records.jsonl),
    those finished on this host only (another machine's speed says nothing of this one's)."""
    here, host = Path(records_path), socket.gethostname()
    others = sorted(p for p in here.parent.parent.glob("*/records.jsonl") if p.resolve() != here.resolve())
    return [r for p in others for r in read_records(p) if r.get("host") == host]


def measured_rates(jobs: list[Job], records: list[dict], siblings: list[dict] = ()) -> dict[str, float]:
    """CPU seconds per unit of work of each rate class that has a measurement (and of each evaluated agent
    within its class, keyed CLASS@AGENT): the study's records, else what the jobs' own commands measured,
    else the classes' speed in `siblings` (other studies' records; by class only)."""
    agent_of = {j.id: j.agent for j in jobs if j.agent}

    def add(totals: dict[str, list[float]], key: str, units: float, cpu_s: float) -> None:
        t = totals.setdefault(key, [0.0, 0.0])
        t[0] += units
        t[1] += cpu_s

    totals: dict[str, list[float]] = {}
    for r in records:
        if r["units"] > 0 and isinstance(r.get("rate_class"), str):
            cpu_s = r["wall_s"] * r["cpus"]
            add(totals, r["rate_class"], r["units"], cpu_s)
            if isinstance(r.get("job"), str) and agent_of.get(r["job"]):
                add(totals, _agent_key(r["rate_class"], agent_of[r["job"]]), r["units"], cpu_s)
    rates = {key: s / u for key, (u, s) in totals.items() if u > 0}
    own: dict[str, list[float]] = {}
    for job in jobs:
        keys = [k for k in (job.rate_class, _agent_key(job.rate_class, job.agent) if job.agent else None) if k and k not in rates]
        if not keys:
            continue
        for units, cpu_s in _own_measurements(job):
            for key in keys:
                add(own, key, units, cpu_s)
    rates.update({key: s / u for key, (u, s) in own.items() if u > 0})
    logs: dict[str, list[float]] = {}
    for job in jobs:
        if job.rate_class not in rates and job.rate_class not in logs:  # a class's logs read once, for its first job
            for units, cpu_s in _stage_logs_beside(job):
                add(logs, job.rate_class, units, cpu_s)
    rates.update({key: s / u for key, (u, s) in logs.items() if u > 0})
    beside: dict[str, list[float]] = {}
    for r in siblings:
        if r["units"] > 0 and isinstance(r.get("rate_class"), str) and r["rate_class"] not in rates:
            add(beside, r["rate_class"], r["units"], r["wall_s"] * r["cpus"])
    rates.update({key: s / u for key, (u, s) in beside.items() if u > 0})
    return rates


def job_hours(job: Job, units: float, rates: dict[str, float]) -> tuple[float, float] | None:
    """(wall hours, CPU hours) of `units` of `job`'s work at its CPU count, or None when its class
    was never measured. Assumes a job's speed scales with its CPUs."""
    rate = rates.get(_agent_key(job.rate_class, job.agent), rates.get(job.rate_class))
    if rate is None:
        return None
    cpu = units * rate / 3600
    return cpu / job.cpus, cpu
