"""The paper's figures, regenerated from whatever results exist.

Each figure is written as PNG and PDF with a CSV of exactly the numbers
plotted beside it. A figure whose inputs are missing is skipped and named,
never drawn from placeholders.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from explorenav.agents import agent_label  # noqa: E402
from explorenav.constants import COARSE_EXTENT_M, FINE_EXTENT_M, MAP_RES_M  # noqa: E402
from explorenav.figures.claims import CURVES, PARADIGMS, write_claims  # noqa: E402
from explorenav.figures.inputs import NOISE_BEYOND, finished_stage_logs  # noqa: E402
from explorenav.io import atomic_path, write_text_atomic  # noqa: E402
from explorenav.mapping.egocentric import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB, topdown_rgb  # noqa: E402
from explorenav.seeding import agent_seed  # noqa: E402

AGENT_ORDER = ("random", "straight", "frontier", "frontier_tuned", "frontier_pg", "oracle")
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
    """The paper's name of a results label (IL+RL Map+RGB, Frontier (paper), ...), else the label itself."""
    if label in BASELINE_NAMES:
        return BASELINE_NAMES[label]
    return next((name for name, labels in CURVES.items() if label in labels), label)


def _counts(episodes: int | None, runs: int) -> str:
    """'100 ep. × 3 runs', '1 run'."""
    r = f"{runs} run{'s' if runs != 1 else ''}"
    return f"{episodes} ep. × {r}" if episodes else r


def _save(fig, out: Path, name: str, header: tuple, rows: list) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        with atomic_path(out / f"{name}.{ext}") as tmp:
            # no timestamps: the same results give the same bytes
            meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
            fig.savefig(tmp, format=ext, dpi=150, bbox_inches="tight", metadata=meta)
        paths.append(out / f"{name}.{ext}")
    plt.close(fig)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    write_text_atomic(out / f"{name}.csv", buf.getvalue())
    return paths + [out / f"{name}.csv"]


def _summaries(results: Path, task: str) -> dict[str, dict]:
    """agent label -> summary.json of results/TASK/AGENT, in a stable order."""
    found = {p.parent.name: json.loads(p.read_text()) for p in sorted((results / task).glob("*/summary.json"))}
    rank = {a: i for i, a in enumerate(AGENT_ORDER)}
    return dict(sorted(found.items(), key=lambda kv: (rank.get(kv[0], len(rank)), kv[0])))


def _legend(agent: str, s: dict) -> str:
    """'IL+RL Map+RGB (100 ep. × 3 runs)'."""
    return f"{legend_name(agent)} ({_counts(s.get('episodes'), s['runs'])})"


def _plot_curve(ax, curve: dict, label: str, **style) -> tuple[str, list[tuple]]:
    """A mean line over its min–max band; its colour and the (step, mean, min, max) rows drawn."""
    t = np.arange(len(curve["mean"]))
    line = ax.plot(t, curve["mean"], label=label, **style)[0]
    ax.fill_between(t, curve["min"], curve["max"], alpha=0.2, color=line.get_color())
    return line.get_color(), [(int(k), curve["mean"][k], curve["min"][k], curve["max"][k]) for k in t]


