"""Model cards: a run folder's recipe, budgets, wall time and measured results, as Markdown.

Everything on the card is read from files the run and the evaluations wrote:

  RUN/recipe.resolved.yaml, RUN/meta.json      recipe, seed, code version, stage status, and where the recipe
                                               departs from the paper's settings (PAPER_SETTINGS)
  RUN/bc/metrics.csv                           per-epoch BC accuracy and time
  RUN/ppo/metrics.csv                          per-iteration PPO steps, time, training coverage
  INIT/metrics.csv, INIT's evaluations         a ppo stage that continues checkpoint INIT (init_mode continue):
                                               the earlier iterations, and the budget it started from
  RESULTS/TASK/LABEL/summary.json              `explorenav eval --task TASK` of RUN/bc/best.pt and RUN/ppo/last.pt
                                               (TASK: coverage, affordance, noise, localization, spl;
                                               LABEL = explorenav.agents.agent_label of the path)

RUN/NOTES.md, when present, is appended verbatim (the findings a person wrote).
"""

from __future__ import annotations

import statistics
from pathlib import Path

from explorenav.errors import ExploreNavError
from explorenav.io import read_summary, write_text_atomic
from explorenav.learn.metrics import BC_COLUMNS, PPO_COLUMNS, read_metrics, read_run_files

TRAIN_COVERAGE_LAST_ITERS = 10  # a run too short for the curve table: coverage of its first and last this many iterations
CURVE_EVERY_ITERS = 100  # the training-curve table has a column every this many iterations
CURVE_WINDOW_ITERS = 25  # each column is the mean of this many iterations (100 episodes on the cpu recipes)
CURVE_ROWS = (  # (ppo/metrics.csv column, row label, decimals); a column the run does not log is left out
    ("true_coverage_m2", "true coverage, m²", 1),
    ("reward_mean", "reward per episode", 2),
    ("extrinsic_collected", "locations collected per episode", 1),
    ("curiosity_reward_mean", "curiosity reward per step", 3),
    ("forward_model_loss", "forward-model loss", 3),
    ("collisions", "collisions per episode", 1),
    ("entropy", "policy entropy", 2),
    ("explained_variance", "value explained variance", 2),
)


# Settings whose recipe-schema default is the paper's value, or exp4nav's where the paper is silent
# (explorenav.learn.recipe, explorenav.config): (section, key, what it is, whose value). A card lists where
# its run departs from them.
PAPER_SETTINGS = (
    ("env", "max_steps", "training episode length, steps (tests run 1,000 either way)", "paper"),
    ("model", "encoder", "image encoder", "paper"),
    ("bc", "lr", "BC learning rate", "exp4nav"),
    ("ppo", "total_steps", "PPO env steps", "paper"),
    ("ppo", "episodes", "PPO episodes an iteration (n_envs × rollouts_per_env)", "exp4nav"),
    ("ppo", "lr", "PPO learning rate", "paper"),
    ("ppo", "epochs", "PPO epochs an iteration", "exp4nav"),
    ("ppo", "clip", "PPO clip range", "exp4nav"),
    ("ppo", "entropy_coef", "entropy coefficient", "paper"),
    ("ppo", "gamma", "discount", "exp4nav"),
)


def _paper_values() -> dict[tuple[str, str], object]:
    """(section, key) -> the paper's (or exp4nav's) value, read from the recipe schema's defaults."""
    from explorenav.config import EnvConfig
    from explorenav.learn.recipe import BCStage, ModelConfig, PPOStage

    defaults = {sec: {k: f.default for k, f in cls.model_fields.items()} for sec, cls in
                (("env", EnvConfig), ("model", ModelConfig), ("bc", BCStage), ("ppo", PPOStage))}  # fmt: skip
    defaults["ppo"]["episodes"] = defaults["ppo"]["n_envs"] * defaults["ppo"]["rollouts_per_env"]
    return {(sec, key): defaults[sec][key] for sec, key, _, _ in PAPER_SETTINGS}


