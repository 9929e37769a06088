"""The paper's claims, one row each, with ours and a verdict computed from the shipped results.

`explorenav figures` writes the table as paper_figures/claims.md and claims.csv.
Every number comes from a results summary (`explorenav eval`); a claim whose
results are missing says "not measured yet" and names what is missing. Means
are over the runs of an evaluation (3 for the benchmark's 100 episodes),
coverage in m² at the end of 1000-step episodes; "(a–b)" is the min–max over
runs. A comparison of two agents holds when the means are in the paper's order
and the lead holds up paired by house: per benchmark house, the mean over its
starts and runs, higher in more houses than lower, with a two-sided sign test
over the houses below SIGN_TEST_P. Means in order that fail the test read
"not shown", with the split of houses.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from explorenav.io import write_text_atomic
from explorenav.tasks.episodes import STARTS_PER_HOUSE
from explorenav.tasks.evaluate import RESULTS_FORMAT

# Results label (explorenav.agents.agent_label) of each curve of the paper's figures, first found wins.
CURVES: dict[str, tuple[str, ...]] = {
    "Random": ("random",),
    "Straight": ("straight",),
    "Frontier": ("frontier",),
    "Frontier (tuned)": ("frontier_tuned",),
    "IL+RL Map+RGB": ("il_rl_map_rgb-ppo-last",),
    "IL+RL RGB": ("il_rl_rgb-ppo-last",),
    "IL+RL Map": ("il_rl_map-ppo-last",),
    "IL+RL Curiosity": ("il_rl_curiosity-ppo-last",),
    "IL Map+RGB": ("il_map_rgb-bc-best", "il_rl_map_rgb-bc-best"),
    "IL RGB": ("il_rgb-bc-best", "il_rl_rgb-bc-best"),
    "IL Map": ("il_map-bc-best", "il_rl_map-bc-best"),
    "RL Map+RGB": ("rl_map_rgb-ppo-last",),
    "RL RGB": ("rl_rgb-ppo-last",),
    "RL Map": ("rl_map-ppo-last",),
    "IL+RL extrinsic 1/m²": ("il_rl_extrinsic_1-ppo-last",),
    "IL+RL extrinsic 4/m²": ("il_rl_extrinsic_4-ppo-last",),
    "IL+RL Map+RGB, trained with 10% noise": ("il_rl_map_rgb_noise10-ppo-last",),
    "IL+RL Map+RGB, 3.2M PPO steps": ("il_rl_map_rgb_3m2-ppo-last",),
}
# The ablation grid (paper §4.3): each training paradigm with each input; "PARADIGM INPUT" names a curve.
PARADIGMS = ("RL", "IL", "IL+RL")
INPUTS = ("Map+RGB", "RGB", "Map")


@dataclass(frozen=True)
class Stat:
    """A mean with its min–max over `runs` runs; `old` when its summary predates fingerprinted results."""

    mean: float
    lo: float
    hi: float
    runs: int
    old: bool = False

    def __str__(self) -> str:
        text = f"{self.mean:.1f} ({self.lo:.1f}–{self.hi:.1f}, {self.runs} runs)" if self.runs > 1 else f"{self.mean:.1f} (1 run)"
        return text + (" [old format]" if self.old else "")


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    ours: str
    verdict: str
    old: bool = False  # `ours` quotes a summary that predates fingerprinted results (marked "[old format]")


class Results:
    """Reads the summaries under a results root (results/TASK/LABEL/summary.json)."""

    def __init__(self, root: Path):
        self.root = Path(root)

    def summary(self, task: str, label: str) -> dict | None:
        path = self.root / task / label / "summary.json"
        return json.loads(path.read_text()) if path.is_file() else None

    def _curve_summary(self, curve: str, task: str, eta: str, step: str = "1000") -> dict | None:
        """The summary of the first label of `curve` evaluated in `task` at `eta` up to `step`."""
        for label in CURVES.get(curve, (curve,)):
            s = self.summary(task, label)
            if s is not None and eta in s["by_eta"] and step in s["by_eta"][eta]["at"]:
                return s
        return None

    def coverage(self, curve: str, task: str = "coverage", eta: str = "0.00", step: str = "1000") -> Stat | None:
        """A curve's coverage at `step` (m²) in `task`'s results at noise `eta`, or None if not evaluated."""
        s = self._curve_summary(curve, task, eta, step)
        if s is None:
            return None
        v = s["by_eta"][eta]["at"][step]
        return Stat(v["mean"], v["min"], v["max"], s["runs"], old=s.get("format", 1) < RESULTS_FORMAT)

    def house_means(self, curve: str, task: str = "coverage", eta: str = "0.00") -> dict[int, float] | None:
        """A curve's final coverage (m²) per benchmark house (episode index // STARTS_PER_HOUSE, as the
        episode set is laid out), the mean over the house's starts and runs; None when not evaluated or
        when the summary has no per-episode finals (older results)."""
        s = self._curve_summary(curve, task, eta)
        per = s["by_eta"][eta].get("final_by_episode") if s else None
        if per is None:
            return None
        values: dict[int, list[float]] = {}
        for k, index in enumerate(per["index"]):
            values.setdefault(index // STARTS_PER_HOUSE, []).extend(run[k] for run in per["runs"])
        return {house: sum(v) / len(v) for house, v in values.items()}


def _missing(results: Results, needs: list[tuple[str, str, str]]) -> list[str]:
    """needs: (curve, task, eta) triples; those with no results, as 'curve (task, η)' strings."""
    return [f"{c} ({t}{', η=' + e if e != '0.00' else ''})" for c, t, e in needs if results.coverage(c, t, e) is None]


@dataclass(frozen=True)
class Paired:
    """`a` against `b`, paired by house: in how many houses a's mean is higher and lower, and the sign test."""

    a: str
    b: str
    up: int
    down: int
    p: float | None  # None: nothing to pair (older results without per-episode finals)

    @property
    def shown(self) -> bool:
        return self.p is not None and self.up > self.down and self.p < SIGN_TEST_P

    def __str__(self) -> str:
        if self.p is None:
            return f"{self.a} / {self.b}: no per-episode results to pair"
        return f"{self.a} / {self.b}: higher in {self.up}, lower in {self.down} houses (sign test p = {self.p:.2g})"