def _coverage_axes(ax, title: str) -> None:
    ax.set_xlabel("time step")
    ax.set_ylabel("coverage (m²)")
    ax.set_ylim(bottom=0)
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def _legend_below(ax, ncol: int = 1) -> None:
    """The legend under the axes, so that the curves stay visible however many there are."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.16), frameon=False, ncol=ncol)


# The curves of the paper's coverage figure (§4.2, left); every other evaluated agent is drawn beside it.
PAPER_COVERAGE_CURVES = ("Random", "Straight", "IL+RL Curiosity", "IL+RL RGB", "IL+RL Map+RGB", "Frontier")
# 20 distinct colours, the saturated half of tab20 first, so that up to 20 curves never share one
DISTINCT_COLOURS = plt.get_cmap("tab20").colors[0::2] + plt.get_cmap("tab20").colors[1::2]


def coverage_vs_time(results: Path, out: Path) -> list[Path] | str:
    summaries = _summaries(results, "coverage")
    if not summaries:
        return f"no results in {results / 'coverage'} (run `explorenav eval --task coverage --agent NAME`)"
    paper = {label for name in PAPER_COVERAGE_CURVES for label in CURVES[name]}
    panels = [("The paper's curves", [a for a in summaries if a in paper]), ("Other agents", [a for a in summaries if a not in paper])]
    panels = [(title, agents) for title, agents in panels if agents]
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.4), sharey=True, squeeze=False)
    colour = {agent: DISTINCT_COLOURS[i % len(DISTINCT_COLOURS)] for i, agent in enumerate(summaries)}
    rows = []
    for ax, (title, agents) in zip(axes[0], panels):
        for agent in agents:
            s = summaries[agent]
            rows += [(agent, *r) for r in _plot_curve(ax, s["by_eta"]["0.00"]["curve"], _legend(agent, s), color=colour[agent])[1]]
        _coverage_axes(ax, title)
        _legend_below(ax)
    fig.suptitle("Coverage on test houses (mean, min–max over runs)")
    order = {agent: i for i, agent in enumerate(summaries)}
    rows.sort(key=lambda r: order[r[0]])  # the CSV in the summaries' order, whatever the panel
    return _save(fig, out, "coverage_vs_time", ("agent", "step", "mean_m2", "min_m2", "max_m2"), rows)


# The paper's ablation figure (§4.3): left, the RGB input (Map+RGB against Map) and centre, the map input
# (Map+RGB against RGB), each under the three training paradigms; right, the reward. A curve: (CURVES name,
# colour, line style); a paradigm keeps its colour, the ablated input is dashed.
PARADIGM_COLOURS = {"RL": "tab:green", "IL": "tab:orange", "IL+RL": "tab:blue"}


def _input_panel(ablated: str) -> tuple[str, tuple]:
    """The panel of Map+RGB (solid) against `ablated` (dashed) under each training paradigm."""
    return f"{'RGB' if ablated == 'Map' else 'Map'} input: Map+RGB vs {ablated}", tuple(
        (f"{p} {x}", PARADIGM_COLOURS[p], "-" if x == "Map+RGB" else "--") for p in PARADIGMS for x in ("Map+RGB", ablated))


ABLATION_PANELS = (
    _input_panel("Map"),
    _input_panel("RGB"),
    ("Reward (IL+RL Map+RGB)", (("IL+RL Map+RGB", "tab:blue", "-"), ("IL+RL extrinsic 1/m²", "tab:purple", "--"), ("IL+RL extrinsic 4/m²", "tab:red", ":"))),
)  # fmt: skip


def ablations(results: Path, out: Path) -> list[Path] | str:
    """The ablation figure as the paper lays it out (ABLATION_PANELS); mean and min–max over runs.
    A curve whose agent has no coverage results is named in its panel as not measured."""
    summaries = _summaries(results, "coverage")
    found = {name: next((summaries[l] for l in labels if l in summaries), None) for name, labels in CURVES.items()}
    wanted = sorted({c for _, curves in ABLATION_PANELS for c, _, _ in curves})
    if not any(found.get(c) for c in wanted):
        return f"no coverage results in {results / 'coverage'} for any ablation agent ({', '.join(wanted)})"
    fig, axes = plt.subplots(1, len(ABLATION_PANELS), figsize=(13, 4.4), sharey=True)
    rows = []
    for ax, (title, curves) in zip(axes, ABLATION_PANELS):
        missing = []
        for name, colour, style in curves:
            s = found.get(name)
            if s is None:
                missing.append(name)
                rows.append((title, name, "not measured", "", "", ""))
                continue
            label = f"{name} ({_counts(s.get('episodes'), s['runs'])})"
            rows += [(title, name, *r) for r in _plot_curve(ax, s["by_eta"]["0.00"]["curve"], label, color=colour, linestyle=style)[1]]
        if missing:
            ax.text(0.02, 0.97, "not measured yet:\n" + "\n".join(missing), transform=ax.transAxes, va="top", fontsize=7, color="0.35")
        _coverage_axes(ax, title)
        _legend_below(ax)
    return _save(fig, out, "ablations", ("panel", "curve", "step", "mean_m2", "min_m2", "max_m2"), rows)


def affordance(results: Path, out: Path) -> list[Path] | str:
    """Each agent's coverage with doors open (solid, the coverage task) and drawn but passable (dashed)."""
    passable = _summaries(results, "affordance")
    if not passable:
        return f"no results in {results / 'affordance'} (run `explorenav eval --task affordance --agent NAME`)"
    opened = _summaries(results, "coverage")
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    rows = []
    for i, (agent, s) in enumerate(passable.items()):
        colour, note = DISTINCT_COLOURS[i % len(DISTINCT_COLOURS)], "; open not measured"
        if agent in opened:
            o = opened[agent]
            label = f"{legend_name(agent)}, doors open ({_counts(o.get('episodes'), o['runs'])})"
            _, drawn = _plot_curve(ax, o["by_eta"]["0.00"]["curve"], label, color=colour)
            rows += [(agent, "open", *r) for r in drawn]
            note = ""
        else:
            rows.append((agent, "open", "not measured", "", "", ""))
        label = f"{legend_name(agent)}, doors passable ({_counts(s.get('episodes'), s['runs'])}{note})"
        _, drawn = _plot_curve(ax, s["by_eta"]["0.00"]["curve"], label, color=colour, linestyle="--")  # the open curve's colour
        rows += [(agent, "passable", *r) for r in drawn]
    _coverage_axes(ax, "Doors open (solid) vs drawn but passable (dashed)")
    _legend_below(ax, ncol=2)
    return _save(fig, out, "affordance_mismatch", ("agent", "doors", "step", "mean_m2", "min_m2", "max_m2"), rows)