def _number(value: object) -> str:
    return f"{value:,}" if isinstance(value, int) and not isinstance(value, bool) else str(value)


def departure_lines(recipe: dict) -> list[str]:
    """The card's list of the settings (PAPER_SETTINGS) where a resolved recipe departs from the paper."""
    sections = {"env": recipe.get("env", {}), "model": recipe.get("model", {})}
    for stage in recipe.get("stages", []):
        sections[stage["kind"]] = dict(stage)
    if "ppo" in sections:  # the PPO batch, in episodes, is what the paper names
        ppo = sections["ppo"]
        ppo["episodes"] = ppo.get("n_envs", 0) * ppo.get("rollouts_per_env", 0)
    paper, lines = _paper_values(), []
    for sec, key, what, whose in PAPER_SETTINGS:
        if sec not in sections:  # no such stage
            continue
        value = sections[sec].get(key, paper[(sec, key)])
        if value != paper[(sec, key)]:
            lines.append(f"- {what}: {_number(value)} ({whose}: {_number(paper[(sec, key)])})")
    return lines or ["- none of " + ", ".join(f"{sec}.{key}" for sec, key, _, _ in PAPER_SETTINGS)]


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s"


def _bc_lines(rows: list[dict]) -> list[str]:
    if not rows:
        return ["- bc: no epoch finished yet"]
    best = max(rows, key=lambda r: float(r["val_accuracy"]))
    last = rows[-1]
    return [
        f"- bc: {last['epoch']} epochs, {last['updates']} updates, {_hms(float(last['time_s']))} of training",
        f"- bc validation action accuracy: best {float(best['val_accuracy']):.3f} (epoch {best['epoch']}), "
        f"last {float(last['val_accuracy']):.3f}; train accuracy (last epoch) {float(last['train_accuracy']):.3f}",
        "- bc per epoch (val accuracy): " + ", ".join(f"{float(r['val_accuracy']):.3f}" for r in rows),
    ]


def _mean(rows: list[dict], key: str) -> float:
    return sum(float(r[key]) for r in rows) / len(rows)


def _ppo_lines(rows: list[dict], total_steps: int | None) -> list[str]:
    if not rows:
        return ["- ppo: no iteration finished yet"]
    last = rows[-1]
    budget = f" of {total_steps:,}" if total_steps else ""
    speed = sorted(float(r["steps_per_s"]) for r in rows)
    out = [
        f"- ppo: {int(last['steps']):,}{budget} env steps, {last['iteration']} iterations, {_hms(float(last['time_s']))} of training "
        f"({int(last['steps']) / max(float(last['time_s']), 1e-9):.0f} steps/s overall; per iteration median "
        f"{statistics.median(speed):.0f}, {speed[0]:.0f}–{speed[-1]:.0f})",
    ]
    curve = _curve_lines(rows)
    if not curve:  # too short for the table: its first and last iterations instead
        tail = rows[-TRAIN_COVERAGE_LAST_ITERS:]
        cov, cov0 = _mean(tail, "true_coverage_m2"), _mean(rows[: len(tail)], "true_coverage_m2")
        out.append(f"- training coverage (mean true coverage of the training episodes, {len(tail)} iterations): "
                   f"first {cov0:.1f} m², last {cov:.1f} m² (episodes of the recipe's env.max_steps)")
    return out + curve


def _curve_lines(rows: list[dict]) -> list[str]:
    """The training curve as a Markdown table: means over CURVE_WINDOW_ITERS iterations from every
    CURVE_EVERY_ITERS-th iteration on, and over the last CURVE_WINDOW_ITERS."""
    w = CURVE_WINDOW_ITERS
    if len(rows) < w:
        return []
    windows = [rows[s : s + w] for s in range(0, len(rows) - w + 1, CURVE_EVERY_ITERS)]
    if len(rows) % CURVE_EVERY_ITERS != w:  # the last window is not already a column
        windows.append(rows[-w:])
    logged = [(key, label, digits) for key, label, digits in CURVE_ROWS if all(r.get(key) not in (None, "") for r in rows)]
    out = [
        "",
        f"Training curve (`ppo/metrics.csv`; each column the mean of {w} iterations, named by their range):",
        "",
        "| iterations | " + " | ".join(f"{part[0]['iteration']}–{part[-1]['iteration']}" for part in windows) + " |",
        "|---|" + "---|" * len(windows),
    ]
    out += [f"| {label} | " + " | ".join(f"{_mean(part, key):.{digits}f}" for part in windows) + " |" for key, label, digits in logged]
    return out + [""]


