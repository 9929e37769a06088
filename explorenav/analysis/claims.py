"""The paper's claims, one row each, with ours and a verdict computed from the shipped results.

`explorenav figures` writes the table as paper_figures/claims.md and claims.csv; the curves and
the results they stand for are explorenav.analysis.curves.
Every number comes from a results summary (`explorenav eval`). The standard of
evidence is one for both directions (docs/claims.md):

- a claim compares pairs of per-house values (the mean over a benchmark house's
  starts, runs and training seeds), with a two-sided exact sign test over the
  houses;
- **holds**: every pair's stated lead is shown (higher in more houses, p < SIGN_TEST_P);
- **does not hold**: some pair's reverse is shown by the same test;
- **not shown**: neither; the row names each such pair's split of houses and p;
- **not measured yet**: results are missing (named), and no measured pair is shown reversed.

Each claim's own rule (what is paired) is the `rule` of its row, written into
claims.md beside the verdict.
"""

from __future__ import annotations

import csv
import io
import statistics
from dataclasses import dataclass, replace
from pathlib import Path

from explorenav.analysis.curves import INPUTS, PARADIGMS, Members, Results, mean_over_seeds
from explorenav.io import write_text_atomic
from explorenav.stats import sign_test_p

SIGN_TEST_P = 0.05  # a paired lead counts as shown when a two-sided sign test over houses puts it below this


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    ours: str
    verdict: str
    rule: str = ""


@dataclass(frozen=True)
class Paired:
    """`a` against `b`, paired by house: in how many houses a's value is higher and lower, and the sign test."""

    a: str
    b: str
    up: int
    down: int
    p: float | None  # None: nothing to pair (a summary without per-episode finals, or other houses)

    def shown_at(self, alpha: float) -> bool:
        """a's lead over b is shown at significance `alpha`."""
        return self.p is not None and self.up > self.down and self.p < alpha

    def reversed_at(self, alpha: float) -> bool:
        """b's lead over a is shown at significance `alpha`, by the same test."""
        return self.p is not None and self.down > self.up and self.p < alpha

    @property
    def shown(self) -> bool:
        return self.shown_at(SIGN_TEST_P)

    @property
    def reversed(self) -> bool:
        return self.reversed_at(SIGN_TEST_P)

    def __str__(self) -> str:
        if self.p is None:
            return f"{self.a} / {self.b}: no per-episode results to pair"
        return f"{self.a} / {self.b}: higher in {self.up}, lower in {self.down} houses (sign test p = {self.p:.2g})"


def paired_houses(a: str, ha: dict | None, b: str, hb: dict | None) -> Paired:
    """`a`'s lead over `b` from their per-house values ({house: value}); both must cover the same houses."""
    if ha is None or hb is None or set(ha) != set(hb):
        return Paired(a, b, 0, 0, None)
    gains = [ha[h] - hb[h] for h in sorted(ha)]
    return Paired(a, b, sum(g > 0 for g in gains), sum(g < 0 for g in gains), sign_test_p(gains))


def paired(results: Results, a: str, b: str, task: str = "coverage", eta: str = "0.00") -> Paired:
    """`a`'s lead over `b` in final coverage, house by house."""
    return paired_houses(a, results.house_means(a, task, eta), b, results.house_means(b, task, eta))


def judge(tests: list[Paired], missing: list[str] = ()) -> str:
    """The verdict on a claim whose every pair in `tests` states a lead (docs/claims.md): does not hold when
    any pair is shown reversed (even while `missing` results are not in: they cannot save it), else not
    measured yet when results are missing, holds when every lead is shown, not shown otherwise."""
    wrong = [t for t in tests if t.reversed]
    if wrong:
        return "does not hold: " + "; ".join(map(str, wrong)) + ("; not measured yet: " + ", ".join(missing) if missing else "")
    if missing:
        return "not measured yet: " + ", ".join(missing)
    weak = [t for t in tests if not t.shown]
    if weak:
        return "not shown: " + "; ".join(map(str, weak))
    return f"holds (paired by house, sign test p ≤ {max(t.p for t in tests):.2g})"


