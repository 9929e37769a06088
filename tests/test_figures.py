"""`explorenav figures` on small fixture results: every file written, and what the figures plot."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_figure_files, box_room, two_rooms

import explorenav.figures.output as output
import explorenav.figures.houses as house_figures
import explorenav.figures.paper as paper
import explorenav.figures.training as training
import explorenav.tasks.snapshots as snapshots
from explorenav.errors import ExploreNavError
from explorenav.figures.downstream import PAPER_ROW, draw_downstream_figures
from explorenav.io import canonical_json, write_text_atomic

REPO = Path(__file__).resolve().parents[1]
STEPS = 20  # episode length of the fixture results and of the map snapshots


def _finished_ppo_run(run: Path, metrics_csv: str, recipe_yaml: str = "model: {}\nstages: [{kind: ppo, init: scratch}]\n") -> None:
    """A training run folder as the trainer leaves it once PPO is done: its log, meta.json, resolved recipe."""
    (run / "ppo").mkdir(parents=True)
    (run / "ppo" / "metrics.csv").write_text(metrics_csv)
    (run / "meta.json").write_text('{"stages": {"ppo": {"status": "done"}}}')
    (run / "recipe.resolved.yaml").write_text(recipe_yaml)


def _write(root: Path, task: str, label: str, summary: dict) -> None:
    (root / task / label).mkdir(parents=True, exist_ok=True)
    (root / task / label / "summary.json").write_text(json.dumps(summary))


def _coverage(final_m2: float, etas=("0.00",), agent: str | None = None, runs: int = 3) -> dict:
    """A summary as explorenav.tasks.evaluate.summarise writes it (the fields the figures read)."""
    mean = [final_m2 * t / STEPS for t in range(STEPS + 1)]
    curve = {"mean": mean, "min": [m - 1 for m in mean], "max": [m + 1 for m in mean]}
    final = {e: final_m2 - 100 * float(e) for e in etas}
    by_eta = {e: {"final": {"mean": f, "min": f - 2, "max": f + 2}, "at": {}, "curve": curve} for e, f in final.items()}  # no checkpoint step within STEPS
    return {"agent": agent or "x", "steps": STEPS, "episodes": 4, "runs": runs, "by_eta": by_eta}


def _spl(no_spl: float, with_spl: float) -> dict:
    """A summary as explorenav.tasks.downstream.summarise_spl writes it."""
    cond = lambda v: {"by_radius": {"0.20": {"spl": v, "success_rate": 0.9, "path_ratio_mean": 1.1}}}  # noqa: E731
    per_house = {f"test_{i:03d}": {"none_spl": no_spl, "with_spl": with_spl} for i in range(2)}
    return {"houses": 2, "queries": 10, "max_steps": 500, "default_radius": "0.20", "no_exploration": cond(no_spl), "with_exploration": cond(with_spl),
            "per_house": per_house}


def _localization() -> dict:
    """A summary as explorenav.tasks.downstream.summarise_localization writes it."""
    curve = {"thresholds_m": [0.0, 1.0, 5.0], "top1": [0.0, 0.4, 0.7], "top5": [0.0, 0.6, 0.9]}
    at = {"1.0": {"top1": 0.4, "top5": 0.6}, "2.0": {"top1": 0.5, "top5": 0.7}}
    per_house = {f"test_{i:03d}": {"top1_1m": 0.4, "top5_1m": 0.6} for i in range(2)}
    return {"by_features": {"colour-layout": {"houses": 2, "queries": 10, "explore_coverage_m2_mean": 50.0, "curve": curve, "at": at,
                                              "per_house": per_house}}}


@pytest.fixture
def fixture_results(tmp_path):
    results = tmp_path / "results"
    for label, final in (("random", 30.0), ("frontier_tuned", 90.0), ("il_rl_map_rgb-ppo-last", 60.0)):
        _write(results, "coverage", label, _coverage(final, agent=label))
    for label in ("frontier_tuned", "straight"):  # straight has no open-door result
        _write(results, "affordance", label, _coverage(60.0, agent=label, runs=1))
    _write(results, "noise", "frontier_tuned", _coverage(90.0, ("0.00", "0.04", "0.10"), "frontier_tuned"))
    _write(results, "noise", "frontier_pg", _coverage(92.0, ("0.00", "0.10"), "frontier_pg", runs=1))  # 0.04 missing
    _write(results, "spl", "straight", _spl(0.7712, 0.7905))
    _write(results, "spl", "frontier_tuned", _spl(0.7712, 0.9242))
    _write(results, "localization", "straight", _localization())
    houses = tmp_path / "houses"
    for split in ("train", "test"):
        for i, house in enumerate((box_room(), two_rooms(), box_room(6.0, 3.0))):  # test_000, the snapshot house: the box
            write_text_atomic(houses / split / f"{split}_{i:03d}.json", canonical_json(house.to_json_dict()))
    _finished_ppo_run(tmp_path / "runs" / "cpu" / "il_rl_map_rgb", "iteration,steps,episodes,true_coverage_m2\n1,2000,4,20.0\n2,4000,8,24.0\n")
    return tmp_path


def _rows(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_every_figure_is_written(fixture_results, monkeypatch):
    root = fixture_results
    monkeypatch.setattr(snapshots, "SNAPSHOT_CHECKPOINT", root / "absent.pt")  # frontier: no torch, fast
    episode = snapshots.snapshot_episode(root / "houses", steps=STEPS)
    out = root / "figs"
    status = {**paper.make_all(root / "results", root / "houses", [root / "runs"], out, snapshots=episode), **draw_downstream_figures(root / "results", out)}
    assert not [v for v in status.values() if isinstance(v, str)], status
    figures = ("coverage_vs_time", "coverage_vs_noise", "affordance_mismatch", "ablations", "house_layouts", "house_area_histogram", "map_snapshots", "policy_inputs",
               "training_curve", "localization_success", "spl_table")  # fmt: skip
    for name in figures:
        assert_figure_files(out, name)
    snaps = _rows(out / "map_snapshots.csv")
    assert {r["agent"] for r in snaps} == {"frontier"}
    assert len(snaps) == STEPS + 1 and [int(r["step"]) for r in snaps if r["panel"] == "1"] == [2, 5, 10, 20]
    assert {int(r["step"]) for r in _rows(out / "policy_inputs.csv")} == {2, 12}


def test_noise_rows_only_at_measured_levels(fixture_results):
    paper.coverage_vs_noise(fixture_results / "results", fixture_results / "figs")
    etas = {}
    for r in _rows(fixture_results / "figs" / "coverage_vs_noise.csv"):
        etas.setdefault(r["agent"], []).append(r["eta"])
    assert etas == {"frontier_tuned": ["0.00", "0.04", "0.10"], "frontier_pg": ["0.00", "0.10"]}


def test_noise_figure_carries_each_agent_past_ten_percent(fixture_results):
    results = fixture_results / "results"
    _write(results, "noise_high", "frontier_tuned", _coverage(90.0, ("0.15", "0.30"), "frontier_tuned", runs=1))
    _write(results, "noise_high", "straight", _coverage(40.0, ("0.15",), "straight", runs=1))  # no 0-10% sweep: drawn anyway
    paper.coverage_vs_noise(results, fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "coverage_vs_noise.csv")
    runs = {(r["agent"], r["eta"]): r["runs"] for r in rows}
    assert [e for a, e in runs if a == "frontier_tuned"] == ["0.00", "0.04", "0.10", "0.15", "0.30"]
    assert runs[("frontier_tuned", "0.10")] == "3" and runs[("frontier_tuned", "0.30")] == "1" and runs[("straight", "0.15")] == "1"


def test_ablations_lay_out_the_papers_panels_and_name_what_is_missing(fixture_results):
    paper.ablations(fixture_results / "results", fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "ablations.csv")
    panels = {}
    for r in rows:
        panels.setdefault(r["panel"], {}).setdefault(r["curve"], []).append(r["step"])
    assert list(panels) == ["RGB input: Map+RGB vs Map", "Map input: Map+RGB vs RGB", "Reward (IL+RL Map+RGB)"]
    for curves in panels.values():
        assert len(curves["IL+RL Map+RGB"]) == STEPS + 1  # measured in the fixture: drawn in every panel
    assert list(panels["RGB input: Map+RGB vs Map"]) == ["RL Map+RGB", "RL Map", "IL Map+RGB", "IL Map", "IL+RL Map+RGB", "IL+RL Map"]
    assert panels["Map input: Map+RGB vs RGB"]["IL+RL RGB"] == ["not measured"]
    assert "no coverage results" in paper.ablations(fixture_results / "nothing", fixture_results / "figs2")


def test_an_ablation_curve_drawn_from_revision_2_says_so_in_its_legend(fixture_results, monkeypatch):
    results = fixture_results / "results"
    _write(results, "coverage", "il_rl_map_rgb_r2_s0-ppo-last", _coverage(70.0, agent="il_rl_map_rgb_r2_s0-ppo-last"))
    legends = []
    plot = paper._plot_curve
    monkeypatch.setattr(paper, "_plot_curve", lambda ax, curve, label, s: legends.append(label) or plot(ax, curve, label, s))
    paper.ablations(results, fixture_results / "figs")
    assert legends.count("IL+RL Map+RGB (revision 2, seed 0) (4 ep. × 3 runs)") == 3  # in each panel


def test_an_ablation_pair_is_drawn_at_one_revision_and_no_panel_clips_its_curves(fixture_results, monkeypatch):
    """The claims' rule: an ablation holds the learner fixed. IL+RL Map exists at revision 1 only, so the RGB
    panel draws IL+RL Map+RGB's revision 1 beside it; the map panel (no IL+RL RGB) its revision 2."""
    results = fixture_results / "results"
    _write(results, "coverage", "il_rl_map_rgb_r2_s0-ppo-last", _coverage(150.0, agent="il_rl_map_rgb_r2_s0-ppo-last"))
    _write(results, "coverage", "il_rl_map-ppo-last", _coverage(55.0, agent="il_rl_map-ppo-last"))
    saved, legends = {}, []
    monkeypatch.setattr(output, "save_figure", lambda fig, path: saved.setdefault("ylim", fig.axes[0].get_ylim()))
    plot = paper._plot_curve
    monkeypatch.setattr(paper, "_plot_curve", lambda ax, curve, label, s: legends.append(label) or plot(ax, curve, label, s))
    paper.ablations(results, fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "ablations.csv")
    final = {(r["panel"], r["curve"]): float(r["mean_m2"]) for r in rows if r["step"] == str(STEPS)}
    assert final[("RGB input: Map+RGB vs Map", "IL+RL Map+RGB")] == 60.0  # revision 1, as its partner
    # revision 1 drawn where revision 2 exists says which; IL+RL Map, which has revision 1 only, needs not
    assert legends == ["IL+RL Map+RGB (revision 1) (4 ep. × 3 runs)", "IL+RL Map (4 ep. × 3 runs)",
                       "IL+RL Map+RGB (revision 2, seed 0) (4 ep. × 3 runs)", "IL+RL Map+RGB (revision 2, seed 0) (4 ep. × 3 runs)"]
    assert final[("Map input: Map+RGB vs RGB", "IL+RL Map+RGB")] == 150.0
    assert saved["ylim"][0] == 0 and saved["ylim"][1] >= 151.0  # the map panel's 150 m² (+1 band) is inside the shared axis


