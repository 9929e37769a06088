"""Run a recipe: its stages in order, into one output folder (the training benchmark: explorenav.bench).

Output folder layout::

    OUT/recipe.resolved.yaml     the recipe with every default and --set applied
    OUT/meta.json                code version, seed, device, per-stage status and counters
    OUT/bc/best.pt  bc/last.pt   best-by-validation-accuracy and latest BC checkpoints
    OUT/bc/metrics.{csv,jsonl}   one row per epoch
    OUT/ppo/last.pt              latest PPO checkpoint (written every ppo.checkpoint_every iterations)
    OUT/ppo/metrics.{csv,jsonl}  one row per iteration

Every file is written atomically. `train(..., resume=True)` continues a run
from its checkpoints (stages marked done are skipped) and refuses a recipe
that differs from the saved one, except in the device, thread and worker
counts, and the budget of an unfinished stage (bc epochs / max_updates, ppo
total_steps); such changes are logged in meta.json under "resumed" and the
saved recipe is rewritten.
"""

from __future__ import annotations

import math
import os
import socket
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

from explorenav import locks
from explorenav.config import validated
from explorenav.errors import ExploreNavError
from explorenav.io import write_json_atomic, write_text_atomic
from explorenav.learn.metrics import RUN_META_FILE, RUN_RECIPE_FILE, STEP_KEYS, read_log_rows, read_run_files
from explorenav.learn.recipe import Recipe, load_recipe, recipe_dict, recipe_yaml
from explorenav.learn.stage import StageRun

DEFAULT_RUNS_ROOT = "runs"
TRAIN_LOCK = ".train.lock"  # OUT/.train.lock: held while a process trains in OUT (explorenav.locks)


def resolve_recipe(recipe_path: str | Path, sets: list[str] | tuple[str, ...] = (), device: str | None = None) -> Recipe:
    """Load + override + validate; `device` (cpu|cuda) replaces the recipe's."""
    recipe = load_recipe(recipe_path, list(sets or ()))
    if device is not None:
        recipe = validated(Recipe, {**recipe_dict(recipe), "device": device}, "--device")
    if recipe.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise ExploreNavError("device cuda: no CUDA device is available to torch here (use --device cpu)")
    return recipe


def imagenet_weight_sets(recipe: Recipe, path: str | Path) -> list[str]:
    """`--imagenet-weights FILE` as --set overrides: every ResNet-18 of the recipe that takes them
    (the policy's encoders when model.encoder is resnet18; the curiosity reward's frozen features)."""
    sets = []
    if recipe.model.encoder == "resnet18":
        sets.append(f"model.imagenet_weights={path}")
    ppo = recipe.stage("ppo")
    if ppo is not None and ppo.reward.kind == "curiosity":
        sets.append(f"ppo.reward.curiosity.weights={path}")
    if not sets:
        raise ExploreNavError("--imagenet-weights: this recipe has no ResNet-18 to load them into (model.encoder is small and the reward is not curiosity)")
    return sets


