"""The paper's figures, regenerated from whatever results exist.

Each figure is written as PNG and PDF with a CSV of exactly the numbers
plotted beside it. A figure whose inputs are missing is skipped and named,
never drawn from placeholders. Every agent has one style in every figure
(explorenav.figures.style); a curve with training seeds is their mean, with
the min–max of the per-seed means as its band.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from explorenav.agents import agent_label  # noqa: E402
from explorenav.constants import COARSE_EXTENT_M, FINE_EXTENT_M  # noqa: E402
from explorenav.errors import ExploreNavError  # noqa: E402
from explorenav.analysis.claims import write_claims  # noqa: E402
from explorenav.analysis.curves import AGENT_ORDER, CURVES, PARADIGMS  # noqa: E402
from explorenav.figures.output import save_figure_files  # noqa: E402
from explorenav.figures.inputs import NOISE_BEYOND, finished_stage_logs  # noqa: E402
from explorenav.houses.topdown import (LAYOUT_COLOURS, MAP_COLOURS, colour_handles, draw_house, draw_path, layout_rgb, map_image,  # noqa: E402
                                     path_handles, scale_bar)  # fmt: skip
from explorenav.figures.style import EXTRA_CURVES, DrawnResults, Palette, Style, agent_of, curve_of, palette, revision_of, seed_of  # noqa: E402
from explorenav.mapping.egocentric import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB  # noqa: E402

if TYPE_CHECKING:
    from explorenav.tasks.snapshots import SnapshotEpisode

# legend and CSV name of a curve, where not the agent label
CURVE_NAMES = {"frontier_pg": "frontier_tuned + pose graph"}


BASELINE_NAMES = {
    "random": "Random",
    "straight": "Straight",
    "frontier": "Frontier (paper)",
    "frontier_tuned": "Frontier (tuned, ExploreNav)",
    "frontier_pg": "Frontier (tuned) + pose graph",
    "oracle": "Oracle (true layout)",
}


def legend_name(label: str) -> str:
    """The paper's name of a results label (IL+RL Map+RGB, Frontier (paper), ...; a training seed's, its
    curve's), else the label itself."""
    if label in BASELINE_NAMES:
        return BASELINE_NAMES[label]
    seeded = seed_of(label)
    if seeded is not None:
        return seeded[0]
    return next((name for name, labels in CURVES.items() if label in labels), label)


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


def _series(results: DrawnResults, pal: Palette, key: str, task: str, eta: str = "0.00") -> Series | None:
    """The series of `key` (a curve name of CURVES, or a results label) in `task` at `eta`; None without results."""
    m = results.members(key, task, eta)
    if m is None:
        return None
    first = m.labels[0]
    agent = agent_of(first, results.root / task / first / "summary.json")
    name = legend_name(agent)
    alone = key not in CURVES and curve_of(agent) in CURVES  # drawn beside what stands for its curve
    if first != agent:
        name += f" ({first})"
    elif alone:
        seed = seed_of(agent)
        name += f" (revision {revision_of(agent)}" + (f", seed {seed[1]})" if seed else ")")
    return Series(m.labels, agent, name, pal.style(agent, stands_in=not alone))


def _labels(results: DrawnResults, task: str) -> list[str]:
    return sorted(p.parent.name for p in (results.root / task).glob("*/summary.json"))


def _agents(results: DrawnResults, levels: list[tuple[str, str]], first: tuple[str, ...] = ()) -> tuple[list[str], list[str]]:
    """Keys (curve names or results labels) with results at some (task, eta) of `levels`: those of `first`,
    in its order, and every other: the baselines, the other curves, then each label that no key's members
    hold (outside agents, older revisions, a seed before all seeds have results), sorted."""
    held = lambda key: [m for task, eta in levels if (m := results.members(key, task, eta)) is not None]  # noqa: E731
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
    ax.set_ylim(bottom=0)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)


def _legend_below(ax, ncol: int = 1) -> None:
    """The legend under the axes, so that the curves stay visible however many there are."""
    if not ax.get_legend_handles_labels()[0]:
        return
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.16), frameon=False, ncol=ncol, handlelength=3)


def check_with(results: Path, labels: list[str] | tuple[str, ...]) -> None:
    """`figures --with LABEL`: each label must have results for the coverage or noise figure."""
    for label in labels:
        if not any((Path(results) / task / label / "summary.json").is_file() for task in ("coverage", "noise", NOISE_BEYOND)):
            raise ExploreNavError(f"--with {label}: no results/coverage/{label} or results/noise/{label} under {results} "
                                  f"(run `explorenav eval --task coverage --agent ... --label {label}`)")  # fmt: skip


