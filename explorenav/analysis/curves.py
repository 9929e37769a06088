"""The curves of the paper's figures and the results that stand for them.

A curve (e.g. "IL+RL Map+RGB") is drawn, and judged in the claims, from one results label
(explorenav.agents.agent_label) or, once every seed has results, from its training seeds.
`Results` reads the summaries under a results root (results/TASK/LABEL/summary.json) and answers
per curve: its members, its coverage, its per-house means.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from explorenav.io import read_summary
from explorenav.tasks.episodes import STARTS_PER_HOUSE
# The baselines first, in this order, wherever results are listed.
AGENT_ORDER = ("random", "straight", "frontier", "frontier_tuned", "frontier_pg", "oracle")

# Results label (explorenav.agents.agent_label) of each curve of the paper's figures, first found wins.
CURVES: dict[str, tuple[str, ...]] = {
    "Random": ("random",),
    "Straight": ("straight",),
    "Frontier": ("frontier",),
    "Frontier (tuned)": ("frontier_tuned",),
    "IL+RL Map+RGB": ("il_rl_map_rgb_r2_s0-ppo-last", "il_rl_map_rgb-ppo-last"),  # revision 2's seed 0 first
    "IL+RL RGB": ("il_rl_rgb-ppo-last",),
    "IL+RL Map": ("il_rl_map-ppo-last",),
    "IL+RL Curiosity": ("il_rl_curiosity_r2-ppo-last", "il_rl_curiosity-ppo-last"),
    "IL Map+RGB": ("il_map_rgb-bc-best", "il_rl_map_rgb-bc-best"),
    "IL RGB": ("il_rgb-bc-best", "il_rl_rgb-bc-best"),
    "IL Map": ("il_map-bc-best", "il_rl_map-bc-best"),
    "RL Map+RGB": ("rl_map_rgb_r3_s0-ppo-last", "rl_map_rgb_r2_s0-ppo-last", "rl_map_rgb-ppo-last"),  # newest revision first
    "RL RGB": ("rl_rgb-ppo-last",),
    "RL Map": ("rl_map-ppo-last",),
    "IL+RL extrinsic 1/m²": ("il_rl_extrinsic_1-ppo-last",),
    "IL+RL extrinsic 4/m²": ("il_rl_extrinsic_4-ppo-last",),
    "IL+RL Map+RGB, trained with 10% noise": ("il_rl_map_rgb_noise10-ppo-last",),
    "IL+RL Map+RGB, 3.2M PPO steps": ("il_rl_map_rgb_3m2-ppo-last",),
    "IL+RL Map+RGB, trained with doors": ("il_rl_map_rgb_doors_r2-ppo-last",),
    "IL Map+RGB, trained with doors": ("il_map_rgb_doors-bc-best",),  # its BC stage: demos replayed with passable doors
    # beyond the paper: the same learner trained on 1000-step episodes (recipes/cpu/il_rl_map_rgb_h1000_r2.yaml)
    "IL+RL Map+RGB, 1000-step training": ("il_rl_map_rgb_h1000_r2-ppo-last",),
}
# The ablation grid (paper §4.3): each training paradigm with each input; "PARADIGM INPUT" names a curve.
PARADIGMS = ("RL", "IL", "IL+RL")
INPUTS = ("Map+RGB", "RGB", "Map")

TRAINING_SEEDS = (0, 1, 2)


def seed_labels(run: str, stage: str) -> tuple[str, ...]:
    """The results labels of a training's seeds: run `RUN_sK` for K in TRAINING_SEEDS, `stage` e.g. 'ppo-last'."""
    return tuple(f"{run}_s{k}-{stage}" for k in TRAINING_SEEDS)


