"""Top-down drawings to scale: a house's layout, or a map an agent built in it.

One set of drawing helpers for the paper's house layouts and map snapshots,
`explorenav rollout`'s map.png and `explorenav houses show`:

- maps keep the policy inputs' colours (free green, occupied blue; docs/world.md),
  except that space nobody has seen is light grey inside the house and white outside it;
- layouts are the paper's (white traversable, black occupied), with the outside of
  the house light grey, so that the cut-out corner of an L-shaped house is not an obstacle;
- every drawing has the house's outline, a metre scale bar and a legend.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from explorenav.houses.geometry import collision_boxes  # noqa: E402
from explorenav.houses.model import House  # noqa: E402
from explorenav.errors import ExploreNavError  # noqa: E402
from explorenav.houses.raster import house_raster, rasterize_boxes, room_mask  # noqa: E402
from explorenav.io import atomic_path  # noqa: E402
from explorenav.mapping.egocentric import FREE_RGB, LABEL_RGB, OCCUPIED_RGB  # noqa: E402
from explorenav.mapping.grid import GridSpec  # noqa: E402
from explorenav.mapping.occupancy import UNKNOWN  # noqa: E402

UNSEEN_INSIDE_RGB = (205, 205, 205)
OUTSIDE_RGB = (255, 255, 255)
MAP_COLOURS = {"free": FREE_RGB, "occupied": OCCUPIED_RGB, "unknown (inside the house)": UNSEEN_INSIDE_RGB, "outside the house": OUTSIDE_RGB}
TRAVERSABLE_RGB, OBSTACLE_RGB, LAYOUT_OUTSIDE_RGB = (255, 255, 255), (0, 0, 0), (222, 222, 222)
LAYOUT_COLOURS = {"traversable": TRAVERSABLE_RGB, "occupied": OBSTACLE_RGB, "outside the house": LAYOUT_OUTSIDE_RGB}
OUTLINE_COLOUR = "0.25"
PATH_COLOUR, AGENT_COLOUR, START_COLOUR = "red", "black", "white"
SCALE_BARS_M = (1.0, 2.0, 5.0, 10.0, 20.0)
MARGIN_M = 0.3  # around the house bounds


def map_image(house: House, labels: np.ndarray, spec: GridSpec) -> np.ndarray:
    """(rows, cols, 3) uint8, north up: a map's labels in MAP_COLOURS, unknown space split by the house's rooms."""
    img = LABEL_RGB[labels]
    unknown, inside = labels == UNKNOWN, room_mask(spec, house)
    img[unknown & inside] = UNSEEN_INSIDE_RGB
    img[unknown & ~inside] = OUTSIDE_RGB
    return np.flipud(img)


def layout_rgb(house: House, spec: GridSpec) -> np.ndarray:
    """(rows, cols, 3) uint8, north up: the true layout in LAYOUT_COLOURS (doors open)."""
    blocked = rasterize_boxes(spec, collision_boxes(house, "open"))
    inside = room_mask(spec, house)
    img = np.empty((*spec.shape, 3), np.uint8)
    img[:] = LAYOUT_OUTSIDE_RGB
    img[inside] = TRAVERSABLE_RGB
    img[blocked] = OBSTACLE_RGB  # walls stand half outside the rooms
    return np.flipud(img)


def extent(spec: GridSpec) -> tuple[float, float, float, float]:
    """imshow's extent of a north-up grid image, metres."""
    return (spec.origin_x_m, spec.origin_x_m + spec.cols * spec.res_m, spec.origin_y_m, spec.origin_y_m + spec.rows * spec.res_m)


def draw_house(ax, house: House, img: np.ndarray, spec: GridSpec, outline: bool = True) -> None:
    """`img` (map_image or layout_rgb) on `ax` in metres, cropped to the house, with its outer walls."""
    ax.imshow(img, extent=extent(spec), interpolation="nearest")
    if outline:
        for w in house.walls:
            if -1 in w.rooms:  # an outer wall
                ax.plot([w.start[0], w.end[0]], [w.start[1], w.end[1]], color=OUTLINE_COLOUR, linewidth=0.8, solid_capstyle="projecting")
    xmin, ymin, xmax, ymax = house.meta.bounds
    ax.set_xlim(xmin - MARGIN_M, xmax + MARGIN_M)
    ax.set_ylim(ymin - MARGIN_M, ymax + MARGIN_M)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def draw_room_types(ax, house: House) -> None:
    """Each room's type at its centre."""
    for room in house.rooms:
        x, y = np.mean(np.asarray(room.polygon), axis=0)
        ax.text(x, y, room.type.replace("_", " "), ha="center", va="center", fontsize=6, color="0.15",
                bbox={"facecolor": "white", "alpha": 0.9, "edgecolor": "none", "pad": 0.8})  # fmt: skip


