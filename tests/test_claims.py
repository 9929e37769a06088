"""The claims table: verdicts computed from results summaries, and what is missing named."""

from __future__ import annotations

import json

import explorenav.analysis.curves as curves
from explorenav.analysis.claims import claims, write_claims


def _summary(root, task, label, by_eta: dict[str, float], runs: int = 3, spread: float = 2.0, houses: list[float] | None = None):
    """A summary whose 100 benchmark episodes (20 houses x 5 starts) all end at the mean, or, with
    `houses`, at mean + houses[h] in house h."""
    d = root / task / label
    d.mkdir(parents=True, exist_ok=True)
    offsets = houses or [0.0] * 20
    finals = lambda m: {"index": list(range(100)), "runs": [[m + offsets[i // 5] for i in range(100)]] * runs}  # noqa: E731
    at = {e: {"at": {"1000": {"mean": m, "min": m - spread, "max": m + spread}}, "final_by_episode": finals(m)} for e, m in by_eta.items()}
    (d / "summary.json").write_text(json.dumps({"agent": label, "runs": runs, "by_eta": at}))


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
    assert order.verdict == "does not hold: IL+RL Map+RGB / IL+RL RGB: higher in 0, lower in 20 houses (sign test p = 1.9e-06)"
    assert "Frontier 190.0 (188.0–192.0, 3 runs)" in order.ours
    assert order.rule.startswith("per house, final coverage: Frontier > IL+RL Map+RGB, IL+RL Map+RGB > IL+RL RGB")


def test_a_lead_in_the_means_that_is_not_significant_is_not_shown(tmp_path):
    _summary(tmp_path, "coverage", "il_rl_map-ppo-last", {"0.00": 120.0})
    _summary(tmp_path, "coverage", "il_rl_map-bc-best", {"0.00": 70.0})
    # RL only 4 m² lower on the mean, yet higher in 8 of the 20 houses: the lead is not shown
    _summary(tmp_path, "coverage", "rl_map-ppo-last", {"0.00": 116.0}, houses=[-40.0 / 3] * 12 + [10.0] * 8)
    row = _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;")
    assert row.verdict == "not shown: IL+RL Map / RL Map: higher in 12, lower in 8 houses (sign test p = 0.5)"
    _summary(tmp_path, "coverage", "rl_map-ppo-last", {"0.00": 116.0}, houses=[5.0] * 2 + [-0.5] * 18)
    assert _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;").verdict == "holds (paired by house, sign test p ≤ 0.0004)"
    # a summary without per-episode finals cannot be paired: its lead is not shown
    (tmp_path / "coverage/il_rl_map-bc-best/summary.json").write_text(json.dumps(
        {"agent": "il_rl_map-bc-best", "runs": 3, "by_eta": {"0.00": {"at": {"1000": {"mean": 70.0, "min": 68.0, "max": 72.0}}}}}))  # fmt: skip
    assert _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;").verdict == "not shown: IL+RL Map / IL Map: no per-episode results to pair"


def test_a_mean_behind_that_is_not_significant_is_not_shown_either(tmp_path):
    """The same standard in both directions: a lower mean fails a claim only when the reverse is shown."""
    _summary(tmp_path, "coverage", "il_rl_map-ppo-last", {"0.00": 100.0})
    _summary(tmp_path, "coverage", "il_rl_map-bc-best", {"0.00": 70.0})
    # RL only 2 m² higher on the mean (106.5 in 8 houses), yet lower than IL+RL (99) in the other 12
    _summary(tmp_path, "coverage", "rl_map-ppo-last", {"0.00": 102.0}, houses=[-3.0] * 12 + [4.5] * 8)
    row = _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;")
    assert row.verdict == "not shown: IL+RL Map / RL Map: higher in 12, lower in 8 houses (sign test p = 0.5)"
    _summary(tmp_path, "coverage", "rl_map-ppo-last", {"0.00": 102.0}, houses=[1.0] * 17 + [-5.0] * 3)
    assert _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map;").verdict == (
        "does not hold: IL+RL Map / RL Map: higher in 3, lower in 17 houses (sign test p = 0.0026)")


def test_a_pair_shown_reversed_fails_a_claim_before_the_rest_is_measured(tmp_path):
    _summary(tmp_path, "coverage", "il_rl_map_rgb-bc-best", {"0.00": 80.0})
    assert _row(claims(tmp_path), "The RGB input helps").verdict.startswith("not measured yet: RL Map+RGB (coverage), RL Map (coverage), IL Map (coverage)")
    _summary(tmp_path, "coverage", "il_rl_map-bc-best", {"0.00": 90.0})
    assert _row(claims(tmp_path), "The RGB input helps").verdict == (
        "does not hold: IL Map+RGB / IL Map: higher in 0, lower in 20 houses (sign test p = 1.9e-06); not measured yet: "
        "RL Map+RGB (coverage), RL Map (coverage), IL+RL Map+RGB (coverage), IL+RL Map (coverage)")


def _seeds(root, run: str, stage: str, means: list[float], houses: list[float] | None = None):
    for k, m in enumerate(means):
        _summary(root, "coverage", f"{run}_s{k}-{stage}", {"0.00": m}, houses=houses)


def test_seeded_curves_are_judged_on_the_mean_over_seeds_and_say_so(tmp_path):
    _summary(tmp_path, "coverage", "il_rl_map_rgb-ppo-last", {"0.00": 100.0})
    _summary(tmp_path, "coverage", "il_rl_map_rgb-bc-best", {"0.00": 90.0})
    _summary(tmp_path, "coverage", "rl_map_rgb-ppo-last", {"0.00": 60.0})
    row = _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map+RGB;")
    assert "compares" not in row.verdict and "IL+RL Map+RGB 100.0 (98.0–102.0, 3 runs)" in row.ours
    _seeds(tmp_path, "il_rl_map_rgb_r2", "ppo-last", [110.0, 120.0])  # two of three seeds: revision 2's seed 0 stands alone
    row = _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map+RGB;")
    assert "IL+RL Map+RGB 110.0 (108.0–112.0, 3 runs)" in row.ours and "IL+RL Map+RGB (revision 2, 1 seed)" in row.verdict
    _seeds(tmp_path, "il_rl_map_rgb_r2", "ppo-last", [110.0, 120.0, 130.0])
    row = _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map+RGB;")
    assert "IL+RL Map+RGB 120.0 (3 seeds: 110.0, 120.0, 130.0; 3 runs each)" in row.ours
    assert row.verdict.startswith("holds") and row.verdict.endswith(
        "; compares IL+RL Map+RGB (revision 2, 3 seeds), IL Map+RGB (revision 1, 1 seed), RL Map+RGB (revision 1, 1 seed)")
    # per house, the mean over seeds: one seed far ahead in a house does not decide it alone
    _seeds(tmp_path, "il_rl_map_rgb_r2", "ppo-last", [80.0, 80.0, 80.0], houses=[40.0] * 4 + [-10.0] * 16)
    assert _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map+RGB;").verdict.startswith(
        "does not hold: IL+RL Map+RGB / IL Map+RGB: higher in 4, lower in 16 houses")


def test_variance_claim_needs_training_seeds_then_compares_their_spread(tmp_path):
    for x in ("map_rgb", "rgb", "map"):
        _summary(tmp_path, "coverage", f"il_rl_{x}-ppo-last", {"0.00": 100.0}, spread=2.0)
        _summary(tmp_path, "coverage", f"rl_{x}-ppo-last", {"0.00": 50.0}, spread=9.0)
    row = _row(claims(tmp_path), "RL only varies more")
    assert row.verdict.startswith("not tested: needs 3 training seeds of RL only and IL+RL (seeds: RL Map+RGB 1,")
    _seeds(tmp_path, "il_rl_map_rgb_r2", "ppo-last", [100.0, 101.0, 102.0])
    _seeds(tmp_path, "rl_map_rgb_r3", "ppo-last", [40.0, 60.0, 80.0])
    row = _row(claims(tmp_path), "RL only varies more")
    assert row.ours == "Map+RGB: per-seed range RL 40.0 vs IL+RL 2.0 m²"
    assert row.verdict == ("holds: Map+RGB: RL only's variance larger (F test p = 0.005); not tested for RGB, Map (one seed); "
                           "compares RL Map+RGB (revision 3, 3 seeds), IL+RL Map+RGB (revision 2, 3 seeds)")
    _seeds(tmp_path, "rl_map_rgb_r3", "ppo-last", [57.0, 60.0, 63.0])  # wider, but not beyond chance with 3 seeds
    assert _row(claims(tmp_path), "RL only varies more").verdict.startswith("not shown: Map+RGB: RL only's variance larger (F test p = 0.")
    _seeds(tmp_path, "rl_map_rgb_r3", "ppo-last", [60.0, 60.05, 60.1])
    assert _row(claims(tmp_path), "RL only varies more").verdict.startswith("does not hold: Map+RGB: RL only's variance smaller (F test p = 0.005")


def test_noise_training_claim_judges_the_share_kept_paired_by_house(tmp_path):
    _summary(tmp_path, "noise", "il_rl_map_rgb-ppo-last", {"0.00": 118.0, "0.10": 117.0})
    row = _row(claims(tmp_path), "Training with 10% noise")
    assert row.verdict == "not measured yet: IL+RL Map+RGB, trained with 10% noise (noise, η=0.10)"
    assert row.ours == "trained without noise 117.0 (115.0–119.0, 3 runs)" and "0.84 × trained without" in row.rule
    _summary(tmp_path, "noise", "il_rl_map_rgb_noise10-ppo-last", {"0.10": 105.0})  # 90% kept, in every house
    row = _row(claims(tmp_path), "Training with 10% noise")
    assert row.verdict.startswith("holds (paired by house, sign test p ≤ ") and row.ours.endswith("; 90% kept")
    _summary(tmp_path, "noise", "il_rl_map_rgb_noise10-ppo-last", {"0.10": 80.0})  # 68% kept
    assert _row(claims(tmp_path), "Training with 10% noise").verdict.startswith("does not hold: trained with noise / 0.84 × without: higher in 0, lower in 20")
    # 84% kept on the mean, above in 8 houses, below in 12: not shown
    _summary(tmp_path, "noise", "il_rl_map_rgb_noise10-ppo-last", {"0.10": 98.3}, houses=[3.0] * 8 + [-2.0] * 12)
    assert _row(claims(tmp_path), "Training with 10% noise").verdict.startswith("not shown: trained with noise / 0.84 × without: higher in 8, lower in 12")


def test_noise_claim_against_frontier(tmp_path):
    etas = {"0.00": 0, "0.04": 0, "0.06": 0, "0.08": 0, "0.10": 0}
    _summary(tmp_path, "noise", "il_rl_map_rgb-ppo-last", {e: 120.0 for e in etas})
    _summary(tmp_path, "noise", "frontier", {"0.00": 190.0, "0.04": 115.0, "0.06": 110.0, "0.08": 125.0, "0.10": 100.0})
    row = _row(claims(tmp_path), "The learned policy overtakes Frontier")
    assert row.verdict == "does not hold: η=0.08: learned / Frontier: higher in 0, lower in 20 houses (sign test p = 1.9e-06)"
    tuned = _row(claims(tmp_path), "Beyond the paper: the same against ExploreNav's tuned frontier")
    assert tuned.verdict.startswith("not measured yet: Frontier (tuned) (noise, η=0.04)")
    _summary(tmp_path, "noise", "frontier_tuned", {"0.00": 190.0, "0.04": 119.0, "0.06": 110.0, "0.08": 100.0, "0.10": 90.0})
    assert _row(claims(tmp_path), "Beyond the paper").verdict == "holds (paired by house, sign test p ≤ 1.9e-06)"


def test_noise_cost_claim_pairs_each_agents_loss_by_house(tmp_path):
    _summary(tmp_path, "noise", "il_rl_map_rgb-ppo-last", {"0.00": 120.0, "0.10": 118.8})
    assert _row(claims(tmp_path), "Noise hurts Frontier").verdict.startswith("not measured yet: Frontier (noise")
    _summary(tmp_path, "noise", "frontier", {"0.00": 200.0, "0.10": 180.0})
    row = _row(claims(tmp_path), "Noise hurts Frontier")
    assert row.ours == "Frontier 200.0 → 180.0 m² (-10%); IL+RL Map+RGB 120.0 → 118.8 m² (-1%)"
    assert row.verdict == "holds (paired by house, sign test p ≤ 1.9e-06)"
    _summary(tmp_path, "noise", "frontier", {"0.00": 200.0, "0.10": 199.0})  # loses 0.5%: less than the learned policy
    assert _row(claims(tmp_path), "Noise hurts Frontier").verdict.startswith("does not hold: Frontier's loss / IL+RL Map+RGB's: higher in 0, lower in 20")


def test_doors_claim_pairs_the_coverage_lost_and_keeps_the_agent_that_never_saw_doors(tmp_path):
    for task, values in (("coverage", (200.0, 120.0, 110.0)), ("affordance", (30.0, 100.0, 30.0))):
        for label, v in zip(("frontier", "il_rl_map_rgb_doors_r2-ppo-last", "il_rl_map_rgb-ppo-last"), values):
            _summary(tmp_path, task, label, {"0.00": v})
    trained = _row(claims(tmp_path), "Doors drawn but passable")
    assert trained.verdict.startswith("holds (paired by house") and "revision 2" in trained.verdict  # 85% lost against 17%
    never = _row(claims(tmp_path), "The same, with the learned policy that never saw")
    assert never.verdict.startswith("does not hold: Frontier's loss / 2 × IL+RL Map+RGB's")  # 85% against 73%
    assert "2 × IL+RL Map+RGB's" in never.rule
    # beside each verdict, how the two compare with the doors drawn: the door agent ahead, the other level with Frontier
    assert trained.ours.endswith("with doors drawn, IL+RL Map+RGB, trained with doors / Frontier: higher in 20, lower in 0 houses (sign test p = 1.9e-06)")
    assert never.ours.endswith("with doors drawn, IL+RL Map+RGB / Frontier: higher in 0, lower in 0 houses (sign test p = 1)")


def _spl_summary(root, per_house: list[tuple[float, float]], label: str = "il_rl_map_rgb-ppo-last"):
    d = root / "spl" / label
    d.mkdir(parents=True, exist_ok=True)
    mean = lambda k: sum(h[k] for h in per_house) / len(per_house)  # noqa: E731
    cond = lambda v: {"by_radius": {"0.20": {"spl": v, "success_rate": 0.9, "path_ratio_mean": 1.1}}}  # noqa: E731
    (d / "summary.json").write_text(json.dumps({
        "houses": len(per_house), "queries": 5, "max_steps": 500,
        "default_radius": "0.20", "no_exploration": cond(mean(0)), "with_exploration": cond(mean(1)),
        "per_house": {f"test_{i:03d}": {"none_spl": a, "with_spl": b} for i, (a, b) in enumerate(per_house)}}))  # fmt: skip


def test_spl_claim_needs_a_gain_in_most_houses(tmp_path):
    from explorenav.stats import sign_test_p

    assert sign_test_p([1.0] * 16 + [-1.0] * 4) == 2 * sum(__import__("math").comb(20, i) for i in range(5)) / 2**20
    assert sign_test_p([0.0, 0.0]) == 1.0 and sign_test_p([1.0, -1.0]) == 1.0
    # a large mean gain from two houses of twenty, the rest a little lower: not shown
    _spl_summary(tmp_path, [(0.5, 0.99)] * 2 + [(0.8, 0.79)] * 18)  # a mean gain from two houses, lower in 18: reversed
    row = _row(claims(tmp_path), "A map from exploration raises SPL")
    assert row.verdict.startswith("does not hold: with exploration / without: higher in 2, lower in 18 houses") and "higher in 2 of 20 houses" in row.ours
    assert row.ours.endswith("; agents: learned = IL+RL Map+RGB (revision 1, 1 seed)")
    _spl_summary(tmp_path, [(0.70, 0.75)] * 12 + [(0.70, 0.69)] * 8)  # more up than down, but not beyond chance
    assert _row(claims(tmp_path), "A map from exploration raises SPL").verdict == (
        "not shown: with exploration / without: higher in 12, lower in 8 houses (sign test p = 0.5)")
    # a small gain in 16 of 20 houses: holds, and the verdict says how small it is beside the paper's
    _spl_summary(tmp_path, [(0.70, 0.73)] * 16 + [(0.70, 0.69)] * 4)
    row = _row(claims(tmp_path), "A map from exploration raises SPL")
    assert row.verdict.startswith("holds (paired by house, sign test p ≤ 0.012)") and "gain 0.02 against the paper's 0.18" in row.verdict
    _spl_summary(tmp_path, [(0.70, 0.60)] * 20)
    assert _row(claims(tmp_path), "A map from exploration raises SPL").verdict.startswith("does not hold: with exploration / without: higher in 0")


def _localization_summary(root, label, per_house: list[float]):
    """A localisation summary whose house h has top-1 success within 1 m per_house[h]."""
    d = root / "localization" / label
    d.mkdir(parents=True, exist_ok=True)
    houses = {f"test_{h:03d}": {"top1_1m": v} for h, v in enumerate(per_house)}
    top1 = sum(per_house) / len(per_house)
    at = {"1.0": {"top1": top1, "top5": top1}, "2.0": {"top1": top1, "top5": top1}}
    curve = {"thresholds_m": [1.0], "top1": [top1], "top5": [top1]}
    (d / "summary.json").write_text(json.dumps({"by_features": {"colour-layout": {
        "houses": len(per_house), "queries": 5, "explore_coverage_m2_mean": 50.0, "curve": curve, "at": at, "per_house": houses}}}))


def test_localization_claim_reports_what_is_measured_and_pairs_by_house(tmp_path):
    _localization_summary(tmp_path, "il_rl_map_rgb-ppo-last", [0.10] * 20)
    _localization_summary(tmp_path, "random", [0.04] * 20)
    row = _row(claims(tmp_path), "Localisation is better")
    assert row.verdict == "not measured yet: localization with curiosity (IL+RL Curiosity)"
    assert row.ours == ("learned 0.100, random 0.040 (top-1 within 1 m, colour-layout); "
                        "agents: learned = IL+RL Map+RGB (revision 1, 1 seed)")  # the revision it judges, whatever the coverage rows judge
    # curiosity: lower on the mean, but higher in 8 of the 20 houses
    _localization_summary(tmp_path, "il_rl_curiosity-ppo-last", [0.12] * 8 + [0.02] * 12)
    assert _row(claims(tmp_path), "Localisation is better").verdict == (
        "not shown: learned / curiosity: higher in 12, lower in 8 houses (sign test p = 0.5)")
    _localization_summary(tmp_path, "il_rl_curiosity-ppo-last", [0.06] * 20)
    assert _row(claims(tmp_path), "Localisation is better").verdict.startswith("holds (paired by house")
    _localization_summary(tmp_path, "il_rl_curiosity-ppo-last", [0.2] * 20)
    assert _row(claims(tmp_path), "Localisation is better").verdict == (
        "does not hold: learned / curiosity: higher in 0, lower in 20 houses (sign test p = 1.9e-06)")


def test_downstream_rows_judge_the_newest_revision_on_its_seeds(tmp_path):
    # revision 1's single runs, then revision 2's seed 0 alone: seed 0 stands for the curve
    _spl_summary(tmp_path, [(0.70, 0.60)] * 20)
    _spl_summary(tmp_path, [(0.70, 0.80)] * 20, "il_rl_map_rgb_r2_s0-ppo-last")
    row = _row(claims(tmp_path), "A map from exploration raises SPL")
    assert row.verdict.startswith("holds") and row.ours.endswith("agents: learned = IL+RL Map+RGB (revision 2, 1 seed)")
    # all three seeds: judged per house on the mean over seeds (a lead in seed 0 alone, undone by seeds 1 and 2)
    _spl_summary(tmp_path, [(0.70, 0.65)] * 20, "il_rl_map_rgb_r2_s1-ppo-last")
    _spl_summary(tmp_path, [(0.70, 0.62)] * 20, "il_rl_map_rgb_r2_s2-ppo-last")
    row = _row(claims(tmp_path), "A map from exploration raises SPL")
    assert row.ours.startswith("SPL 0.70 without, 0.69 with (3 seeds: 0.80, 0.65, 0.62) (-0.01;")
    assert row.ours.endswith("agents: learned = IL+RL Map+RGB (revision 2, 3 seeds)")
    assert row.verdict.startswith("does not hold: with exploration / without: higher in 0, lower in 20 houses")
    # a seed over other houses: nothing to pair, never a verdict from part of the seeds
    _spl_summary(tmp_path, [(0.70, 0.62)] * 19, "il_rl_map_rgb_r2_s2-ppo-last")
    assert "no per-episode results to pair" in _row(claims(tmp_path), "A map from exploration raises SPL").verdict
    # localisation: revision 2's seeds and curiosity revision 2 stand for their curves once they have results
    for label, value in (("il_rl_map_rgb-ppo-last", 0.02), ("il_rl_curiosity-ppo-last", 0.20), ("random", 0.04),
                         ("il_rl_map_rgb_r2_s0-ppo-last", 0.10), ("il_rl_map_rgb_r2_s1-ppo-last", 0.12),
                         ("il_rl_map_rgb_r2_s2-ppo-last", 0.11), ("il_rl_curiosity_r2-ppo-last", 0.05)):
        _localization_summary(tmp_path, label, [value] * 20)
    row = _row(claims(tmp_path), "Localisation is better")
    assert row.ours == ("learned 0.110 (3 seeds: 0.100, 0.120, 0.110), curiosity 0.050, random 0.040 (top-1 within 1 m, colour-layout); "
                        "agents: learned = IL+RL Map+RGB (revision 2, 3 seeds), curiosity = IL+RL Curiosity (revision 2, 1 seed)")
    assert row.verdict.startswith("holds (paired by house")


def test_write_claims_writes_markdown_and_csv(tmp_path):
    paths = write_claims(tmp_path / "results", tmp_path / "out")
    assert [p.name for p in paths] == ["claims.md", "claims.csv"]
    csv_rows = (tmp_path / "out/claims.csv").read_text().splitlines()
    assert csv_rows[0] == "claim,paper,ours,verdict,rule" and len(csv_rows) == 1 + len(claims(tmp_path / "results"))
    assert all("not measured yet" in r or "not tested" in r for r in csv_rows[1:])
    md = (tmp_path / "out/claims.md").read_text()
    assert "| claim | paper | ExploreNav | verdict | rule |" in md and "docs/claims.md" in md


def test_legends_use_the_papers_names():
    from explorenav.figures.paper import _counts
    from explorenav.figures.style import legend_name

    assert legend_name("il_rl_map_rgb-ppo-last") == "IL+RL Map+RGB" and legend_name("il_rl_map_rgb-bc-best") == "IL Map+RGB"
    assert legend_name("frontier") == "Frontier (paper)" and legend_name("frontier_tuned").startswith("Frontier (tuned")
    assert legend_name("my_run-ppo-last") == "my_run-ppo-last"  # an unknown run keeps its label
    assert _counts(100, 1) == "100 ep. × 1 run" and _counts(None, 3) == "3 runs"


def test_horizon_rows_pair_the_1000_step_agent_with_il_rl_and_frontier(tmp_path):
    for label, m in (("il_rl_map_rgb-ppo-last", 120.0), ("frontier", 200.0)):
        _summary(tmp_path, "coverage", label, {"0.00": m})
    row = _row(claims(tmp_path), "Beyond the paper: training on 1000-step episodes")
    assert row.verdict == "not measured yet: IL+RL Map+RGB, 1000-step training (coverage)"
    _summary(tmp_path, "coverage", "il_rl_map_rgb_h1000_r2-ppo-last", {"0.00": 140.0})  # 20 of the gap of 80: 25%
    row = _row(claims(tmp_path), "Beyond the paper: training on 1000-step episodes")
    assert row.verdict.startswith("holds (paired by house") and "compares IL+RL Map+RGB, 1000-step training (revision 2, 1 seed)" in row.verdict
    assert row.verdict.endswith("IL+RL Map+RGB (revision 1, 1 seed), Frontier (baseline)")  # nothing trained: no revision
    _summary(tmp_path, "noise", "il_rl_map_rgb_h1000_r2-ppo-last", {"0.00": 140.0, "0.10": 138.0})
    _summary(tmp_path, "noise", "frontier", {"0.00": 200.0, "0.10": 180.0})
    noise_cost = _row(claims(tmp_path), "Beyond the paper: noise hurts Frontier more")
    assert noise_cost.verdict.endswith("compares Frontier (baseline), IL+RL Map+RGB, 1000-step training (revision 2, 1 seed)")
    assert row.ours.endswith("closes 25% of the gap to Frontier at 1000 steps (median over houses 25%)")
    assert "at 500 steps" not in row.ours  # summaries without per-episode values at 500 are not paired there
    for label, m500 in (("il_rl_map_rgb-ppo-last", 90.0), ("il_rl_map_rgb_h1000_r2-ppo-last", 85.0)):
        path = tmp_path / "coverage" / label / "summary.json"
        s = json.loads(path.read_text())
        s["by_eta"]["0.00"]["at_by_episode"] = {"500": [[m500] * 100] * 3}
        s["by_eta"]["0.00"]["at"]["500"] = {"mean": m500, "min": m500, "max": m500}
        path.write_text(json.dumps(s))
    row = _row(claims(tmp_path), "Beyond the paper: training on 1000-step episodes")
    assert "; at 500 steps, IL+RL Map+RGB, 1000-step training / IL+RL Map+RGB: higher in 0, lower in 20 houses" in row.ours
    assert row.verdict.startswith("holds")  # the verdict is the lead at 1000 steps
    # a lead of 2 m² on the mean from 12 houses of 20 is not shown
    _summary(tmp_path, "coverage", "il_rl_map_rgb_h1000_r2-ppo-last", {"0.00": 122.0}, houses=[5.0] * 12 + [-4.5] * 8)
    assert _row(claims(tmp_path), "Beyond the paper: training on 1000-step").verdict.startswith("not shown: IL+RL Map+RGB, 1000-step training / IL+RL Map+RGB: higher in 12, lower in 8")


def test_crossing_row_holds_at_the_first_level_shown_after_the_correction_for_three_levels(tmp_path):
    start = "Beyond the paper: past the paper's sweep"
    _summary(tmp_path, "noise_high", "frontier", {"0.15": 160.0, "0.20": 150.0, "0.30": 120.0}, runs=1)
    assert _row(claims(tmp_path), start).verdict.startswith("not measured yet: IL+RL Map+RGB, 1000-step training (noise_high, η=0.15)")
    # behind by the same test at every level: does not hold
    _summary(tmp_path, "noise_high", "il_rl_map_rgb_h1000_r2-ppo-last", {"0.15": 140.0, "0.20": 135.0, "0.30": 110.0}, runs=1)
    assert _row(claims(tmp_path), start).verdict.startswith("does not hold: η=0.15: learned / Frontier: higher in 0, lower in 20")
    # ahead at 30% in 15 houses of 20: p = 0.041, shown at 0.05 but not at 0.05 / 3
    _summary(tmp_path, "noise_high", "il_rl_map_rgb_h1000_r2-ppo-last", {"0.15": 140.0, "0.20": 135.0, "0.30": 120.0}, runs=1, houses=[1.0] * 15 + [-3.0] * 5)
    row = _row(claims(tmp_path), start)
    assert row.verdict.startswith("not shown: ") and "η=0.30: learned / Frontier: higher in 15, lower in 5 houses (sign test p = 0.041)" in row.verdict
    # ahead at 20% and 30% in 16 of 20 (p = 0.012 < 0.0167): holds from 20%
    _summary(tmp_path, "noise_high", "il_rl_map_rgb_h1000_r2-ppo-last", {"0.15": 140.0, "0.20": 150.0, "0.30": 120.0}, runs=1, houses=[1.0] * 16 + [-3.0] * 4)
    assert _row(claims(tmp_path), start).verdict.startswith("holds from η = 0.20 (paired by house, sign test p = 0.012 < 0.0167)")


def test_a_row_reads_one_set_of_agents_across_its_tasks(tmp_path):
    """The doors row's learned agent: revision 2's seed in both tasks only once it has both, else revision 1 in both."""
    for task, values in (("coverage", (200.0, 110.0)), ("affordance", (30.0, 30.0))):
        for label, v in zip(("frontier", "il_rl_map_rgb-ppo-last"), values):
            _summary(tmp_path, task, label, {"0.00": v})
    _seeds(tmp_path, "il_rl_map_rgb_r2", "ppo-last", [150.0, 150.0, 150.0])  # coverage only: no affordance for the seeds
    never = _row(claims(tmp_path), "The same, with the learned policy that never saw")
    assert "IL+RL Map+RGB 110.0 → 30.0 m²" in never.ours and "compares" not in never.verdict
    assert "IL+RL Map+RGB 150.0" in _row(claims(tmp_path), "IL+RL beats IL only and RL only (Map+RGB;").ours


def test_input_rows_pair_each_paradigm_at_one_recipe_revision(tmp_path, monkeypatch):
    """An input ablation holds the learner fixed: RL Map+RGB's revision 2 is not paired with revision 1's RL Map."""
    _summary(tmp_path, "coverage", "rl_map_rgb-ppo-last", {"0.00": 60.0})
    _summary(tmp_path, "coverage", "rl_map-ppo-last", {"0.00": 59.0}, houses=[1.0] * 10 + [-1.0] * 10)
    _summary(tmp_path, "coverage", "rl_map_rgb_r2_s0-ppo-last", {"0.00": 40.0})
    row = _row(claims(tmp_path), "The RGB input helps")
    assert row.ours.startswith("revision 1: RL Map+RGB 60.0 (58.0–62.0, 3 runs); RL Map 59.0")
    assert "(RL Map+RGB revision 2 not paired: RL Map has none)" in row.ours
    _summary(tmp_path, "coverage", "rl_map_rgb_r3_s0-ppo-last", {"0.00": 45.0})  # two newer revisions: named once
    assert "(RL Map+RGB revisions 2, 3 not paired: RL Map has none)" in _row(claims(tmp_path), "The RGB input helps").ours
    assert row.verdict.startswith("not measured yet:") and "RL Map+RGB / RL Map" not in row.verdict  # 10 up, 10 down: no reverse
    assert row.rule.startswith("per house, final coverage, each pair at one recipe revision")
    # once RL Map has a revision 2, the pair moves to it, and its reverse is shown there
    _summary(tmp_path, "coverage", "rl_map_r2-ppo-last", {"0.00": 70.0})
    monkeypatch.setitem(curves.CURVES, "RL Map", ("rl_map_r2-ppo-last", "rl_map-ppo-last"))
    monkeypatch.setitem(curves.REVISIONS, "rl_map_r2-ppo-last", 2)
    row = _row(claims(tmp_path), "The RGB input helps")
    assert row.ours.startswith("revision 2: RL Map+RGB 40.0") and row.verdict.startswith(
        "does not hold: RL Map+RGB / RL Map: higher in 0, lower in 20 houses")