def _summary(results: Path, task: str, label: str) -> dict | None:
    path = results / task / label / "summary.json"
    return read_summary(path) if path.is_file() else None


def _runs(runs: int) -> tuple[str, str]:
    """The run count and what a number over them is: ('3 runs', 'm², mean and min–max over runs'), ('1 run', 'm²')."""
    return (f"{runs} runs", "m², mean and min–max over runs") if runs > 1 else ("1 run", "m²")


def _at_line(what: str, s: dict) -> str:
    """A coverage-style summary's noise-free coverage at each reported step, with its run spread."""
    at = s["by_eta"]["0.00"]["at"]
    parts = [f"{k} steps {v['mean']:.1f} ({v['min']:.1f}–{v['max']:.1f})" for k, v in sorted(at.items(), key=lambda kv: int(kv[0]))]
    runs, unit = _runs(s["runs"])
    return f"- {what}, {s['episodes']} episodes × {runs} ({unit}): " + "; ".join(parts)


# Results roots of `eval --split train` a card reports, with what each was run for.
TRAIN_SPLIT_RESULTS = (("decisions", "the settings decision's evaluation"), ("coverage_train", "results/coverage_train: the studies' training-house rollouts"))


def _noise_line(s: dict, what: str) -> str:
    """A noise summary's coverage at the end of its episodes at each eta (with the run spread where runs > 1)."""
    spread = (lambda f: f" ({f['min']:.1f}–{f['max']:.1f})") if s["runs"] > 1 else (lambda f: "")
    parts = [f"η={eta}: {v['final']['mean']:.1f}{spread(v['final'])}" for eta, v in sorted(s["by_eta"].items(), key=lambda kv: float(kv[0]))]
    runs, unit = _runs(s["runs"])
    return f"- coverage at the end of {s['steps']}-step episodes {what} ({s['episodes']} episodes × {runs}, {unit}): " + ", ".join(parts)


def _eval_lines(results: Path, label: str) -> list[str]:
    """One line per shipped evaluation of `label`: coverage, doors, noise sweep, localisation, SPL."""
    lines = []
    if s := _summary(results, "coverage", label):
        lines.append(_at_line("coverage, noise-free", s))
    if s := _summary(results, "affordance", label):
        lines.append(_at_line("coverage with doors drawn but passable", s))
    for task, why in TRAIN_SPLIT_RESULTS:  # `eval --split train`
        if s := _summary(results, task, label):
            lines.append(_at_line(f"coverage on the TRAINING houses, noise-free ({why})", s))
    for task, what in (("noise", "vs noise"), ("noise_high", "beyond the paper's noise sweep")):
        if s := _summary(results, task, label):
            lines.append(_noise_line(s, what))
    if s := _summary(results, "localization", label):
        for features, f in s["by_features"].items():
            top1 = [h["top1_1m"] for h in f["per_house"].values()]
            lines.append(
                f"- localisation after its exploration ({f['houses']} test houses, {features} features, exploration coverage "
                f"{f['explore_coverage_m2_mean']:.1f} m²): top-1 / top-5 success within 1 m {f['at']['1.0']['top1']:.3f} / "
                f"{f['at']['1.0']['top5']:.3f}, within 2 m {f['at']['2.0']['top1']:.3f} / {f['at']['2.0']['top5']:.3f}; "
                f"top-1 within 1 m per house {min(top1):.2f}–{max(top1):.2f}"
            )
    if s := _summary(results, "spl", label):
        r = s["default_radius"]
        none, with_ = s["no_exploration"]["by_radius"][r], s["with_exploration"]["by_radius"][r]
        per_house = [h["with_spl"] for h in s["per_house"].values()]
        lines.append(
            f"- SPL with its exploration map, success within {float(r):.2f} m ({s['houses']} test houses, {s['queries']} queries): "
            f"{with_['spl']:.3f} (per house {min(per_house):.3f}–{max(per_house):.3f}; without exploration {none['spl']:.3f}); "
            f"success {with_['success_rate']:.3f} (without {none['success_rate']:.3f})"
        )
    return lines or ["- not evaluated yet"]