def test_affordance_draws_the_papers_pair_and_every_agents_loss(fixture_results):
    results = fixture_results / "results"
    _write(results, "affordance", "frontier", _coverage(20.0, agent="frontier"))
    _write(results, "coverage", "frontier", _coverage(100.0, agent="frontier"))
    paper.affordance(results, fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "affordance_mismatch.csv")
    curves = {(r["agent"], r["doors"]) for r in rows if r["panel"] == "curves"}
    assert curves == {("frontier", "open"), ("frontier", "passable"), ("il_rl_map_rgb-ppo-last", "open")}  # the paper's agents where measured
    lost = {(r["agent"], r["doors"]): r["mean_m2"] for r in rows if r["panel"] == "coverage lost"}
    assert lost == {("frontier", "open"): "100.0", ("frontier", "passable"): "20.0", ("frontier_tuned", "open"): "90.0",
                    ("frontier_tuned", "passable"): "60.0", ("straight", "passable"): "60.0", ("straight", "open"): ""}  # fmt: skip
    assert [r["step"] for r in rows if r["agent"] == "straight" and r["doors"] == "open"] == ["not measured"]


def _shared_ylims(monkeypatch) -> dict[str, list[tuple]]:
    """Patch the figures' writer: {figure file name: each panel's y limits} of what gets saved."""
    limits = {}
    monkeypatch.setattr(output, "save_figure", lambda fig, path: limits.setdefault(Path(path).stem, [ax.get_ylim() for ax in fig.axes]))
    return limits


