"""The paper's figures, regenerated from whatever results exist.

Each figure is written as PNG and PDF with a CSV of exactly the numbers
plotted beside it. A figure whose inputs are missing is skipped and named,
never drawn from placeholders. Every agent has one style in every figure
(explorenav.figures.style); a curve with training seeds is their mean, with
the min–max of the per-seed means as its band.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from explorenav.errors import ExploreNavError  # noqa: E402
from explorenav.analysis.claims import write_claims  # noqa: E402
from explorenav.analysis.curves import AGENT_ORDER, CURVES, PARADIGMS, Members  # noqa: E402
from explorenav.figures.houses import house_layouts, map_snapshots  # noqa: E402
from explorenav.figures.output import legend_below, save_figure_files, shared_ylim_from_zero  # noqa: E402
from explorenav.figures.training import training_curves  # noqa: E402
from explorenav.figures.inputs import NOISE_BEYOND, check_summaries  # noqa: E402
from explorenav.figures.style import EXTRA_CURVES, DrawnResults, Palette, Style, agent_of, alone_name, curve_of, legend_name, palette, stand_in_name  # noqa: E402

if TYPE_CHECKING:
    from explorenav.tasks.snapshots import SnapshotEpisode

# legend and CSV name of a curve, where not the agent label
CURVE_NAMES = {"frontier_pg": "frontier_tuned + pose graph"}


def _counts(episodes: int | None, runs: int) -> str:
    """'100 ep. × 3 runs', '1 run'."""
    r = f"{runs} run{'s' if runs != 1 else ''}"
    return f"{episodes} ep. × {r}" if episodes else r


# -- what a figure draws as one line ------------------------------------------------------------------
@dataclass(frozen=True)
class Series:
    """One line: what stands for a curve (one results label, or its training seeds, drawn as their mean),
    or a results label drawn on its own (an outside agent, an older revision)."""

    labels: tuple[str, ...]
    agent: str  # the agent label of labels[0] (a results folder may hold a subset run of an agent)
    name: str
    style: Style

    @property
    def key(self) -> str:
        """The CSV's agent column: the label, or the seed labels joined by '+'."""
        return "+".join(self.labels)

    @property
    def seeds(self) -> int:
        return len(self.labels)


def _series(results: DrawnResults, pal: Palette, key: str, task: str, eta: str = "0.00", m: Members | None = None) -> Series | None:
    """The series of `key` (a curve name of CURVES, or a results label) in `task` at `eta`, drawn from `m` where
    given (_line_members), else from what stands for it there; None without results."""
    m = m or results.members(key, task, eta)
    if m is None:
        return None
    first = m.labels[0]
    agent = agent_of(first, results.root / task / first / "summary.json")
    alone = key not in CURVES and curve_of(agent) in CURVES  # drawn beside what stands for its curve
    if first != agent:
        name = f"{legend_name(agent)} ({first})"
    else:
        name = alone_name(agent) if alone else stand_in_name(m, max(results.revisions(key, task, eta), default=1))
    return Series(m.labels, agent, name, pal.style(agent, stands_in=not alone))


def _labels(results: DrawnResults, task: str) -> list[str]:
    return sorted(p.parent.name for p in (results.root / task).glob("*/summary.json"))


def _line_members(results: DrawnResults, key: str, levels: list[tuple[str, str]]) -> list[tuple[tuple[str, str], Members]]:
    """The (level, members) that `key`'s line is drawn from: one set of agents along the whole line, the set
    that stands for it at the last level of `levels` with results (a noise figure lists the levels beyond
    the paper's sweep first; the doors figure, passable last), at every level where that set has results
    (an older revision's sweep beyond 10% is not joined on)."""
    last = next((m for task, eta in reversed(levels) if (m := results.members(key, task, eta)) is not None), None)
    if last is None:
        return []
    return [((task, eta), last) for task, eta in levels if all(results.has_results(task, label, eta, "1000") for label in last.labels)]