def _world_line(env: dict, bc_stage: dict | None) -> str:
    """What the run was trained in: training houses, door mode, episode length and odometry noise (and the demos)."""
    from explorenav.config import EnvConfig

    field = lambda key: env.get(key, EnvConfig.model_fields[key].default)  # noqa: E731
    doors = {"open": "open doorways", "passable": "door panels drawn but passable", "closed": "closed doors"}.get(field("door_mode"), field("door_mode"))
    demos = f"; demos `{bc_stage['demos']}`" if bc_stage and bc_stage.get("demos") else ""
    n = len(env.get("houses") or [])
    houses = f"{n} listed house{'s' * (n != 1)}" if n else f"{field('split')} houses"
    return f"- trained in: {houses}, {doors}, {field('max_steps')}-step episodes, odometry noise η = {float(field('noise_eta')):g}{demos}"


def _ppo_start_line(ppo_stage: dict, has_bc: bool) -> str | None:
    """Where a ppo stage's weights start: this run's BC stage, random, or another run's checkpoint (None when it
    continues one: that has its own line)."""
    init = ppo_stage.get("init", "previous")
    if _continued_from(ppo_stage) is not None:
        return None
    if init == "scratch" or (init == "previous" and not has_bc):
        return "- ppo starts from random weights"
    if init == "previous":
        return "- ppo starts from this run's BC stage (`bc/best.pt`)"
    return f"- ppo starts from the weights of `{init}`"


def _continued_from(ppo_stage: dict | None) -> Path | None:
    """The checkpoint a ppo stage continues (ppo.init_mode continue), else None."""
    if ppo_stage and ppo_stage.get("init_mode") == "continue":  # train.preflight: then init names a ppo checkpoint
        return Path(ppo_stage["init"])
    return None


def model_card(run_dir: str | Path, results: str | Path = "results") -> str:
    """The Markdown card of a run folder (see the module docstring for what it reads)."""
    from explorenav.agents import agent_label

    run = Path(run_dir)
    recipe, meta = read_run_files(run)
    stages = {s["kind"]: s for s in recipe["stages"]}
    model = recipe["model"]
    out = [
        f"# Model card: {run.name}",
        "",
        f"- recipe: `{run / 'recipe.resolved.yaml'}` (resolved; revision {recipe.get('revision', 1)}, seed {recipe['seed']}, device {meta.get('device')})",
        f"- model: variant {model['variant']}, encoder {model['encoder']}; stages: "
        + ", ".join(f"{k} ({meta['stages'].get(k, {}).get('status', '?')})" for k in stages),
        f"- code version: {meta.get('code_version')}; created {meta.get('created')}, updated {meta.get('updated')}",
        _world_line(recipe.get("env", {}), stages.get("bc")),
        "",
        "## Where its settings depart from the paper's (or exp4nav's, where the paper is silent)",
        *departure_lines(recipe),
        "",
        "## Training (measured, from the run's metrics files)",
    ]
    if "bc" in stages:
        out += _bc_lines(read_metrics(run / "bc" / "metrics.csv", BC_COLUMNS))
    start = _continued_from(stages.get("ppo"))
    if "ppo" in stages:
        rows = read_metrics(run / "ppo" / "metrics.csv", PPO_COLUMNS)
        if (begins := _ppo_start_line(stages["ppo"], "bc" in stages)) is not None:
            out.append(begins)
        if start is not None:  # the curve and speeds are the whole run's: the earlier folder's iterations first
            earlier = [r for r in read_metrics(start.parent / "metrics.csv", PPO_COLUMNS) if not rows or int(r["iteration"]) < int(rows[0]["iteration"])]
            out.append(f"- continues `{start}` (ppo.init_mode continue): its {len(earlier)} iterations "
                       f"({int(earlier[-1]['steps']) if earlier else 0:,} steps, from {start.parent / 'metrics.csv'}) are the first of the figures below")
            rows = earlier + rows
        out += _ppo_lines(rows, stages["ppo"].get("total_steps"))
    out += _file_lines(run)
    for sub, name in (("bc", "best.pt"), ("ppo", "last.pt")):
        ckpt = run / sub / name
        if ckpt.is_file():
            out += ["", f"## Evaluation of `{ckpt}` (`explorenav eval`, results/…/{agent_label(str(ckpt))})"]
            out += _eval_lines(Path(results), agent_label(str(ckpt)))
    if start is not None:
        out += ["", f"## Evaluation of the budget it continues, `{start}` (`explorenav eval`, results/…/{agent_label(str(start))})"]
        out += _eval_lines(Path(results), agent_label(str(start)))
    notes = run / "NOTES.md"
    if notes.is_file():
        out += ["", notes.read_text().rstrip()]
    return "\n".join(out) + "\n"