BANDS = "band: min–max over runs; with training seeds, mean over seeds and min–max of the per-seed means"
# The curves of the paper's coverage figure (§4.2, left); every other evaluated agent is drawn beside it.
PAPER_COVERAGE_CURVES = ("Random", "Straight", "IL+RL Curiosity", "IL+RL RGB", "IL+RL Map+RGB", "Frontier")


def coverage_vs_time(results: Path, out: Path, with_agents: tuple[str, ...] = ()) -> list[Path] | str:
    """Left, the paper's curves and the agents of `with_agents` (results labels); right, every other agent."""
    r, pal = DrawnResults(results), palette(results)
    first, others = _agents(r, [("coverage", "0.00")], (*PAPER_COVERAGE_CURVES, *with_agents))
    if not first and not others:
        return f"no results in {Path(results) / 'coverage'} (run `explorenav eval --task coverage --agent NAME`)"
    panels = [(p, keys) for p, keys in (("The paper's curves" + (" and yours" if with_agents else ""), first), ("Other agents", others)) if keys]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.4), sharey=True, squeeze=False)
    rows = []
    for ax, (title, keys) in zip(axes[0], panels):
        for key in keys:
            s = _series(r, pal, key, "coverage")
            drawn = _plot_curve(ax, _time_curve(r, "coverage", s), f"{s.name} ({_summary_counts(r, 'coverage', s)})", s)
            rows += [(s.key, *row) for row in drawn]
        _coverage_axes(ax, title)
        _legend_below(ax)
    fig.suptitle(f"Coverage on test houses (mean; {BANDS})", fontsize=10)
    return save_figure_files(fig, out, "coverage_vs_time", ("agent", "step", "mean_m2", "min_m2", "max_m2"), rows)


# The paper's ablation figure (§4.3): left, the RGB input (Map+RGB against Map) and centre, the map input
# (Map+RGB against RGB), each under the three training paradigms; right, the reward. Each agent in its own
# style (explorenav.figures.style: a paradigm's hue, an input's line style).
def _input_panel(ablated: str) -> tuple[str, tuple[str, ...]]:
    """The panel of Map+RGB against `ablated` under each training paradigm."""
    return f"{'RGB' if ablated == 'Map' else 'Map'} input: Map+RGB vs {ablated}", tuple(f"{p} {x}" for p in PARADIGMS for x in ("Map+RGB", ablated))


ABLATION_PANELS = (_input_panel("Map"), _input_panel("RGB"), ("Reward (IL+RL Map+RGB)", ("IL+RL Map+RGB", "IL+RL extrinsic 1/m²", "IL+RL extrinsic 4/m²")))


def ablations(results: Path, out: Path) -> list[Path] | str:
    """The ablation figure as the paper lays it out (ABLATION_PANELS). A curve whose agent has no coverage
    results is named in its panel as not measured."""
    r, pal = DrawnResults(results), palette(results)
    wanted = sorted({c for _, curves in ABLATION_PANELS for c in curves})
    if not any(r.members(c, "coverage") for c in wanted):
        return f"no coverage results in {Path(results) / 'coverage'} for any ablation agent ({', '.join(wanted)})"
    fig, axes = plt.subplots(1, len(ABLATION_PANELS), figsize=(13, 4.4), sharey=True)
    rows = []
    for ax, (title, curves) in zip(axes, ABLATION_PANELS):
        missing = []
        for name in curves:
            s = _series(r, pal, name, "coverage")
            if s is None:
                missing.append(name)
                rows.append((title, name, "not measured", "", "", ""))
                continue
            drawn = _plot_curve(ax, _time_curve(r, "coverage", s), f"{name} ({_summary_counts(r, 'coverage', s)})", s)
            rows += [(title, name, *row) for row in drawn]
        if missing:
            ax.text(0.02, 0.97, "not measured yet:\n" + "\n".join(missing), transform=ax.transAxes, va="top", fontsize=7, color="0.35")
        _coverage_axes(ax, title)
        _legend_below(ax)
    fig.suptitle(f"Ablations: coverage on test houses (mean; {BANDS})", fontsize=10)
    return save_figure_files(fig, out, "ablations", ("panel", "curve", "step", "mean_m2", "min_m2", "max_m2"), rows)