def _agents(results: DrawnResults, levels: list[tuple[str, str]], first: tuple[str, ...] = ()) -> tuple[list[str], list[str]]:
    """Keys (curve names or results labels) with results at some (task, eta) of `levels`: those of `first`,
    in its order, and every other: the baselines, the other curves, then each label that no key's line
    holds (outside agents, older revisions, a seed before all seeds have results), sorted."""
    held = lambda key: [m for _, m in _line_members(results, key, levels)]  # noqa: E731
    known = [*(c for c in CURVES if CURVES[c][0] in AGENT_ORDER), *(label for ls in EXTRA_CURVES.values() for label in ls), *CURVES]
    found = {key: ms for key in dict.fromkeys([*first, *known]) if (ms := held(key))}
    used = {label for ms in found.values() for m in ms for label in m.labels}
    rest = [label for label in sorted({label for task, _ in levels for label in _labels(results, task)} - used) if held(label)]
    return [k for k in first if k in found], [k for k in found if k not in first] + rest


def _summary_counts(results: DrawnResults, task: str, s: Series) -> str:
    """'100 ep. × 3 runs', '3 seeds × 100 ep. × 3 runs'."""
    summary = results.summary(task, s.labels[0])
    counts = _counts(summary.get("episodes"), summary["runs"])
    return f"{s.seeds} seeds × {counts}" if s.seeds > 1 else counts


def _time_curve(results: DrawnResults, task: str, s: Series, eta: str = "0.00") -> dict:
    """Mean coverage against time with its band: one label's mean and min–max over runs; seeds', the mean of
    their means and the min–max of the per-seed means."""
    curves = [results.summary(task, label)["by_eta"][eta]["curve"] for label in s.labels]
    if len(curves) == 1:
        return curves[0]
    n = min(len(c["mean"]) for c in curves)
    means = np.array([c["mean"][:n] for c in curves])
    return {"mean": means.mean(axis=0).tolist(), "min": means.min(axis=0).tolist(), "max": means.max(axis=0).tolist()}


def _final(results: DrawnResults, task: str, s: Series, eta: str) -> tuple[float, float, float] | None:
    """(mean, min, max) coverage at episode end, as _time_curve's band; None where a label lacks `eta`."""
    finals = [(results.summary(task, label) or {}).get("by_eta", {}).get(eta, {}).get("final") for label in s.labels]
    if any(f is None for f in finals):
        return None
    if len(finals) == 1:
        return finals[0]["mean"], finals[0]["min"], finals[0]["max"]
    means = [f["mean"] for f in finals]
    return float(np.mean(means)), min(means), max(means)


def _plot_curve(ax, curve: dict, label: str, s: Series) -> list[tuple]:
    """A mean line over its band, in the series' style (its gid: the agent, for tests and SVG); the (step, mean, min, max) rows drawn."""
    t, style = np.arange(len(curve["mean"])), s.style
    ax.plot(t, curve["mean"], label=label, gid=s.agent, **style.kw())
    ax.fill_between(t, curve["min"], curve["max"], alpha=0.18, color=style.colour, linewidth=0)
    return [(int(k), curve["mean"][k], curve["min"][k], curve["max"][k]) for k in t]