# -- claims -------------------------------------------------------------------------------------------
Also = dict[str, tuple[tuple[str, str], ...]]  # curve -> the (task, eta) pairs a row reads it at, all from one set of agents


def _missing(results: Results, needs: list[tuple[str, str, str]], also: Also | None = None) -> list[str]:
    """needs: (curve, task, eta) triples; those with no results, as 'curve (task, η)' strings."""
    also = also or {}
    return [f"{c} ({t}{', η=' + e if e != '0.00' else ''})" for c, t, e in needs if results.coverage(c, t, e, also=also.get(c, ())) is None]


def _provenance(results: Results, needs: list[tuple[str, str, str]], also: Also | None = None) -> str:
    """A note when the measured curves of a row differ in recipe revision or number of training seeds (a baseline
    counts as revision 1 with one seed; the note names it a baseline)."""
    also = also or {}
    return _mix(m for m in (results.members(c, t, e, also=also.get(c, ())) for c, t, e in needs) if m is not None)


def _mix(members) -> str:
    """'; compares ...' naming each curve's revision and seeds, when `members` differ in them; else ''."""
    found = {m.curve: m for m in members}
    if len({(m.revision, m.seeds) for m in found.values()}) <= 1:
        return ""
    return "; compares " + ", ".join(m.describe() for m in found.values())


def _pairs_claim(results: Results, claim: str, paper: str, pairs: list[tuple[str, str]], task: str = "coverage", eta: str = "0.00") -> Claim:
    """Every (a, b) of `pairs`: a covers more than b."""
    curves = list(dict.fromkeys(c for pair in pairs for c in pair))
    needs = [(c, task, eta) for c in curves]
    stats = {c: results.coverage(c, task, eta) for c in curves}
    ours = "; ".join(f"{c} {s}" for c, s in stats.items() if s is not None) or "—"
    missing = _missing(results, needs)
    tests = [paired(results, a, b, task, eta) for a, b in pairs if stats[a] and stats[b]]
    rule = "per house, final coverage: " + ", ".join(f"{a} > {b}" for a, b in pairs)
    return Claim(claim, paper, ours, judge(tests, missing) + _provenance(results, needs), rule)


def _ablation_claim(results: Results, claim: str, paper: str, pairs: list[tuple[str, str]], task: str = "coverage",
                    eta: str = "0.00") -> Claim:
    """Every (a, b) of `pairs`: a covers more than b, the two read at one recipe revision, the newest both have
    results at: an ablation holds the learner fixed (docs/claims.md). A newer revision of one curve without
    a partner at it is named, not paired."""
    parts, tests, missing, held = [], [], [], []
    for a, b in pairs:
        revs = {c: results.revisions(c, task, eta) for c in (a, b)}
        rev = max(revs[a] & revs[b], default=None)  # Results.shared_revision, from the sets already read
        if rev is None:
            missing += _missing(results, [(c, task, eta) for c in (a, b)]) or [f"{a} and {b} at one recipe revision"]
            parts += [f"{c} {results.coverage(c, task, eta)} (unpaired)" for c in (a, b) if revs[c]]
            continue
        stat = {c: results.coverage(c, task, eta, revision=rev) for c in (a, b)}
        newer = {c: [str(r) for r in sorted(revs[c]) if r > rev] for c in (a, b)}
        unpaired = [f"{c} revision{'s' if len(rs) > 1 else ''} {', '.join(rs)} not paired: {b if c == a else a} has none" for c, rs in newer.items() if rs]
        parts.append(f"revision {rev}: {a} {stat[a]}; {b} {stat[b]}" + "".join(f" ({u})" for u in unpaired))
        tests.append(paired_houses(a, results.house_means(a, task, eta, revision=rev), b, results.house_means(b, task, eta, revision=rev)))
        held += [results.members(c, task, eta, revision=rev) for c in (a, b)]
    rule = ("per house, final coverage, each pair at one recipe revision (the newest both have): "
            + ", ".join(f"{a} > {b}" for a, b in pairs))
    return Claim(claim, paper, "; ".join(parts) or "—", judge(tests, missing) + _mix(held), rule)