# Curves trained with several seeds (recipes/study/revision2.yaml), with their recipe revision: judged on
# every seed once all have results, else on the first single run of CURVES that has (the newest revision's
# seed 0 first). BC has no revision-2 change, so IL Map+RGB's seed 0 is the shipped BC stage. RL only's seeds
# are revision 3 (1e-4: revision 2's 3e-4 did not hold up at full length; docs/learning.md).
SEEDED: dict[str, tuple[tuple[str, ...], int]] = {
    "IL+RL Map+RGB": (seed_labels("il_rl_map_rgb_r2", "ppo-last"), 2),
    "IL Map+RGB": (("il_rl_map_rgb-bc-best", "il_map_rgb_s1-bc-best", "il_map_rgb_s2-bc-best"), 1),
    "RL Map+RGB": (seed_labels("rl_map_rgb_r3", "ppo-last"), 3),
}
# The recipe revision of the single-run labels that are not revision 1.
REVISIONS: dict[str, int] = {"il_rl_curiosity_r2-ppo-last": 2, "il_rl_map_rgb_doors_r2-ppo-last": 2,
                             "il_rl_map_rgb_h1000_r2-ppo-last": 2, "il_rl_map_rgb_r2_s0-ppo-last": 2,
                             "rl_map_rgb_r2_s0-ppo-last": 2, "rl_map_rgb_r3_s0-ppo-last": 3}


@dataclass(frozen=True)
class Members:
    """What stands for a curve in one task: one results label per training seed, and their recipe revision."""

    curve: str
    labels: tuple[str, ...]
    revision: int

    @property
    def seeds(self) -> int:
        return len(self.labels)

    @property
    def baseline(self) -> bool:
        """A baseline of AGENT_ORDER: nothing trained, so no recipe revision and no training seeds."""
        return all(label in AGENT_ORDER for label in self.labels)

    def describe(self) -> str:
        if self.baseline:
            return f"{self.curve} (baseline)"
        return f"{self.curve} (revision {self.revision}, {self.seeds} seed{'s' if self.seeds > 1 else ''})"


@dataclass(frozen=True)
class Stat:
    """A curve's mean coverage (m²). One seed: min–max over its `runs` runs; seeds: the per-seed means."""

    mean: float
    lo: float
    hi: float
    runs: int
    seed_means: tuple[float, ...] = ()

    def __str__(self) -> str:
        if len(self.seed_means) > 1:
            seeds = ", ".join(f"{m:.1f}" for m in self.seed_means)
            return f"{self.mean:.1f} ({len(self.seed_means)} seeds: {seeds}; {self.runs} runs each)"
        return f"{self.mean:.1f} ({self.lo:.1f}–{self.hi:.1f}, {self.runs} runs)" if self.runs > 1 else f"{self.mean:.1f} (1 run)"