def test_no_shared_axis_clips_a_later_panel(fixture_results, monkeypatch):
    """Panels sharing y reach from 0 to above the highest panel, when that panel is drawn last: the doors
    figure's passable panel, the training curve's decision-run panel."""
    results = fixture_results / "results"
    _write(results, "coverage", "frontier", _coverage(20.0, agent="frontier"))
    _write(results, "affordance", "frontier", _coverage(150.0, agent="frontier"))  # passable above open
    _finished_ppo_run(fixture_results / "runs" / "cpu" / "decisions" / "high", "iteration,steps,episodes,true_coverage_m2\n1,2000,4,180.0\n2,4000,8,200.0\n")
    limits = _shared_ylims(monkeypatch)
    paper.affordance(results, fixture_results / "figs")
    training.training_curves([fixture_results / "runs"], fixture_results / "figs", results)
    open_panel, passable_panel = limits["affordance_mismatch"][:2]
    assert open_panel == passable_panel and open_panel[0] == 0 and open_panel[1] >= 151.0  # 150 m² +1 band
    assert len(limits["training_curve"]) == 2 and all(lim[0] == 0 and lim[1] >= 200.0 for lim in limits["training_curve"])


def _drawn_styles(monkeypatch) -> dict[str, dict[str, tuple]]:
    """Patch the figures' writer: {figure file name: {line gid (the agent): (colour, line style)}} of what gets drawn."""
    import matplotlib.colors

    drawn: dict[str, dict[str, tuple]] = {}

    def record(fig, path):
        lines = [line for ax in fig.axes for line in ax.get_lines() if line.get_gid()]
        drawn[Path(path).stem] = {line.get_gid(): (matplotlib.colors.to_hex(line.get_color()), line.get_linestyle()) for line in lines}

    monkeypatch.setattr(output, "save_figure", record)
    return drawn


def test_each_agent_keeps_one_colour_in_every_figure(fixture_results, monkeypatch):
    from explorenav.figures.style import curve_of

    results = fixture_results / "results"
    _write(results, "coverage", "bump_turn", _coverage(40.0, agent="my_agent.py:BumpTurn"))  # an outside agent
    _write(results, "noise", "bump_turn", _coverage(40.0, ("0.00", "0.10"), "my_agent.py:BumpTurn"))
    _write(results, "noise", "il_rl_map_rgb-ppo-last", _coverage(60.0, ("0.00", "0.10"), "il_rl_map_rgb-ppo-last"))
    _write(results, "affordance", "il_rl_map_rgb-ppo-last", _coverage(50.0, agent="il_rl_map_rgb-ppo-last"))
    _write(results, "localization", "il_rl_map_rgb-ppo-last", _localization())
    drawn = _drawn_styles(monkeypatch)
    out = fixture_results / "figs"
    paper.coverage_vs_time(results, out)
    paper.coverage_vs_noise(results, out)
    paper.affordance(results, out)
    paper.ablations(results, out)
    training.training_curves([fixture_results / "runs"], out, results)
    draw_downstream_figures(results, out)
    colours: dict[str, set] = {}
    for figure, styles in drawn.items():
        agents = {curve_of(gid) or gid: style for gid, style in styles.items()}
        assert len(set(agents.values())) == len(agents), f"{figure}: two agents share a style {agents}"
        for agent, (colour, _) in agents.items():
            colours.setdefault(agent, set()).add((figure, colour))
    assert {"IL+RL Map+RGB", "bump_turn", "Frontier (tuned)"} <= set(colours)
    for agent, seen in colours.items():
        assert len({c for _, c in seen}) == 1, f"{agent} changes colour: {sorted(seen)}"
    figures_of = {agent: {f for f, _ in seen} for agent, seen in colours.items()}
    assert figures_of["IL+RL Map+RGB"] == {"coverage_vs_time", "coverage_vs_noise", "affordance_mismatch", "ablations", "training_curve", "localization_success"}


