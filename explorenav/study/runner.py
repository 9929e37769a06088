"""Plan and run a study: every job in dependency order, on this machine or on a Ray cluster.

`plan` gives each job its state (done, running, ready, waiting, stale,
blocked) and an estimate of what the rest costs. `run` starts what is ready,
at most `jobs` at a time locally, or as Ray tasks that each ask for the job's
CPUs (and GPU), and goes on until nothing more can run. A job is one
`explorenav` command in a subprocess, its output in STATE/logs/JOB.log. A job
that fails is reported with the end of its log; the jobs that need it are
skipped, the others go on; a rerun retries only what is not done. Killing the
runner at any moment kills its jobs with it (their parent-death signal), and
the next run resumes each job from its own checkpoints and episode files. A
job that another process still runs (a killed runner's Ray task that its
cluster has not stopped yet) is waited for, up to HELD_WAIT_S, then resumed or
counted done; after that it is skipped.

On Ray, every node runs the job's command in the same working directory, so
the results root (and the data, checkpoints and recipes) must be one shared
filesystem mounted at the same path on every node (NFS, a cluster drive).
Without one, each node writes its results to its own disk: jobs that need
them fail on other nodes with "not found" errors, and the driver's plan does
not see them. A job holds a lock file (STATE/locks) while it runs, written by
the driver.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path

from explorenav import locks
from explorenav.errors import ExploreNavError
from explorenav.study.estimate import append_record, job_hours, measured_rates, read_records, sibling_records
from explorenav.study.jobs import NOT_NEEDED, Job, State, expand
from explorenav.study.spec import Study

LOG_TAIL_LINES = 5
POLL_S = 0.5
# How long a job held by another process is waited for before it is skipped. A killed driver's Ray
# tasks live on until the cluster notices the driver is gone (seconds to a minute); a job that
# another runner is really running holds its lock far longer.
HELD_WAIT_S = 180.0


# -- locks ------------------------------------------------------------------------------------------
def _lock_path(study: Study, job: Job) -> Path:
    return study.state_path / "locks" / (job.id.replace("/", "__") + ".lock")


def lock_holder(study: Study, job: Job) -> dict | None:
    """Who runs `job` now: this study's runner (its lock), or for a training stage any `explorenav train`
    working in the run folder (its TRAIN_LOCK)."""
    found = locks.holder(_lock_path(study, job))
    if found is None and job.kind in ("bc", "ppo"):
        from explorenav.learn.train import TRAIN_LOCK

        found = locks.holder(Path(job.writes[0]).parent.parent / TRAIN_LOCK)
    return found


# -- the plan ---------------------------------------------------------------------------------------
@dataclass
class Planned:
    job: Job
    state: State
    hours: tuple[float, float] | None  # (wall, CPU) for the work left; None when never measured


def plan(study: Study, jobs: list[Job] | None = None) -> list[Planned]:
    """Every job with its state and estimate. A job whose inputs are not all done is waiting, unless
    it is a finished training stage or map study; one whose input no job makes and that does not exist is blocked;
    an unfinished job whose every dependent is done is not needed (a fresh clone's demos)."""
    jobs = jobs if jobs is not None else expand(study)
    writers = {w for j in jobs for w in j.writes}
    kinds = {j.id: j.kind for j in jobs}
    states: dict[str, State] = {}
    for job in jobs:  # listed order is a valid dependency order
        holder = lock_holder(study, job)
        pending = [d for d in job.deps if states[d].name != "done"]
        missing = [r for r in job.reads if not Path(r).exists() and not any(r == w or r.startswith(w + os.sep) for w in writers)]
        if missing:
            states[job.id] = State("blocked", f"{missing[0]} is missing and no job of the study makes it", runnable=False)
        elif holder is not None and job.check().name != "done":  # a run's lock does not cover its finished stages
            states[job.id] = State("running", locks.describe(holder), _full_units(job))
        elif pending and job.kind in ("bc", "ppo", "map_study") and (own := job.check()).name == "done":
            states[job.id] = own  # finished, it needs none of its inputs again (a fresh clone has no demos and no frames)
        elif pending:
            more = f" and {len(pending) - 3} more" if len(pending) > 3 else ""
            # a fresh clone ships results but not its houses: they are checked (and likely done) once the houses exist
            on_disk = all(kinds[d] == "houses" for d in pending) and any(Path(w).exists() for w in job.writes)
            detail = "needs " + ", ".join(pending[:3]) + more + ("; its results are on disk, checked once the houses exist" if on_disk else "")
            states[job.id] = State("waiting", detail, _full_units(job), results_on_disk=on_disk)
        else:
            states[job.id] = job.check()
    needed_by: dict[str, list[str]] = {}
    for job in jobs:
        for d in job.deps:
            needed_by.setdefault(d, []).append(job.id)
    for job in reversed(jobs):  # dependents first
        users = needed_by.get(job.id, [])
        if users and states[job.id].name not in ("done", "running") and all(states[u].name in ("done", NOT_NEEDED) for u in users):
            states[job.id] = State(NOT_NEEDED, "every job that needs it is done", 0, runnable=False)  # e.g. the demos of finished BC stages
    rates = measured_rates(jobs, read_records(study.records_path), sibling_records(study.records_path))
    return [Planned(j, states[j.id], job_hours(j, states[j.id].units, rates) if states[j.id].units else (0.0, 0.0)) for j in jobs]


def _full_units(job: Job) -> float:
    """The work of a job whose inputs are not ready, or that is running: all of it, as far as the job can say."""
    if job.size is not None:
        return job.size
    if job.kind in ("bc", "ppo"):
        return job.check().units  # a training stage knows its budget (or what is left of it) from its recipe
    return 1


def plan_json(planned: list[Planned]) -> dict:
    counts: dict[str, int] = {}
    for p in planned:
        counts[p.state.name] = counts.get(p.state.name, 0) + 1
    left = [p for p in planned if p.state.name not in ("done", NOT_NEEDED)]
    known = [p.hours for p in left if p.hours is not None]
    return {
        "jobs": [
            {"id": p.job.id, "kind": p.job.kind, "state": p.state.name, "detail": p.state.detail, "runnable": p.state.runnable,
             "work_left": p.state.units, "unit": p.job.unit, "cpus": p.job.cpus, "gpus": p.job.gpus, "deps": p.job.deps,
             "wall_hours": None if p.hours is None else round(p.hours[0], 3), "cpu_hours": None if p.hours is None else round(p.hours[1], 3),
             "command": p.job.command}  # fmt: skip
            for p in planned
        ],
        "counts": counts,
        "remaining": {"jobs": len(left), "cpu_hours": round(sum(h[1] for h in known), 2), "wall_hours_one_at_a_time": round(sum(h[0] for h in known), 2),
                      "jobs_without_estimate": [p.job.id for p in left if p.hours is None],
                      "results_on_disk": [p.job.id for p in left if p.state.results_on_disk]},  # fmt: skip
    }


# -- executors --------------------------------------------------------------------------------------
def _die_with_parent() -> None:
    """In the job's process, before exec: SIGTERM when the process that started it dies (Linux prctl)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _start(argv: tuple[str, ...], cwd: str, log_path: str) -> subprocess.Popen:
    Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    log = open(log_path, "a")
    log.write(f"\n== {time.strftime('%Y-%m-%d %H:%M:%S')} on {socket.gethostname()}: explorenav {' '.join(argv)}\n")
    log.flush()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "explorenav.cli", *argv], cwd=cwd, stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, env=env, preexec_fn=_die_with_parent)  # fmt: skip
    log.close()
    return proc


def run_command(argv: tuple[str, ...], cwd: str, log_path: str) -> dict:
    """Run one job's command to the end (the body of a Ray task): exit code, wall time, node."""
    t0 = time.perf_counter()
    rc = _start(argv, cwd, log_path).wait()
    return {"rc": rc, "wall_s": time.perf_counter() - t0, "node": socket.gethostname()}


class LocalExecutor:
    """Up to `slots` job processes on this machine."""

    def __init__(self, slots: int):
        self.slots = slots
        self.running: dict[str, tuple[subprocess.Popen, float]] = {}

    def free(self) -> bool:
        return len(self.running) < self.slots

    def submit(self, job: Job, cwd: str, log_path: str) -> None:
        self.running[job.id] = (_start(job.argv, cwd, log_path), time.perf_counter())

    def wait(self, timeout_s: float | None = None) -> list[tuple[str, dict]]:
        """The jobs that finished, once at least one has; [] when `timeout_s` passes first."""
        deadline = None if timeout_s is None else time.perf_counter() + timeout_s
        while True:
            finished = [(jid, p, t0) for jid, (p, t0) in self.running.items() if p.poll() is not None]
            if finished:
                for jid, _, _ in finished:
                    del self.running[jid]
                return [(jid, {"rc": p.returncode, "wall_s": time.perf_counter() - t0, "node": socket.gethostname()}) for jid, p, t0 in finished]
            if deadline is not None and time.perf_counter() >= deadline:
                return []
            time.sleep(POLL_S)

    def close(self) -> None:
        for p, _ in self.running.values():
            p.terminate()


def _is_loopback(address: str) -> bool:
    host = address.rsplit(":", 1)[0] if ":" in address else address
    return host in ("127.0.0.1", "localhost", "::1")


def connect_ray(address: str):
    """ray, initialised: `local` starts an instance on this machine bound to 127.0.0.1; else joins ADDRESS."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage reports leave the machine
    if address == "local" or _is_loopback(address):
        # Ray replaces 127.0.0.1 by the machine's network address unless told this is a single-host setup.
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    try:
        import ray
    except ImportError:
        raise ExploreNavError("--ray needs the ray package: pip install 'explorenav[study]'") from None
    kwargs = {"log_to_driver": False, "configure_logging": False}
    try:
        if address == "local":
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, _node_ip_address="127.0.0.1", **kwargs)
        else:
            ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise ExploreNavError(f"--ray {address}: cannot connect ({str(err).splitlines()[0] if str(err) else type(err).__name__})") from None
    return ray


class RayExecutor:
    """Each job a Ray task asking for its CPUs and GPUs; the cluster decides where and how many at once."""

    def __init__(self, address: str, slots: int | None):
        self.ray = connect_ray(address)
        self.remote = self.ray.remote(run_command)
        self.slots = slots
        self.running: dict = {}  # ObjectRef -> job id
        nodes = [n for n in self.ray.nodes() if n.get("Alive")]
        self.max_cpus = max((n["Resources"].get("CPU", 0) for n in nodes), default=0)
        self.max_gpus = max((n["Resources"].get("GPU", 0) for n in nodes), default=0)

    def free(self) -> bool:
        return self.slots is None or len(self.running) < self.slots

    def submit(self, job: Job, cwd: str, log_path: str) -> None:
        if job.gpus > self.max_gpus:
            raise ExploreNavError(f"{job.id} needs {job.gpus} GPU and no node of the cluster has one")
        cpus = min(job.cpus, self.max_cpus)  # a job asks for at most what the largest node has
        ref = self.remote.options(num_cpus=cpus, num_gpus=job.gpus, max_retries=0).remote(job.argv, cwd, log_path)
        self.running[ref] = job.id

    def wait(self, timeout_s: float | None = None) -> list[tuple[str, dict]]:
        """The jobs that finished, once at least one has; [] when `timeout_s` passes first."""
        done, _ = self.ray.wait(list(self.running), num_returns=1, timeout=timeout_s)
        out = []
        for ref in done:
            jid = self.running.pop(ref)
            try:
                out.append((jid, self.ray.get(ref)))
            except Exception as err:  # noqa: BLE001 - a lost node or worker: the job failed, the study goes on
                out.append((jid, {"rc": -1, "wall_s": 0.0, "node": "?", "error": f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"}))
        return out

    def close(self) -> None:
        self.ray.shutdown()


# -- the run ----------------------------------------------------------------------------------------
def _log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    try:
        text = path.read_text(errors="replace").replace("\r", "\n").splitlines()
    except OSError:
        return ""
    return "\n".join(f"    {line}" for line in [t for t in text if t.strip()][-lines:])


def selected(job_id: str, only: tuple[str, ...]) -> bool:
    """Whether `--only` picks this job. Each entry is a job id (`noise/frontier`, not
    `noise/frontier_pg`), a folder of ids (`train/il_rl_rgb`: its bc and ppo stages; `train/`: every
    training) or a shell pattern (`coverage/il_rl_*`)."""
    return not only or any(fnmatchcase(job_id, p) or fnmatchcase(job_id, p.rstrip("/") + "/*") for p in only)


def depth_first(ready: list[Job], finished: dict[str, int]) -> list[Job]:
    """`ready` with the jobs that the most recently finished job unlocked first, so that a finished
    training's evaluations run before the next training starts; the study file's order otherwise.
    `finished`: job id -> its place in this run's order of completion."""
    return sorted(ready, key=lambda j: -max((finished.get(d, -1) for d in j.deps), default=-1))


def with_needs(chosen: set[str], jobs: list[Job]) -> set[str]:
    """`chosen` and every job that one of them needs, directly or through another."""
    by_id, out, todo = {j.id: j for j in jobs}, set(), list(chosen)
    while todo:
        jid = todo.pop()
        if jid not in out:
            out.add(jid)
            todo += by_id[jid].deps
    return out


def _to_run(study: Study, jobs: list[Job], only: tuple[str, ...], with_deps: bool = False) -> tuple[set[str], dict[str, str], list[Job]]:
    """(done, skipped, pending) at the start of a run: the jobs done, those chosen (`only`, with what they
    need where `with_deps`) that cannot run (their state and why), and those chosen to run; neither the jobs
    that are not needed."""
    planned = {p.job.id: p for p in plan(study, jobs)}
    done = {jid for jid, p in planned.items() if p.state.name == "done"}
    unneeded = {jid for jid, p in planned.items() if p.state.name == NOT_NEEDED}
    unmatched = [p for p in only if not any(selected(j.id, (p,)) for j in jobs)]
    if unmatched:
        raise ExploreNavError(f"--only {unmatched[0]} selects no job of study {study.name} (`explorenav study plan` lists them)")
    chosen = {j.id for j in jobs if selected(j.id, only)}
    if with_deps:
        chosen = with_needs(chosen, jobs)
    skipped: dict[str, str] = {jid: f"{p.state.name}: {p.state.detail}" for jid, p in planned.items() if jid in chosen
                               and jid not in unneeded and p.state.name != "running" and not p.state.runnable}  # fmt: skip
    pending = [j for j in jobs if j.id in chosen and j.id not in done | unneeded and j.id not in skipped]
    return done, skipped, pending


class _Schedule:
    """One run's jobs as they move between pending, held (another process runs them), running, done,
    failed and skipped; each method is one kind of move, `run` loops over them."""

    def __init__(self, study: Study, jobs: list[Job], executor, done: set[str], skipped: dict[str, str], pending: list[Job], say):
        self.study, self.by_id, self.executor, self.say = study, {j.id: j for j in jobs}, executor, say
        self.done, self.skipped, self.pending = done, skipped, pending
        self.held: dict[str, float] = {}  # job id -> until when it is waited for, while another process runs it
        self.ran: list[str] = []
        self.failed: dict[str, str] = {}
        self.started: dict[str, float] = {}  # job id -> its units of work left when it started
        self.finished: dict[str, int] = {}  # job id -> its place in this run's order of completion
        self.cwd = os.getcwd()

    def _log(self, jid: str) -> Path:
        return self.study.state_path / "logs" / (jid.replace("/", "__") + ".log")

    def _mark_done(self, jid: str) -> None:
        self.done.add(jid)
        self.finished[jid] = len(self.finished)

    def poll_held(self) -> None:
        """A held job whose holder let go is done, or pending again to resume here; one held too long is skipped."""
        for jid in list(self.held):
            job = self.by_id[jid]
            if lock_holder(self.study, job) is None:
                del self.held[jid]
                if job.check().name == "done":
                    self._mark_done(jid)
                    self.say(f"done   {jid} by another process")
                else:
                    self.pending.append(job)
            elif time.perf_counter() >= self.held[jid]:
                del self.held[jid]
                self.skipped[jid] = "another process is running it"

    def drop_blocked(self) -> None:
        """A pending job that needs a failed or skipped job is skipped."""
        for job in list(self.pending):
            bad = [d for d in job.deps if d in self.failed or d in self.skipped]
            if bad:
                self.pending.remove(job)
                self.skipped[job.id] = f"needs {bad[0]}, which {'failed' if bad[0] in self.failed else 'did not run'}"

    def start_ready(self) -> None:
        """Start the jobs whose inputs are done while the executor has room (depth first); one that another
        process holds is waited for instead."""
        for job in depth_first([j for j in self.pending if all(d in self.done for d in j.deps)], self.finished):
            if not self.executor.free():
                break
            self.pending.remove(job)
            # a job planned as waiting may be done once its inputs exist (a fresh clone's shipped results,
            # once its houses are generated again): checked here, not rerun
            if (now := job.check()).name == "done":
                self._mark_done(job.id)
                self.say(f"done   {job.id}: already done once its inputs exist")
                continue
            if (holder := lock_holder(self.study, job)) is not None or not locks.acquire(_lock_path(self.study, job)):
                self.held[job.id] = time.perf_counter() + HELD_WAIT_S
                self.say(f"wait   {job.id}: another process runs it ({locks.describe(holder) if holder else 'its lock was just taken'})")
                continue
            self.started[job.id] = now.units  # the work left now that its inputs exist
            self.say(f"start  {job.id}: {job.command}  (log {self._log(job.id)})")
            self.executor.submit(job, self.cwd, str(self._log(job.id)))

    def collect(self) -> None:
        """Wait for running jobs to end (at most POLL_S while a held job is watched); each is done or failed."""
        for jid, result in self.executor.wait(POLL_S if self.held else None):
            job = self.by_id[jid]
            locks.release(_lock_path(self.study, job))
            after = job.check() if result["rc"] == 0 else None
            if after is not None and after.name == "done":
                self._mark_done(jid)
                self.ran.append(jid)
                append_record(self.study.records_path, job, self.started[jid], result["wall_s"], result["node"])
                self.say(f"done   {jid} in {result['wall_s']:.0f} s on {result['node']}")
            else:
                why = result.get("error") or (f"exit {result['rc']}" if result["rc"] != 0 else f"exit 0, but {after.name}: {after.detail}")
                self.failed[jid] = why
                self.say(f"FAILED {jid} ({why}); log {self._log(jid)}:\n{_log_tail(self._log(jid))}")

    def release_unfinished(self) -> None:
        """The locks of jobs this run started and that neither finished nor failed (the run was stopped)."""
        for jid in self.started:
            if jid not in self.done and jid not in self.failed:
                locks.release(_lock_path(self.study, self.by_id[jid]))


def run(study: Study, slots: int | None = None, ray_address: str | None = None, say=print, only: tuple[str, ...] = (),
        with_deps: bool = False) -> dict:  # fmt: skip
    """Run every job that is not done, in dependency order; returns what ran, failed and was skipped.

    `slots`: jobs at once (default: 1 on this machine; on Ray, as many as the cluster's CPUs allow).
    `only`: run just the jobs these select (`selected`); `with_deps`: and every job they need that is not done
    (without it, a chosen job whose inputs are missing is not run, and the outcome says why).
    `say`: where progress lines go (one line per start, finish and failure).
    """
    jobs = expand(study)
    if slots is not None and slots < 1:
        raise ExploreNavError(f"--jobs must be at least 1, got {slots}")
    done, skipped, pending = _to_run(study, jobs, only, with_deps)
    executor = RayExecutor(ray_address, slots) if ray_address else LocalExecutor(slots or 1)
    say(f"study {study.name}: {len(done)} of {len(jobs)} jobs done, {len(pending)} to run" + (f" on Ray ({ray_address})" if ray_address else f", {slots or 1} at a time"))
    schedule = _Schedule(study, jobs, executor, done, skipped, pending, say)
    try:
        while True:
            schedule.poll_held()
            schedule.drop_blocked()
            schedule.start_ready()
            if not executor.running and not schedule.held:
                break
            if executor.running:
                schedule.collect()
            else:
                time.sleep(POLL_S)
    finally:
        schedule.release_unfinished()
        executor.close()
    skipped.update({j.id: "needs a job that did not finish" for j in schedule.pending})
    return {"ran": schedule.ran, "failed": schedule.failed, "skipped": skipped, "done": len(done), "jobs": len(jobs)}