def paired(results: Results, a: str, b: str, task: str = "coverage", eta: str = "0.00") -> Paired:
    """`a`'s lead over `b` in final coverage, house by house (both must cover the same houses)."""
    return paired_houses(a, results.house_means(a, task, eta), b, results.house_means(b, task, eta))


def paired_houses(a: str, ha: dict | None, b: str, hb: dict | None) -> Paired:
    """`a`'s lead over `b` from their per-house values ({house: value}, as Results.house_means gives)."""
    if ha is None or hb is None or set(ha) != set(hb):
        return Paired(a, b, 0, 0, None)
    gains = [ha[h] - hb[h] for h in sorted(ha)]
    return Paired(a, b, sum(g > 0 for g in gains), sum(g < 0 for g in gains), sign_test_p(gains))


def _verdict(tests: list[Paired]) -> str:
    """'holds' when every lead is shown paired by house, else 'not shown' naming those that are not."""
    weak = [t for t in tests if not t.shown]
    if weak:
        return "not shown: " + "; ".join(str(t) for t in weak)
    return f"holds (paired by house, sign test p ≤ {max(t.p for t in tests):.2g})"


def _any_old(stats) -> bool:
    """Whether any of the measured statistics (None: not measured) comes from an old-format summary."""
    return any(s.old for s in stats if s is not None)


def _order_claim(results: Results, claim: str, paper: str, order: list[str], task: str = "coverage", eta: str = "0.00") -> Claim:
    """Holds when the curves' means fall in `order` (first highest)."""
    missing = _missing(results, [(c, task, eta) for c in order])
    stats = {c: results.coverage(c, task, eta) for c in order}
    ours = "; ".join(f"{c} {stats[c]}" for c in order if stats[c] is not None)
    old = _any_old(stats.values())
    if missing:
        return Claim(claim, paper, ours or "—", "not measured yet: " + ", ".join(missing), old)
    wrong = [f"{a} {stats[a].mean:.1f} ≤ {b} {stats[b].mean:.1f}" for a, b in zip(order, order[1:]) if stats[a].mean <= stats[b].mean]
    if wrong:
        return Claim(claim, paper, ours, "does not hold: " + "; ".join(wrong), old)
    return Claim(claim, paper, ours, _verdict([paired(results, a, b, task, eta) for a, b in zip(order, order[1:])]), old)