def test_figures_draw_an_outside_agent_with_its_label(fixture_results, monkeypatch):
    import matplotlib.pyplot as plt

    results = fixture_results / "results"
    _write(results, "coverage", "bump_turn", _coverage(40.0, agent="my_agent.py:BumpTurn"))
    _write(results, "noise", "bump_turn", _coverage(40.0, ("0.00", "0.10"), "my_agent.py:BumpTurn"))
    panels = {}

    def record(fig, path):  # each panel's legend texts
        panels[Path(path).stem] = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes if ax.get_legend()]

    monkeypatch.setattr(output, "save_figure", record)
    for with_agents in ((), ("bump_turn",)):
        paper.coverage_vs_time(results, fixture_results / "figs", with_agents)
        paper.coverage_vs_noise(results, fixture_results / "figs", with_agents)
        for figure in ("coverage_vs_time", "coverage_vs_noise"):
            holding = [i for i, texts in enumerate(panels[figure]) if any(t.startswith("bump_turn (") for t in texts)]
            assert holding == ([0] if with_agents else [len(panels[figure]) - 1]), (figure, with_agents, panels[figure])  # beside the paper's, or among the others
    assert {r["agent"] for r in _rows(fixture_results / "figs" / "coverage_vs_time.csv")} >= {"bump_turn", "random"}
    plt.close("all")
    with pytest.raises(ExploreNavError, match="--with nobody: no results"):
        paper.make_all(results, fixture_results / "houses", [fixture_results / "runs"], fixture_results / "figs2", ("nobody",))
    assert not (fixture_results / "figs2").exists()  # refused before anything is drawn


def test_a_curve_with_seeds_is_their_mean_with_the_per_seed_range(fixture_results):
    from explorenav.analysis.curves import SEEDED

    results = fixture_results / "results"
    seeds, _ = SEEDED["IL+RL Map+RGB"]
    for label, final in zip(seeds, (50.0, 60.0, 70.0)):
        _write(results, "coverage", label, _coverage(final, agent=label))
    paper.coverage_vs_time(results, fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "coverage_vs_time.csv")
    end = {r["agent"]: (float(r["mean_m2"]), float(r["min_m2"]), float(r["max_m2"])) for r in rows if r["step"] == str(STEPS)}
    assert end["+".join(seeds)] == pytest.approx((60.0, 50.0, 70.0))  # the band: per-seed means, not one seed's runs (49-71)
    assert end["il_rl_map_rgb-ppo-last"] == pytest.approx((60.0, 59.0, 61.0))  # the single revision-1 run, drawn on its own


def test_training_curve_is_a_running_mean_over_the_last_episodes(tmp_path):
    values, counts = np.array([10.0, 20.0, 30.0, 40.0, 50.0]), np.array([4, 4, 4, 4, 4])
    assert training.running_mean(values, counts, 8).tolist() == [10.0, 15.0, 25.0, 35.0, 45.0]  # the last 2 iterations' 8 episodes
    assert training.running_mean(values, np.array([2, 2, 8, 2, 2]), 4).tolist() == pytest.approx([10.0, 15.0, 30.0, 32.0, 45.0])  # whole iterations, weighted by episodes
    # a run continuing another (the 3.2M run) logs from iteration 801 with 3200 episodes before it: still smoothed
    rows = [f"{801 + i},{1602000 + 2000 * i},{3204 + 4 * i},{v}" for i, v in enumerate((10.0, 30.0, 20.0, 40.0))]
    _finished_ppo_run(tmp_path / "runs" / "long", "iteration,steps,episodes,true_coverage_m2\n" + "\n".join(rows) + "\n")
    training.training_curves([tmp_path / "runs"], tmp_path / "figs")
    smoothed = [float(r["smoothed_m2"]) for r in _rows(tmp_path / "figs" / "training_curve.csv")]
    assert smoothed == pytest.approx([10.0, 20.0, 20.0, 25.0])  # fewer than 100 episodes yet: the mean of all so far


def test_spl_table_has_the_papers_row(fixture_results):
    draw_downstream_figures(fixture_results / "results", fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "spl_table.csv")
    assert {r["condition"]: float(r["spl"]) for r in rows if r["agent"] == PAPER_ROW} == {"no_exploration": 0.69, "with_exploration": 0.87}
    assert {r["agent"] for r in rows} == {"straight", "frontier_tuned", PAPER_ROW}