class Results:
    """Reads the summaries under a results root (results/TASK/LABEL/summary.json)."""

    def __init__(self, root: Path):
        self.root = Path(root)

    def summary(self, task: str, label: str) -> dict | None:
        path = self.root / task / label / "summary.json"
        return read_summary(path) if path.is_file() else None

    def has_results(self, task: str, label: str, eta: str, step: str) -> bool:
        """Whether `label` has `task` results at `eta` reaching `step` (a hook: the figures accept any length)."""
        s = self.summary(task, label)
        return s is not None and eta in s["by_eta"] and step in s["by_eta"][eta]["at"]

    def members(self, curve: str, task: str = "coverage", eta: str = "0.00", step: str = "1000",
                also: tuple[tuple[str, str], ...] = (), revision: int | None = None) -> Members | None:
        """The labels that stand for `curve` in `task` at `eta` up to `step`: its seeds when every one has
        results, else the first label of CURVES that has; None when none has. `also`: more (task, eta)
        pairs the same labels must have results in, so that a row comparing a curve across tasks or noise
        levels reads one set of agents throughout. `revision`: only agents of that recipe revision."""
        needs = ((task, eta), *also)
        for labels, rev in self._candidates(curve):
            if revision not in (None, rev):
                continue
            if all(self.has_results(t, label, e, step) for label in labels for t, e in needs):
                return Members(curve, labels, rev)
        return None

    def downstream_members(self, curve: str, task: str, has: Callable[[dict], bool] = lambda summary: True) -> Members | None:
        """The labels that stand for `curve` in a task with one summary an agent and no noise levels or steps
        (localization, spl): its seeds when every one has a summary for which `has` holds, else the first label
        of CURVES that has; None when none has."""
        for labels, rev in self._candidates(curve):
            if all((s := self.summary(task, label)) is not None and has(s) for label in labels):
                return Members(curve, labels, rev)
        return None

    def revisions(self, curve: str, task: str = "coverage", eta: str = "0.00", step: str = "1000") -> set[int]:
        """The recipe revisions at which `curve` has results in `task` at `eta` up to `step`."""
        revs = {rev for _, rev in self._candidates(curve)}
        return {rev for rev in revs if self.members(curve, task, eta, step, revision=rev) is not None}

    @staticmethod
    def _candidates(curve: str):
        """The label sets that may stand for `curve`, preferred first: its seeds, then each label of CURVES."""
        if curve in SEEDED:
            yield SEEDED[curve]
        for label in CURVES.get(curve, (curve,)):
            yield (label,), REVISIONS.get(label, 1)

    def shared_revision(self, a: str, b: str, task: str = "coverage", eta: str = "0.00") -> int | None:
        """The newest recipe revision at which both curves have results in `task` at `eta`, or None."""
        return max(self.revisions(a, task, eta) & self.revisions(b, task, eta), default=None)

    def coverage(self, curve: str, task: str = "coverage", eta: str = "0.00", step: str = "1000",
                 also: tuple[tuple[str, str], ...] = (), revision: int | None = None) -> Stat | None:
        """A curve's coverage at `step` (m²) in `task`'s results at noise `eta`, or None if not evaluated
        (`also`, `revision`: as for `members`)."""
        m = self.members(curve, task, eta, step, also, revision)
        if m is None:
            return None
        stats = [(s["by_eta"][eta]["at"][step], s["runs"]) for s in (self.summary(task, label) for label in m.labels)]
        if len(stats) == 1:
            (v, runs), = stats
            return Stat(v["mean"], v["min"], v["max"], runs)
        means = tuple(v["mean"] for v, _ in stats)
        return Stat(sum(means) / len(means), min(means), max(means), stats[0][1], means)

    def house_means(self, curve: str, task: str = "coverage", eta: str = "0.00",
                    also: tuple[tuple[str, str], ...] = (), step: str | None = None,
                    revision: int | None = None) -> dict[int, float] | None:
        """A curve's final coverage (m²), or its coverage at `step`, per benchmark house (episode index //
        STARTS_PER_HOUSE, as the episode set is laid out): the mean over the house's starts and runs, then
        over seeds; None when not evaluated or when a summary has no per-episode values there (`also`,
        `revision`: as for `members`)."""
        m = self.members(curve, task, eta, step or "1000", also, revision)
        if m is None:
            return None
        per_seed = [_house_means(self.summary(task, label), eta, step) for label in m.labels]
        return None if any(h is None for h in per_seed) else mean_over_seeds(per_seed)


def mean_over_seeds(per_seed: list[dict]) -> dict | None:
    """Per house, the mean of the seeds' values ({house: value} each); None when the seeds cover different
    houses (nothing to pair)."""
    if any(set(h) != set(per_seed[0]) for h in per_seed):
        return None
    return {house: sum(h[house] for h in per_seed) / len(per_seed) for house in per_seed[0]}


def _house_means(summary: dict, eta: str, step: str | None = None) -> dict[int, float] | None:
    """Per house, the mean final coverage, or at `step` (a checkpoint step before the last: at_by_episode)."""
    row = summary["by_eta"][eta]
    per = row.get("final_by_episode")
    if per is None:
        return None
    if step is not None:
        at = row.get("at_by_episode", {}).get(step)  # a checkpoint step before the last
        if at is not None:
            per = {"index": per["index"], "runs": at}
        elif step != str(summary.get("steps")):
            return None
    values: dict[int, list[float]] = {}
    for k, index in enumerate(per["index"]):
        values.setdefault(index // STARTS_PER_HOUSE, []).extend(run[k] for run in per["runs"])
    return {house: sum(v) / len(v) for house, v in values.items()}


# -- the paired test ---------------------------------------------------------------------------------


def task_summaries(results: Path, task: str) -> dict[str, dict]:
    """agent label -> summary.json of results/TASK/AGENT, in a stable order."""
    found = {p.parent.name: read_summary(p) for p in sorted((results / task).glob("*/summary.json"))}
    rank = {a: i for i, a in enumerate(AGENT_ORDER)}
    return dict(sorted(found.items(), key=lambda kv: (rank.get(kv[0], len(rank)), kv[0])))
