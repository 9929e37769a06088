"""The training curves of the finished PPO runs, by paradigm as the ablation figure splits them."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from explorenav.figures.inputs import finished_stage_logs  # noqa: E402
from explorenav.figures.output import legend_below, save_figure_files, shared_ylim_from_zero  # noqa: E402
from explorenav.figures.style import Palette, alone_name, curve_of, legend_name, palette, revision_of, seed_of  # noqa: E402
from explorenav.learn.metrics import read_metrics, read_run_recipe  # noqa: E402

TRAINING_CURVE_COLUMNS = ("iteration", "steps", "episodes", "true_coverage_m2")  # what the curve reads of ppo/metrics.csv
TRAINING_CURVE_WINDOW_EPISODES = 100  # smoothing window of the training curve
# The panels of the training curve, by paradigm as the ablation figure splits them.
OTHER_REWARDS = ("IL+RL Curiosity", "IL+RL extrinsic 1/m²", "IL+RL extrinsic 4/m²")
TRAINING_PANELS = ("IL+RL (coverage reward)", "RL only (coverage reward)", "IL+RL, other rewards", "decision runs (training houses)",
                   "beyond the paper: longer training episodes", "other runs")  # fmt: skip
DECISIONS_DIR = "decisions"  # runs in a decisions/ folder (checkpoints/cpu/decisions/): the short runs that chose revision 2's settings


def running_mean(values: np.ndarray, counts: np.ndarray, window: int) -> np.ndarray:
    """At each iteration, the mean over its last `window` episodes (whole iterations, reaching back until
    they hold at least `window` episodes, or to the start); `values[i]` is iteration i's mean over `counts[i]` episodes."""
    n = np.concatenate([[0], np.cumsum(counts)])
    total = np.concatenate([[0.0], np.cumsum(np.asarray(values, float) * counts)])
    end = np.arange(1, len(n))
    start = np.maximum(np.searchsorted(n, n[end] - window, side="right") - 1, 0)  # the latest start with >= window episodes
    return (total[end] - total[start]) / (n[end] - n[start])


