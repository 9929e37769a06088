"""The claims table: verdicts computed from results summaries, and what is missing named."""

from __future__ import annotations

import json

from explorenav.figures.claims import claims, write_claims
from explorenav.tasks.evaluate import RESULTS_FORMAT


def _summary(root, task, label, by_eta: dict[str, float], runs: int = 3, spread: float = 2.0, houses: list[float] | None = None):
    """A summary whose 100 benchmark episodes (20 houses x 5 starts) all end at the mean, or, with
    `houses`, at mean + houses[h] in house h."""
    d = root / task / label
    d.mkdir(parents=True, exist_ok=True)
    offsets = houses or [0.0] * 20
    finals = lambda m: {"index": list(range(100)), "runs": [[m + offsets[i // 5] for i in range(100)]] * runs}  # noqa: E731
    at = {e: {"at": {"1000": {"mean": m, "min": m - spread, "max": m + spread}}, "final_by_episode": finals(m)} for e, m in by_eta.items()}
    (d / "summary.json").write_text(json.dumps({"agent": label, "runs": runs, "by_eta": at, "format": RESULTS_FORMAT}))


def _row(rows, start):
    return next(r for r in rows if r.claim.startswith(start))


def test_order_claim_holds_fails_and_names_what_is_missing(tmp_path):
    _summary(tmp_path, "coverage", "random", {"0.00": 25.0})
    _summary(tmp_path, "coverage", "straight", {"0.00": 50.0})
    _summary(tmp_path, "coverage", "il_rl_map_rgb-ppo-last", {"0.00": 120.0})
    assert _row(claims(tmp_path), "The learned policy beats Straight").verdict.startswith("holds (paired by house")
    order = _row(claims(tmp_path), "Noise-free coverage order")
    assert order.verdict.startswith("not measured yet") and "Frontier (coverage)" in order.verdict and "IL+RL Curiosity" in order.verdict
    for label, value in (("frontier", 190.0), ("il_rl_rgb-ppo-last", 130.0), ("il_rl_curiosity-ppo-last", 40.0)):
        _summary(tmp_path, "coverage", label, {"0.00": value})
    order = _row(claims(tmp_path), "Noise-free coverage order")
    assert order.verdict == "does not hold: IL+RL Map+RGB 120.0 ≤ IL+RL RGB 130.0"
    assert "Frontier 190.0 (188.0–192.0, 3 runs)" in order.ours


def test_a_lead_in_the_means_must_hold_up_house_by_house(tmp_path):
    _summary(tmp_path, "coverage", "il_rl_map-ppo-last", {"0.00": 120.0})
    _summary(tmp_path, "coverage", "il_rl_map-bc-best", {"0.00": 70.0})
    # RL only: 4 m² lower on the mean, yet higher in 8 of the 20 houses (a 40 m² lead in 12 of them)
    _summary(tmp_path, "coverage", "rl_map-ppo-last", {"0.00": 116.0}, houses=[-40.0 / 3] * 12 + [10.0] * 8)
    row = _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;")
    assert row.verdict == "not shown: IL+RL Map / RL Map: higher in 12, lower in 8 houses (sign test p = 0.5)"
    _summary(tmp_path, "coverage", "rl_map-ppo-last", {"0.00": 116.0}, houses=[5.0] * 2 + [-0.5] * 18)
    assert _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;").verdict == "holds (paired by house, sign test p ≤ 0.0004)"
    # an older summary without per-episode finals cannot be paired: its lead is not shown
    (tmp_path / "coverage/il_rl_map-bc-best/summary.json").write_text(json.dumps(
        {"agent": "il_rl_map-bc-best", "runs": 3, "by_eta": {"0.00": {"at": {"1000": {"mean": 70.0, "min": 68.0, "max": 72.0}}}}}))  # fmt: skip
    assert _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;").verdict == "not shown: IL+RL Map / IL Map: no per-episode results to pair"


def test_a_pair_out_of_order_fails_a_claim_before_the_rest_is_measured(tmp_path):
    _summary(tmp_path, "coverage", "il_rl_map_rgb-bc-best", {"0.00": 80.0})
    assert _row(claims(tmp_path), "The RGB input helps").verdict.startswith("not measured yet: RL Map+RGB (coverage), RL Map (coverage), IL Map (coverage)")
    _summary(tmp_path, "coverage", "il_rl_map-bc-best", {"0.00": 90.0})
    assert _row(claims(tmp_path), "The RGB input helps").verdict == (
        "does not hold: IL Map+RGB 80.0 ≤ IL Map 90.0; not measured yet: RL Map+RGB (coverage), RL Map (coverage), "
        "IL+RL Map+RGB (coverage), IL+RL Map (coverage)")


def test_variance_claim_compares_run_ranges_of_rl_only_and_il_rl(tmp_path):
    for x, label in (("map_rgb", "Map+RGB"), ("rgb", "RGB"), ("map", "Map")):
        _summary(tmp_path, "coverage", f"il_rl_{x}-ppo-last", {"0.00": 100.0}, spread=2.0)
        _summary(tmp_path, "coverage", f"rl_{x}-ppo-last", {"0.00": 50.0}, spread=5.0)
    row = _row(claims(tmp_path), "RL only varies more")
    assert row.ours == "Map+RGB: RL 10.0 vs IL+RL 4.0 m²; RGB: RL 10.0 vs IL+RL 4.0 m²; Map: RL 10.0 vs IL+RL 4.0 m²"
    assert row.verdict.startswith("holds (no significance test); ranges over 3 evaluation runs")
    _summary(tmp_path, "coverage", "rl_rgb-ppo-last", {"0.00": 50.0}, spread=1.0)
    assert _row(claims(tmp_path), "RL only varies more").verdict.startswith("does not hold: RL only's range ≤ IL+RL's for RGB; ranges")


def test_noise_training_claim_is_paired_by_house(tmp_path):
    _summary(tmp_path, "noise", "il_rl_map_rgb-ppo-last", {"0.00": 118.0, "0.10": 117.0})
    row = _row(claims(tmp_path), "Training with 10% noise")
    assert row.verdict == "not measured yet: IL+RL Map+RGB, trained with 10% noise (noise, η=0.10)"
    assert row.ours == "test-time noise only 117.0 (115.0–119.0, 3 runs)"
    _summary(tmp_path, "noise", "il_rl_map_rgb_noise10-ppo-last", {"0.10": 99.0})
    assert _row(claims(tmp_path), "Training with 10% noise").verdict.startswith("holds (paired by house, sign test p ≤ ")
    # lower on the mean, yet higher in 8 of the 20 houses: not shown
    _summary(tmp_path, "noise", "il_rl_map_rgb_noise10-ppo-last", {"0.10": 99.0}, houses=[-24.0] * 12 + [27.0] * 8)
    assert _row(claims(tmp_path), "Training with 10% noise").verdict.startswith("not shown: IL+RL Map+RGB / IL+RL Map+RGB, trained with 10% noise: higher in 12, lower in 8")
    _summary(tmp_path, "noise", "il_rl_map_rgb_noise10-ppo-last", {"0.10": 121.0})
    assert _row(claims(tmp_path), "Training with 10% noise").verdict == "does not hold: trained with noise 121.0 ≥ test-time noise only 117.0"


def test_noise_claim_against_frontier(tmp_path):
    etas = {"0.00": 0, "0.04": 0, "0.06": 0, "0.08": 0, "0.10": 0}
    _summary(tmp_path, "noise", "il_rl_map_rgb-ppo-last", {e: 120.0 for e in etas})
    _summary(tmp_path, "noise", "frontier", {"0.00": 190.0, "0.04": 115.0, "0.06": 110.0, "0.08": 125.0, "0.10": 100.0})
    row = _row(claims(tmp_path), "The learned policy overtakes Frontier")
    assert row.verdict == "does not hold: learned ≤ frontier at η = 0.08"
    tuned = _row(claims(tmp_path), "Beyond the paper: the same against ExploreNav's tuned frontier")
    assert tuned.verdict.startswith("not measured yet: Frontier (tuned) (noise, η=0.04)")
    _summary(tmp_path, "noise", "frontier_tuned", {"0.00": 190.0, "0.04": 119.0, "0.06": 110.0, "0.08": 100.0, "0.10": 90.0})
    assert _row(claims(tmp_path), "Beyond the paper").verdict == "holds (paired by house, sign test p ≤ 1.9e-06)"


def test_noise_cost_claim_compares_each_agents_own_loss(tmp_path):
    _summary(tmp_path, "noise", "il_rl_map_rgb-ppo-last", {"0.00": 120.0, "0.10": 118.8})
    assert _row(claims(tmp_path), "Noise hurts Frontier").verdict.startswith("not measured yet: Frontier (noise")
    _summary(tmp_path, "noise", "frontier", {"0.00": 200.0, "0.10": 180.0})
    row = _row(claims(tmp_path), "Noise hurts Frontier")
    assert row.ours == "Frontier 200.0 → 180.0 (-10.0%; lower in 20 of 20 houses); IL+RL Map+RGB 120.0 → 118.8 (-1.0%; lower in 20 of 20 houses)"
    assert row.verdict == "holds (paired by house, sign test p ≤ 1.9e-06)"
    old = tmp_path / "noise/frontier/summary.json"
    old.write_text(json.dumps({k: v for k, v in json.loads(old.read_text()).items() if k != "format"}))  # made before fingerprints
    marked = _row(claims(tmp_path), "Noise hurts Frontier")
    assert marked.ours.endswith("[old format]") and marked.old
    assert not _row(claims(tmp_path), "The learned policy beats Straight").old  # rows that quote only current results
    _summary(tmp_path, "noise", "frontier", {"0.00": 200.0, "0.10": 199.0})  # loses 0.5%: less than the learned policy
    assert _row(claims(tmp_path), "Noise hurts Frontier").verdict == "does not hold: Frontier loses 0.5%, the learned policy 1.0%"


def _spl_summary(root, per_house: list[tuple[float, float]]):
    d = root / "spl" / "il_rl_map_rgb-ppo-last"
    d.mkdir(parents=True, exist_ok=True)
    mean = lambda k: sum(h[k] for h in per_house) / len(per_house)  # noqa: E731
    cond = lambda v: {"by_radius": {"0.20": {"spl": v}}}  # noqa: E731
    (d / "summary.json").write_text(json.dumps({
        "default_radius": "0.20", "no_exploration": cond(mean(0)), "with_exploration": cond(mean(1)),
        "per_house": {f"test_{i:03d}": {"none_spl": a, "with_spl": b} for i, (a, b) in enumerate(per_house)}}))  # fmt: skip


def test_spl_claim_needs_a_gain_in_most_houses(tmp_path):
    from explorenav.figures.claims import sign_test_p

    assert sign_test_p([1.0] * 16 + [-1.0] * 4) == 2 * sum(__import__("math").comb(20, i) for i in range(5)) / 2**20
    assert sign_test_p([0.0, 0.0]) == 1.0 and sign_test_p([1.0, -1.0]) == 1.0
    # a large mean gain from two houses of twenty, the rest a little lower: not shown
    _spl_summary(tmp_path, [(0.5, 0.99)] * 2 + [(0.8, 0.79)] * 18)
    row = _row(claims(tmp_path), "A map from exploration raises SPL")
    assert row.verdict.startswith("not shown: higher in 2, lower in 18 houses") and "higher in 2 of 20 houses" in row.ours
    _spl_summary(tmp_path, [(0.70, 0.75)] * 12 + [(0.70, 0.69)] * 8)  # more up than down, but not beyond chance
    assert _row(claims(tmp_path), "A map from exploration raises SPL").verdict == "not shown: higher in 12, lower in 8 houses (sign test p = 0.5)"
    # a small gain in 16 of 20 houses: holds, and the verdict says how small it is beside the paper's
    _spl_summary(tmp_path, [(0.70, 0.73)] * 16 + [(0.70, 0.69)] * 4)
    row = _row(claims(tmp_path), "A map from exploration raises SPL")
    assert row.verdict.startswith("holds (sign test over houses p = 0.012)") and "gain 0.02 against the paper's 0.18" in row.verdict
    _spl_summary(tmp_path, [(0.70, 0.60)] * 20)
    assert _row(claims(tmp_path), "A map from exploration raises SPL").verdict == "does not hold"


def _localization_summary(root, label, per_house: list[float]):
    """A localisation summary whose house h has top-1 success within 1 m per_house[h]."""
    d = root / "localization" / label
    d.mkdir(parents=True, exist_ok=True)
    houses = {f"test_{h:03d}": {"top1_1m": v} for h, v in enumerate(per_house)}
    top1 = sum(per_house) / len(per_house)
    (d / "summary.json").write_text(json.dumps({"by_features": {"colour-layout": {"at": {"1.0": {"top1": top1}}, "per_house": houses}}}))


def test_localization_claim_reports_what_is_measured_and_pairs_by_house(tmp_path):
    _localization_summary(tmp_path, "il_rl_map_rgb-ppo-last", [0.10] * 20)
    _localization_summary(tmp_path, "random", [0.04] * 20)
    row = _row(claims(tmp_path), "Localisation is better")
    assert row.verdict == "not measured yet: localization with curiosity (il_rl_curiosity-ppo-last)"
    assert row.ours == "learned 0.100, random 0.040 (top-1 within 1 m, colour-layout)"
    # curiosity: lower on the mean, but higher in 8 of the 20 houses
    _localization_summary(tmp_path, "il_rl_curiosity-ppo-last", [0.12] * 8 + [0.02] * 12)
    assert _row(claims(tmp_path), "Localisation is better").verdict == (
        "not shown: learned / curiosity: higher in 12, lower in 8 houses (sign test p = 0.5)")
    _localization_summary(tmp_path, "il_rl_curiosity-ppo-last", [0.06] * 20)
    assert _row(claims(tmp_path), "Localisation is better").verdict.startswith("holds (paired by house")
    _localization_summary(tmp_path, "il_rl_curiosity-ppo-last", [0.2] * 20)
    assert _row(claims(tmp_path), "Localisation is better").verdict == "does not hold: learned ≤ curiosity"


def test_write_claims_writes_markdown_and_csv(tmp_path):
    paths = write_claims(tmp_path / "results", tmp_path / "out")
    assert [p.name for p in paths] == ["claims.md", "claims.csv"]
    csv_rows = (tmp_path / "out/claims.csv").read_text().splitlines()
    assert csv_rows[0] == "claim,paper,ours,verdict" and len(csv_rows) == 1 + len(claims(tmp_path / "results"))
    assert all("not measured yet" in r for r in csv_rows[1:])
    assert "[old format]" not in (tmp_path / "out/claims.md").read_text()  # its legend only where a row is marked
    _summary(tmp_path / "results", "noise", "frontier", {"0.00": 200.0, "0.10": 180.0})
    _summary(tmp_path / "results", "noise", "il_rl_map_rgb-ppo-last", {"0.00": 120.0, "0.10": 118.8})
    old = tmp_path / "results/noise/frontier/summary.json"
    old.write_text(json.dumps({k: v for k, v in json.loads(old.read_text()).items() if k != "format"}))
    write_claims(tmp_path / "results", tmp_path / "out")
    assert "[old format]: from results made before" in (tmp_path / "out/claims.md").read_text()


def test_legends_use_the_papers_names():
    from explorenav.figures.paper import _counts, legend_name

    assert legend_name("il_rl_map_rgb-ppo-last") == "IL+RL Map+RGB" and legend_name("il_rl_map_rgb-bc-best") == "IL Map+RGB"
    assert legend_name("frontier") == "Frontier (paper)" and legend_name("frontier_tuned").startswith("Frontier (tuned")
    assert legend_name("my_run-ppo-last") == "my_run-ppo-last"  # an unknown run keeps its label
    assert _counts(100, 1) == "100 ep. × 1 run" and _counts(None, 3) == "3 runs"