# The paper's doors figure: Frontier and the learned agent with doors open and drawn but passable.
AFFORDANCE_CURVES = ("Frontier", "IL+RL Map+RGB", "IL+RL Map+RGB, trained with doors")
DOOR_TASKS = {"open": "coverage", "passable": "affordance"}


def affordance(results: Path, out: Path) -> list[Path] | str:
    """Left and centre: AFFORDANCE_CURVES against time, doors open and passable; right: every agent with
    passable-door results, its coverage at episode end with doors open and passable, and the share lost."""
    r, pal = DrawnResults(results), palette(results)
    first, others = _agents(r, [("affordance", "0.00")], AFFORDANCE_CURVES)
    if not first and not others:
        return f"no results in {Path(results) / 'affordance'} (run `explorenav eval --task affordance --agent NAME`)"
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2), gridspec_kw={"width_ratios": (1, 1, 1.2)}, layout="constrained")
    rows = []
    for ax, (doors, task) in zip(axes, DOOR_TASKS.items()):
        missing = []
        for key in AFFORDANCE_CURVES:
            s = _series(r, pal, key, task)
            if s is None:
                missing.append(key)
                continue
            drawn = _plot_curve(ax, _time_curve(r, task, s), f"{s.name} ({_summary_counts(r, task, s)})", s)
            rows += [("curves", s.key, doors, *row) for row in drawn]
        if missing:
            ax.text(0.02, 0.97, "not measured yet:\n" + "\n".join(missing), transform=ax.transAxes, va="top", fontsize=7, color="0.35")
        _coverage_axes(ax, "Doors open" if doors == "open" else "Doors drawn but passable")
        _legend_below(ax)
    axes[1].sharey(axes[0])
    axes[1].set_ylim(bottom=0)
    rows += _coverage_lost(axes[2], r, pal, first + others)
    fig.suptitle(f"Doors: open against drawn but passable (mean; {BANDS})", fontsize=10)
    return save_figure_files(fig, out, "affordance_mismatch", ("panel", "agent", "doors", "step", "mean_m2", "min_m2", "max_m2"), rows)


def _coverage_lost(ax, r: DrawnResults, pal: Palette, keys: list[str]) -> list[tuple]:
    """Each agent a row: coverage at episode end with doors open (filled) and passable (hollow), and the share lost."""
    rows, ticks = [], []
    for y, key in enumerate(keys):
        found = {doors: s for doors, task in DOOR_TASKS.items() if (s := _series(r, pal, key, task))}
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
            at = {e: (task, s) for task, e in levels if (s := _series(r, pal, key, task, e)) is not None}  # eta -> where it is measured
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
        _legend_below(ax)
    axes[0][0].set_ylabel("coverage at episode end (m²)")
    axes[0][0].set_ylim(0, 1.08 * max(row[-1] for row in rows))  # from 0: the drop with η at its true size
    fig.suptitle("Coverage under odometry noise (mean; bars: min–max over runs, or of the per-seed means)", fontsize=10)
    return save_figure_files(fig, out, "coverage_vs_noise", ("agent", "curve", "eta", "steps", "episodes", "runs", "mean_m2", "min_m2", "max_m2"), rows)


HOUSE_ROW_MAX_HEIGHT_IN = 2.4  # the tallest house's height, less where the row would pass the width below
HOUSE_ROW_MAX_WIDTH_IN = 13.0
HOUSE_GAP_IN, HOUSE_TITLE_IN, HOUSE_BAR_IN = 0.3, 0.5, 0.55


def _layout_row(images: list[np.ndarray], specs: list) -> tuple:
    """A figure with one axes per house image, all at the same metres per inch: (fig, axes)."""
    sizes_m = [(img.shape[1] * spec.res_m, img.shape[0] * spec.res_m) for img, spec in zip(images, specs)]
    m_per_in = max(sum(w for w, _ in sizes_m) / HOUSE_ROW_MAX_WIDTH_IN, max(h for _, h in sizes_m) / HOUSE_ROW_MAX_HEIGHT_IN)
    fig_w_in = sum(w for w, _ in sizes_m) / m_per_in + HOUSE_GAP_IN * (len(images) + 1)
    fig_h_in = max(h for _, h in sizes_m) / m_per_in + HOUSE_TITLE_IN + HOUSE_BAR_IN
    fig = plt.figure(figsize=(fig_w_in, fig_h_in))
    axes, x_in = [], HOUSE_GAP_IN
    for w_m, h_m in sizes_m:
        axes.append(fig.add_axes((x_in / fig_w_in, HOUSE_BAR_IN / fig_h_in, w_m / m_per_in / fig_w_in, h_m / m_per_in / fig_h_in)))
        x_in += w_m / m_per_in + HOUSE_GAP_IN
    return fig, axes