def _episodes_per_iteration(iterations: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    """Episodes in each logged iteration from the cumulative count; a run that continues another (its log
    starts after iteration 1) counts its first row as the mean iteration so far, not every episode before it."""
    first = episodes[0] / max(int(iterations[0]), 1)
    return np.diff(episodes, prepend=episodes[0] - first)


def _training_panel(run: Path, run_dir: Path, curve: str | None) -> str:
    """The TRAINING_PANELS entry of a run (`run`: its folder under the runs root): the decision runs apart, and
    runs trained on episodes of another length than the paper's (their coverage is over other episodes), then
    by its curve, else by its recipe (reward kind, a BC or checkpoint start)."""
    from explorenav.config import EnvConfig

    if DECISIONS_DIR in run.parts[:-1]:
        return TRAINING_PANELS[3]
    recipe = read_run_recipe(run_dir)
    paper_steps = EnvConfig.model_fields["max_steps"].default
    if (recipe.get("env") or {}).get("max_steps", paper_steps) != paper_steps:
        return TRAINING_PANELS[4]
    if curve is not None:
        if curve in OTHER_REWARDS:
            return TRAINING_PANELS[2]
        return TRAINING_PANELS[1] if curve.startswith("RL ") else TRAINING_PANELS[0]
    stages = recipe["stages"]
    ppo = next((s for s in stages if s["kind"] == "ppo"), None)
    if ppo is None:
        return TRAINING_PANELS[5]
    if (ppo.get("reward") or {}).get("kind", "coverage") != "coverage":
        return TRAINING_PANELS[2]
    imitated = any(s["kind"] == "bc" for s in stages) or ppo.get("init") not in (None, "previous", "scratch")
    return TRAINING_PANELS[0] if imitated else TRAINING_PANELS[1]


def _training_lines(files: list[tuple[Path, Path, Path]]) -> dict[str, list]:
    """The PPO logs (metrics file, run name, run folder) as lines, grouped by curve: a curve's seeds, or one
    run: {group: [(run, run_dir, label, steps, per-iteration coverage m², its running mean)]}."""
    lines: dict[str, list] = {}
    for f, run, run_dir in files:
        data = [(int(r["iteration"]), int(r["steps"]), int(r["episodes"]), float(r["true_coverage_m2"])) for r in read_metrics(f, TRAINING_CURVE_COLUMNS)]
        if not data:
            continue
        iterations, steps, episodes, cov = (np.array(col) for col in zip(*data))
        smooth = running_mean(cov, _episodes_per_iteration(iterations, episodes), TRAINING_CURVE_WINDOW_EPISODES)
        label = f"{run.name}-ppo-last"
        seeded = seed_of(label)
        lines.setdefault(f"{seeded[0]} seeds" if seeded else str(run), []).append((run, run_dir, label, steps, cov, smooth))
    return lines


def _draw_run_group(ax, group: list, pal: Palette, revised: dict[str, int]) -> list[tuple]:
    """One curve's training runs (`group`: its seeds, or one run) on `ax`: the seeds' mean and min–max band
    where they log the same steps, else each run's running mean over its faint per-iteration means.
    Returns the CSV rows (run, steps, true coverage, smoothed)."""
    run, _, label, steps, cov, smooth = group[0]
    style, name = pal.style(label), legend_name(label) if curve_of(label) is not None else run.name
    if curve_of(label) in revised:  # a curve with a revised recipe: each run says its revision, older ones in their own dashes
        name = alone_name(label) if len(group) == 1 else f"{name} (revision {revision_of(label)})"
        style = pal.style(label, stands_in=revision_of(label) == revised[curve_of(label)])
    if len(steps) > 1 and steps[0] > steps[1] - steps[0]:  # the log starts mid-training: a run continuing another
        name += f" (continued from {(steps[0] - (steps[1] - steps[0])) / 1e6:g}M steps)"
    same_steps = all(np.array_equal(g[3], steps) for g in group)
    if len(group) > 1 and same_steps:
        seeds = np.array([g[5] for g in group])
        ax.fill_between(steps, seeds.min(axis=0), seeds.max(axis=0), color=style.colour, alpha=0.18, linewidth=0)
        ax.plot(steps, seeds.mean(axis=0), label=f"{name} ({len(group)} seeds)", gid=label, **style.kw())
    rows = []
    for g_run, _, g_label, g_steps, g_cov, g_smooth in group:
        if len(group) == 1 or not same_steps:
            ax.plot(g_steps, g_cov, color=style.colour, alpha=0.1, linewidth=0.5)
            seed = seed_of(g_label)
            ax.plot(g_steps, g_smooth, label=name + (f" (seed {seed[1]})" if seed and len(group) > 1 else ""), gid=g_label, **style.kw())
        rows += [(str(g_run), int(st), round(float(cv), 3), round(float(sm), 3)) for st, cv, sm in zip(g_steps, g_cov, g_smooth)]
    return rows


def training_curves(runs: Path | list[Path], out: Path, results: Path | None = None) -> list[Path] | str:
    """Mean episode true coverage against env steps, one line per finished PPO stage under `runs` (one root
    or several; a run still training is left out until its stage is done), in panels by paradigm.

    Each PPO iteration logs the mean of its few episodes (4 in revision 1's cpu recipes, 16 in revision 2's), so each line is the
    running mean over the last TRAINING_CURVE_WINDOW_EPISODES episodes (running_mean), over the faint
    per-iteration means; a curve's training seeds are drawn as the mean of their lines, the band their min–max.
    Colours are the agents' (explorenav.figures.style), from the palette of `results` when given.
    """
    roots = [Path(runs)] if isinstance(runs, (str, Path)) else [Path(r) for r in runs]
    files = sorted({(f, f.parent.parent.relative_to(root), f.parent.parent) for root in roots for f in finished_stage_logs(root, "ppo")})
    if not files:
        return f"no finished PPO stage under {', '.join(map(str, roots))} (run `explorenav train --recipe ...`)"
    lines = _training_lines(files)
    if not lines:
        return f"PPO metrics under {', '.join(map(str, roots))} are empty"
    labels = {line[2] for group in lines.values() for line in group}
    known = list(palette(results).outside) if results is not None else []
    pal = Palette([*known, *sorted(labels - set(known))])  # the results' agents first: their colours stay theirs
    revised = {}  # curve with a revised recipe -> the newest revision drawn, which keeps the curve's own style
    for label in labels:
        if curve_of(label) is not None and revision_of(label) > 1:
            revised[curve_of(label)] = max(revised.get(curve_of(label), 0), revision_of(label))
    panels: dict[str, list] = {}
    for group in lines.values():
        panels.setdefault(_training_panel(group[0][0], group[0][1], curve_of(group[0][2])), []).append(group)
    panels = {p: panels[p] for p in TRAINING_PANELS if p in panels}
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4.2), sharey=True, squeeze=False)
    rows = []
    for ax, (title, groups) in zip(axes[0], panels.items()):
        for group in groups:
            rows += _draw_run_group(ax, group, pal, revised)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("env steps (millions)")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1e6:g}"))
        ax.grid(alpha=0.3)
        legend_below(ax)
    shared_ylim_from_zero(axes[0])
    axes[0][0].set_ylabel("mean coverage at training-episode end (m²)")
    fig.suptitle(f"Training curves on the training houses: running mean of the last {TRAINING_CURVE_WINDOW_EPISODES} episodes "
                 "(faint: each iteration's mean; seeds: their mean and min–max)", fontsize=10)  # fmt: skip
    return save_figure_files(fig, out, "training_curve", ("run", "steps", "true_coverage_m2", "smoothed_m2"), rows)
