"""`explorenav figures` on small fixture results: every file written, and what the figures plot."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from conftest import box_room, two_rooms

import explorenav.figures.paper as paper
from explorenav.figures.downstream import PAPER_ROW, draw_downstream_figures
from explorenav.io import canonical_json, write_text_atomic

REPO = Path(__file__).resolve().parents[1]
STEPS = 20  # episode length of the fixture results and of the map snapshots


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
    return {"by_features": {"colour-layout": {"houses": 2, "queries": 10, "curve": curve}}}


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
    metrics = tmp_path / "runs" / "cpu" / "il_rl_map_rgb" / "ppo" / "metrics.csv"
    metrics.parent.mkdir(parents=True)
    metrics.write_text("iteration,steps,episodes,true_coverage_m2\n1,2000,4,20.0\n2,4000,8,24.0\n")
    (metrics.parent.parent / "meta.json").write_text('{"stages": {"ppo": {"status": "done"}}}')  # a finished stage: drawn
    return tmp_path


def _rows(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_every_figure_is_written(fixture_results, monkeypatch):
    root = fixture_results
    monkeypatch.setattr(paper, "SNAPSHOT_CHECKPOINT", root / "absent.pt")  # frontier: no torch, fast
    monkeypatch.setattr(paper, "SNAPSHOT_STEPS", STEPS)
    out = root / "figs"
    status = {**paper.make_all(root / "results", root / "houses", [root / "runs"], out), **draw_downstream_figures(root / "results", out)}
    assert not [v for v in status.values() if isinstance(v, str)], status
    figures = ("coverage_vs_time", "coverage_vs_noise", "affordance_mismatch", "ablations", "house_layouts", "house_area_histogram", "map_snapshots", "policy_inputs",
               "training_curve", "localization_success", "spl_table")  # fmt: skip
    for name in figures:
        for ext in ("png", "pdf", "csv"):
            assert (out / f"{name}.{ext}").stat().st_size > 0, f"{name}.{ext}"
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


def test_affordance_pairs_open_and_passable(fixture_results):
    paper.affordance(fixture_results / "results", fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "affordance_mismatch.csv")
    doors = {(r["agent"], r["doors"]) for r in rows}
    assert doors == {("frontier_tuned", "open"), ("frontier_tuned", "passable"), ("straight", "open"), ("straight", "passable")}
    assert [r["step"] for r in rows if r["agent"] == "straight" and r["doors"] == "open"] == ["not measured"]
    assert sum(r["agent"] == "frontier_tuned" and r["doors"] == "open" for r in rows) == STEPS + 1


def test_spl_table_has_the_papers_row(fixture_results):
    draw_downstream_figures(fixture_results / "results", fixture_results / "figs")
    rows = _rows(fixture_results / "figs" / "spl_table.csv")
    assert {r["condition"]: float(r["spl"]) for r in rows if r["agent"] == PAPER_ROW} == {"no_exploration": 0.69, "with_exploration": 0.87}
    assert {r["agent"] for r in rows} == {"straight", "frontier_tuned", PAPER_ROW}


@pytest.mark.skipif(not (REPO / paper.SNAPSHOT_CHECKPOINT).is_file(), reason="the shipped checkpoint is not in this checkout")
def test_snapshots_show_the_shipped_learned_agent(fixture_results, monkeypatch):
    monkeypatch.setattr(paper, "SNAPSHOT_CHECKPOINT", REPO / paper.SNAPSHOT_CHECKPOINT)  # wherever pytest runs
    paths = paper.map_snapshots(fixture_results / "houses", fixture_results / "figs", steps=10)
    assert len(paths) == 6
    assert {r["agent"] for r in _rows(fixture_results / "figs" / "map_snapshots.csv")} == {"il_rl_map_rgb-ppo-last"}