def coverage_vs_noise(results: Path, out: Path) -> list[Path] | str:
    summaries, beyond = _summaries(results, "noise"), _summaries(results, NOISE_BEYOND)
    if not summaries and not beyond:
        return f"no results in {results / 'noise'} (run `explorenav eval --task noise --agent NAME`)"
    # each agent's levels: (eta, the summary it comes from); the paper's range first, then beyond it
    levels_of = {agent: {e: s for s in (beyond.get(agent), summaries.get(agent)) if s for e in s["by_eta"]} for agent in {**summaries, **beyond}}
    levels = sorted({e for lv in levels_of.values() for e in lv}, key=float)
    x_pct = np.array([100 * float(e) for e in levels])
    fig, ax = plt.subplots(figsize=(5, 3.6))
    rows = []
    for agent, lv in levels_of.items():
        # NaN at a level this agent lacks: no marker there, and the line breaks instead of bridging it
        mean = np.array([lv[e]["by_eta"][e]["final"]["mean"] if e in lv else np.nan for e in levels])
        main = summaries.get(agent) or beyond[agent]
        base = agent_label(main.get("agent", agent))  # the agent's own name, whatever folder holds the run
        runs = sorted({s["runs"] for s in lv.values()}, reverse=True)
        label = _legend(base, main) if len(runs) == 1 else f"{legend_name(base)} ({_counts(main.get('episodes'), runs[0])}; η > 10%: {_counts(None, runs[1])})"
        line = ax.plot(x_pct, mean, marker="o", label=label)[0]
        measured = [e for e in levels if e in lv]
        m, lo, hi = (np.array([lv[e]["by_eta"][e]["final"][k] for e in measured]) for k in ("mean", "min", "max"))
        ax.errorbar([100 * float(e) for e in measured], m, yerr=[m - lo, hi - m], fmt="none", capsize=3, color=line.get_color())
        rows += [(agent, CURVE_NAMES.get(base, base), e, lv[e]["steps"], lv[e]["episodes"], lv[e]["runs"], *v) for e, *v in zip(measured, m, lo, hi)]
    ax.set_xticks(x_pct)
    ax.set_ylim(0, 1.08 * max(r[-1] for r in rows))  # from 0: the drop with η at its true size
    ax.set_xlabel("noise η (%)")
    ax.set_ylabel("coverage at episode end (m²)")
    ax.set_title("Coverage under odometry noise")
    _legend_below(ax)  # inside, it hid IL+RL RGB's flat line at 70 m²
    ax.grid(alpha=0.3)
    return _save(fig, out, "coverage_vs_noise", ("agent", "curve", "eta", "steps", "episodes", "runs", "mean_m2", "min_m2", "max_m2"), rows)