def _order_claim(results: Results, claim: str, paper: str, order: list[str], task: str = "coverage", eta: str = "0.00") -> Claim:
    """The curves fall in `order` (first highest): each covers more than the next."""
    return _pairs_claim(results, claim, paper, list(zip(order, order[1:])), task, eta)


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
        _overtake_claim(r, "Frontier", "The learned policy overtakes Frontier once odometry noise reaches 4%"),
        _overtake_claim(r, "Frontier (tuned)", "Beyond the paper: the same against ExploreNav's tuned frontier"),
        _noise_cost_claim(r),
        _noise_training_claim(r),
        _doors_claim(r, "IL+RL Map+RGB, trained with doors", "Doors drawn but passable hurt Frontier much more than the learned policy"),
        _doors_claim(r, "IL+RL Map+RGB", "The same, with the learned policy that never saw a drawn door"),
    ]
    # ablations: "in all settings, pre-training with imitation learning helps ..., though training with RL
    # improves coverage further"; the RGB input (left) and the map input (centre) each help; the reward (right)
    rows += [
        _pairs_claim(r, f"IL+RL beats IL only and RL only ({x}; ablation)", "IL+RL > IL and IL+RL > RL, for every input",
                     [(f"IL+RL {x}", f"IL {x}"), (f"IL+RL {x}", f"RL {x}")])
        for x in INPUTS
    ]  # fmt: skip
    rows += [
        _ablation_claim(r, "The RGB input helps (ablation, left)", "Map+RGB > Map, for RL, IL and IL+RL",
                           [(f"{p} Map+RGB", f"{p} Map") for p in PARADIGMS]),
        _ablation_claim(r, "The map input helps (ablation, centre)", "Map+RGB > RGB, for RL, IL and IL+RL",
                           [(f"{p} Map+RGB", f"{p} RGB") for p in PARADIGMS]),
        _variance_claim(r),
        _ablation_claim(r, "The coverage reward beats extrinsic rewards (IL+RL Map+RGB; ablation, right)", "coverage > extrinsic at 1/m² and 4/m²",
                        [("IL+RL Map+RGB", "IL+RL extrinsic 1/m²"), ("IL+RL Map+RGB", "IL+RL extrinsic 4/m²")]),
    ]  # fmt: skip
    rows.append(_spl_claim(r))
    rows.append(_localization_claim(r))
    # beyond the paper: is the gap to Frontier at 1000 steps the 500-step training horizon?
    rows += [
        _horizon_claim(r),
        _overtake_claim(r, "Frontier", "Beyond the paper: the 1000-step agent overtakes Frontier once odometry noise reaches 4%", HORIZON_AGENT),
        _noise_cost_claim(r, "Beyond the paper: noise hurts Frontier more than the 1000-step agent (η = 0 → 10%)", HORIZON_AGENT),
        _crossing_claim(r, "Frontier", "Beyond the paper: past the paper's sweep (η = 15–30%), the 1000-step agent passes Frontier", HORIZON_AGENT),
    ]
    return rows


HORIZON_AGENT = "IL+RL Map+RGB, 1000-step training"