def _loss(clean: Stat, hurt: Stat) -> float:
    return 1.0 - hurt.mean / clean.mean


def claims(results_root: Path) -> list[Claim]:
    """Every claim of the paper that ExploreNav measures, in the paper's order."""
    r = Results(results_root)
    rows = [
        _order_claim(
            r,
            "Noise-free coverage order (coverage figure, left)",
            "Frontier > IL+RL Map+RGB > IL+RL RGB > Straight > IL+RL Curiosity > Random",
            ["Frontier", "IL+RL Map+RGB", "IL+RL RGB", "Straight", "IL+RL Curiosity", "Random"],
        ),
        _order_claim(r, "The learned policy beats Straight and Random without noise", "IL+RL Map+RGB > Straight > Random",
                     ["IL+RL Map+RGB", "Straight", "Random"]),  # fmt: skip
    ]
    # noise: overtaking frontier by 4%; beyond the paper, the same against the tuned frontier
    rows.append(_overtake_claim(r, "Frontier", "The learned policy overtakes Frontier once odometry noise reaches 4%"))
    rows.append(_overtake_claim(r, "Frontier (tuned)", "Beyond the paper: the same against ExploreNav's tuned frontier"))
    rows.append(_noise_cost_claim(r))
    rows.append(_noise_training_claim(r))
    # passable doors
    need = [(c, t, "0.00") for c in ("Frontier", "IL+RL Map+RGB") for t in ("coverage", "affordance")]
    missing = _missing(r, need)
    claim, paper = "Doors drawn but passable hurt Frontier much more than the learned policy", "frontier collapses, learned barely changes"
    if missing:
        rows.append(Claim(claim, paper, "—", "not measured yet: " + ", ".join(missing)))
    else:
        lf = _loss(r.coverage("Frontier"), r.coverage("Frontier", "affordance"))
        ll = _loss(r.coverage("IL+RL Map+RGB"), r.coverage("IL+RL Map+RGB", "affordance"))
        verdict = "holds" if lf > 2 * max(ll, 0.0) and lf > ll + 0.1 else "does not hold"
        rows.append(Claim(claim, paper, f"coverage lost: frontier {100 * lf:.0f}%, learned {100 * ll:.0f}%", verdict + " (rule: frontier loses > 2× and > 10 points more)"))
    # ablations: "in all settings, pre-training with imitation learning helps ..., though training with RL
    # improves coverage further"; the RGB input (left) and the map input (centre) each help; the reward (right)
    rows += [
        _pairs_claim(r, f"IL+RL beats IL only and RL only ({x}; ablation)", "IL+RL > IL and IL+RL > RL, for every input",
                     [(f"IL+RL {x}", f"IL {x}"), (f"IL+RL {x}", f"RL {x}")])
        for x in INPUTS
    ]  # fmt: skip
    rows += [
        _pairs_claim(r, "The RGB input helps (ablation, left)", "Map+RGB > Map, for RL, IL and IL+RL", [(f"{p} Map+RGB", f"{p} Map") for p in PARADIGMS]),
        _pairs_claim(r, "The map input helps (ablation, centre)", "Map+RGB > RGB, for RL, IL and IL+RL", [(f"{p} Map+RGB", f"{p} RGB") for p in PARADIGMS]),
        _variance_claim(r),
        _pairs_claim(r, "The coverage reward beats extrinsic rewards (IL+RL Map+RGB; ablation, right)", "coverage > extrinsic at 1/m² and 4/m²",
                     [("IL+RL Map+RGB", "IL+RL extrinsic 1/m²"), ("IL+RL Map+RGB", "IL+RL extrinsic 4/m²")]),
    ]  # fmt: skip
    rows.append(_spl_claim(r))
    rows.append(_localization_claim(r))
    return rows


NOISE_CLAIM_ETAS = ("0.04", "0.06", "0.08", "0.10")  # "once odometry noise reaches 4%": every level from 4% on