def _coverage_axes(ax, title: str) -> None:
    ax.set_xlabel("time step")
    ax.set_ylabel("coverage (m²)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)


def check_inputs(results: Path, labels: list[str] | tuple[str, ...]) -> None:
    """Before anything is drawn: every summary is readable (check_summaries) and each `--with` label has results."""
    check_summaries(results)
    check_with(results, labels)


def check_with(results: Path, labels: list[str] | tuple[str, ...]) -> None:
    """`figures --with LABEL`: each label must have results for the coverage or noise figure."""
    for label in labels:
        if not any((Path(results) / task / label / "summary.json").is_file() for task in ("coverage", "noise", NOISE_BEYOND)):
            raise ExploreNavError(f"--with {label}: no results/coverage/{label} or results/noise/{label} under {results} "
                                  f"(run `explorenav eval --task coverage --agent ... --label {label}`)")  # fmt: skip


BANDS = "band: min–max over runs; with training seeds, mean over seeds and min–max of the per-seed means"
# The curves of the paper's coverage figure (§4.2, left); every other evaluated agent is drawn beside it.
PAPER_COVERAGE_CURVES = ("Random", "Straight", "IL+RL Curiosity", "IL+RL RGB", "IL+RL Map+RGB", "Frontier")


COVERAGE_PANELS = ("The paper's curves", "The ablation agents", "Variants, references and other runs")


def coverage_vs_time(results: Path, out: Path, with_agents: tuple[str, ...] = ()) -> list[Path] | str:
    """Left, the paper's curves and the agents of `with_agents` (results labels); centre, the ablation
    figure's agents (ABLATION_PANELS) at what stands for each; right, every other agent and run (the
    baselines beyond the paper, variants, older revisions, a seed before all seeds have results)."""
    r, pal = DrawnResults(results), palette(results)
    first, others = _agents(r, [("coverage", "0.00")], (*PAPER_COVERAGE_CURVES, *with_agents))
    if not first and not others:
        return f"no results in {Path(results) / 'coverage'} (run `explorenav eval --task coverage --agent NAME`)"
    ablation = {c for _, curves in ABLATION_PANELS for c in curves}
    grouped = (first, [k for k in others if k in ablation], [k for k in others if k not in ablation])
    titles = (COVERAGE_PANELS[0] + (" and yours" if with_agents else ""), *COVERAGE_PANELS[1:])
    panels = [(title, keys) for title, keys in zip(titles, grouped) if keys]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.4), sharey=True, squeeze=False)
    rows = []
    for ax, (title, keys) in zip(axes[0], panels):
        for key in keys:
            s = _series(r, pal, key, "coverage")
            drawn = _plot_curve(ax, _time_curve(r, "coverage", s), f"{s.name} ({_summary_counts(r, 'coverage', s)})", s)
            rows += [(title, s.key, *row) for row in drawn]
        _coverage_axes(ax, title)
        legend_below(ax)
    shared_ylim_from_zero(axes[0])
    fig.suptitle(f"Coverage on test houses (mean; {BANDS})", fontsize=10)
    return save_figure_files(fig, out, "coverage_vs_time", ("panel", "agent", "step", "mean_m2", "min_m2", "max_m2"), rows)


# The paper's ablation figure (§4.3): left, the RGB input (Map+RGB against Map) and centre, the map input
# (Map+RGB against RGB), each under the three training paradigms; right, the reward. Each agent in its own
# style (explorenav.figures.style: a paradigm's hue, an input's line style).
def _input_panel(ablated: str) -> tuple[str, tuple[str, ...]]:
    """The panel of Map+RGB against `ablated` under each training paradigm."""
    return f"{'RGB' if ablated == 'Map' else 'Map'} input: Map+RGB vs {ablated}", tuple(f"{p} {x}" for p in PARADIGMS for x in ("Map+RGB", ablated))


ABLATION_PANELS = (_input_panel("Map"), _input_panel("RGB"), ("Reward (IL+RL Map+RGB)", ("IL+RL Map+RGB", "IL+RL extrinsic 1/m²", "IL+RL extrinsic 4/m²")))


def _panel_revisions(r: DrawnResults, k: int, curves: tuple[str, ...]) -> dict[str, int]:
    """The recipe revision each curve of ablation panel `k` is drawn at (the claims' rule: an ablation holds
    the learner fixed): an input panel's pairs (Map+RGB, then the ablated input, per paradigm) each at the
    newest revision both have; the reward panel's extrinsic curves each with the coverage reward's curve."""
    pairs = list(zip(curves[::2], curves[1::2])) if k < 2 else [(curves[0], c) for c in curves[1:]]
    out = {}
    for a, b in pairs:
        rev = r.shared_revision(a, b, "coverage")
        if rev is not None:
            out[a] = out[b] = rev
    return out