def _horizon_claim(results: Results) -> Claim:
    """The agent trained on 1000-step episodes covers more at 1000 steps than IL+RL Map+RGB (500-step
    training), paired by house; beside it, the share of the gap to Frontier at 1000 steps that it closes."""
    base = "IL+RL Map+RGB"
    claim = "Beyond the paper: training on 1000-step episodes raises coverage at 1000 steps"
    paper = "— (the paper trains on 500-step episodes and tests on 1000)"
    rule = f"per house, final coverage (1000 steps): {HORIZON_AGENT} > {base}"
    curves = (HORIZON_AGENT, base, "Frontier")
    needs = [(c, "coverage", "0.00") for c in curves]
    at = {c: (results.coverage(c, step="500"), results.coverage(c)) for c in curves}
    ours = "; ".join(f"{c} {a.mean:.1f} at 500, {b.mean:.1f} at 1000 steps" if a else f"{c} {b.mean:.1f} at 1000 steps"
                     for c, (a, b) in at.items() if b is not None) or "—"
    missing = _missing(results, needs)
    if missing:
        return Claim(claim, paper, ours, "not measured yet: " + ", ".join(missing), rule)
    h, b, f = (results.house_means(c) for c in curves)
    closed = [(h[k] - b[k]) / (f[k] - b[k]) for k in sorted(b) if f[k] > b[k]] if h and b and f and set(h) == set(b) == set(f) else []
    gap = at["Frontier"][1].mean - at[base][1].mean
    if gap > 0:
        ours += f"; closes {100 * (at[HORIZON_AGENT][1].mean - at[base][1].mean) / gap:.0f}% of the gap to Frontier at 1000 steps"
        if closed:
            ours += f" (median over houses {100 * statistics.median(closed):.0f}%)"
    at_500 = paired_houses(HORIZON_AGENT, results.house_means(HORIZON_AGENT, step="500"), base, results.house_means(base, step="500"))
    if at_500.p is not None:  # beside the verdict: what the longer training costs or gains within the paper's horizon
        ours += f"; at 500 steps, {at_500}"
    test = paired(results, HORIZON_AGENT, base)
    return Claim(claim, paper, ours, judge([test]) + _provenance(results, needs), rule)


NOISE_CLAIM_ETAS = ("0.04", "0.06", "0.08", "0.10")  # "once odometry noise reaches 4%": every level from 4% on


@dataclass(frozen=True)
class _PerEta:
    """`learned` against `frontier` at each eta of a sweep, the learned curve read from one set of agents at every eta."""

    needs: list[tuple[str, str, str]]
    also: Also
    ours: str
    tests: dict[str, Paired]  # eta -> learned's lead, for the etas where both have results


def _per_eta(results: Results, learned: str, frontier: str, task: str, etas: tuple[str, ...]) -> _PerEta:
    needs = [(c, task, e) for c in (learned, frontier) for e in etas]
    also: Also = {learned: tuple((task, e) for e in etas)}
    stats = {e: (results.coverage(learned, task, e, also=also[learned]), results.coverage(frontier, task, e)) for e in etas}
    ours = "; ".join(f"η={e}: learned {a} vs frontier {b}" for e, (a, b) in stats.items() if a and b) or "—"
    tests = {}
    for e, (a, b) in stats.items():
        if a and b:
            t = paired_houses("learned", results.house_means(learned, task, e, also[learned]), frontier, results.house_means(frontier, task, e))
            tests[e] = Paired(f"η={e}: learned", t.b, t.up, t.down, t.p)
    return _PerEta(needs, also, ours, tests)


def _overtake_claim(results: Results, frontier: str, claim: str, learned: str = "IL+RL Map+RGB") -> Claim:
    """At every eta of NOISE_CLAIM_ETAS, `learned` covers more than `frontier`."""
    paper = "learned > frontier from η = 4%"
    sweep = _per_eta(results, learned, frontier, "noise", NOISE_CLAIM_ETAS)
    rule = f"per house, final coverage at each η of {', '.join(NOISE_CLAIM_ETAS)}: {'learned' if learned == 'IL+RL Map+RGB' else learned} > {frontier}"
    verdict = judge(list(sweep.tests.values()), _missing(results, sweep.needs, sweep.also))
    return Claim(claim, paper, sweep.ours, verdict + _provenance(results, sweep.needs, sweep.also), rule)


HIGH_NOISE_TASK, HIGH_NOISE_ETAS = "noise_high", ("0.15", "0.20", "0.30")  # the study's sweep past the paper's 10%