def test_downstream_figures_draw_a_curves_seeds_as_their_mean_and_name_each_other_run(fixture_results, monkeypatch):
    results, seeds = fixture_results / "results", ("il_rl_map_rgb_r2_s0-ppo-last", "il_rl_map_rgb_r2_s1-ppo-last", "il_rl_map_rgb_r2_s2-ppo-last")
    _write(results, "spl", "il_rl_map_rgb-ppo-last", _spl(0.7712, 0.80))
    _write(results, "spl", seeds[0], _spl(0.7712, 0.81))
    legends = []
    monkeypatch.setattr(output, "save_figure", lambda fig, path: legends.extend(
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()))

    def spl_rows() -> dict:
        draw_downstream_figures(results, fixture_results / "figs")
        return {r["agent"]: float(r["spl"]) for r in _rows(fixture_results / "figs" / "spl_table.csv") if r["condition"] == "with_exploration"}

    # seeds 1 and 2 lack results: seed 0 stands for the curve, revision 1 is drawn beside it, each named
    assert spl_rows() == {"straight": 0.7905, "frontier_tuned": 0.9242, seeds[0]: 0.81, "il_rl_map_rgb-ppo-last": 0.80, PAPER_ROW: 0.87}
    for label, spl, top1_1m in zip(seeds[1:], (0.83, 0.85), (0.2, 0.6)):
        _write(results, "spl", label, _spl(0.7712, spl))
        loc = _localization()
        loc["by_features"]["colour-layout"]["curve"]["top1"] = [0.0, top1_1m, 0.8]
        _write(results, "localization", label, loc)
    rows = spl_rows()
    assert rows["+".join(seeds)] == pytest.approx((0.81 + 0.83 + 0.85) / 3) and rows["il_rl_map_rgb-ppo-last"] == 0.80
    # seed 0 has no localisation: neither do the seeds stand for the curve there; seeds 1 and 2 are drawn alone, named
    assert "IL+RL Map+RGB (revision 2, seed 1) (2×5)" in legends and "IL+RL Map+RGB (revision 2, seed 2) (2×5)" in legends, legends
    legends.clear()
    _write(results, "localization", seeds[0], _localization())  # top1 at 1 m: 0.4, 0.2, 0.6 -> their mean
    draw_downstream_figures(results, fixture_results / "figs")
    top1 = {(r["agent"], r["threshold_m"]): float(r["top1"]) for r in _rows(fixture_results / "figs" / "localization_success.csv")}
    assert top1["+".join(seeds), "1.0"] == pytest.approx((0.4 + 0.2 + 0.6) / 3)
    assert "IL+RL Map+RGB (revision 2) (3 seeds × 2×5)" in legends, legends


def test_every_spl_table_cell_fits_its_column_at_the_shipped_counts(fixture_results, monkeypatch):
    """20 houses × 50 queries and three seeds ("3 seeds × 20×50"), beside the longest agent names: no text
    runs past its cell's edges (it once did, cut off in paper_figures/spl_table.png)."""
    results = fixture_results / "results"
    for label in ("il_rl_map_rgb-ppo-last", "il_rl_map_rgb_r2_s0-ppo-last", "il_rl_map_rgb_r2_s1-ppo-last", "il_rl_map_rgb_r2_s2-ppo-last"):
        _write(results, "spl", label, {**_spl(0.7612, 0.8012), "houses": 20, "queries": 1000})
    figures = []
    monkeypatch.setattr(output, "save_figure", lambda fig, path: figures.append(fig))
    draw_downstream_figures(results, fixture_results / "figs")
    (table,) = {id(t): t for fig in figures for ax in fig.axes for t in ax.tables}.values()  # saved as PNG and PDF
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(table.figure)
    canvas.draw()  # places each cell's text
    renderer = canvas.get_renderer()
    cells = table.get_celld()
    assert any(cell.get_text().get_text() == "3 seeds × 20×50" for cell in cells.values())
    for (row, col), cell in cells.items():
        box, text = cell.get_window_extent(renderer), cell.get_text().get_window_extent(renderer)
        assert box.x0 <= text.x0 and text.x1 <= box.x1, (row, col, cell.get_text().get_text())


@pytest.mark.skipif(not (REPO / snapshots.SNAPSHOT_CHECKPOINT).is_file(), reason="the shipped checkpoint is not in this checkout")
def test_snapshots_show_the_shipped_learned_agent(fixture_results, monkeypatch):
    monkeypatch.setattr(snapshots, "SNAPSHOT_CHECKPOINT", REPO / snapshots.SNAPSHOT_CHECKPOINT)  # wherever pytest runs
    episode = snapshots.snapshot_episode(fixture_results / "houses", steps=10)
    assert episode.spec == str(REPO / snapshots.SNAPSHOT_CHECKPOINT) and episode.missing is None
    paths = house_figures.map_snapshots(episode, fixture_results / "figs")
    assert len(paths) == 6
    assert {r["agent"] for r in _rows(fixture_results / "figs" / "map_snapshots.csv")} == {"il_rl_map_rgb-ppo-last"}


def test_figures_command_refuses_an_unknown_with_label(fixture_results):
    from typer.testing import CliRunner

    from explorenav.cli import app

    r = CliRunner().invoke(app, ["figures", "--results", str(fixture_results / "results"), "--houses", str(fixture_results / "houses"),
                                 "--runs", str(fixture_results / "runs"), "--out", str(fixture_results / "figs"), "--with", "nobody"])  # fmt: skip
    assert isinstance(r.exception, ExploreNavError) and str(r.exception).startswith("--with nobody: no results")


_ROW = '{"by_eta": {"0.00": {"final": {"mean": 1.0}, "final_by_episode": %s%s}}}'


@pytest.mark.parametrize("damage", ['{"by_eta": ', "[1, 2]", '{"agent": "x"}', '{"by_eta": {"0.00": {"collisions_mean": 1.0}}}',
                                    '{"by_eta": {"0.00": {"at": {"1000": {"mean": "many"}}}}}',
                                    _ROW % ('{"index": [0, 1], "runs": [[1.0]]}', ""), _ROW % ('{"index": [0, 1], "runs": [[1.0, "x"]]}', ""),
                                    _ROW % ('{"index": [0, 0], "runs": [[1.0, 2.0]]}', ""), _ROW % ('{"index": [0, 1], "runs": [[1.0, NaN]]}', ""),
                                    _ROW % ('{"index": [0, 1], "runs": [[1.0, 2.0]]}', ', "at_by_episode": {"500": [[1.0]]}')],
                         ids=["truncated", "not an object", "no rows", "row without coverage", "mean not a number",
                              "episodes short", "episode not a number", "index repeated", "episode NaN", "at_by_episode short"])