def ablations(results: Path, out: Path) -> list[Path] | str:
    """The ablation figure as the paper lays it out (ABLATION_PANELS). A curve whose agent has no coverage
    results is named in its panel as not measured."""
    r, pal = DrawnResults(results), palette(results)
    wanted = sorted({c for _, curves in ABLATION_PANELS for c in curves})
    if not any(r.members(c, "coverage") for c in wanted):
        return f"no coverage results in {Path(results) / 'coverage'} for any ablation agent ({', '.join(wanted)})"
    fig, axes = plt.subplots(1, len(ABLATION_PANELS), figsize=(13, 4.4), sharey=True)
    rows = []
    for k, (ax, (title, curves)) in enumerate(zip(axes, ABLATION_PANELS)):
        missing = []
        revision = _panel_revisions(r, k, curves)
        for name in curves:
            s = _series(r, pal, name, "coverage", m=r.members(name, "coverage", revision=revision.get(name)))
            if s is None:
                missing.append(name)
                rows.append((title, name, "not measured", "", "", ""))
                continue
            drawn = _plot_curve(ax, _time_curve(r, "coverage", s), f"{s.name} ({_summary_counts(r, 'coverage', s)})", s)  # says its revision
            rows += [(title, name, *row) for row in drawn]
        if missing:
            ax.text(0.02, 0.97, "not measured yet:\n" + "\n".join(missing), transform=ax.transAxes, va="top", fontsize=7, color="0.35")
        _coverage_axes(ax, title)
        legend_below(ax)
    shared_ylim_from_zero(axes)
    fig.suptitle(f"Ablations: coverage on test houses (mean; {BANDS})", fontsize=10)
    return save_figure_files(fig, out, "ablations", ("panel", "curve", "step", "mean_m2", "min_m2", "max_m2"), rows)


# The paper's doors figure: Frontier and the learned agent with doors open and drawn but passable.
AFFORDANCE_CURVES = ("Frontier", "IL+RL Map+RGB", "IL+RL Map+RGB, trained with doors")
DOOR_TASKS = {"open": "coverage", "passable": "affordance"}
DOOR_LEVELS = [("coverage", "0.00"), ("affordance", "0.00")]  # passable last: the agents with passable-door results decide


def affordance(results: Path, out: Path) -> list[Path] | str:
    """Left and centre: AFFORDANCE_CURVES against time, doors open and passable; right: every agent with
    passable-door results, its coverage at episode end with doors open and passable, and the share lost."""
    r, pal = DrawnResults(results), palette(results)
    first, others = _agents(r, [("affordance", "0.00")], AFFORDANCE_CURVES)  # the agents with passable-door results
    if not first and not others:
        return f"no results in {Path(results) / 'affordance'} (run `explorenav eval --task affordance --agent NAME`)"
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2), gridspec_kw={"width_ratios": (1, 1, 1.2)}, layout="constrained")
    rows = []
    for ax, (doors, task) in zip(axes, DOOR_TASKS.items()):
        missing = []
        for key in AFFORDANCE_CURVES:
            s = _door_series(r, pal, key).get(doors)
            if s is None:
                missing.append(key)
                continue
            drawn = _plot_curve(ax, _time_curve(r, task, s), f"{s.name} ({_summary_counts(r, task, s)})", s)
            rows += [("curves", s.key, doors, *row) for row in drawn]
        if missing:
            ax.text(0.02, 0.97, "not measured yet:\n" + "\n".join(missing), transform=ax.transAxes, va="top", fontsize=7, color="0.35")
        _coverage_axes(ax, "Doors open" if doors == "open" else "Doors drawn but passable")
        legend_below(ax)
    axes[1].sharey(axes[0])
    shared_ylim_from_zero(axes[:2])
    rows += _coverage_lost(axes[2], r, pal, first + others)
    fig.suptitle(f"Doors: open against drawn but passable (mean; {BANDS})", fontsize=10)
    return save_figure_files(fig, out, "affordance_mismatch", ("panel", "agent", "doors", "step", "mean_m2", "min_m2", "max_m2"), rows)