def house_layouts(houses: Path, out: Path) -> list[Path] | str:
    from explorenav.houses.raster import house_raster
    from explorenav.houses.schema import load_house

    train, test = sorted((houses / "train").glob("*.json")), sorted((houses / "test").glob("*.json"))
    if len(train) < 3 or len(test) < 3:
        return f"need at least 3 train and 3 test houses in {houses} (run `explorenav houses generate`)"
    picks = [(load_house(p), "train") for p in train[:3]] + [(load_house(p), "test") for p in test[:3]]
    specs = [house_raster(house).spec for house, _ in picks]
    images = [layout_rgb(house, spec) for (house, _), spec in zip(picks, specs)]
    fig, axes = _layout_row(images, specs)
    rows = []
    for ax, img, spec, (house, split) in zip(axes, images, specs, picks):
        ax.imshow(img, extent=(0, img.shape[1] * spec.res_m, 0, img.shape[0] * spec.res_m), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{house.id}\n{house.meta.traversable_area_m2:.0f} m²", fontsize=8)
        rows.append((house.id, split, house.meta.traversable_area_m2, img.shape[1] * spec.res_m, img.shape[0] * spec.res_m))
    scale_bar(axes[0], images[0].shape[1] * specs[0].res_m)
    fig.suptitle("Training and test houses, all drawn to the same scale", fontsize=9, y=1.0)
    fig.legend(handles=colour_handles(LAYOUT_COLOURS), loc="lower right", ncol=3, fontsize=7, frameon=False, bbox_to_anchor=(1.0, 0.0))
    paths = save_figure_files(fig, out, "house_layouts", ("house_id", "split", "traversable_area_m2", "width_m", "height_m"), rows)

    areas = {split: [load_house(p).meta.traversable_area_m2 for p in files] for split, files in (("train", train), ("test", test))}
    fig, ax = plt.subplots(figsize=(5, 3.4))
    bins = np.arange(0, 700, 50)
    # side by side: overlapping translucent bars mix into a third colour no legend names
    ax.hist(list(areas.values()), bins=bins, label=[f"{split} (mean {np.mean(a):.1f} m²)" for split, a in areas.items()])
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))  # counts of houses
    ax.set_xlabel("traversable area (m²)")
    ax.set_ylabel("houses")
    ax.legend(fontsize=8)
    ax.set_title("Area of training and test houses")
    rows = [(split, i, a) for split, vals in areas.items() for i, a in enumerate(vals)]
    return paths + save_figure_files(fig, out, "house_area_histogram", ("split", "index", "traversable_area_m2"), rows)


POLICY_INPUTS = {"rgb": "RGB view", "coarse_map": f"coarse map ({COARSE_EXTENT_M:g} m)", "fine_map": f"fine map ({FINE_EXTENT_M:g} m)"}
HEADING_ARROW_FRACTION = 0.08  # arrow length, of the house's width


def _draw_snapshots(house, grid, poses: list[dict], maps: dict[int, np.ndarray], title: str) -> tuple:
    """The true map at each snapshot step, cropped to the house, with the path so far and the agent's pose.

    `poses`: the episode's trajectory rows (explorenav.tasks.rollout.TRAJECTORY_FIELDS), step 0 first.
    """
    xmin, _, xmax, _ = house.meta.bounds
    arrow_m = HEADING_ARROW_FRACTION * (xmax - xmin)
    fig, axes = plt.subplots(1, len(maps), figsize=(3 * len(maps), 3.8), squeeze=False, layout="constrained")
    for ax, t in zip(axes[0], sorted(maps)):
        draw_house(ax, house, map_image(house, maps[t], grid), grid)
        xy = np.array([(p["x_m"], p["y_m"]) for p in poses[: t + 1]])
        draw_path(ax, xy, arrow_m, end_yaw=poses[t]["yaw_rad"])
        ax.set_title(f"t = {t}: {poses[t]['true_coverage_m2']:.0f} m²", fontsize=9)
    scale_bar(axes[0][0], xmax - xmin)
    fig.suptitle(title, fontsize=10)
    fig.legend(handles=colour_handles(MAP_COLOURS) + path_handles(), loc="outside lower center", ncol=7, fontsize=7, frameon=False)
    rows = [(p["step"], p["x_m"], p["y_m"], p["yaw_rad"], p["true_coverage_m2"], int(p["step"] in maps)) for p in poses]
    return fig, rows