def preflight(recipe: Recipe, need_demos: bool = True, ppo_started: bool = False) -> None:
    """Fail before anything is written when a file the recipe names is missing. ppo_started: the run's
    ppo stage resumes from its own checkpoint, so ppo.init is no longer read (a continued run resumes after
    the run it continued was shipped weights only)."""
    from explorenav.houses.schema import house_files

    cfg = recipe.env
    if cfg.houses:
        missing = [h for h in cfg.houses if not Path(h).is_file()]
        if missing:
            raise ExploreNavError(f"env.houses: {missing[0]} not found")
    else:
        house_files(Path(cfg.house_dir) / cfg.split)  # one-line error when the split is missing or empty
    weights = [("model.imagenet_weights", recipe.model.imagenet_weights)]
    ppo = recipe.stage("ppo")
    if ppo is not None and ppo.reward.kind == "curiosity":
        weights.append(("ppo.reward.curiosity.weights", ppo.reward.curiosity.weights))
    for key, path in weights:
        if path is not None and not Path(path).is_file():
            raise ExploreNavError(
                f"{key}: {path} not found (save torchvision's resnet18 ImageNet state dict there, or --set {key}=null)"
            )
    bc = recipe.stage("bc")
    if bc is not None and need_demos and not Path(bc.demos).exists():
        raise ExploreNavError(
            f"bc.demos: demo dataset {bc.demos} not found; build it with `explorenav demos generate` (about 1.5 min on 2 cores) "
            f"then `explorenav demos replay data/demos/oracle_train.jsonl` (about 21 min, 736 MB)"
        )
    if bc is not None and need_demos:
        from explorenav.demos.dataset import DemoDataset

        modes = DemoDataset(bc.demos).door_modes()
        if modes != {cfg.door_mode}:  # the frames must show doors as the env the policy will act in draws them
            raise ExploreNavError(f"bc.demos: demo dataset {bc.demos} was replayed with door_mode {', '.join(sorted(modes))}, but env.door_mode "
                                  f"is {cfg.door_mode}: set env.door_mode to match, or replay the demos with --door-mode {cfg.door_mode}")
    if ppo is None or ppo_started:
        return
    if ppo.init not in ("previous", "scratch") and not Path(ppo.init).is_file():
        raise ExploreNavError(f"ppo.init: checkpoint {ppo.init} not found (or use previous / scratch)")
    if ppo.init_mode == "continue":
        if ppo.init in ("previous", "scratch"):
            raise ExploreNavError("ppo.init_mode continue: ppo.init must name the ppo checkpoint to continue")
        from explorenav.learn.checkpoint import load_checkpoint

        found = load_checkpoint(ppo.init, "ppo.init")
        steps = found.get("counters", {}).get("steps", 0)
        if found.get("stage") != "ppo":
            raise ExploreNavError(f"ppo.init {ppo.init}: a {found.get('stage')} checkpoint; init_mode continue needs a ppo one")
        if found.get("optimizer") is None:
            raise ExploreNavError(f"ppo.init {ppo.init}: weights only (no optimiser state); init_mode continue needs the run's resumable "
                                  "checkpoint (init_mode weights starts a new run from these weights)")
        if steps >= ppo.total_steps:
            raise ExploreNavError(f"ppo.init {ppo.init}: already at {steps:,} steps; ppo.total_steps {ppo.total_steps:,} leaves nothing to continue")


# What a resumed run may change: how it runs (not what it computes), and, while a stage is
# unfinished, how long it runs. Thread and worker counts change float summation order (and
# workers the policy's batches; `acting` where the policy's forward passes run, on the same
# action streams), so a run resumed with other counts is no longer bit-identical to an
# uninterrupted one.
RESUME_EXECUTION_KEYS = frozenset({"torch_threads", "update_threads", "workers", "loader_workers", "acting"})
RESUME_BUDGET_KEYS = {"bc": frozenset({"epochs", "max_updates"}), "ppo": frozenset({"total_steps"})}


def _leaf_differences(a: Any, b: Any, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        keys = list(a) + [k for k in b if k not in a]
        return [d for k in keys for d in _leaf_differences(a.get(k), b.get(k), f"{where}.{k}" if where else str(k))]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _leaf_differences(x, y, f"{where}.{i}")]
    return [where or "<top level>"] if a != b else []


def _stage_default(kind: str, keys: list[str]) -> Any:
    """The recipe schema's default of a (nested) stage key, as it appears in a resolved recipe (JSON types)."""
    from explorenav.learn.recipe import BCStage, PPOStage

    value: Any = (BCStage if kind == "bc" else PPOStage).model_construct(kind=kind).model_dump(mode="json")
    for key in keys:
        if not isinstance(value, dict) or key not in value:
            return object()  # equal to nothing
        value = value[key]
    return value


def _lookup(d: Any, keys: list[str]) -> tuple[bool, Any]:
    """(found, value) of the nested key path `keys` in `d`."""
    for key in keys:
        if not isinstance(d, dict) or key not in d:
            return False, None
        d = d[key]
    return True, d


def resume_changes(old: dict, new: dict, stage_status: dict, out: Path) -> dict[str, list]:
    """The allowed differences between the saved and the given recipe, {path: [old, new]}; else a one-line error."""
    changes: dict[str, list] = {}
    for path in _leaf_differences(old, new):
        parts = path.split(".")
        allowed = path == "device"
        if path == "revision" and "revision" not in old and new["revision"] == 1:
            continue  # runs started before recipes had revisions are revision 1
        if len(parts) >= 3 and parts[0] == "stages" and parts[1].isdigit() and int(parts[1]) < len(new.get("stages", [])):
            kind, key = new["stages"][int(parts[1])].get("kind"), parts[2]
            saved_stage = old["stages"][int(parts[1])] if int(parts[1]) < len(old.get("stages", [])) else {}
            if not _lookup(saved_stage, parts[2:])[0] and _lookup(new["stages"][int(parts[1])], parts[2:])[1] == _stage_default(kind, parts[2:]):
                continue  # a key the saved recipe lacks, at its default: the same computation
            if key in RESUME_EXECUTION_KEYS:
                allowed = True
            elif key in RESUME_BUDGET_KEYS.get(kind, ()):
                if stage_status.get(kind, {}).get("status") == "done":
                    raise ExploreNavError(f"--resume: {path} is a budget of the {kind} stage, which {out} has already finished")
                allowed = True
        if not allowed:
            raise ExploreNavError(f"--resume: the recipe differs from the one {out} was started with, at {path}")
        get = lambda d: d["stages"][int(parts[1])].get(parts[2]) if len(parts) == 3 else d.get(path)  # noqa: E731
        changes[path] = [get(old), get(new)]
    return changes


