"""The downstream figures: localisation success curves and the navigation SPL table.

Drawn from results/localization/AGENT/summary.json and results/spl/AGENT/summary.json
(explorenav.tasks.downstream); PNG, PDF and the CSV of what is drawn, as in
explorenav.figures.paper.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from explorenav.analysis.curves import task_summaries  # noqa: E402
from explorenav.figures.output import save_figure_files  # noqa: E402
from explorenav.figures.style import legend_name  # noqa: E402
from explorenav.figures.style import palette  # noqa: E402
from explorenav.tasks.downstream import NO_EXPLORATION  # noqa: E402
from explorenav.tasks.downstream.localize import DEFAULT_FEATURES  # noqa: E402

CONDITIONS = ("no_exploration", "with_exploration")
# The paper's navigation SPL without and with a prior exploration run of its learned policy.
PAPER_SPL = {"no_exploration": 0.69, "with_exploration": 0.87}
PAPER_ROW = "Paper (Chen et al., 2019)"


def _agent_summaries(results: Path, task: str) -> dict[str, dict]:
    """The agents' summaries of `task`, without the agent-independent no-exploration folder."""
    return {a: s for a, s in task_summaries(Path(results), task).items() if a != NO_EXPLORATION}


def _pick_features(summaries: dict[str, dict]) -> str:
    """The feature set most agents have results for; ties go to the paper's ImageNet features, then the default."""
    counts: dict[str, int] = {}
    for s in summaries.values():
        for name in s["by_features"]:
            counts[name] = counts.get(name, 0) + 1
    pref = {"resnet18-imagenet": 0, DEFAULT_FEATURES: 1}
    return min(counts, key=lambda n: (-counts[n], pref.get(n, 2), n)) if counts else DEFAULT_FEATURES


def _per_house(houses: int, queries: int) -> str:
    """'20×50': houses × queries per house."""
    return f"{houses}×{queries // max(houses, 1)}"


def localization_figure(results: Path, out: Path) -> list[Path] | str:
    summaries = _agent_summaries(results, "localization")
    if not summaries:
        return f"no results in {Path(results) / 'localization'} (run `explorenav eval --task localization --agent NAME`)"
    features, pal = _pick_features(summaries), palette(results)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.3), sharey=True)
    rows = []
    for agent, s in summaries.items():
        e = s["by_features"].get(features)
        if e is None:
            continue
        c = e["curve"]
        for ax, key in zip(axes, ("top1", "top5")):
            ax.plot(c["thresholds_m"], c[key], label=f"{legend_name(agent)} ({_per_house(e['houses'], e['queries'])})", gid=agent, **pal.style(agent).kw())
        rows += [(agent, features, e["houses"], e["queries"], t, a, b) for t, a, b in zip(c["thresholds_m"], c["top1"], c["top5"])]
    for ax, title in zip(axes, ("Top-1", "Top-5")):
        ax.set_title(f"{title} localisation ({features})", fontsize=9)
        ax.set_xlabel("success threshold (m)")
        ax.set_xlim(0, 5)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate")
    axes[1].legend(fontsize=7, loc="upper left", title="agent (houses×queries)", title_fontsize=7)
    return save_figure_files(fig, out, "localization_success", ("agent", "features", "houses", "queries", "threshold_m", "top1", "top5"), rows)


def _bold_better(table, row: int, spl_without: float, spl_with: float) -> None:
    """Bold the better SPL of a table row (columns 2 and 3), neither on a tie."""
    if spl_without != spl_with:
        table[row, 3 if spl_with > spl_without else 2].get_text().set_fontweight("bold")


def spl_table_figure(results: Path, out: Path) -> list[Path] | str:
    summaries = _agent_summaries(results, "spl")
    if not summaries:
        return f"no results in {Path(results) / 'spl'} (run `explorenav eval --task spl --agent NAME`)"
    cells, spls, rows = [], [], []
    for agent, s in summaries.items():
        n, w = (s[cond]["by_radius"][s["default_radius"]] for cond in CONDITIONS)
        rates = f"{n['success_rate']:.3f} / {w['success_rate']:.3f}"
        cells.append([legend_name(agent), _per_house(s["houses"], s["queries"]), f"{n['spl']:.3f}", f"{w['spl']:.3f}", rates])
        spls.append((n["spl"], w["spl"]))
        for cond in CONDITIONS:
            for r, v in s[cond]["by_radius"].items():
                rows.append((agent, cond, r, s["houses"], s["queries"], s["max_steps"], v["spl"], v["success_rate"], v["path_ratio_mean"]))
    # the paper's numbers at its own precision; it reports no success rates
    cells.append([PAPER_ROW, "—", f"{PAPER_SPL['no_exploration']:.2f}", f"{PAPER_SPL['with_exploration']:.2f}", "—"])
    spls.append((PAPER_SPL["no_exploration"], PAPER_SPL["with_exploration"]))
    rows += [(PAPER_ROW, cond, "", "", "", "", PAPER_SPL[cond], "", "") for cond in CONDITIONS]
    radius = next(iter(summaries.values()))["default_radius"]
    fig, ax = plt.subplots(figsize=(8.5, 0.7 + 0.3 * (len(cells) + 2)))
    ax.axis("off")
    table = ax.table(
        cellText=cells,
        colLabels=["exploration\nagent", "houses ×\nqueries", "SPL\n(no exploration)", "SPL\n(with exploration)", "success rate\nno / with"],
        colWidths=[0.32, 0.12, 0.18, 0.18, 0.2],  # of the axes width; the paper names are long
        loc="center",
        cellLoc="center",
    )
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    table.scale(1, 1.4)
    for j in range(5):
        table[0, j].set_height(table[0, j].get_height() * 1.8)
    for j, (spl_without, spl_with) in enumerate(spls, start=1):
        _bold_better(table, j, spl_without, spl_with)
    ax.set_title(f"Navigation SPL (ours: success within {radius} m)", fontsize=9)
    return save_figure_files(fig, out, "spl_table", ("agent", "condition", "radius_m", "houses", "queries", "max_steps", "spl", "success_rate", "path_ratio_mean"), rows)


def draw_downstream_figures(results_root: Path, out_dir: Path) -> dict[str, list[Path] | str]:
    """Draw the localisation curves and the SPL table (PNG, PDF, CSV); a string value says what is missing."""
    return {
        "localization_success": localization_figure(Path(results_root), Path(out_dir)),
        "spl_table": spl_table_figure(Path(results_root), Path(out_dir)),
    }