def _draw_policy_inputs(inputs: dict[int, dict[str, np.ndarray]], agent_name: str) -> tuple:
    """RGB and both map crops at each input step, the agent at the crops' centre, facing up."""
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(len(inputs), len(POLICY_INPUTS), figsize=(7, 0.6 + 2.4 * len(inputs)), squeeze=False, layout="constrained")
    for r, t in enumerate(sorted(inputs)):
        for ax, (key, name) in zip(axes[r], POLICY_INPUTS.items()):
            img = inputs[t][key]
            ax.imshow(img, interpolation="nearest")
            if key != "rgb":
                centre_px = (img.shape[1] - 1) / 2
                ax.plot(centre_px, centre_px, "^", color="black", markersize=5)
            ax.set_title(f"{name}, t = {t}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"Policy inputs of {agent_name}", fontsize=10)
    # the crops keep the policy's own colours: unknown white wherever it lies
    handles = colour_handles({"unknown": UNKNOWN_RGB, "free": FREE_RGB, "occupied": OCCUPIED_RGB})
    handles.append(Line2D([], [], linestyle="none", marker="^", color="black", label="agent (facing up)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    rows = [(t, key, int((inputs[t][key] != 255).any(axis=2).sum())) for t in sorted(inputs) for key in POLICY_INPUTS if key != "rgb"]
    return fig, rows


def map_snapshots(episode: "SnapshotEpisode | str", out: Path) -> list[Path] | str:
    """The episode's true map at four times, and the policy inputs at t and t+10
    (explorenav.tasks.snapshots.snapshot_episode plays it; a string says why there is none)."""
    if isinstance(episode, str):
        return episode
    label = agent_label(episode.spec)
    name, house, steps = legend_name(label), episode.house, episode.steps
    title = f"{name} on {house.id}, {steps} steps" + (f" (no learned agent: {episode.missing} not found)" if episode.missing else "")
    fig, rows = _draw_snapshots(house, episode.grid, episode.poses, episode.maps, title)
    header = ("agent", "house_id", "step", "x_m", "y_m", "yaw_rad", "true_coverage_m2", "panel")
    paths = save_figure_files(fig, out, "map_snapshots", header, [(label, house.id, *r) for r in rows])
    fig, rows = _draw_policy_inputs(episode.inputs, name)
    return paths + save_figure_files(fig, out, "policy_inputs", ("agent", "step", "input", "known_pixels"), [(label, *r) for r in rows])


TRAINING_CURVE_WINDOW_EPISODES = 100  # smoothing window of the training curve
# The panels of the training curve, by paradigm as the ablation figure splits them.
OTHER_REWARDS = ("IL+RL Curiosity", "IL+RL extrinsic 1/m²", "IL+RL extrinsic 4/m²")
TRAINING_PANELS = ("IL+RL (coverage reward)", "RL only (coverage reward)", "IL+RL, other rewards", "other runs")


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


def _training_panel(run_dir: Path, curve: str | None) -> str:
    """The TRAINING_PANELS entry of a run: by its curve, else by its recipe (reward kind, a BC start)."""
    if curve is not None:
        if curve in OTHER_REWARDS:
            return TRAINING_PANELS[2]
        return TRAINING_PANELS[1] if curve.startswith("RL ") else TRAINING_PANELS[0]
    try:
        import yaml

        stages = yaml.safe_load((run_dir / "recipe.resolved.yaml").read_text())["stages"]
        ppo = next(s for s in stages if s["kind"] == "ppo")
    except (OSError, ValueError, KeyError, TypeError, StopIteration, AttributeError):
        return TRAINING_PANELS[3]
    if (ppo.get("reward") or {}).get("kind", "coverage") != "coverage":
        return TRAINING_PANELS[2]
    imitated = any(s["kind"] == "bc" for s in stages) or ppo.get("init") not in (None, "previous")
    return TRAINING_PANELS[0] if imitated else TRAINING_PANELS[1]


def training_curves(runs: Path | list[Path], out: Path, results: Path | None = None) -> list[Path] | str:
    """Mean episode true coverage against env steps, one line per finished PPO stage under `runs` (one root
    or several; a run still training is left out until its stage is done), in panels by paradigm.

    Each PPO iteration logs the mean of its few episodes (4 in the cpu recipes), so each line is the
    running mean over the last TRAINING_CURVE_WINDOW_EPISODES episodes (running_mean), over the faint
    per-iteration means; a curve's training seeds are drawn as the mean of their lines, the band their min–max.
    Colours are the agents' (explorenav.figures.style), from the palette of `results` when given.
    """
    roots = [Path(runs)] if isinstance(runs, (str, Path)) else [Path(r) for r in runs]
    files = sorted({(f, f.parent.parent.relative_to(root), f.parent.parent) for root in roots for f in finished_stage_logs(root, "ppo")})
    if not files:
        return f"no finished PPO stage under {', '.join(map(str, roots))} (run `explorenav train --recipe ...`)"
    lines: dict[str, list] = {}  # a curve's seeds, or one run: [(run, label, steps, raw, smooth)]
    for f, run, run_dir in files:
        with open(f) as fh:
            data = [(int(r["iteration"]), int(r["steps"]), int(r["episodes"]), float(r["true_coverage_m2"])) for r in csv.DictReader(fh)]
        if not data:
            continue
        iterations, steps, episodes, cov = (np.array(col) for col in zip(*data))
        smooth = running_mean(cov, _episodes_per_iteration(iterations, episodes), TRAINING_CURVE_WINDOW_EPISODES)
        label = f"{run.name}-ppo-last"
        seeded = seed_of(label)
        lines.setdefault(f"{seeded[0]} seeds" if seeded else str(run), []).append((run, run_dir, label, steps, cov, smooth))
    if not lines:
        return f"PPO metrics under {', '.join(map(str, roots))} are empty"
    labels = {line[2] for group in lines.values() for line in group}
    known = list(palette(results).outside) if results is not None else []
    pal = Palette([*known, *sorted(labels - set(known))])  # the results' agents first: their colours stay theirs
    panels: dict[str, list] = {}
    for group in lines.values():
        panels.setdefault(_training_panel(group[0][1], curve_of(group[0][2])), []).append(group)
    panels = {p: panels[p] for p in TRAINING_PANELS if p in panels}
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4.2), sharey=True, squeeze=False)
    rows = []
    for ax, (title, groups) in zip(axes[0], panels.items()):
        for group in groups:
            run, _, label, steps, cov, smooth = group[0]
            style, name = pal.style(label), legend_name(label)
            if len(steps) > 1 and steps[0] > steps[1] - steps[0]:  # the log starts mid-training: a run continuing another
                name += f" (continued from {(steps[0] - (steps[1] - steps[0])) / 1e6:g}M steps)"
            same_steps = all(np.array_equal(g[3], steps) for g in group)
            if len(group) > 1 and same_steps:
                seeds = np.array([g[5] for g in group])
                ax.fill_between(steps, seeds.min(axis=0), seeds.max(axis=0), color=style.colour, alpha=0.18, linewidth=0)
                ax.plot(steps, seeds.mean(axis=0), label=f"{name} ({len(group)} seeds)", gid=label, **style.kw())
            for g_run, _, g_label, g_steps, g_cov, g_smooth in group:
                if len(group) == 1 or not same_steps:
                    ax.plot(g_steps, g_cov, color=style.colour, alpha=0.1, linewidth=0.5)
                    seed = seed_of(g_label)
                    ax.plot(g_steps, g_smooth, label=name + (f" (seed {seed[1]})" if seed and len(group) > 1 else ""), gid=g_label, **style.kw())
                rows += [(str(g_run), int(st), round(float(cv), 3), round(float(sm), 3)) for st, cv, sm in zip(g_steps, g_cov, g_smooth)]
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("env steps (millions)")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1e6:g}"))
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        _legend_below(ax)
    axes[0][0].set_ylabel("mean episode coverage (m², 500 steps)")
    fig.suptitle(f"Training curves on the training houses: running mean of the last {TRAINING_CURVE_WINDOW_EPISODES} episodes "
                 "(faint: each iteration's mean; seeds: their mean and min–max)", fontsize=10)  # fmt: skip
    return save_figure_files(fig, out, "training_curve", ("run", "steps", "true_coverage_m2", "smoothed_m2"), rows)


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
    """Draw every figure it can; a string value names what is missing. `with_agents`: results labels drawn
    beside the paper's agents in the coverage and noise figures (check_with first); `snapshots`: the episode
    of the map snapshots (explorenav.tasks.snapshots.snapshot_episode)."""
    check_with(results, with_agents)
    return {name: fn(results, houses, runs, out) for name, fn in _figures(tuple(with_agents), snapshots).items()}