def test_figures_refuse_a_damaged_summary_in_one_line_before_drawing(fixture_results, damage):
    from typer.testing import CliRunner

    from explorenav.cli import app

    bad = fixture_results / "results" / "coverage" / "random" / "summary.json"
    bad.write_text(damage)
    r = CliRunner().invoke(app, ["figures", "--results", str(fixture_results / "results"), "--houses", str(fixture_results / "houses"),
                                 "--runs", str(fixture_results / "runs"), "--out", str(fixture_results / "figs")])  # fmt: skip
    expected = f"{bad}: by_eta 0.00: " if "final_by_episode" in damage else f"{bad}: not a"
    assert isinstance(r.exception, ExploreNavError) and str(r.exception).startswith(expected) and "\n" not in str(r.exception)
    assert not (fixture_results / "figs").exists()  # nothing drawn


@pytest.mark.parametrize("file,damage", [
    ("meta.json", '{"stages": '), ("meta.json", '{"stages": {"ppo": "done"}}'), ("meta.json", "[]"),
    ("recipe.resolved.yaml", "model: {"), ("recipe.resolved.yaml", "model: {}\nstages: [{init: scratch}]\n"), ("recipe.resolved.yaml", "[]"),
], ids=["meta truncated", "meta stage not an object", "meta not an object", "recipe truncated", "recipe stage without a kind", "recipe not a mapping"])
def test_figures_refuse_a_damaged_run_file_in_one_line_before_drawing(fixture_results, file, damage):
    """A finished run's meta.json decides whether its training curve is drawn (damaged, it is named, not read
    as 'still training'); its resolved recipe places the curve in a panel."""
    from typer.testing import CliRunner

    from explorenav.cli import app

    bad = fixture_results / "runs" / "cpu" / "il_rl_map_rgb" / file
    bad.write_text(damage)
    r = CliRunner().invoke(app, ["figures", "--results", str(fixture_results / "results"), "--houses", str(fixture_results / "houses"),
                                 "--runs", str(fixture_results / "runs"), "--out", str(fixture_results / "figs")])  # fmt: skip
    assert isinstance(r.exception, ExploreNavError) and str(r.exception).startswith(f"{bad}: ") and "\n" not in str(r.exception)
    assert not (fixture_results / "figs").exists()  # nothing drawn


@pytest.mark.parametrize("task,damage,where", [
    ("spl", lambda s: s.pop("with_exploration"), "with_exploration is missing"),
    ("spl", lambda s: s["per_house"].__setitem__("test_001", "x"), "per_house.test_001 is not an object"),
    ("spl", lambda s: s["no_exploration"]["by_radius"]["0.20"].__setitem__("spl", "high"), "no_exploration.by_radius.0.20.spl is not a number"),
    ("spl", lambda s: s.__setitem__("default_radius", "0.36"), "default_radius '0.36' has no by_radius row"),
    ("localization", lambda s: s["by_features"]["colour-layout"]["curve"]["top1"].append(None), "curve.top1 is not a list of numbers"),
    ("localization", lambda s: s["by_features"]["colour-layout"].pop("per_house"), "colour-layout.per_house is missing"),
], ids=["spl-condition", "spl-house", "spl-value", "spl-radius", "localization-curve", "localization-houses"])
def test_figures_refuse_a_damaged_downstream_summary_in_one_line(fixture_results, task, damage, where):
    from typer.testing import CliRunner

    from explorenav.cli import app

    summary = _spl(0.7712, 0.7905) if task == "spl" else _localization()
    damage(summary)
    bad = fixture_results / "results" / task / "straight" / "summary.json"
    bad.write_text(json.dumps(summary))
    r = CliRunner().invoke(app, ["figures", "--results", str(fixture_results / "results"), "--houses", str(fixture_results / "houses"),
                                 "--runs", str(fixture_results / "runs"), "--out", str(fixture_results / "figs")])  # fmt: skip
    assert isinstance(r.exception, ExploreNavError) and str(r.exception).startswith(f"{bad}: not a {task} results summary")
    assert where in str(r.exception) and "\n" not in str(r.exception) and not (fixture_results / "figs").exists()


def test_maps_tell_unexplored_inside_from_outside_and_name_the_rooms():
    from explorenav.houses.raster import house_raster, room_mask
    from explorenav.houses.topdown import MAP_COLOURS, OUTSIDE_RGB, UNSEEN_INSIDE_RGB, house_figure, map_image, rollout_figure
    from explorenav.mapping.occupancy import UNKNOWN

    house = two_rooms()
    spec = house_raster(house).spec
    labels = np.full(spec.shape, UNKNOWN, np.uint8)  # nothing seen yet
    img, inside = map_image(house, labels, spec), np.flipud(room_mask(spec, house))
    assert (img[inside] == UNSEEN_INSIDE_RGB).all() and (img[~inside] == OUTSIDE_RGB).all() and inside.any() and (~inside).any()
    poses = np.array([[1.0, 1.0, 0.0], [2.0, 1.5, 1.0]])
    fig = rollout_figure(house, labels, spec, poses, "two_rooms: frontier, 1 steps, 0.0 m² covered")
    legend = {t.get_text() for t in fig.legends[0].get_texts()}
    assert set(MAP_COLOURS) | {"path", "start", "end (arrow: heading)"} <= legend
    assert fig.axes[0].get_title().startswith("two_rooms: frontier")
    fig = house_figure(house)
    assert {room.type.replace("_", " ") for room in house.rooms} <= {t.get_text() for t in fig.axes[0].texts}