def _crossing_claim(results: Results, frontier: str, claim: str, learned: str) -> Claim:
    """Somewhere in HIGH_NOISE_ETAS, `learned` covers more than `frontier`. One sign test a level, each at
    SIGN_TEST_P / (number of levels) (Bonferroni: the row looks at every level): holds at the lowest level whose
    lead is shown, does not hold when `frontier`'s lead is shown at every level, not shown otherwise."""
    task, etas = HIGH_NOISE_TASK, HIGH_NOISE_ETAS
    paper = "— (the paper's sweep ends at 10%)"
    alpha = SIGN_TEST_P / len(etas)
    rule = (f"per house, final coverage at each η of {', '.join(etas)} ({task}): {learned} > {frontier}; holds at the lowest η whose lead "
            f"is shown at p < {alpha:.3g} (0.05 / {len(etas)} levels), does not hold when {frontier}'s is shown at every η")
    sweep = _per_eta(results, learned, frontier, task, etas)
    missing = _missing(results, sweep.needs, sweep.also)
    if missing:
        return Claim(claim, paper, sweep.ours, "not measured yet: " + ", ".join(missing), rule)
    said = "; ".join(map(str, sweep.tests.values()))
    first = next((e for e, t in sweep.tests.items() if t.shown_at(alpha)), None)
    if first is not None:
        verdict = f"holds from η = {first} (paired by house, sign test p = {sweep.tests[first].p:.2g} < {alpha:.3g}): {said}"
    elif all(t.reversed_at(alpha) for t in sweep.tests.values()):
        verdict = f"does not hold: {said}"
    else:
        verdict = f"not shown: {said}"
    return Claim(claim, paper, sweep.ours, verdict + _provenance(results, sweep.needs, sweep.also), rule)


def _loss_by_house(results: Results, curve: str, clean: tuple[str, str], hurt: tuple[str, str]) -> dict[int, float] | None:
    """Per house, the share of `curve`'s coverage lost from (task, eta) `clean` to `hurt`: 1 - hurt / clean."""
    a, b = results.house_means(curve, *clean, also=(clean, hurt)), results.house_means(curve, *hurt, also=(clean, hurt))
    if a is None or b is None or set(a) != set(b):
        return None
    return {h: 1.0 - b[h] / a[h] for h in a if a[h] > 0}


def _loss_claim(results: Results, claim: str, paper: str, learned: str, clean: tuple[str, str], hurt: tuple[str, str], what: str,
                factor: float = 1.0) -> Claim:
    """Frontier loses a share of its coverage from `clean` to `hurt` more than `factor` times `learned`'s, paired by house."""
    agents = ("Frontier", learned)
    needs = [(c, t, e) for c in agents for t, e in (clean, hurt)]
    also: Also = {c: (clean, hurt) for c in agents}  # each agent's before and after from the same agents
    missing = _missing(results, needs, also)
    times = f"{factor:g} × " if factor != 1 else ""
    rule = f"per house, the share of coverage lost {what} (1 − after / before): Frontier's > {times}{learned}'s"
    cov = lambda c, s: results.coverage(c, *s, also=also[c])  # noqa: E731
    if missing:
        measured = [c for c in agents if cov(c, clean) and cov(c, hurt)]
        ours = "; ".join(f"{c} {cov(c, clean).mean:.1f} → {cov(c, hurt).mean:.1f}" for c in measured) or "—"
        return Claim(claim, paper, ours, "not measured yet: " + ", ".join(missing), rule)
    parts = []
    for c in agents:
        before, after = cov(c, clean), cov(c, hurt)
        parts.append(f"{c} {before.mean:.1f} → {after.mean:.1f} m² ({-100 * (1 - after.mean / before.mean):+.0f}%)")
    learned_loss = _loss_by_house(results, learned, clean, hurt)
    scaled = {h: factor * v for h, v in learned_loss.items()} if learned_loss else None
    test = paired_houses("Frontier's loss", _loss_by_house(results, "Frontier", clean, hurt), f"{times}{learned}'s", scaled)
    return Claim(claim, paper, "; ".join(parts), judge([test]) + _provenance(results, needs, also), rule)


