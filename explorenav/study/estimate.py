"""What the rest of a study costs, from measured speeds only.

Each job belongs to a rate class (explorenav.study.jobs: a PPO stage of one
input variant and reward, an evaluation of one agent kind...). A class's speed,
in wall seconds per unit of work at the job's CPU count, comes from:

1. the study's records (RESULTS/study/NAME/records.jsonl): one line per job the
   study runner finished, with its units of work and wall time;
2. for training stages, the metrics of the study's run folders (time_s over
   steps of ppo/metrics.csv, over epochs of bc/metrics.csv), however they ran.

A class with no measurement has no estimate; the plan says how many jobs that
leaves out instead of guessing.
"""

from __future__ import annotations

import csv
import json
import os
import socket
import time
from pathlib import Path

from explorenav.study.jobs import Job


def read_records(path: Path) -> list[dict]:
    """The records file's lines; a torn last line (a kill mid-write) is skipped."""
    if not Path(path).is_file():
        return []
    out = []
    for line in Path(path).read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out


def append_record(path: Path, job: Job, units: float, wall_s: float, node: str) -> None:
    """One finished job's measured time, appended and synced (one line, so a reader never sees half a record)."""
    from explorenav.learn.checkpoint import code_version

    entry = {"job": job.id, "rate_class": job.rate_class, "units": units, "unit": job.unit, "wall_s": round(wall_s, 1),
             "cpus": job.cpus, "node": node, "host": socket.gethostname(), "code_version": code_version(),
             "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}  # fmt: skip
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        f.write(json.dumps(entry) + "\n")
        f.flush()
        os.fsync(f.fileno())


def _metrics_rate(csv_path: Path, unit_column: str) -> tuple[float, float] | None:
    """(units, seconds) of a training log: its last row's counter and time_s."""
    try:
        with open(csv_path) as f:
            rows = list(csv.DictReader(f))
        last = rows[-1]
        return float(last[unit_column]), float(last["time_s"])
    except (OSError, IndexError, KeyError, ValueError):
        return None


def measured_rates(jobs: list[Job], records: list[dict]) -> dict[str, float]:
    """Seconds per unit of each rate class that has a measurement (records first, then training logs)."""
    totals: dict[str, list[float]] = {}
    for r in records:
        if r.get("units", 0) > 0 and r.get("rate_class"):
            t = totals.setdefault(r["rate_class"], [0.0, 0.0])
            t[0] += r["units"]
            t[1] += r["wall_s"]
    rates = {cls: s / u for cls, (u, s) in totals.items() if u > 0}
    logs: dict[str, list[float]] = {}
    for job in jobs:
        if job.kind not in ("bc", "ppo") or job.rate_class in rates:
            continue
        run = Path(job.writes[0]).parent.parent
        found = _metrics_rate(run / job.kind / "metrics.csv", "steps" if job.kind == "ppo" else "epoch")
        if found and found[0] > 0:
            t = logs.setdefault(job.rate_class, [0.0, 0.0])
            t[0] += found[0]
            t[1] += found[1]
    rates.update({cls: s / u for cls, (u, s) in logs.items()})
    return rates


def job_hours(job: Job, units: float, rates: dict[str, float]) -> tuple[float, float] | None:
    """(wall hours, CPU hours) of `units` of `job`'s work, or None when its class was never measured."""
    rate = rates.get(job.rate_class)
    if rate is None:
        return None
    wall = units * rate / 3600
    return wall, wall * job.cpus