def test_a_revision_2_seed_standing_for_a_paper_curve_says_its_revision_and_seed(fixture_results, monkeypatch):
    import matplotlib.pyplot as plt

    results = fixture_results / "results"
    _write(results, "coverage", "il_rl_map_rgb_r2_s0-ppo-last", _coverage(70.0, agent="il_rl_map_rgb_r2_s0-ppo-last"))
    panels = {}
    monkeypatch.setattr(output, "save_figure", lambda fig, path: panels.setdefault(
        Path(path).stem, [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes if ax.get_legend()]))
    paper.coverage_vs_time(results, fixture_results / "figs")
    paper_panel, other_panel = panels["coverage_vs_time"][0], panels["coverage_vs_time"][-1]
    assert any(t.startswith("IL+RL Map+RGB (revision 2, seed 0) (") for t in paper_panel), paper_panel
    assert any(t.startswith("IL+RL Map+RGB (revision 1) (") for t in other_panel), other_panel  # the older run beside it
    for seed in (1, 2):  # with all its seeds, the curve is their mean and names no seed
        _write(results, "coverage", f"il_rl_map_rgb_r2_s{seed}-ppo-last", _coverage(70.0 + seed, agent=f"il_rl_map_rgb_r2_s{seed}-ppo-last"))
    panels.clear()
    paper.coverage_vs_time(results, fixture_results / "figs")
    assert "IL+RL Map+RGB (revision 2) (3 seeds × 4 ep. × 3 runs)" in panels["coverage_vs_time"][0], panels["coverage_vs_time"][0]
    plt.close("all")


def test_the_coverage_figure_draws_ablation_agents_apart_from_variants(fixture_results):
    """Three panels: the paper's curves, the ablation figure's agents, every other agent or run; the CSV
    names each row's panel."""
    results = fixture_results / "results"
    _write(results, "coverage", "rl_map-ppo-last", _coverage(40.0, agent="rl_map-ppo-last"))
    _write(results, "coverage", "oracle", _coverage(95.0, agent="oracle"))
    paper.coverage_vs_time(results, fixture_results / "figs")
    panel_of = {r["agent"]: r["panel"] for r in _rows(fixture_results / "figs" / "coverage_vs_time.csv")}
    assert panel_of["random"] == paper.COVERAGE_PANELS[0] and panel_of["il_rl_map_rgb-ppo-last"] == paper.COVERAGE_PANELS[0]
    assert panel_of["rl_map-ppo-last"] == paper.COVERAGE_PANELS[1]  # RL Map: an ablation agent
    assert panel_of["oracle"] == panel_of["frontier_tuned"] == paper.COVERAGE_PANELS[2]


def test_a_noise_line_is_one_set_of_agents_from_end_to_end(fixture_results):
    """Revision 2's sweep to 10% stands for the learned agent; revision 1's sweep with its levels past 10% is
    drawn on its own, never joined onto revision 2's line."""
    results = fixture_results / "results"
    _write(results, "noise", "il_rl_map_rgb_r2_s0-ppo-last", _coverage(150.0, ("0.00", "0.10"), agent="il_rl_map_rgb_r2_s0-ppo-last"))
    _write(results, "noise", "il_rl_map_rgb-ppo-last", _coverage(120.0, ("0.00", "0.10"), agent="il_rl_map_rgb-ppo-last"))
    _write(results, "noise_high", "il_rl_map_rgb-ppo-last", _coverage(120.0, ("0.20",), agent="il_rl_map_rgb-ppo-last"))
    paper.coverage_vs_noise(results, fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "coverage_vs_noise.csv")
    points = lambda agent: sorted(r["eta"] for r in rows if r["agent"] == agent)  # noqa: E731
    assert points("il_rl_map_rgb_r2_s0-ppo-last") == ["0.00", "0.10"]
    assert points("il_rl_map_rgb-ppo-last") == ["0.00", "0.10", "0.20"]  # its own line, whole


def test_the_doors_figure_takes_open_and_passable_from_one_set_of_agents(fixture_results):
    """Revision 2's seed with open-door results only does not replace revision 1 in the doors figure, whose
    share lost would otherwise divide revision 1's passable coverage by revision 2's open one."""
    results = fixture_results / "results"
    _write(results, "affordance", "il_rl_map_rgb-ppo-last", _coverage(20.0, agent="il_rl_map_rgb-ppo-last"))
    _write(results, "coverage", "il_rl_map_rgb_r2_s0-ppo-last", _coverage(150.0, agent="il_rl_map_rgb_r2_s0-ppo-last"))
    paper.affordance(results, fixture_results / "figs")
    rows = [r for r in _rows(fixture_results / "figs" / "affordance_mismatch.csv") if r["panel"] != "curves" or r["step"] == str(STEPS)]
    learned = {(r["panel"], r["doors"]): r["agent"] for r in rows if r["agent"].startswith("il_rl_map_rgb")}
    assert learned == {(panel, doors): "il_rl_map_rgb-ppo-last" for panel in ("curves", "coverage lost") for doors in ("open", "passable")}