def _overtake_claim(results: Results, frontier: str, claim: str) -> Claim:
    """Holds when IL+RL Map+RGB's mean exceeds `frontier`'s at every eta of NOISE_CLAIM_ETAS."""
    paper = "learned > frontier from η = 4%"
    missing = _missing(results, [(c, "noise", e) for c in ("IL+RL Map+RGB", frontier) for e in NOISE_CLAIM_ETAS])
    if missing:
        return Claim(claim, paper, "—", "not measured yet: " + ", ".join(missing))
    pairs = {e: (results.coverage("IL+RL Map+RGB", "noise", e), results.coverage(frontier, "noise", e)) for e in NOISE_CLAIM_ETAS}
    old = _any_old(s for pair in pairs.values() for s in pair)
    ours = "; ".join(f"η={e}: learned {a.mean:.1f} vs frontier {b.mean:.1f}" for e, (a, b) in pairs.items()) + (" [old format]" if old else "")
    behind = [e for e, (a, b) in pairs.items() if a.mean <= b.mean]
    if behind:
        return Claim(claim, paper, ours, "does not hold: learned ≤ frontier at η = " + ", ".join(behind), old)
    tests = [paired(results, "IL+RL Map+RGB", frontier, "noise", e) for e in NOISE_CLAIM_ETAS]
    return Claim(claim, paper, ours, _verdict([Paired(f"η={e}: {t.a}", t.b, t.up, t.down, t.p) for e, t in zip(NOISE_CLAIM_ETAS, tests)]), old)


def _noise_training_claim(results: Results) -> Claim:
    """Holds when the agent trained with 10% noise in map and reward covers less at 10% test noise than the
    one trained without it, and the gap holds up house by house (the paper: 98.9 against 117.4 m²)."""
    test_only, trained, eta = "IL+RL Map+RGB", "IL+RL Map+RGB, trained with 10% noise", "0.10"
    claim = "Training with 10% noise in map and reward costs coverage at 10% test noise"
    paper = "117.4 m² (noise at test only) vs 98.9 m² (trained with it)"
    a, b = results.coverage(test_only, "noise", eta), results.coverage(trained, "noise", eta)
    ours = "; ".join(f"{name} {s}" for name, s in (("test-time noise only", a), ("trained with noise", b)) if s is not None)
    missing = _missing(results, [(c, "noise", eta) for c in (test_only, trained)])
    why_not = f"trained with noise {b.mean:.1f} ≥ test-time noise only {a.mean:.1f}" if a and b and b.mean >= a.mean else ""
    row = Claim(claim, paper, ours or "—", "", _any_old((a, b)))
    return _judge(row, why_not, missing, lambda: _verdict([paired(results, test_only, trained, "noise", eta)]))


def _noise_cost_claim(results: Results, eta: str = "0.10") -> Claim:
    """Holds when Frontier loses a larger share of its coverage from η = 0 to `eta` than IL+RL Map+RGB,
    and its loss holds up house by house (lower at `eta` in more houses than not, sign test)."""
    claim = f"Noise hurts Frontier more than the learned policy (η = 0 → {float(eta):.0%})"
    paper = "frontier falls steeply with noise; the learned policy stays flat (117.4 m² at 10%)"
    agents = ("Frontier", "IL+RL Map+RGB")
    missing = _missing(results, [(c, "noise", e) for c in agents for e in ("0.00", eta)])
    if missing:
        return Claim(claim, paper, "—", "not measured yet: " + ", ".join(missing))
    parts, loss, tests = [], {}, {}
    for c in agents:
        clean, noisy = results.coverage(c, "noise", "0.00"), results.coverage(c, "noise", eta)
        loss[c] = _loss(clean, noisy)
        tests[c] = paired_houses(f"{c} at η=0", results.house_means(c, "noise", "0.00"), f"η={eta}", results.house_means(c, "noise", eta))
        parts.append(f"{c} {clean.mean:.1f} → {noisy.mean:.1f} ({-100 * loss[c]:+.1f}%; lower in {tests[c].up} of {tests[c].up + tests[c].down} houses)")
    old = any(results.coverage(c, "noise", e).old for c in agents for e in ("0.00", eta))
    ours = "; ".join(parts) + (" [old format]" if old else "")
    if loss["Frontier"] <= loss["IL+RL Map+RGB"]:
        return Claim(claim, paper, ours, f"does not hold: Frontier loses {100 * loss['Frontier']:.1f}%, the learned policy {100 * loss['IL+RL Map+RGB']:.1f}%", old)
    return Claim(claim, paper, ours, _verdict([tests["Frontier"]]), old)