SCALE_BARS_M = (1.0, 2.0, 5.0, 10.0, 20.0)
HOUSE_ROW_MAX_HEIGHT_IN = 2.4  # the tallest house's height, less where the row would pass the width below
HOUSE_ROW_MAX_WIDTH_IN = 13.0
HOUSE_GAP_IN, HOUSE_TITLE_IN, HOUSE_BAR_IN = 0.3, 0.5, 0.4


def _scale_bar(ax, width_m: float) -> None:
    """A bar under an axes whose data units are metres: the longest of SCALE_BARS_M within a third of `width_m`."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    length_m = max([b for b in SCALE_BARS_M if b <= width_m / 3], default=SCALE_BARS_M[0])
    bar = AnchoredSizeBar(ax.transData, length_m, f"{length_m:g} m", loc="upper left", bbox_to_anchor=(0, 0), bbox_transform=ax.transAxes,
                          frameon=False, size_vertical=0, pad=0.1, borderpad=0.1, fontproperties={"size": 7})  # fmt: skip
    ax.add_artist(bar)


def _layout_row(images: list[np.ndarray], res_m: float) -> tuple:
    """A figure with one axes per image, all at the same metres per inch: (fig, axes, m_per_inch)."""
    sizes_m = [(img.shape[1] * res_m, img.shape[0] * res_m) for img in images]
    m_per_in = max(sum(w for w, _ in sizes_m) / HOUSE_ROW_MAX_WIDTH_IN, max(h for _, h in sizes_m) / HOUSE_ROW_MAX_HEIGHT_IN)
    fig_w_in = sum(w for w, _ in sizes_m) / m_per_in + HOUSE_GAP_IN * (len(images) + 1)
    fig_h_in = max(h for _, h in sizes_m) / m_per_in + HOUSE_TITLE_IN + HOUSE_BAR_IN
    fig = plt.figure(figsize=(fig_w_in, fig_h_in))
    axes, x_in = [], HOUSE_GAP_IN
    for img, (w_m, h_m) in zip(images, sizes_m):
        ax = fig.add_axes((x_in / fig_w_in, HOUSE_BAR_IN / fig_h_in, w_m / m_per_in / fig_w_in, h_m / m_per_in / fig_h_in))
        ax.imshow(img, cmap="gray", vmin=0, vmax=255, extent=(0, w_m, 0, h_m))
        ax.set_xticks([])
        ax.set_yticks([])
        axes.append(ax)
        x_in += w_m / m_per_in + HOUSE_GAP_IN
    return fig, axes, m_per_in


def house_layouts(houses: Path, out: Path) -> list[Path] | str:
    from explorenav.houses.draw import layout_image
    from explorenav.houses.schema import load_house

    train, test = sorted((houses / "train").glob("*.json")), sorted((houses / "test").glob("*.json"))
    if len(train) < 3 or len(test) < 3:
        return f"need at least 3 train and 3 test houses in {houses} (run `explorenav houses generate`)"
    picks = [(load_house(p), "train") for p in train[:3]] + [(load_house(p), "test") for p in test[:3]]
    images = [layout_image(house) for house, _ in picks]
    fig, axes, m_per_in = _layout_row(images, MAP_RES_M)
    rows = []
    for ax, img, (house, split) in zip(axes, images, picks):
        ax.set_title(f"{house.id}\n{house.meta.traversable_area_m2:.0f} m²", fontsize=8)
        rows.append((house.id, split, house.meta.traversable_area_m2, img.shape[1] * MAP_RES_M, img.shape[0] * MAP_RES_M))
    _scale_bar(axes[0], images[0].shape[1] * MAP_RES_M)
    fig.suptitle(f"Training and test houses, all at {m_per_in:.1f} m per inch", fontsize=9, y=1.0)
    paths = _save(fig, out, "house_layouts", ("house_id", "split", "traversable_area_m2", "width_m", "height_m"), rows)

    areas = {split: [load_house(p).meta.traversable_area_m2 for p in files] for split, files in (("train", train), ("test", test))}
    fig, ax = plt.subplots(figsize=(5, 3.4))
    bins = np.arange(0, 700, 50)
    for split, a in areas.items():
        ax.hist(a, bins=bins, alpha=0.6, label=f"{split} (mean {np.mean(a):.1f} m²)")
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))  # counts of houses
    ax.set_xlabel("traversable area (m²)")
    ax.set_ylabel("houses")
    ax.legend(fontsize=8)
    ax.set_title("Area of training and test houses")
    rows = [(split, i, a) for split, vals in areas.items() for i, a in enumerate(vals)]
    return paths + _save(fig, out, "house_area_histogram", ("split", "index", "traversable_area_m2"), rows)


# The map snapshots show the shipped learned agent (IL+RL Map+RGB), as the paper does; without it, frontier.
SNAPSHOT_CHECKPOINT = Path("checkpoints/cpu/il_rl_map_rgb/ppo/last.pt")
SNAPSHOT_FALLBACK = "frontier"
SNAPSHOT_STEPS = 1000
SNAPSHOT_HOUSE = Path("test/test_000.json")  # under the house root
POLICY_INPUTS = {"rgb": "RGB view", "coarse_map": f"coarse map ({COARSE_EXTENT_M:g} m)", "fine_map": f"fine map ({FINE_EXTENT_M:g} m)"}
PATH_COLOUR, AGENT_COLOUR = "red", "black"
HEADING_ARROW_FRACTION = 0.08  # arrow length, of the house's width
HOUSE_MARGIN_M = 0.3  # around the house bounds in the snapshots


class _Snapshots:
    """A run_episode recorder: the true map at `map_steps`, the policy inputs at `input_steps`."""

    def __init__(self, env, map_steps: set[int], input_steps: set[int]):
        self.env, self.map_steps, self.input_steps = env, map_steps, input_steps
        self.maps: dict[int, np.ndarray] = {}
        self.inputs: dict[int, dict[str, np.ndarray]] = {}

    def add(self, obs: dict, info: dict) -> None:
        t = info["step"]
        if t in self.map_steps:
            self.maps[t] = self.env.map_view("true")[0]
        if t in self.input_steps:
            self.inputs[t] = {k: obs[k].copy() for k in POLICY_INPUTS}


def _map_legend(agent_marker: str, agent_text: str, path: bool) -> list:
    """Legend handles: the map colours (docs/world.md), the agent marker and, if drawn, the path."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    colours = {"unknown": UNKNOWN_RGB, "free": FREE_RGB, "occupied": OCCUPIED_RGB}
    handles = [Patch(facecolor=np.array(rgb) / 255, edgecolor="0.5", label=name) for name, rgb in colours.items()]
    if path:
        handles.append(Line2D([], [], color=PATH_COLOUR, label="path"))
    return handles + [Line2D([], [], linestyle="none", marker=agent_marker, color=AGENT_COLOUR, label=agent_text)]