def test_training_curve_panels_decision_runs_apart_and_rl_from_scratch_as_rl_only(tmp_path, monkeypatch):
    panels = {}
    monkeypatch.setattr(output, "save_figure", lambda fig, path: panels.update(
        {ax.get_title(): [t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes if ax.get_legend()}))
    runs = (("cpu/decisions/rl_lr1e-3", "scratch", 500), ("cpu/my_rl", "scratch", 500), ("cpu/my_il_rl", "some/bc/best.pt", 500),
            ("cpu/my_il_rl_long", "some/bc/best.pt", 1000))  # fmt: skip
    for run, init, max_steps in runs:
        _finished_ppo_run(tmp_path / "runs" / run, "iteration,steps,episodes,true_coverage_m2\n1,2000,4,20.0\n2,4000,8,24.0\n",
                          f"env: {{max_steps: {max_steps}}}\nmodel: {{}}\nstages:\n  - {{kind: ppo, init: {init}, reward: {{kind: coverage}}}}\n")
    training.training_curves(tmp_path / "runs", tmp_path / "figs")
    # coverage over 1000-step episodes is not drawn beside coverage over the paper's 500
    assert panels == {"IL+RL (coverage reward)": ["my_il_rl"], "RL only (coverage reward)": ["my_rl"], "decision runs (training houses)": ["rl_lr1e-3"],
                      "beyond the paper: longer training episodes": ["my_il_rl_long"]}  # fmt: skip


def test_training_curve_names_the_revision_where_a_curve_has_runs_of_two(tmp_path, monkeypatch):
    legends = {}
    monkeypatch.setattr(output, "save_figure", lambda fig, path: legends.update(
        {t.get_text(): line.get_linestyle() for ax in fig.axes if ax.get_legend() for t, line in zip(ax.get_legend().get_texts(), ax.get_legend().get_lines())}))
    for run in ("cpu/il_rl_map_rgb", "cpu/il_rl_map_rgb_r2_s0"):
        _finished_ppo_run(tmp_path / "runs" / run, "iteration,steps,episodes,true_coverage_m2\n1,2000,4,20.0\n2,4000,8,24.0\n")
    training.training_curves(tmp_path / "runs", tmp_path / "figs")
    assert legends == {"IL+RL Map+RGB (revision 1)": "-.", "IL+RL Map+RGB (revision 2, seed 0)": "-"}


def test_each_revision_of_a_curve_is_drawn_in_a_style_of_its_own(tmp_path, monkeypatch):
    # RL Map+RGB has runs of revisions 1, 2 and 3: the newest keeps the curve's style, the others get their own dashes
    dashes = {}
    monkeypatch.setattr(output, "save_figure", lambda fig, path: dashes.update(
        {line.get_label(): line._unscaled_dash_pattern for ax in fig.axes for line in ax.get_lines() if not line.get_label().startswith("_")}))
    for run in ("cpu/rl_map_rgb", "cpu/rl_map_rgb_r2_s0", "cpu/rl_map_rgb_r3_s0"):
        _finished_ppo_run(tmp_path / "runs" / run, "iteration,steps,episodes,true_coverage_m2\n1,2000,4,20.0\n2,4000,8,24.0\n",
                          "env: {max_steps: 500}\nmodel: {}\nstages:\n  - {kind: ppo, init: scratch, reward: {kind: coverage}}\n")
    training.training_curves(tmp_path / "runs", tmp_path / "figs")
    assert sorted(dashes) == ["RL Map+RGB (revision 1)", "RL Map+RGB (revision 2)", "RL Map+RGB (revision 3, seed 0)"]
    assert dashes["RL Map+RGB (revision 3, seed 0)"] == (0, None)  # solid: the curve's own style
    assert len(set(dashes.values())) == 3, dashes


def test_labels_beside_what_stands_for_their_curve_never_look_alike():
    from explorenav.figures.style import AGENT_STYLES, Palette, curve_labels

    pal = Palette()
    for curve in ("RL Map+RGB", "IL+RL Map+RGB", "IL Map+RGB", "IL+RL Curiosity"):
        others = [pal.style(label, stands_in=False) for label in curve_labels(curve)[1:]]
        assert len(set(others)) == len(others), curve
        assert AGENT_STYLES[curve] not in others and all(s.colour == AGENT_STYLES[curve].colour for s in others)


def test_every_curve_has_a_style_of_its_own():
    from explorenav.analysis.curves import CURVES
    from explorenav.figures.style import AGENT_STYLES, EXTRA_CURVES

    names = [*CURVES, *EXTRA_CURVES]
    assert [n for n in names if n not in AGENT_STYLES] == []
    styles = [AGENT_STYLES[n] for n in names]
    assert len(set(styles)) == len(styles), "two curves share a style"


def test_the_1000_step_agent_is_drawn_among_the_other_agents(fixture_results, monkeypatch):
    import matplotlib.pyplot as plt

    results = fixture_results / "results"
    _write(results, "coverage", "il_rl_map_rgb_h1000_r2-ppo-last", _coverage(80.0, agent="il_rl_map_rgb_h1000_r2-ppo-last"))
    _write(results, "noise", "il_rl_map_rgb_h1000_r2-ppo-last", _coverage(80.0, ("0.00", "0.10"), "il_rl_map_rgb_h1000_r2-ppo-last"))
    panels = {}
    monkeypatch.setattr(output, "save_figure", lambda fig, path: panels.setdefault(
        Path(path).stem, [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes if ax.get_legend()]))
    paper.coverage_vs_time(results, fixture_results / "figs")
    paper.coverage_vs_noise(results, fixture_results / "figs")
    paper_panel, other_panel = panels["coverage_vs_time"][0], panels["coverage_vs_time"][-1]
    assert not any("1000-step training" in t for t in paper_panel)
    assert any(t.startswith("IL+RL Map+RGB, 1000-step training (") for t in other_panel), other_panel
    assert any("1000-step training" in t for panel in panels["coverage_vs_noise"] for t in panel), panels["coverage_vs_noise"]
    plt.close("all")