def _checkpoint_kind(path: Path) -> str:
    """'resumable' when the file carries its optimiser state, else 'weights only'."""
    from explorenav.learn.checkpoint import load_checkpoint

    return "resumable" if load_checkpoint(path).get("optimizer") is not None else "weights only"


def _file_lines(run: Path) -> list[str]:
    found = [run / sub / name for sub, name in (("bc", "best.pt"), ("bc", "last.pt"), ("ppo", "last.pt")) if (run / sub / name).is_file()]
    if not found:
        return []
    return ["- checkpoint files: " + "; ".join(f"`{p.relative_to(run)}` {p.stat().st_size / 1e6:.1f} MB ({_checkpoint_kind(p)})" for p in found)]


def ship_run(run_dir: str | Path) -> list[str]:
    """Make a run folder what a repository ships: each finished stage's checkpoint weights only
    (learn.checkpoint.write_weights_only; the same agent, its policy digest is checked unchanged) and a
    finished bc stage's resumable bc/last.pt removed. An unfinished stage keeps its resumable checkpoint.
    Returns one line per change. A run being trained is refused."""
    from explorenav import locks
    from explorenav.learn.checkpoint import load_checkpoint, policy_digest, write_weights_only
    from explorenav.learn.train import TRAIN_LOCK

    run = Path(run_dir)
    _, meta = read_run_files(run)
    busy = locks.holder(run / TRAIN_LOCK)
    if busy is not None:
        raise ExploreNavError(f"{run} is being trained by {locks.describe(busy)}; ship it when the run has stopped")
    done = {k for k, v in meta["stages"].items() if v.get("status") == "done"}
    changes = []
    for kind, name in (("bc", "best.pt"), ("ppo", "last.pt")):
        path = run / kind / name
        if kind not in done or not path.is_file() or load_checkpoint(path).get("optimizer") is None:
            continue
        before, size = policy_digest(path), path.stat().st_size
        write_weights_only(path, path)
        if policy_digest(path) != before:  # cannot happen unless write_weights_only drops a weight
            raise ExploreNavError(f"{path}: the weights-only copy is not the same policy")
        changes.append(f"{path}: {size / 1e6:.1f} -> {path.stat().st_size / 1e6:.1f} MB, weights only (policy digest unchanged)")
    if "bc" in done and (run / "bc" / "last.pt").is_file():
        (run / "bc" / "last.pt").unlink()
        changes.append(f"{run / 'bc' / 'last.pt'}: removed (the finished bc stage's resumable checkpoint; bc/best.pt is the agent)")
    return changes


def write_model_card(run_dir: str | Path, results: str | Path = "results") -> Path:
    path = Path(run_dir) / "MODEL_CARD.md"
    write_text_atomic(path, model_card(run_dir, results))
    return path