def _draw_snapshots(house, grid, poses: list[dict], maps: dict[int, np.ndarray], title: str) -> tuple:
    """The true map at each snapshot step, cropped to the house, with the path so far and the agent's pose.

    `poses`: the episode's trajectory rows (explorenav.tasks.rollout.TRAJECTORY_FIELDS), step 0 first.
    """
    extent = (grid.origin_x_m, grid.origin_x_m + grid.cols * grid.res_m, grid.origin_y_m, grid.origin_y_m + grid.rows * grid.res_m)
    xmin, ymin, xmax, ymax = house.meta.bounds
    arrow_m = HEADING_ARROW_FRACTION * (xmax - xmin)
    fig, axes = plt.subplots(1, len(maps), figsize=(3 * len(maps), 3.6), squeeze=False, layout="constrained")
    for ax, t in zip(axes[0], sorted(maps)):
        ax.imshow(topdown_rgb(maps[t]), extent=extent, interpolation="nearest")
        ax.plot([p["x_m"] for p in poses[: t + 1]], [p["y_m"] for p in poses[: t + 1]], color=PATH_COLOUR, linewidth=0.8)
        x, y, yaw = poses[t]["x_m"], poses[t]["y_m"], poses[t]["yaw_rad"]
        ax.plot(x, y, "o", color=AGENT_COLOUR, markersize=3)
        head = (x + arrow_m * np.cos(yaw), y + arrow_m * np.sin(yaw))
        ax.annotate("", xy=head, xytext=(x, y), arrowprops={"arrowstyle": "-|>", "color": AGENT_COLOUR, "lw": 1.5, "mutation_scale": 14})
        ax.set_xlim(xmin - HOUSE_MARGIN_M, xmax + HOUSE_MARGIN_M)
        ax.set_ylim(ymin - HOUSE_MARGIN_M, ymax + HOUSE_MARGIN_M)
        ax.set_title(f"t = {t}: {poses[t]['true_coverage_m2']:.0f} m²", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    _scale_bar(axes[0][0], xmax - xmin)
    fig.suptitle(title, fontsize=10)
    fig.legend(handles=_map_legend("o", "agent (arrow: heading)", path=True), loc="outside lower center", ncol=5, fontsize=8, frameon=False)
    rows = [(p["step"], p["x_m"], p["y_m"], p["yaw_rad"], p["true_coverage_m2"], int(p["step"] in maps)) for p in poses]
    return fig, rows


def _draw_policy_inputs(inputs: dict[int, dict[str, np.ndarray]], agent_name: str) -> tuple:
    """RGB and both map crops at each input step, the agent at the crops' centre, facing up."""
    fig, axes = plt.subplots(len(inputs), len(POLICY_INPUTS), figsize=(7, 0.6 + 2.4 * len(inputs)), squeeze=False, layout="constrained")
    for r, t in enumerate(sorted(inputs)):
        for ax, (key, name) in zip(axes[r], POLICY_INPUTS.items()):
            img = inputs[t][key]
            ax.imshow(img, interpolation="nearest")
            if key != "rgb":
                centre_px = (img.shape[1] - 1) / 2
                ax.plot(centre_px, centre_px, "^", color=AGENT_COLOUR, markersize=5)
            ax.set_title(f"{name}, t = {t}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"Policy inputs of {agent_name}", fontsize=10)
    fig.legend(handles=_map_legend("^", "agent (facing up)", path=False), loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    rows = [(t, key, int((inputs[t][key] != 255).any(axis=2).sum())) for t in sorted(inputs) for key in POLICY_INPUTS if key != "rgb"]
    return fig, rows


def map_snapshots(houses: Path, out: Path, agent: str | None = None, steps: int | None = None) -> list[Path] | str:
    """One episode on SNAPSHOT_HOUSE: the true map at four times, and the policy inputs at t and t+10.

    `agent`: a baseline name or checkpoint (default: SNAPSHOT_CHECKPOINT if it exists, else frontier);
    `steps` (at least 10; default SNAPSHOT_STEPS): the episode length.
    """
    from explorenav.tasks.agents import make_agent
    from explorenav.env.explore_env import ExploreNavEnv
    from explorenav.houses.schema import load_house
    from explorenav.tasks.rollout import TRAJECTORY_FIELDS, run_episode

    path = houses / SNAPSHOT_HOUSE
    if not path.is_file():
        return f"{path} missing (run `explorenav houses generate --split test`)"
    steps = SNAPSHOT_STEPS if steps is None else steps
    missing = agent is None and not SNAPSHOT_CHECKPOINT.is_file()
    spec = agent or (SNAPSHOT_FALLBACK if missing else str(SNAPSHOT_CHECKPOINT))
    label, name = agent_label(spec), legend_name(agent_label(spec))
    house = load_house(path)
    env = ExploreNavEnv(houses=(str(path),), max_steps=steps)
    recorder = _Snapshots(env, {steps // 10, steps // 4, steps // 2, steps}, {steps // 10, steps // 10 + 10})
    try:
        record = run_episode(env, make_agent(spec, seed=agent_seed(0), house=house), steps, seed=0, recorder=recorder)
        grid = env.map_view("true")[1]
    finally:
        env.close()
    title = f"{name} on {house.id}, {steps} steps" + (f" (no learned agent: {SNAPSHOT_CHECKPOINT} not found)" if missing else "")
    fig, rows = _draw_snapshots(house, grid, [dict(zip(TRAJECTORY_FIELDS, r)) for r in record.rows], recorder.maps, title)
    header = ("agent", "house_id", "step", "x_m", "y_m", "yaw_rad", "true_coverage_m2", "panel")
    paths = _save(fig, out, "map_snapshots", header, [(label, house.id, *r) for r in rows])
    fig, rows = _draw_policy_inputs(recorder.inputs, name)
    return paths + _save(fig, out, "policy_inputs", ("agent", "step", "input", "known_pixels"), [(label, *r) for r in rows])


TRAINING_CURVE_WINDOW_EPISODES = 100  # smoothing window of the training curve


def training_curves(runs: Path | list[Path], out: Path) -> list[Path] | str:
    """Mean episode true coverage against env steps, one line per finished PPO stage under `runs` (one root
    or several; a run still training is left out until its stage is done).

    Each PPO iteration logs the mean of its few episodes (4 in the cpu recipes), so the
    solid line is a trailing mean over the last TRAINING_CURVE_WINDOW_EPISODES episodes;
    the per-iteration means are drawn faint behind it.
    """
    roots = [Path(runs)] if isinstance(runs, (str, Path)) else [Path(r) for r in runs]
    files = sorted({(f, f.parent.parent.relative_to(root)) for root in roots for f in finished_stage_logs(root, "ppo")})
    if not files:
        return f"no finished PPO stage under {', '.join(map(str, roots))} (run `explorenav train --recipe ...`)"
    fig, ax = plt.subplots(figsize=(5, 3.6))
    rows = []
    for f, run in files:
        with open(f) as fh:
            data = [(int(r["steps"]), int(r["episodes"]), float(r["true_coverage_m2"])) for r in csv.DictReader(fh)]
        if not data:
            continue
        steps = np.array([d[0] for d in data])
        per_iter = np.diff([0] + [d[1] for d in data])  # episodes in each iteration
        cov = np.array([d[2] for d in data])
        k = max(1, round(TRAINING_CURVE_WINDOW_EPISODES / max(1, int(per_iter.max()))))
        c = np.cumsum(np.insert(cov * per_iter, 0, 0.0))
        n = np.cumsum(np.insert(per_iter, 0, 0))
        lo = np.maximum(np.arange(1, len(cov) + 1) - k, 0)
        smooth = (c[1:] - c[lo]) / (n[1:] - n[lo])
        label = legend_name(f"{run.name}-ppo-last")
        faint = f"per-iteration mean of {int(per_iter.max())} episodes (faint)" if not rows else None
        line = ax.plot(steps, cov, alpha=0.2, linewidth=0.7, label=faint)[0]
        ax.plot(steps, smooth, color=line.get_color(), label=f"{label}: mean of the last {k * int(per_iter.max())} episodes")
        rows += [(str(run), int(st), round(float(cv), 3), round(float(sm), 3)) for st, cv, sm in zip(steps, cov, smooth)]
    if not rows:
        plt.close(fig)
        return f"PPO metrics under {', '.join(map(str, roots))} are empty"
    ax.set_xlabel("env steps (millions)")
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1e6:g}"))
    ax.set_ylabel("mean episode coverage (m², 500 steps)")
    ax.set_title("Training curve (train houses)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, out, "training_curve", ("run", "steps", "true_coverage_m2", "smoothed_m2"), rows)


FIGURES: dict[str, Callable] = {
    "coverage_vs_time": lambda r, h, ru, o: coverage_vs_time(r, o),
    "coverage_vs_noise": lambda r, h, ru, o: coverage_vs_noise(r, o),
    "affordance_mismatch": lambda r, h, ru, o: affordance(r, o),
    "ablations": lambda r, h, ru, o: ablations(r, o),
    "house_layouts": lambda r, h, ru, o: house_layouts(h, o),
    "map_snapshots": lambda r, h, ru, o: map_snapshots(h, o),
    "training_curve": lambda r, h, ru, o: training_curves(ru, o),
    "claims": lambda r, h, ru, o: write_claims(r, o),
}


def make_all(results: Path, houses: Path, runs: Path | list[Path], out: Path) -> dict[str, list[Path] | str]:
    """Draw every figure it can; a string value names what is missing."""
    return {name: fn(results, houses, runs, out) for name, fn in FIGURES.items()}
