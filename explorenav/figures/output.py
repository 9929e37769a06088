"""How every figure is written: PNG and PDF, and a CSV of exactly what it draws."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from explorenav.houses.topdown import save_figure  # noqa: E402
from explorenav.io import write_text_atomic  # noqa: E402


def save_figure_files(fig, out: Path, name: str, header: tuple, rows: list) -> list[Path]:
    """OUT/NAME.png, OUT/NAME.pdf and OUT/NAME.csv (`header`, then `rows`); closes `fig`."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.{ext}" for ext in ("png", "pdf")]
    for path in paths:
        save_figure(fig, path)
    plt.close(fig)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    write_text_atomic(out / f"{name}.csv", buf.getvalue())
    return paths + [out / f"{name}.csv"]


def legend_below(ax, ncol: int = 1) -> None:
    """The legend under the axes, so that the curves stay visible however many there are."""
    if not ax.get_legend_handles_labels()[0]:
        return
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.16), frameon=False, ncol=ncol, handlelength=3)


def shared_ylim_from_zero(axes) -> None:
    """Axes that share y, from 0 to just above every one's data. Call it once, after every panel is drawn:
    a limit set panel by panel freezes the shared axis at the data drawn so far and clips a later panel."""
    drawn = [ax.dataLim.y1 for ax in axes if ax.has_data()]
    if drawn:
        axes[0].set_ylim(0, 1.05 * max(drawn))
