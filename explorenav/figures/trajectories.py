"""Where explorers go over an episode: each agent's path on the house layout, coloured by step, and its
coverage against time (`explorenav probe horizon --plot DIR`; explorenav.analysis.horizon reads the
episodes). One row per benchmark episode, one column per agent, the same episode (house and start) in a row.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from explorenav.analysis.horizon import CELL_M, Episodes, cells, find_house_file, first_seen  # noqa: E402
from explorenav.errors import ExploreNavError  # noqa: E402
from explorenav.figures.output import save_figure_files  # noqa: E402
from explorenav.houses.topdown import draw_house, layout_rgb, scale_bar  # noqa: E402

PATH_CMAP = "viridis"  # step 0 dark, the last step yellow
PANEL_IN = 3.0


def episode_row(eps: Episodes, index: int) -> int:
    """The row of `eps` holding benchmark episode `index` in its first run; a one-line error if none does."""
    for row, (rec, path) in enumerate(zip(eps.records, eps.paths)):
        if rec.get("index") == index and "/run0/" in path.replace("\\", "/"):
            return row
    raise ExploreNavError(f"{eps.folder}: no episode {index} in run 0 (--plot-episode)")


def _draw_path(ax, xy: np.ndarray, steps: int, mark_step: int | None):
    """The path (T+1, 2) as segments coloured by step, its start (white circle), and the point at `mark_step`."""
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    lines = LineCollection(segments, cmap=PATH_CMAP, norm=plt.Normalize(0, steps), linewidths=1.1)
    lines.set_array(np.arange(1, len(xy)))
    ax.add_collection(lines)
    ax.plot(*xy[0], "o", ms=5, mfc="white", mec="black", mew=0.8, zorder=3)
    if mark_step is not None and mark_step < len(xy):
        ax.plot(*xy[mark_step], "X", ms=7, color="crimson", mec="white", mew=0.6, zorder=3)
    return lines


def trajectories_figure(all_eps: list[Episodes], names: list[str], house_dir: Path, indices: list[int], out: Path,
                        mark_step: int | None = 500, name: str = "horizon_trajectories") -> list[Path]:  # fmt: skip
    """OUT/NAME.{png,pdf,csv}: per episode of `indices`, each agent's path on the layout, then the coverage curves.
    The CSV holds every drawn point: episode index, agent, step, x_m, y_m, true coverage, and the step at which the
    point's CELL_M grid cell was first visited (the revisits: a point whose cell was first visited before it)."""
    from explorenav.houses.raster import house_raster
    from explorenav.houses.schema import load_house

    picks = [[episode_row(eps, i) for eps in all_eps] for i in indices]  # checked before anything is drawn
    cols = len(all_eps) + 1
    fig, axes = plt.subplots(len(indices), cols, figsize=(PANEL_IN * cols, PANEL_IN * len(indices) + 0.6), squeeze=False, layout="constrained")
    rows, lines = [], None
    for r, (index, pick) in enumerate(zip(indices, picks)):
        first = all_eps[0]
        house_ids = {eps.house_ids[k] for eps, k in zip(all_eps, pick)}
        if len(house_ids) != 1:
            raise ExploreNavError(f"episode {index} is played in different houses across the folders ({', '.join(sorted(house_ids))})")
        house = load_house(find_house_file(house_dir, first.house_ids[pick[0]], first.records[pick[0]], first.paths[pick[0]]))
        spec = house_raster(house).spec
        img = layout_rgb(house, spec)
        curve_ax = axes[r][-1]
        for c, (eps, k, label) in enumerate(zip(all_eps, pick, names)):
            ax = axes[r][c]
            draw_house(ax, house, img, spec)
            xy, cov = eps.xy[k], eps.coverage[k]
            seen = first_seen(cells(xy[None], CELL_M))[0]  # the step each point's cell was first visited
            lines = _draw_path(ax, xy, eps.steps, mark_step)
            title = f"{label}\n{cov[-1]:.0f} m² at {eps.steps}"
            if mark_step is not None and mark_step < eps.steps:
                back = float(np.mean(seen[mark_step + 1:] <= mark_step))
                title = (f"{label}\n{cov[mark_step]:.0f} m² at step {mark_step}, {cov[-1]:.0f} at {eps.steps}\n"
                         f"after {mark_step}: {100 * back:.0f}% of steps in cells seen by then")
            ax.set_title(title, fontsize=7)
            curve_ax.plot(np.arange(len(cov)), cov, label=label, linewidth=1.2)
            rows += [(index, label, t, round(float(x), 3), round(float(y), 3), round(float(v), 3), int(f))
                     for t, ((x, y), v, f) in enumerate(zip(xy, cov, seen))]  # fmt: skip
        axes[r][0].set_ylabel(f"episode {index}: {house.id}", fontsize=8)
        scale_bar(axes[r][0], house.meta.bounds[2] - house.meta.bounds[0])
        if mark_step is not None:
            curve_ax.axvline(mark_step, color="crimson", linewidth=0.8, linestyle=":")
        curve_ax.set_xlabel("time step", fontsize=8)
        curve_ax.set_ylabel("true coverage (m²)", fontsize=8)
        curve_ax.tick_params(labelsize=7)
        curve_ax.grid(alpha=0.3)
        curve_ax.legend(fontsize=7, frameon=False)
    bar = fig.colorbar(lines, ax=axes[:, :-1].ravel().tolist(), orientation="horizontal", fraction=0.04, pad=0.02, aspect=50)
    bar.set_label("time step" + (f" (✕: step {mark_step}, the paper's training horizon)" if mark_step is not None else ""), fontsize=8)
    bar.ax.tick_params(labelsize=7)
    header = ("episode", "agent", "step", "x_m", "y_m", "true_coverage_m2", f"cell_first_step_{CELL_M:g}m")
    return save_figure_files(fig, out, name, header, rows)