def _noise_cost_claim(results: Results, claim: str | None = None, learned: str = "IL+RL Map+RGB", eta: str = "0.10") -> Claim:
    claim = claim or f"Noise hurts Frontier more than the learned policy (η = 0 → {float(eta):.0%})"
    paper = "frontier falls steeply with noise; the learned policy stays flat (117.4 m² at 10%)"
    return _loss_claim(results, claim, paper, learned, ("noise", "0.00"), ("noise", eta), f"from η = 0 to η = {eta}")


def _doors_claim(results: Results, learned: str, claim: str) -> Claim:
    paper = "frontier collapses, learned barely changes"
    # "much more": more than twice the learned policy's share, per house
    row = _loss_claim(results, claim, paper, learned, ("coverage", "0.00"), ("affordance", "0.00"), "when open doorways get passable door panels", 2.0)
    with_doors = paired(results, learned, "Frontier", "affordance")
    if with_doors.p is None:  # no paired affordance results
        return row
    # beside the verdict, measured on its own: a share kept says nothing of how much either covers with the doors drawn
    return replace(row, ours=f"{row.ours}; with doors drawn, {with_doors}")


NOISE_TRAINING_SHARE = 98.9 / 117.4  # the paper: trained with 10% noise 98.9 m², "only a minor degradation from 117.4"


def _noise_training_claim(results: Results) -> Claim:
    """At 10% test noise, the agent trained with 10% noise in map and reward keeps at least the paper's share
    (98.9 / 117.4 = 0.84) of the coverage of the agent trained without noise, paired by house."""
    test_only, trained, eta = "IL+RL Map+RGB", "IL+RL Map+RGB, trained with 10% noise", "0.10"
    claim = "Training with 10% noise in map and reward costs only a little coverage at 10% test noise"
    paper = "98.9 m² (trained with noise) against 117.4 m²: 84% kept"
    share = NOISE_TRAINING_SHARE
    rule = f"per house at η = 10%: trained with noise > {share:.2f} × trained without (the paper's share kept)"
    needs = [(c, "noise", eta) for c in (test_only, trained)]
    a, b = results.coverage(test_only, "noise", eta), results.coverage(trained, "noise", eta)
    ours = "; ".join(f"{name} {s}" for name, s in (("trained without noise", a), ("trained with noise", b)) if s is not None) or "—"
    missing = _missing(results, needs)
    if missing:
        return Claim(claim, paper, ours, "not measured yet: " + ", ".join(missing), rule)
    ours += f"; {100 * b.mean / a.mean:.0f}% kept"
    ref = results.house_means(test_only, "noise", eta)
    scaled = {h: share * v for h, v in ref.items()} if ref else None
    test = paired_houses("trained with noise", results.house_means(trained, "noise", eta), f"{share:.2f} × without", scaled)
    return Claim(claim, paper, ours, judge([test]) + _provenance(results, needs), rule)


VARIANCE_MIN_SEEDS = 3


def variance_ratio_p(a: list[float], b: list[float]) -> float:
    """Two-sided F test that two samples' variances are equal (p-value); 1.0 when either has no spread."""
    from scipy.stats import f

    va, vb = _variance(a), _variance(b)
    if va == 0 or vb == 0:
        return 1.0
    one_sided = f.sf(va / vb, len(a) - 1, len(b) - 1)
    return float(min(1.0, 2 * min(one_sided, 1 - one_sided)))