def _judge(row: Claim, why_not: str, missing: list[str], holds: Callable[[], str], caveat: str = "") -> Claim:
    """`row` with its verdict: a measured failure (`why_not`, "" for none) fails the claim even while other
    curves are not measured yet (they cannot save it; they are named too), else what is missing, else
    `holds()`, which may run paired tests on the complete results. `caveat` follows a judged verdict."""
    if why_not:
        verdict = "does not hold: " + why_not + ("; not measured yet: " + ", ".join(missing) if missing else "") + caveat
    elif missing:
        verdict = "not measured yet: " + ", ".join(missing)
    else:
        verdict = holds() + caveat
    return replace(row, verdict=verdict)


def _pairs_claim(results: Results, claim: str, paper: str, pairs: list[tuple[str, str]]) -> Claim:
    """Holds when, in every (a, b) of `pairs`, a's mean coverage exceeds b's and the lead holds up paired by
    house. A measured pair out of order fails the claim even while other curves are not measured yet."""
    curves = list(dict.fromkeys(c for pair in pairs for c in pair))
    stats = {c: results.coverage(c) for c in curves}
    ours = "; ".join(f"{c} {s}" for c, s in stats.items() if s is not None)
    old = _any_old(stats.values())
    missing = _missing(results, [(c, "coverage", "0.00") for c in curves])
    worse = [f"{a} {stats[a].mean:.1f} ≤ {b} {stats[b].mean:.1f}" for a, b in pairs if stats[a] and stats[b] and stats[a].mean <= stats[b].mean]
    return _judge(Claim(claim, paper, ours or "—", "", old), "; ".join(worse), missing, lambda: _verdict([paired(results, a, b) for a, b in pairs]))


def _variance_claim(results: Results) -> Claim:
    """Holds when, for every input, RL only's range of mean coverage over runs (max − min, m²) is wider than
    IL+RL's. No significance test: a range over 3 runs is all a summary has."""
    claim = "RL only varies more from run to run; IL pre-training reduces the variance (ablation, left and centre)"
    paper = "RL-only policies have a fairly large variance; IL reduces it"
    caveat = "; ranges over 3 evaluation runs of one trained policy each: training seeds, which the paper's runs may be, are not varied"
    stats = {(p, x): results.coverage(f"{p} {x}") for p in ("RL", "IL+RL") for x in INPUTS}
    width = {k: s.hi - s.lo for k, s in stats.items() if s is not None}
    measured = [x for x in INPUTS if ("RL", x) in width and ("IL+RL", x) in width]
    ours = "; ".join(f"{x}: RL {width['RL', x]:.1f} vs IL+RL {width['IL+RL', x]:.1f} m²" for x in measured) or "—"
    old = _any_old(stats.values())
    missing = _missing(results, [(f"{p} {x}", "coverage", "0.00") for p in ("RL", "IL+RL") for x in INPUTS])
    narrow = [x for x in measured if width["RL", x] <= width["IL+RL", x]]
    why_not = "RL only's range ≤ IL+RL's for " + ", ".join(narrow) if narrow else ""
    return _judge(Claim(claim, paper, ours, "", old), why_not, missing, lambda: "holds (no significance test)", caveat)


SIGN_TEST_P = 0.05  # a paired gain counts only when a two-sided sign test over houses puts it below this


def sign_test_p(gains: list[float]) -> float:
    """Two-sided exact sign test: how likely a split of gains at least this lopsided is when up and down are
    equally likely (ties dropped)."""
    up, down = sum(g > 0 for g in gains), sum(g < 0 for g in gains)
    n, k = up + down, min(up, down)
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)