def draw_path(ax, xy: np.ndarray, arrow_m: float, start_yaw: float | None = None, end_yaw: float | None = None) -> None:
    """A path (N, 2) in metres with its start (white circle) and end (black circle, arrow: heading)."""
    ax.plot(xy[:, 0], xy[:, 1], color=PATH_COLOUR, linewidth=0.8)
    ax.plot(*xy[0], "o", color=START_COLOUR, markeredgecolor=AGENT_COLOUR, markersize=5, zorder=4)
    if start_yaw is not None:
        _arrow(ax, xy[0], start_yaw, arrow_m, "0.4")
    ax.plot(*xy[-1], "o", color=AGENT_COLOUR, markersize=3.5, zorder=4)
    if end_yaw is not None:
        _arrow(ax, xy[-1], end_yaw, arrow_m, AGENT_COLOUR)


def _arrow(ax, xy, yaw: float, length_m: float, colour) -> None:
    head = (xy[0] + length_m * np.cos(yaw), xy[1] + length_m * np.sin(yaw))
    ax.annotate("", xy=head, xytext=tuple(xy), arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.3, "mutation_scale": 12}, zorder=5)


def scale_bar(ax, width_m: float) -> None:
    """A bar under an axes whose data units are metres: the longest of SCALE_BARS_M within a third of `width_m`."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    length_m = max([b for b in SCALE_BARS_M if b <= width_m / 3], default=SCALE_BARS_M[0])
    bar = AnchoredSizeBar(ax.transData, length_m, f"{length_m:g} m", loc="upper left", bbox_to_anchor=(0, 0), bbox_transform=ax.transAxes,
                          frameon=False, size_vertical=0.12, pad=0.1, borderpad=0.3, sep=2, fontproperties={"size": 7})  # fmt: skip
    ax.add_artist(bar)


def colour_handles(colours: dict[str, tuple]) -> list:
    """Legend handles for named colours (0-255 RGB)."""
    return [Patch(facecolor=np.array(rgb) / 255, edgecolor="0.5", label=name) for name, rgb in colours.items()]


def path_handles(heading: bool = True) -> list:
    """Legend handles of draw_path: the path, its start and its end."""
    end = "end (arrow: heading)" if heading else "end"
    return [Line2D([], [], color=PATH_COLOUR, label="path"),
            Line2D([], [], linestyle="none", marker="o", color=START_COLOUR, markeredgecolor=AGENT_COLOUR, label="start"),
            Line2D([], [], linestyle="none", marker="o", color=AGENT_COLOUR, markersize=4, label=end)]  # fmt: skip


def house_size_in(house: House, width_in: float = 5.5, max_height_in: float = 6.5) -> tuple[float, float]:
    """A figure size that keeps the house's aspect, with room for a title and a legend."""
    xmin, ymin, xmax, ymax = house.meta.bounds
    w, h = xmax - xmin + 2 * MARGIN_M, ymax - ymin + 2 * MARGIN_M
    scale = min(width_in / w, max_height_in / h)
    return w * scale + 0.4, h * scale + 1.4


def rollout_figure(house: House, labels: np.ndarray, spec: GridSpec, poses: np.ndarray, title: str):
    """A rollout's map.png: the true map, the path from start to end pose; `poses` (N, 3) x, y, yaw."""
    fig, ax = plt.subplots(figsize=house_size_in(house), layout="constrained")
    draw_house(ax, house, map_image(house, labels, spec), spec)
    xmin, _, xmax, _ = house.meta.bounds
    draw_path(ax, poses[:, :2], 0.06 * (xmax - xmin), poses[0, 2], poses[-1, 2])
    scale_bar(ax, xmax - xmin)
    ax.set_title(title, fontsize=9)
    fig.legend(handles=colour_handles(MAP_COLOURS) + path_handles(), loc="outside lower center", ncol=4, fontsize=7, frameon=False)
    return fig


def house_figure(house: House, spec: GridSpec | None = None):
    """`houses show`: the layout, each room's type, a scale bar and a legend; `spec`: the grid (default: house_raster's)."""
    spec = spec or house_raster(house).spec
    fig, ax = plt.subplots(figsize=house_size_in(house), layout="constrained")
    draw_house(ax, house, layout_rgb(house, spec), spec, outline=False)  # the outer walls are drawn black
    draw_room_types(ax, house)
    xmin, _, xmax, _ = house.meta.bounds
    scale_bar(ax, xmax - xmin)
    ax.set_title(f"{house.id} ({house.meta.split}): {house.meta.traversable_area_m2:.0f} m² traversable, {len(house.rooms)} rooms", fontsize=9)
    fig.legend(handles=colour_handles(LAYOUT_COLOURS), loc="outside lower center", ncol=3, fontsize=7, frameon=False)
    return fig


def write_house_figure(house: House, path: str | Path) -> None:
    """house_figure as a PNG (or PDF, by the suffix); a one-line error for another suffix."""
    if Path(path).suffix.lower() not in (".png", ".pdf"):
        raise ExploreNavError(f"{path}: output must be a .png or .pdf file")
    fig = house_figure(house)
    save_figure(fig, path)
    plt.close(fig)


def save_figure(fig, path: str | Path, dpi: int = 150) -> None:
    """Write `fig` atomically in the format of `path`'s suffix, with no timestamps (same input, same bytes)."""
    path = Path(path)
    ext = path.suffix.lstrip(".").lower()
    with atomic_path(path) as tmp:
        meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
        fig.savefig(tmp, format=ext, dpi=dpi, bbox_inches="tight", metadata=meta)