def strict_json(value: Any) -> Any:
    """`value` with every non-finite float replaced by None: NaN and Infinity are not JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    return value


class RunMeta:
    """OUT/meta.json: what produced the run and where each stage stands."""

    def __init__(self, path: Path, data: dict):
        self.path, self.data = path, data

    @classmethod
    def create(cls, path: Path, recipe: Recipe, code_version: str) -> "RunMeta":
        data = {
            "code_version": code_version,
            "seed": recipe.seed,
            "device": recipe.device,
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "stages": {s.kind: {"status": "pending"} for s in recipe.stages},
        }
        meta = cls(path, data)
        meta.write()
        return meta

    def write(self) -> None:
        write_json_atomic(self.path, strict_json(self.data))

    def stage(self, kind: str, **fields: Any) -> None:
        self.data["stages"].setdefault(kind, {}).update(fields)
        self.data["updated"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        self.write()


def train(
    recipe_path: str | Path,
    sets: list[str] | tuple[str, ...] = (),
    out_dir: str | Path | None = None,
    resume: bool = False,
    device: str | None = None,
    progress: bool | None = None,
    demo_dataset: Any = None,
    hooks: dict[str, Callable] | None = None,
    imagenet_weights: str | Path | None = None,
    until: str | None = None,
) -> dict:
    """Run the recipe's stages in order into `out_dir` (default runs/RECIPE_STEM); returns a summary dict.

    resume=True continues the run in out_dir (a fresh start when out_dir holds none).
    progress: a rich bar on a terminal, else a plain line on stderr every minute (default on). demo_dataset: a
    DemoDataset-like object to use instead of opening the bc stage's `demos` path.
    hooks: test hooks ("after_iteration", "after_epoch"), called with the trainer.
    imagenet_weights: a torchvision resnet18 state dict, set where the recipe takes one (imagenet_weight_sets).
    until: a stage kind ("bc" or "ppo"): stop once that stage is done (a study runs a shared BC stage alone).
    Bad input of any kind raises a one-line ExploreNavError.
    """
    from explorenav.learn.checkpoint import code_version

    recipe = resolve_recipe(recipe_path, sets, device)
    if imagenet_weights is not None:
        sets = [*sets, *imagenet_weight_sets(recipe, imagenet_weights)]
        recipe = resolve_recipe(recipe_path, sets, device)
    if until is not None and recipe.stage(until) is None:
        raise ExploreNavError(f"--until {until}: the recipe has no {until} stage (it has {', '.join(s.kind for s in recipe.stages)})")
    out = Path(out_dir) if out_dir is not None else Path(DEFAULT_RUNS_ROOT) / Path(recipe_path).stem
    if progress is None:
        progress = True  # a bar on a terminal, plain lines on stderr otherwise (LiveProgress)
    meta_path = out / RUN_META_FILE
    saved_recipe = out / RUN_RECIPE_FILE
    version = code_version()
    if meta_path.is_file() and not resume:
        raise ExploreNavError(f"{out} already holds a run (meta.json); pass --resume to continue it, or choose another --out")
    busy = locks.holder(out / TRAIN_LOCK)
    if busy is not None:
        raise ExploreNavError(f"{out} is being trained by {locks.describe(busy)}")
    if resume and meta_path.is_file():
        meta = _reopen_run(recipe, out, version, need_demos=demo_dataset is None)
    else:
        preflight(recipe, need_demos=demo_dataset is None)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(saved_recipe, recipe_yaml(recipe))
        meta = RunMeta.create(meta_path, recipe, version)
    with locks.held(out / TRAIN_LOCK, str(out)):
        return _run_stages(recipe, out, meta, resume, demo_dataset, progress, hooks, version, until)


def _reopen_run(recipe: Recipe, out: Path, version: str, need_demos: bool) -> "RunMeta":
    """The run in `out` to resume with `recipe`: its meta.json, with this resumption (and any allowed
    recipe change, rewritten into recipe.resolved.yaml) logged under "resumed"."""
    try:
        old, meta_data = read_run_files(out)
    except ExploreNavError as err:
        raise ExploreNavError(f"cannot resume: {err}") from None
    meta = RunMeta(out / RUN_META_FILE, meta_data)
    new = recipe_dict(recipe)
    changes = resume_changes(old, new, meta.data["stages"], out)
    bc_done = meta.data["stages"].get("bc", {}).get("status") == "done"
    preflight(recipe, need_demos=need_demos and not bc_done, ppo_started=_ppo_resumes(out, True))  # a finished bc stage needs no demos
    for kind, info in meta.data["stages"].items():  # the logs the unfinished stages will resume: read before meta.json changes
        if info.get("status") != "done" and (out / kind / "metrics.jsonl").is_file():
            read_log_rows(out / kind / "metrics.jsonl", STEP_KEYS[kind], int(info.get(STEP_KEYS[kind], 0)))
    meta.data["device"] = recipe.device
    entry = {"at": datetime.now(timezone.utc).isoformat(timespec="seconds"), "code_version": version}
    if changes:
        entry["changes"] = changes
        write_text_atomic(out / RUN_RECIPE_FILE, recipe_yaml(recipe))
    meta.data.setdefault("resumed", []).append(entry)
    meta.write()
    return meta


def _run_stages(recipe: Recipe, out: Path, meta: "RunMeta", resume: bool, demo_dataset, progress, hooks, version: str, until: str | None) -> dict:
    """The stages of `recipe` in order, skipping those meta.json marks done, stopping after `until`."""

    summary: dict[str, Any] = {"out_dir": str(out), "stages": {}}
    previous_ckpt: Path | None = None
    for stage in recipe.stages:
        kind = stage.kind
        status = meta.data["stages"].get(kind, {}).get("status")
        stage_dir = out / kind
        if status == "done":
            previous_ckpt = stage_dir / ("best.pt" if kind == "bc" else "last.pt")
            summary["stages"][kind] = {"status": "done (earlier)"}
            if kind == until:
                break
            continue
        # host and CPUs of this session: `study plan` reads a finished log's speed only as this machine's
        meta.stage(kind, status="running", started=meta.data["stages"][kind].get("started") or datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   host=socket.gethostname(), cpus=len(os.sched_getaffinity(0)))
        on_ckpt = lambda counters, kind=kind: meta.stage(kind, **counters)  # noqa: E731
        run = StageRun(recipe.device, resume, progress, hooks, version, on_ckpt)
        try:
            if kind == "bc":
                from explorenav.learn.bc import BCTrainer

                trainer = BCTrainer(recipe, stage_dir, run, dataset=demo_dataset)
                row = trainer.run()
                previous_ckpt = trainer.best_path
            else:
                from explorenav.learn.ppo import PPOTrainer

                init = None if _ppo_resumes(out, resume) else _ppo_init(stage.init, previous_ckpt)
                trainer = PPOTrainer(recipe, stage_dir, run, init_checkpoint=init)
                row = trainer.run()
                previous_ckpt = trainer.ckpt_path
        except ExploreNavError as err:
            meta.stage(kind, status="failed", error=str(err))
            raise
        except KeyboardInterrupt:
            meta.stage(kind, status="interrupted")
            raise
        meta.stage(kind, status="done", finished=datetime.now(timezone.utc).isoformat(timespec="seconds"), last=row)
        summary["stages"][kind] = {"status": "done", "checkpoint": str(previous_ckpt), "last": row}
        if kind == until:
            break
    return summary


def _ppo_resumes(out: Path, resume: bool) -> bool:
    """Whether the ppo stage in run folder `out` goes on from its own checkpoint (as PPOTrainer does), so
    that its ppo.init is not read again."""
    return resume and (out / "ppo" / "last.pt").is_file()


def _ppo_init(init: str, previous: Path | None) -> Path | None:
    if init == "previous":
        return previous
    if init == "scratch":
        return None
    path = Path(init)
    if not path.is_file():
        raise ExploreNavError(f"ppo.init: checkpoint {path} not found (or use previous / scratch)")
    return path