def _spl_claim(results: Results) -> Claim:
    """Holds when SPL with the exploration map is higher on the mean and in more houses than not, with a
    sign test over the houses below SIGN_TEST_P; the size of the gain is reported beside the paper's."""
    claim, paper = "A map from exploration raises SPL (learned policy's exploration)", "SPL 0.69 without, 0.87 with exploration (+0.18)"
    s = results.summary("spl", "il_rl_map_rgb-ppo-last")
    if s is None:
        return Claim(claim, paper, "—", "not measured yet: spl with il_rl_map_rgb-ppo-last")
    radius = s["default_radius"]  # the headline: Habitat's 0.2 m from the agent's centre; per_house is at it
    none, with_ = s["no_exploration"]["by_radius"][radius]["spl"], s["with_exploration"]["by_radius"][radius]["spl"]
    gains = [h["with_spl"] - h["none_spl"] for h in s["per_house"].values()]  # at the default (first) radius
    up, down, p = sum(g > 0 for g in gains), sum(g < 0 for g in gains), sign_test_p(gains)
    ours = f"SPL {none:.2f} without, {with_:.2f} with ({with_ - none:+.2f}; success within {radius} m); higher in {up} of {len(gains)} houses"
    if with_ <= none:
        verdict = "does not hold"
    elif up <= down or p >= SIGN_TEST_P:
        verdict = f"not shown: higher in {up}, lower in {down} houses (sign test p = {p:.2g})"
    else:
        verdict = f"holds (sign test over houses p = {p:.2g}), with a gain {with_ - none:.2f} against the paper's 0.18"
    return Claim(claim, paper, ours, verdict)


def _localization_claim(results: Results) -> Claim:
    """Holds when the learned policy's top-1 success within 1 m is higher than curiosity's and random's on
    the mean and, paired by house, in more houses than not with a sign test below SIGN_TEST_P."""
    claim, paper = "Localisation is better after the learned policy's exploration than after curiosity or random", "learned > curiosity, random (top-1)"
    labels = {"learned": "il_rl_map_rgb-ppo-last", "curiosity": "il_rl_curiosity-ppo-last", "random": "random"}
    found = {k: results.summary("localization", v) for k, v in labels.items()}
    feats = next(iter(found["learned"]["by_features"])) if found["learned"] else None
    top1 = {k: s["by_features"][feats]["at"]["1.0"]["top1"] for k, s in found.items() if s is not None and feats in s["by_features"]}
    ours = (", ".join(f"{k} {v:.3f}" for k, v in top1.items()) + f" (top-1 within 1 m, {feats})") if top1 else "—"
    missing = [f"{k} ({labels[k]})" for k in labels if k not in top1]
    if missing:
        return Claim(claim, paper, ours, "not measured yet: localization with " + ", ".join(missing))
    behind = [k for k in ("curiosity", "random") if top1["learned"] <= top1[k]]
    if behind:
        return Claim(claim, paper, ours, "does not hold: learned ≤ " + ", ".join(behind))
    per = {k: {h: v["top1_1m"] for h, v in found[k]["by_features"][feats]["per_house"].items()} for k in labels}
    return Claim(claim, paper, ours, _verdict([paired_houses("learned", per["learned"], other, per[other]) for other in ("curiosity", "random")]))


def write_claims(results_root: Path, out: Path) -> list[Path]:
    """paper_figures/claims.md and claims.csv from the results under `results_root`."""
    rows = claims(results_root)
    md = [
        "# The paper's claims, measured again",
        "",
        "Written by `explorenav figures` from the summaries under `results/` (see explorenav/figures/claims.py for each rule).",
        "Coverage in m² at the end of 1000-step episodes, 100 benchmark episodes; mean (min–max over runs).",
        *(["[old format]: from results made before episode fingerprints and independent random streams; to be regenerated."]
          if any(c.old for c in rows) else []),
        f"A lead in the means holds only if it holds up house by house (the mean over a house's starts and runs higher in more of the 20 "
        f"houses than lower, two-sided sign test p < {SIGN_TEST_P}); otherwise it reads \"not shown\", with the split of houses.",
        "",
        "| claim | paper | ExploreNav | verdict |",
        "|---|---|---|---|",
    ]
    md += [f"| {c.claim} | {c.paper} | {c.ours} | {c.verdict} |" for c in rows]
    md += ["", "What lies behind each verdict, and what it does not test (for example, whether an agent met drawn doors in training): "
           "[docs/findings.md](../docs/findings.md)."]  # fmt: skip
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("claim", "paper", "ours", "verdict"))
    w.writerows((c.claim, c.paper, c.ours, c.verdict) for c in rows)
    write_text_atomic(out / "claims.md", "\n".join(md) + "\n")
    write_text_atomic(out / "claims.csv", buf.getvalue())
    return [out / "claims.md", out / "claims.csv"]