def _variance_claim(results: Results) -> Claim:
    """With at least VARIANCE_MIN_SEEDS training seeds of RL only and of IL+RL for an input: RL only's per-seed
    mean coverage spreads wider (max − min shown), by a two-sided F test on the per-seed means' variances."""
    claim = "RL only varies more from run to run; IL pre-training reduces the variance (ablation, left and centre)"
    paper = "RL-only policies have a fairly large variance; IL reduces it"
    rule = f"per input with ≥ {VARIANCE_MIN_SEEDS} training seeds of both: RL only's variance of per-seed means > IL+RL's (F test)"
    stats = {(p, x): results.coverage(f"{p} {x}") for p in ("RL", "IL+RL") for x in INPUTS}
    seeded = [x for x in INPUTS if all(stats[p, x] and len(stats[p, x].seed_means) >= VARIANCE_MIN_SEEDS for p in ("RL", "IL+RL"))]
    if not seeded:
        have = ", ".join(f"{p} {x} {len(s.seed_means) or 1}" for (p, x), s in stats.items() if s is not None) or "none"
        return Claim(claim, paper, "—", f"not tested: needs {VARIANCE_MIN_SEEDS} training seeds of RL only and IL+RL (seeds: {have})", rule)
    shown, reversed_, weak, parts = [], [], [], []
    for x in seeded:
        rl, il = stats["RL", x].seed_means, stats["IL+RL", x].seed_means
        parts.append(f"{x}: per-seed range RL {max(rl) - min(rl):.1f} vs IL+RL {max(il) - min(il):.1f} m²")
        p = variance_ratio_p(list(rl), list(il))
        wider = _variance(rl) > _variance(il)
        text = f"{x}: RL only's variance {'larger' if wider else 'smaller'} (F test p = {p:.2g})"
        (shown if wider and p < SIGN_TEST_P else reversed_ if not wider and p < SIGN_TEST_P else weak).append(text)
    if reversed_:
        verdict = "does not hold: " + "; ".join(reversed_)
    elif weak:
        verdict = "not shown: " + "; ".join(weak)
    else:
        verdict = "holds: " + "; ".join(shown)
    untested = [x for x in INPUTS if x not in seeded]
    verdict += f"; not tested for {', '.join(untested)} (one seed)" if untested else ""
    return Claim(claim, paper, "; ".join(parts), verdict + _mix(results.members(f"{p} {x}") for x in seeded for p in ("RL", "IL+RL")), rule)


def _variance(values) -> float:
    """The sample variance (n - 1)."""
    mean = sum(values) / len(values)
    return sum((v - mean) ** 2 for v in values) / (len(values) - 1)


def _trained_agents(members: dict[str, Members]) -> str:
    """'; agents: NAME = CURVE (revision R, N seeds), ...' for the trained agents of a downstream row, whose
    agents are chosen by the downstream results they have (not the coverage rows' agents)."""
    named = [f"{name} = {m.describe()}" for name, m in members.items() if not m.baseline]
    return "; agents: " + ", ".join(named) if named else ""


def _seed_values(values: list[float], digits: int) -> str:
    """' (N seeds: v1, v2, ...)' after a mean over training seeds; '' for one seed."""
    return f" ({len(values)} seeds: {', '.join(f'{v:.{digits}f}' for v in values)})" if len(values) > 1 else ""


SPL_LEARNED = "IL+RL Map+RGB"


def _spl_claim(results: Results) -> Claim:
    """SPL with the exploration map is higher than without it, paired by house (the mean over the learned
    agent's training seeds); the gain's size is reported beside the paper's."""
    claim, paper = "A map from exploration raises SPL (learned policy's exploration)", "SPL 0.69 without, 0.87 with exploration (+0.18)"
    rule = "per house, SPL with the exploration map > without it"
    learned = results.downstream_members(SPL_LEARNED, "spl")
    if learned is None:
        return Claim(claim, paper, "—", f"not measured yet: spl with {SPL_LEARNED}", rule)
    summaries = [results.summary("spl", label) for label in learned.labels]
    radius = summaries[0]["default_radius"]  # the headline: Habitat's 0.2 m from the agent's centre; per_house is at it
    none_by_seed = [s["no_exploration"]["by_radius"][radius]["spl"] for s in summaries]
    with_by_seed = [s["with_exploration"]["by_radius"][radius]["spl"] for s in summaries]
    none, with_ = statistics.fmean(none_by_seed), statistics.fmean(with_by_seed)
    with_houses = mean_over_seeds([{h: v["with_spl"] for h, v in s["per_house"].items()} for s in summaries])
    none_houses = mean_over_seeds([{h: v["none_spl"] for h, v in s["per_house"].items()} for s in summaries])
    test = paired_houses("with exploration", with_houses, "without", none_houses)
    ours = (f"SPL {none:.2f} without, {with_:.2f} with{_seed_values(with_by_seed, 2)} ({with_ - none:+.2f}; success within {radius} m); "
            f"higher in {test.up} of {len(with_houses or {})} houses" + _trained_agents({"learned": learned}))
    verdict = judge([test])
    if test.shown:
        verdict += f", with a gain {with_ - none:.2f} against the paper's 0.18"
    return Claim(claim, paper, ours, verdict, rule)


