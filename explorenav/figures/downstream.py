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

import numpy as np  # noqa: E402

from explorenav.analysis.curves import CURVES, task_summaries  # noqa: E402
from explorenav.figures.output import save_figure_files  # noqa: E402
from explorenav.figures.style import DrawnResults, Style, alone_name, curve_labels, curve_of, legend_name, palette, revision_of, stand_in_name  # noqa: E402
from explorenav.errors import ExploreNavError  # noqa: E402
from explorenav.tasks.downstream import NO_EXPLORATION  # noqa: E402
from explorenav.tasks.downstream.localize import DEFAULT_FEATURES  # noqa: E402

CONDITIONS = ("no_exploration", "with_exploration")
# The paper's navigation SPL without and with a prior exploration run of its learned policy.
PAPER_SPL = {"no_exploration": 0.69, "with_exploration": 0.87}
PAPER_ROW = "Paper (Chen et al., 2019)"


def _agent_summaries(results: Path, task: str) -> dict[str, dict]:
    """The agents' summaries of `task`, without the agent-independent no-exploration folder."""
    return {a: s for a, s in task_summaries(Path(results), task).items() if a != NO_EXPLORATION}


def _lines(results: Path, task: str, summaries: dict[str, dict], has=lambda summary: True) -> list[tuple[str, tuple[str, ...], Style]]:
    """(name, labels, style) of each line (or table row) of a downstream figure, for the agents of `summaries`
    whose summary `has`: what stands for a paper curve as the claims choose it (Results.downstream_members: its
    seeds, drawn as their mean, once every seed has results), then each other label of that curve on its own,
    named by its revision and seed; an agent ExploreNav does not know, by its label."""
    drawn, pal = DrawnResults(results), palette(results)
    present = [label for label, s in summaries.items() if has(s)]
    lines, placed = [], set()
    for label in present:
        curve = curve_of(label)
        if label in placed:
            continue
        if curve not in CURVES:
            lines.append((legend_name(label), (label,), pal.style(label)))
            placed.add(label)
            continue
        m = drawn.downstream_members(curve, task, has)  # None when only seeds beyond seed 0 have results
        if m is not None:
            newest = max(revision_of(other) for other in present if curve_of(other) == curve)
            lines.append((stand_in_name(m, newest), m.labels, pal.style(m.labels[0])))
        stands = m.labels if m is not None else ()
        others = [other for other in curve_labels(curve) if other in present and other not in stands]
        lines += [(alone_name(other), (other,), pal.style(other, stands_in=False)) for other in others]
        placed.update(stands, others)
    return lines


def _count(labels: tuple[str, ...], houses: int, queries: int) -> str:
    """'20×50', or '3 seeds × 20×50' for a curve drawn as the mean of its seeds."""
    return (f"{len(labels)} seeds × " if len(labels) > 1 else "") + _per_house(houses, queries)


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
    features = _pick_features(summaries)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.3), sharey=True)
    rows = []
    for name, labels, style in _lines(results, "localization", summaries, has=lambda s: features in s["by_features"]):
        entries = [summaries[label]["by_features"][features] for label in labels]
        e, thresholds = entries[0], entries[0]["curve"]["thresholds_m"]
        if any(x["curve"]["thresholds_m"] != thresholds for x in entries):
            raise ExploreNavError(f"localisation results of {', '.join(labels)} use different success thresholds; rerun them with one")
        top = {key: np.mean([x["curve"][key] for x in entries], axis=0).tolist() for key in ("top1", "top5")}  # mean over seeds
        for ax, key in zip(axes, ("top1", "top5")):
            ax.plot(thresholds, top[key], label=f"{name} ({_count(labels, e['houses'], e['queries'])})", gid="+".join(labels), **style.kw())
        rows += [("+".join(labels), features, e["houses"], e["queries"], t, a, b) for t, a, b in zip(thresholds, top["top1"], top["top5"])]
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
    for name, labels, _ in _lines(results, "spl", summaries):
        seeds = [summaries[label] for label in labels]
        s = seeds[0]
        if any((x["houses"], x["queries"], x["max_steps"], x["default_radius"]) != (s["houses"], s["queries"], s["max_steps"], s["default_radius"]) for x in seeds):
            raise ExploreNavError(f"SPL results of {', '.join(labels)} differ in houses, queries, steps or radius; rerun them alike")
        mean = {(cond, r): {k: float(np.mean([x[cond]["by_radius"][r][k] for x in seeds])) for k in ("spl", "success_rate", "path_ratio_mean")}
                for cond in CONDITIONS for r in s[cond]["by_radius"]}  # fmt: skip
        n, w = (mean[cond, s["default_radius"]] for cond in CONDITIONS)
        rates = f"{n['success_rate']:.3f} / {w['success_rate']:.3f}"
        cells.append([name, _count(labels, s["houses"], s["queries"]), f"{n['spl']:.3f}", f"{w['spl']:.3f}", rates])
        spls.append((n["spl"], w["spl"]))
        rows += [("+".join(labels), cond, r, s["houses"], s["queries"], s["max_steps"], v["spl"], v["success_rate"], v["path_ratio_mean"])
                 for (cond, r), v in mean.items()]  # fmt: skip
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
        colWidths=[0.3, 0.16, 0.17, 0.17, 0.2],  # of the axes width; the paper names are long, and a seeded count ("3 seeds × 20×50")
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