def _door_series(r: DrawnResults, pal: Palette, key: str) -> dict[str, Series]:
    """doors ("open", "passable") -> `key`'s series, both from one set of agents (_line_members; passable decides)."""
    doors_of = {task: doors for doors, task in DOOR_TASKS.items()}
    return {doors_of[task]: _series(r, pal, key, task, eta, m) for (task, eta), m in _line_members(r, key, DOOR_LEVELS)}


def _coverage_lost(ax, r: DrawnResults, pal: Palette, keys: list[str]) -> list[tuple]:
    """Each agent a row: coverage at episode end with doors open (filled) and passable (hollow), and the share lost."""
    rows, ticks = [], []
    for y, key in enumerate(keys):
        found = _door_series(r, pal, key)
        ends = {doors: _final(r, DOOR_TASKS[doors], s, "0.00") for doors, s in found.items()}
        s = found["passable"]
        ticks.append(s.name)
        for doors, (mean, lo, hi) in ends.items():
            steps = r.summary(DOOR_TASKS[doors], found[doors].labels[0])["steps"]
            rows.append(("coverage lost", found[doors].key, doors, steps, mean, lo, hi))
            bar = ax.errorbar(mean, y, xerr=[[mean - lo], [hi - mean]], fmt="o", color=s.style.colour, markersize=6, capsize=2,
                              markerfacecolor=s.style.colour if doors == "open" else "white")  # fmt: skip
            bar.lines[0].set_gid(s.agent)
        if "open" in ends:
            (o, *_), (p, *_) = ends["open"], ends["passable"]
            ax.plot([o, p], [y, y], color=s.style.colour, linewidth=1, alpha=0.6)
            right = max(e[2] for e in ends.values())
            ax.annotate(f"{-100 * (1 - p / o):+.0f}%", (right, y), xytext=(6, 0), textcoords="offset points", va="center", fontsize=7)
        else:
            rows.append(("coverage lost", s.key, "open", "not measured", "", "", ""))
            ax.annotate("open: not measured", (ends["passable"][0], y), xytext=(6, 0), textcoords="offset points", va="center", fontsize=7, color="0.35")
    ax.set_yticks(range(len(keys)), ticks, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 1.18 * max(float(row[6]) for row in rows if row[4] != ""))  # room for the share lost
    ax.set_xlabel("coverage at episode end (m²)")
    ax.set_title("Every agent at episode end: doors open (●), passable (○), change", fontsize=10)
    ax.grid(alpha=0.3, axis="x")
    return rows


# The paper's noise figure (§4.2, centre): Frontier against the learned agent, and the learned agent trained with noise.
PAPER_NOISE_CURVES = ("Frontier", "IL+RL Map+RGB", "IL+RL Map+RGB, trained with 10% noise")


