"""A study expanded into jobs: what each runs, what it reads and writes, and where it stands.

Every job is one `explorenav` command line, so `explorenav study plan` can show
the commands behind the figures and a job run by hand counts as done. A job's
state comes from the files it would write, by the same checks the commands
use to resume:

- houses, demos, dataset: their files exist (house files, the demo file, the
  dataset's index.json, which is written last);
- a training stage (bc or ppo): the run folder's meta.json says the stage is
  done, and its saved recipe is this one (up to what a resume may change);
- an evaluation: every episode file carries this job's fingerprint
  (explorenav.tasks.results) and summary.json was made from them;
- spl / localisation: every house file is this agent's, on these queries;
- a map study: its summary exists, and its rows were made from the frames recorded now (if any);
- figures: OUT/inputs.json lists the digests of the results they read.

Dependencies come from paths: a job that reads a path another job writes (or
a file inside it) runs after it; two jobs that write the same path (an
agent's exploration cache, shared by its localisation and SPL runs) run in the
order listed. A path every job of a kind fills with the same content (the
no-exploration SPL episodes) is made by the first such job, which alone the
others wait for: one agent's pending training holds up no other agent.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from explorenav.errors import ExploreNavError
from explorenav.io import read_json_object
from explorenav.study.spec import Evaluation, Study, Training
from explorenav.tasks import task_folder

NOT_NEEDED = "not needed"  # unfinished, but every job that needs it is done (explorenav.study.runner.plan)


@dataclass(frozen=True)
class State:
    """Where a job stands. name: done, ready (may run now), stale (its outputs were made by something
    else: it reruns them, or cannot run when `runnable` is False), waiting and running (set by the plan),
    blocked (an input no job makes is missing), not needed (set by the plan: every dependent is done).
    units: the work left, in the job's rate unit. results_on_disk: waiting only for houses, with its outputs
    already there (a fresh clone's shipped results: checked, not rerun, once the houses exist)."""

    name: str
    detail: str = ""
    units: float = 0.0
    runnable: bool = True
    results_on_disk: bool = False


@dataclass
class Job:
    id: str
    kind: str  # houses, demos, dataset, bc, ppo, eval, spl, localization, map_study, figures
    argv: tuple[str, ...]  # arguments of `explorenav`
    reads: tuple[str, ...]
    writes: tuple[str, ...]
    cpus: int
    unit: str  # what `State.units` counts: houses, demos, epochs, env steps, episode steps, houses, figure sets
    rate_class: str  # jobs of one class run at one measured speed (explorenav.study.estimate)
    check: Callable[[], State] = field(repr=False)
    gpus: int = 0
    deps: list[str] = field(default_factory=list)
    size: float | None = None  # all of the job's work in `unit`, known when it is built (evaluations); None: ask `check`
    fills: tuple[str, ...] = ()  # paths whose content is the same whichever job writes them: the first job filling one makes it, the rest wait for that one only
    agent: str = ""  # an evaluation's agent label: its own measured speed, where there is one, beats its rate class's

    @property
    def command(self) -> str:
        return " ".join(["explorenav", *(_quote(a) for a in self.argv)])


def _quote(arg: str) -> str:
    return arg if re.fullmatch(r"[A-Za-z0-9_./=:,#+-]+", arg) else "'" + arg.replace("'", "'\\''") + "'"


def _norm(path: str | Path) -> str:
    return os.path.normpath(str(path))


# -- setup ------------------------------------------------------------------------------------------
def _houses_job(split: str, count: int, seed: int) -> Job:
    from explorenav.config import DEFAULT_HOUSE_ROOT

    folder = Path(DEFAULT_HOUSE_ROOT) / split

    def check() -> State:
        missing = [i for i in range(count) if not (folder / f"{split}_{i:03d}.json").is_file()]
        return State("done") if not missing else State("ready", f"{len(missing)} of {count} houses to write", len(missing))

    argv = ("houses", "generate", "--split", split, "--count", str(count), "--seed", str(seed))
    return Job(f"houses/{split}", "houses", argv, (), (_norm(folder),), 1, "houses", "houses", check)


def _demo_jobs(study: Study) -> list[Job]:
    from explorenav.config import DEFAULT_HOUSE_ROOT
    from explorenav.demos.dataset import INDEX_FILE

    demos = study.setup.demos
    if demos is None:
        return []
    train_houses = _norm(Path(DEFAULT_HOUSE_ROOT) / "train")

    def check_file() -> State:
        return State("done") if Path(demos.file).is_file() else State("ready", f"{demos.count} demos to generate", demos.count)

    def check_dataset(folder: str) -> Callable[[], State]:
        return lambda: State("done") if (Path(folder) / INDEX_FILE).is_file() else State("ready", f"{demos.count} demos to replay", demos.count)

    generate = ("demos", "generate", "--count", str(demos.count), "--seed", str(demos.seed), "--out", demos.file, "--workers", "2")
    replay = ("demos", "replay", demos.file, "--out", demos.dataset, "--workers", "2")
    jobs = [
        Job("demos", "demos", generate, (train_houses,), (_norm(demos.file),), 2, "demos", "demos", check_file),
        Job("dataset", "dataset", replay, (train_houses, _norm(demos.file)), (_norm(demos.dataset),), 2, "demos", "dataset", check_dataset(demos.dataset)),
    ]
    if demos.passable_dataset:
        passable = ("demos", "replay", demos.file, "--out", demos.passable_dataset, "--door-mode", "passable", "--workers", "2")
        reads = (train_houses, _norm(demos.file))
        jobs.append(Job("dataset/passable", "dataset", passable, reads, (_norm(demos.passable_dataset),), 2, "demos", "dataset", check_dataset(demos.passable_dataset)))
    return jobs


# -- training ---------------------------------------------------------------------------------------
STAGE_CHECKPOINT = {"bc": "bc/best.pt", "ppo": "ppo/last.pt"}  # what an evaluation of NAME/STAGE loads


def stage_rate_class(recipe, stage) -> str:
    """What decides a training stage's speed: its kind, the policy's inputs and encoder, the device, and a PPO stage's reward."""
    cls = f"{stage.kind}:{recipe.model.variant}:{recipe.model.encoder}:{recipe.device}"
    return cls + (f":{stage.reward.kind}" if stage.kind == "ppo" else "")


def _recipe_of(t: Training):
    """The training's recipe with its `set` overrides; an error names the training."""
    from explorenav.learn.train import resolve_recipe

    try:
        return resolve_recipe(t.recipe, t.set)
    except ExploreNavError as err:
        raise ExploreNavError(f"training {t.name}: {err}") from None


def _training_jobs(t: Training) -> list[Job]:
    recipe = _recipe_of(t)
    houses = _norm(Path(recipe.env.house_dir) / recipe.env.split) if not recipe.env.houses else None
    jobs = []
    for stage in recipe.stages:
        kind = stage.kind
        reads = [houses] if houses else [_norm(h) for h in recipe.env.houses]
        if kind == "bc":
            reads.append(_norm(stage.demos))
            units, unit = stage.epochs, "epochs"
        else:
            if stage.init not in ("previous", "scratch"):
                reads.append(_norm(stage.init))
            elif stage.init == "previous" and recipe.stage("bc") is not None:
                reads.append(_norm(Path(t.out) / STAGE_CHECKPOINT["bc"]))
            units, unit = stage.total_steps, "env steps"
        argv = ["train", "--recipe", t.recipe, "--out", t.out, "--resume", "--until", kind]
        for s in t.set:
            argv += ["--set", s]
        cls = stage_rate_class(recipe, stage)
        cpus = 2 if kind == "bc" else max(2, stage.n_envs if stage.workers is None else stage.workers)
        jobs.append(
            Job(f"train/{t.name}/{kind}", kind, tuple(argv), tuple(reads), (_norm(Path(t.out) / STAGE_CHECKPOINT[kind]),), cpus, unit, cls,
                lambda t=t, kind=kind, units=units, recipe=recipe: _stage_state(t, kind, units, recipe), gpus=int(recipe.device == "cuda"))  # fmt: skip
        )
    return jobs


def _stage_state(t: Training, kind: str, units: int, recipe) -> State:
    """A training stage's state from its run folder (meta.json, recipe.resolved.yaml)."""
    from explorenav.learn.metrics import RUN_META_FILE, read_run_files
    from explorenav.learn.recipe import recipe_dict
    from explorenav.learn.train import resume_changes

    out = Path(t.out)
    if not (out / RUN_META_FILE).is_file():
        start = _continued_steps(recipe) if kind == "ppo" else 0
        return State("ready", f"not started; continues from {start:,} steps" if start else "not started", units - start)
    try:
        saved, meta = read_run_files(out)
    except ExploreNavError as err:
        return State("stale", f"run files unreadable: {err}", units, runnable=False)
    stages = meta["stages"]
    try:
        resume_changes(saved, recipe_dict(recipe), stages, out)
    except ExploreNavError as err:
        return State("stale", f"{err} (move the folder away to retrain)", units, runnable=False)
    info = stages.get(kind, {})
    if info.get("status") == "done":
        return State("done")
    if kind == "bc":
        epoch = int(info.get("epoch", 0))
        return State("ready", f"epoch {epoch} of {units}" if epoch else "not started", units - epoch)
    steps = int(info.get("steps", 0))
    return State("ready", f"{steps:,} of {units:,} steps" if steps else "not started", units - steps)


def _continued_steps(recipe) -> int:
    """Env steps a ppo stage with init_mode continue starts from: its init checkpoint's counter (0 otherwise,
    or while that checkpoint is missing: the stage then waits for it)."""
    from explorenav.learn.checkpoint import load_checkpoint

    ppo = recipe.stage("ppo")
    if ppo.init_mode != "continue" or not Path(ppo.init).is_file():
        return 0
    try:
        return int(load_checkpoint(ppo.init, "ppo.init").get("counters", {}).get("steps", 0))
    except ExploreNavError:
        return 0  # train's own check names the problem when the stage runs


# -- evaluations --------------------------------------------------------------------------------------
def resolve_agent(study: Study, spec: str) -> str:
    """TRAINING/STAGE[#mode] -> that stage's checkpoint path[#mode]; any other spec unchanged."""
    path, sep, mode = spec.partition("#")
    name, _, stage = path.partition("/")
    for t in study.trainings:
        if t.name == name and stage in STAGE_CHECKPOINT:
            return str(Path(t.out) / STAGE_CHECKPOINT[stage]) + sep + mode
    return spec


def _agent_class(study: Study, spec: str) -> str:
    """What decides an evaluation's speed: the baseline, or the policy's inputs and encoder."""
    from explorenav.agents import is_checkpoint_spec

    path = spec.partition("#")[0]
    name, _, _ = path.partition("/")
    t = next((t for t in study.trainings if t.name == name), None)
    if t is not None:
        model = _recipe_of(t).model
        return f"policy:{model.variant}:{model.encoder}"
    return "policy" if is_checkpoint_spec(spec) else spec


def _eval_job(study: Study, ev: Evaluation, spec: str) -> Job:
    from explorenav.agents import agent_label, checkpoint_spec, is_checkpoint_spec

    agent = resolve_agent(study, spec)
    label = agent_label(agent)
    task_dir = ev.results or task_folder(ev.task, ev.split)
    out = Path(study.results) / task_dir / label
    split_houses = getattr(study.setup.houses, ev.split)  # how many houses the split has
    reads = [_norm(Path("data/houses") / ev.split)]
    if is_checkpoint_spec(agent):
        reads.append(_norm(checkpoint_spec(agent)[0]))
    if ev.task in ("spl", "localization"):
        # At its default place an agent's exploration cache is shared by its localisation and SPL runs.
        default = _norm(out) == _norm(Path("results") / task_dir / label)
        argv = ["eval", "--task", ev.task, "--agent", agent, "--workers", str(ev.workers)] + ([] if default else ["--out", str(out)])
        for opt, value in (("--houses", ev.houses), ("--queries", ev.queries), ("--features", ev.features)):
            if value is not None:
                argv += [opt, str(value)]
        if ev.split != "test":
            argv += ["--split", ev.split]
        setup = _downstream_setup(study, ev, agent, out, default)
        writes, fills = [_norm(out), _norm(setup.explore_dir(label))], ()
        if ev.task == "spl":
            from explorenav.tasks.downstream import no_exploration_folder

            fills = (_norm(no_exploration_folder(out)),)  # the no-exploration episodes: the same for every agent
        houses = ev.houses or split_houses
        check = lambda: _downstream_state(ev, agent, out, setup, houses)  # noqa: E731
        unit, job_id, size = "houses", f"{task_dir}/{label}" + (f"/{ev.features}" if ev.features else ""), houses
    else:
        argv = ["eval", "--task", ev.task, "--agent", agent, "--steps", str(ev.steps), "--runs", str(ev.runs), "--workers", str(ev.workers), "--out", str(out)]
        if ev.split != "test":
            argv += ["--split", ev.split]
        if ev.noise is not None:
            argv += ["--noise", ",".join(f"{e:g}" for e in ev.noise)]
        if ev.episodes is not None:
            argv += ["--episodes", str(ev.episodes)]
        if ev.save_frames:
            argv += ["--save-frames"]
        writes, fills = [_norm(out)], ()
        check = lambda: _coverage_state(ev, agent, out)  # noqa: E731
        from explorenav.tasks.episodes import STARTS_PER_HOUSE
        from explorenav.tasks.evaluate import task_etas

        episodes = ev.episodes or split_houses * STARTS_PER_HOUSE
        unit, job_id, size = "episode steps", f"{task_dir}/{label}", ev.steps * ev.runs * episodes * len(task_etas(ev.task, ev.noise))
    # Coverage, noise and affordance run one episode loop at one speed per agent: one rate class serves all three.
    rate_class = f"{ev.task if ev.task in ('spl', 'localization') else 'episodes'}:{_agent_class(study, spec)}"
    return Job(job_id, ev.task if ev.task in ("spl", "localization") else "eval", tuple(argv), tuple(reads), tuple(writes),
               ev.workers, unit, rate_class, check, size=size, fills=fills, agent=label)  # fmt: skip


def _coverage_state(ev: Evaluation, agent: str, out: Path) -> State:
    from explorenav.tasks.episodes import DEFAULT_EPISODES_FILE, TRAIN_EPISODES_FILE
    from explorenav.tasks.evaluate import plan_evaluation, task_etas
    from explorenav.tasks.results import evaluation_status

    etas = task_etas(ev.task, ev.noise)
    episodes_file = TRAIN_EPISODES_FILE if ev.split == "train" else DEFAULT_EPISODES_FILE
    try:
        out, jobs = plan_evaluation(ev.task, agent, ev.steps, ev.runs, etas, ev.episodes, out, episodes_file, Path("data/houses") / ev.split,
                                    save_frames=ev.save_frames, write=False)  # fmt: skip
    except ExploreNavError as err:
        return State("stale", str(err), 0, runnable=False)
    status = evaluation_status(ev.task, agent, out, jobs)  # a noise sweep's eta = 0 may be the coverage task's
    if status.current:
        return State("done")
    counts: dict[str, int] = {}
    own = status.todo
    for j in own:
        s = j.status()
        counts[s] = counts.get(s, 0) + 1
    todo = len(own) - counts.get("done", 0)
    if not todo:
        return State("ready", "summary to write", 0)
    detail = f"{todo} of {len(own)} episodes to run" + "".join(f", {n} {k}" for k, n in counts.items() if k not in ("done", "missing"))
    return State("stale" if any(k in counts for k in ("stale", "unreadable")) else "ready", detail, todo * ev.steps)


def _downstream_setup(study: Study, ev: Evaluation, agent: str, out: Path, default: bool):
    """The DownstreamSetup the job's command builds (explorenav eval --task spl|localization)."""
    from explorenav.tasks.downstream import DownstreamSetup

    return DownstreamSetup.on_split(ev.split, ev.task, agent, results=Path(study.results), out=None if default else out, workers=ev.workers,
                                    houses=ev.houses, queries=ev.queries)  # fmt: skip


def _downstream_state(ev: Evaluation, agent: str, out: Path, setup, houses: int) -> State:
    """Every house file is this agent's, on these queries, and the summary holds them. Nothing is built: without the
    query set (a fresh clone) a house file is checked by where its queries come from (queries.queries_source)."""
    from dataclasses import replace

    from explorenav.houses.schema import house_files
    from explorenav.tasks.downstream import job_done, plan_localization, plan_spl

    try:
        house_files(setup.house_dir)
    except ExploreNavError:  # the houses are not generated yet: every house is work
        return State("ready", f"{houses} houses to run (their houses are not generated yet)", houses)
    try:
        if ev.task == "spl":
            out, jobs = plan_spl(agent, replace(setup, build_queries=False))
        else:
            out, jobs = plan_localization(agent, replace(setup, build_queries=False), features=ev.features)
    except ExploreNavError as err:
        return State("stale", str(err), houses, runnable=False)
    todo = sum(not job_done(j) for j in jobs)
    if todo:
        unbuilt = "" if "queries" in jobs[0].entry else "query set to build; "
        return State("ready", f"{unbuilt}{todo} of {len(jobs)} houses to run", todo)
    if (summary := read_json_object(out / "summary.json")) is None:
        return State("ready", "summary to write", 0)
    if ev.task == "localization" and jobs[0].features not in summary.get("by_features", {}):
        return State("ready", "summary to write", 0)
    return State("done")


# -- map study -----------------------------------------------------------------------------------------
def _map_study_job(study: Study, ev: Evaluation, eval_job: Job) -> Job:
    """`explorenav map study` on the noisy episodes an evaluation recorded with their frames."""
    from explorenav.tasks.episodes import STARTS_PER_HOUSE
    from explorenav.tasks.evaluate import task_etas

    source = Path(eval_job.writes[0])
    out = Path(study.results) / ev.map_study / source.name
    noisy = sum(e > 0 for e in task_etas(ev.task, ev.noise))
    size = noisy * ev.runs * (ev.episodes or study.setup.houses.test * STARTS_PER_HOUSE)
    return Job(f"{ev.map_study}/{source.name}", "map_study", ("map", "study", str(source), "--out", str(out)), (_norm(source),),
               (_norm(out),), 1, "episodes", "map_study", lambda: _map_study_state(source, out, size), size=size)  # fmt: skip


def _map_study_state(source: Path, out: Path, size: int) -> State:
    """Done when OUT/summary.json exists and every noisy episode's row was made from the frames recorded
    now; the frames are not shipped, so without them a written summary stands."""
    from explorenav.tasks.slam_study import cached_row

    if not (out / "summary.json").is_file():
        return State("ready", "not run yet", size)
    recorded = [p.with_name(p.name.removesuffix(".frames.npz") + ".json") for p in source.glob("eta_*/run*/ep*.frames.npz")
                if float(p.parts[-3].removeprefix("eta_")) > 0]  # fmt: skip
    stale = sum(cached_row(out, episode) is None for episode in recorded)
    return State("ready", f"{stale} of {len(recorded)} episodes to score", stale) if stale else State("done")


# -- figures ------------------------------------------------------------------------------------------
def _figures_job(study: Study, reads: list[str]) -> Job:
    from explorenav.figures.inputs import INPUTS_FILE, figure_inputs

    out = Path(study.figures.out)
    runs = sorted({str(Path(t.out).parent) for t in study.trainings}) or ["checkpoints"]

    def check() -> State:
        if (recorded := read_json_object(out / INPUTS_FILE)) is None:
            return State("ready", "not drawn yet", 1)
        now = figure_inputs(Path(study.results), Path("data/houses"), [Path(r) for r in runs])
        return State("done") if recorded == now else State("ready", "results changed since they were drawn", 1)

    argv = ["figures", "--results", study.results, "--out", str(out)]
    for r in runs:
        argv += ["--runs", r]
    return Job("figures", "figures", tuple(argv), tuple(sorted(set(reads))), (_norm(out),), 1, "figure sets", "figures", check)


# -- the whole study ----------------------------------------------------------------------------------
def expand(study: Study) -> list[Job]:
    """Every job of the study, in a valid order, with `deps` filled in; one-line errors for
    references to unknown trainings and for dependency cycles."""
    jobs = [_houses_job("train", study.setup.houses.train, study.setup.houses.seed),
            _houses_job("test", study.setup.houses.test, study.setup.houses.seed), *_demo_jobs(study)]  # fmt: skip
    for t in study.trainings:
        jobs += _training_jobs(t)
    names = {t.name for t in study.trainings}
    evaluations: dict[str, tuple[Evaluation, Job]] = {}
    for ev in study.evaluations:
        for spec in ev.agents:
            head = spec.partition("#")[0]
            if re.fullmatch(r"[A-Za-z0-9_.-]+/(bc|ppo)", head) and head.split("/")[0] not in names:
                raise ExploreNavError(f"evaluations: agent {spec!r} names no training of this study (trainings: {', '.join(sorted(names)) or 'none'})")
            job = _eval_job(study, ev, spec)
            if job.id in evaluations:
                raise ExploreNavError(f"evaluations: {job.id} is listed twice")
            evaluations[job.id] = (ev, job)
            jobs.append(job)
            if ev.map_study is not None:
                jobs.append(_map_study_job(study, ev, job))
    _after_coverage(evaluations)
    if study.figures is not None:
        # the figures read no frame recordings and no map study (docs/slam.md's tables are theirs)
        recorders = {job.id for ev, job in evaluations.values() if ev.save_frames}
        reads = [w for j in jobs if j.kind not in ("houses", "demos", "dataset", "map_study") and j.id not in recorders for w in j.writes]
        jobs.append(_figures_job(study, reads))
    _link(jobs)
    return jobs


def _after_coverage(evaluations: dict[str, tuple[Evaluation, Job]]) -> None:
    """A noise sweep through eta = 0 takes that pass from the same agent's coverage results
    (explorenav.tasks.results.shared_rows): it reads them, so it runs after a coverage job of the same
    episodes, runs and steps, and its own work is the other etas (what the plan costs before either ran)."""
    from explorenav.tasks.evaluate import task_etas

    for ev, job in evaluations.values():
        if ev.task != "noise" or 0 not in task_etas(ev.task, ev.noise):
            continue
        label = job.id.split("/", 1)[1]
        found = evaluations.get(f"coverage/{label}")
        if found is not None and (found[0].steps, found[0].runs, found[0].episodes, found[0].split) == (ev.steps, ev.runs, ev.episodes, ev.split):
            job.reads = (*job.reads, found[1].writes[0])
            job.size -= found[1].size  # the coverage job's size is the eta = 0 pass


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def _link(jobs: list[Job]) -> None:
    """deps from paths: readers after writers, writers of one path in listed order, and the jobs filling a
    path after the first one that fills it. Reorders `jobs` so each comes after its deps (a training listed
    before the training whose checkpoint it starts from is fine)."""
    first_filler: dict[str, str] = {}
    for job in jobs:
        for f in job.fills:
            first_filler.setdefault(f, job.id)
    for i, job in enumerate(jobs):
        deps = []
        for j, other in enumerate(jobs):
            if other is job:
                continue
            feeds = any(_inside(r, w) for r in job.reads for w in other.writes)
            shares = j < i and any(_inside(a, b) or _inside(b, a) for a in job.writes for b in other.writes)
            filled = any(first_filler[f] == other.id for f in job.fills)
            if feeds or shares or filled:
                deps.append(other.id)
        job.deps = deps
    order = {j.id: k for k, j in enumerate(jobs)}
    state = dict.fromkeys(order, 0)  # 0 unvisited, 1 on the stack, 2 finished
    by_id = {j.id: j for j in jobs}

    ordered: list[Job] = []

    def visit(jid: str, path: list[str]) -> None:
        if state[jid] == 1:
            raise ExploreNavError(f"study: jobs depend on each other in a cycle: {' -> '.join([*path, jid])}")
        if state[jid] == 0:
            state[jid] = 1
            for d in by_id[jid].deps:
                visit(d, [*path, jid])
            state[jid] = 2
            ordered.append(by_id[jid])

    for jid in order:
        visit(jid, [])
    jobs[:] = ordered  # each job after what it needs; the listed order where the file already is one
