"""The figures of houses: the benchmark's layouts and areas, and the map snapshots of one episode
(explorenav.tasks.snapshots plays it)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from explorenav.agents import agent_label  # noqa: E402
from explorenav.constants import COARSE_EXTENT_M, FINE_EXTENT_M  # noqa: E402
from explorenav.figures.output import save_figure_files  # noqa: E402
from explorenav.figures.style import legend_name  # noqa: E402
from explorenav.houses.topdown import (LAYOUT_COLOURS, MAP_COLOURS, colour_handles, draw_house, draw_path, layout_rgb, map_image,  # noqa: E402
                                     path_handles, scale_bar)  # fmt: skip
from explorenav.mapping.egocentric import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB  # noqa: E402

if TYPE_CHECKING:
    from explorenav.tasks.snapshots import SnapshotEpisode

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