def coverage_vs_noise(results: Path, out: Path, with_agents: tuple[str, ...] = ()) -> list[Path] | str:
    """Coverage at episode end against η, from the paper's sweep (results/noise) and beyond it (NOISE_BEYOND);
    left, the paper's agents and `with_agents`, right, every other agent."""
    r, pal = DrawnResults(results), palette(results)
    tasks = (NOISE_BEYOND, "noise")  # at a level both have, the paper's sweep wins
    etas = {task: sorted({e for label in _labels(r, task) for e in r.summary(task, label)["by_eta"]}, key=float) for task in tasks}
    levels = [(task, e) for task in tasks for e in etas[task]]
    first, others = _agents(r, levels, (*PAPER_NOISE_CURVES, *with_agents))
    if not first and not others:
        return f"no results in {Path(results) / 'noise'} (run `explorenav eval --task noise --agent NAME`)"
    x_levels = sorted({e for _, e in levels}, key=float)
    x_pct = np.array([100 * float(e) for e in x_levels])
    panels = [(p, keys) for p, keys in (("Frontier and the learned agent" + (", and yours" if with_agents else ""), first), ("Other agents", others)) if keys]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 3.8), sharey=True, squeeze=False)
    rows = []
    for ax, (title, keys) in zip(axes[0], panels):
        for key in keys:
            at = {e: (task, _series(r, pal, key, task, e, m)) for (task, e), m in _line_members(r, key, levels)}  # eta -> where it is measured
            main_task, main = next(((t, s) for t, s in at.values() if t == "noise"), next(iter(at.values())))
            ends = {e: _final(r, task, s, e) for e, (task, s) in at.items()}
            mean = np.array([ends[e][0] if e in ends else np.nan for e in x_levels])  # NaN: the line breaks instead of bridging a gap
            main_counts = _summary_counts(r, main_task, main)
            beyond = sorted({_summary_counts(r, t, s) for t, s in at.values()} - {main_counts})
            label = f"{main.name} ({main_counts}" + (f"; η > 10%: {', '.join(beyond)}" if beyond else "") + ")"
            ax.plot(x_pct, mean, marker="o", markersize=4, label=label, gid=main.agent, **main.style.kw())
            measured = [e for e in x_levels if e in ends]
            m, lo, hi = (np.array([ends[e][k] for e in measured]) for k in range(3))
            ax.errorbar([100 * float(e) for e in measured], m, yerr=[m - lo, hi - m], fmt="none", capsize=3, color=main.style.colour)
            for e in measured:
                task, s = at[e]
                summary = r.summary(task, s.labels[0])
                rows.append((s.key, CURVE_NAMES.get(s.agent, s.agent) if s.seeds == 1 else key, e, summary["steps"], summary.get("episodes"), summary["runs"], *ends[e]))
        ax.set_xticks(x_pct)
        ax.set_xlabel("noise η (%)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        legend_below(ax)
    axes[0][0].set_ylabel("coverage at episode end (m²)")
    axes[0][0].set_ylim(0, 1.08 * max(row[-1] for row in rows))  # from 0: the drop with η at its true size
    fig.suptitle("Coverage under odometry noise (mean; bars: min–max over runs, or of the per-seed means)", fontsize=10)
    return save_figure_files(fig, out, "coverage_vs_noise", ("agent", "curve", "eta", "steps", "episodes", "runs", "mean_m2", "min_m2", "max_m2"), rows)


def _figures(with_agents: tuple[str, ...], snapshots: "SnapshotEpisode | str") -> dict[str, Callable]:
    return {
        "coverage_vs_time": lambda r, h, ru, o: coverage_vs_time(r, o, with_agents),
        "coverage_vs_noise": lambda r, h, ru, o: coverage_vs_noise(r, o, with_agents),
        "affordance_mismatch": lambda r, h, ru, o: affordance(r, o),
        "ablations": lambda r, h, ru, o: ablations(r, o),
        "house_layouts": lambda r, h, ru, o: house_layouts(h, o),
        "map_snapshots": lambda r, h, ru, o: map_snapshots(snapshots, o),
        "training_curve": lambda r, h, ru, o: training_curves(ru, o, r),
        "claims": lambda r, h, ru, o: write_claims(r, o),
    }



def make_all(results: Path, houses: Path, runs: Path | list[Path], out: Path, with_agents: tuple[str, ...] = (),
             snapshots: "SnapshotEpisode | str" = "no snapshot episode given") -> dict[str, list[Path] | str]:  # fmt: skip
    """check_inputs, then draw_all."""
    check_inputs(results, with_agents)
    return draw_all(results, houses, runs, out, with_agents, snapshots)


def draw_all(results: Path, houses: Path, runs: Path | list[Path], out: Path, with_agents: tuple[str, ...] = (),
             snapshots: "SnapshotEpisode | str" = "no snapshot episode given") -> dict[str, list[Path] | str]:  # fmt: skip
    """Draw every figure it can from inputs check_inputs has passed; a string value names what is missing.
    `with_agents`: results labels drawn beside the paper's agents in the coverage and noise figures;
    `snapshots`: the episode of the map snapshots (explorenav.tasks.snapshots.snapshot_episode)."""
    return {name: fn(results, houses, runs, out) for name, fn in _figures(tuple(with_agents), snapshots).items()}