LOCALIZATION_CURVES = {"learned": "IL+RL Map+RGB", "curiosity": "IL+RL Curiosity", "random": "Random"}


def _localization_claim(results: Results) -> Claim:
    """The learned policy's top-1 success within 1 m is higher than curiosity's and random's, paired by house
    (each agent's value per house the mean over its training seeds), on the learned agent's feature set."""
    claim, paper = "Localisation is better after the learned policy's exploration than after curiosity or random", "learned > curiosity, random (top-1)"
    rule = "per house, top-1 success within 1 m: learned > curiosity, learned > random"
    first = results.downstream_members(LOCALIZATION_CURVES["learned"], "localization")
    feats = next(iter(results.summary("localization", first.labels[0])["by_features"])) if first else None
    members = {k: results.downstream_members(c, "localization", has=lambda s: feats in s["by_features"]) for k, c in LOCALIZATION_CURVES.items()}
    found = {k: [results.summary("localization", label)["by_features"][feats] for label in m.labels] for k, m in members.items() if m}
    top1 = {k: [s["at"]["1.0"]["top1"] for s in seeds] for k, seeds in found.items()}
    ours = (", ".join(f"{k} {statistics.fmean(v):.3f}{_seed_values(v, 3)}" for k, v in top1.items()) + f" (top-1 within 1 m, {feats})"
            + _trained_agents({k: m for k, m in members.items() if m})) if top1 else "—"
    missing = [f"{k} ({LOCALIZATION_CURVES[k]})" for k in LOCALIZATION_CURVES if k not in top1]
    per = {k: mean_over_seeds([{h: v["top1_1m"] for h, v in s["per_house"].items()} for s in seeds]) for k, seeds in found.items()}
    tests = [paired_houses("learned", per["learned"], k, per[k]) for k in ("curiosity", "random") if "learned" in per and k in per]
    verdict = judge(tests, ["localization with " + ", ".join(missing)] if missing else [])
    return Claim(claim, paper, ours, verdict, rule)


def write_claims(results_root: Path, out: Path) -> list[Path]:
    """paper_figures/claims.md and claims.csv from the results under `results_root`."""
    rows = claims(results_root)
    md = [
        "# The paper's claims, measured again",
        "",
        "Written by `explorenav figures` from the summaries under `results/`; the standard of evidence is in "
        "[docs/claims.md](../docs/claims.md), and each row's rule beside its verdict.",
        "Coverage in m² at the end of 1000-step episodes, 100 benchmark episodes; mean (min–max over runs, or the per-seed means).",
        f"Every verdict pairs values by house (a mean over the house's starts, runs and training seeds) with a two-sided sign test, "
        f"p < {SIGN_TEST_P}: **holds** when each stated lead is shown, **does not hold** when a reverse is shown, **not shown** otherwise "
        "(with each pair's split of houses and p).",
        "",
        "| claim | paper | ExploreNav | verdict | rule |",
        "|---|---|---|---|---|",
    ]
    md += [f"| {c.claim} | {c.paper} | {c.ours} | {c.verdict} | {c.rule} |" for c in rows]
    md += ["", "What lies behind each verdict: [docs/findings.md](../docs/findings.md)."]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("claim", "paper", "ours", "verdict", "rule"))
    w.writerows((c.claim, c.paper, c.ours, c.verdict, c.rule) for c in rows)
    write_text_atomic(out / "claims.md", "\n".join(md) + "\n")
    write_text_atomic(out / "claims.csv", buf.getvalue())
    return [out / "claims.md", out / "claims.csv"]
