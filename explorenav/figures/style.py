"""One style per agent, used by every figure: a colour, and a line style.

An agent is a curve of the paper's figures (explorenav.analysis.curves.CURVES, its
seeds in SEEDED) or one of the baselines drawn beside them (EXTRA_CURVES). Its
style comes from AGENT_STYLES whatever the figure:

- the ablation agents share a hue per training paradigm (IL+RL blue, IL orange,
  RL green) and a line style per input (Map+RGB solid, RGB dashed, Map dotted),
  so that the ablation figure reads as the paper's while each agent stays one style;
- an agent's training seeds share its style (a curve with seeds is drawn as their mean);
- a results label that is not what stands for its curve (an older recipe revision,
  the seeds before all of them have results) keeps the curve's colour with a line style of
  OTHER_MEMBER_LINESTYLES, chosen by its place among the curve's labels, so that two of them never look alike;
- an agent ExploreNav does not know (an outside agent, `--agent file.py:factory`)
  gets a colour of OUTSIDE_COLOURS, in the sorted order of such labels under the
  results root, so that it too keeps one colour in every figure.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from explorenav.agents import agent_label
from explorenav.errors import ExploreNavError
from explorenav.analysis.curves import CURVES, REVISIONS, SEEDED, TRAINING_SEEDS, Members, Results
from explorenav.figures.inputs import DRAWN_TASKS


@dataclass(frozen=True)
class Style:
    colour: str
    linestyle: str = "-"

    def kw(self) -> dict:
        """Keyword arguments of matplotlib's plot."""
        return {"color": self.colour, "linestyle": self.linestyle}


# Baselines the figures draw that no claim names.
EXTRA_CURVES: dict[str, tuple[str, ...]] = {"Frontier (tuned) + pose graph": ("frontier_pg",), "Oracle": ("oracle",)}
AGENT_STYLES: dict[str, Style] = {
    "Random": Style("#7f7f7f"),
    "Straight": Style("#8c564b"),
    "Frontier": Style("#d62728"),
    "Frontier (tuned)": Style("#e377c2"),
    "Frontier (tuned) + pose graph": Style("#7b4173"),
    "Oracle": Style("#000000"),
    "IL+RL Map+RGB": Style("#1f77b4"),
    "IL+RL RGB": Style("#17becf", "--"),
    "IL+RL Map": Style("#393b79", ":"),
    "IL Map+RGB": Style("#ff7f0e"),
    "IL RGB": Style("#d4a017", "--"),
    "IL Map": Style("#a6611a", ":"),
    "RL Map+RGB": Style("#2ca02c"),
    "RL RGB": Style("#8fbc3f", "--"),
    "RL Map": Style("#00441b", ":"),
    "IL+RL Curiosity": Style("#9467bd"),
    "IL+RL extrinsic 1/m²": Style("#c51b7d", "--"),
    "IL+RL extrinsic 4/m²": Style("#35978f", ":"),
    "IL+RL Map+RGB, trained with 10% noise": Style("#6a51a3", "--"),
    "IL+RL Map+RGB, 3.2M PPO steps": Style("#08519c", (0, (5, 1, 1, 1))),
    "IL+RL Map+RGB, trained with doors": Style("#ff1493"),
    "IL Map+RGB, trained with doors": Style("#ff1493", "--"),
    "IL+RL Map+RGB, 1000-step training": Style("#6baed6", (0, (3, 1))),
}
# Dash patterns of the labels drawn beside what stands for their curve; none is an agent's own (AGENT_STYLES)
OTHER_MEMBER_LINESTYLES = ("-.", (0, (3, 1, 1, 1, 1, 1)), (0, (8, 2, 1, 2)), (0, (6, 2)), (0, (1, 3)))
# Outside agents, in turn: colours no agent of AGENT_STYLES has (tab10's saturated ones are taken)
OUTSIDE_COLOURS = ("#e6550d", "#31a354", "#3182bd", "#756bb1", "#636363", "#f0027f", "#bf5b17", "#666600", "#1b9e77", "#d95f02")


def seed_of(label: str) -> tuple[str, int] | None:
    """(curve, seed) of a training seed's results label, else None."""
    for curve, (labels, _) in SEEDED.items():
        if label in labels:
            return curve, TRAINING_SEEDS[labels.index(label)]
    return None


def curve_of(label: str) -> str | None:
    """The agent (curve name) a results label belongs to, or None for an agent ExploreNav does not know."""
    seeded = seed_of(label)
    if seeded is not None:
        return seeded[0]
    return next((name for name, labels in {**CURVES, **EXTRA_CURVES}.items() if label in labels), None)


def curve_labels(curve: str) -> tuple[str, ...]:
    """Every results label ExploreNav knows for `curve`: its revisions (newest first), then its training seeds."""
    return tuple(dict.fromkeys((*CURVES.get(curve, EXTRA_CURVES.get(curve, ())), *SEEDED.get(curve, ((), 0))[0])))


def revision_of(label: str) -> int:
    """The recipe revision of a known label (1 unless claims says otherwise)."""
    seeded = seed_of(label)
    return SEEDED[seeded[0]][1] if seeded else REVISIONS.get(label, 1)


class Palette:
    """Styles of the agents in one results root: every figure drawn from it gives an agent the same one."""

    def __init__(self, labels: list[str] | tuple[str, ...] = ()):
        """`labels`: agent labels in the order their agents get OUTSIDE_COLOURS (the known ones are skipped)."""
        outside = [label for label in dict.fromkeys(labels) if curve_of(label) is None]
        self.outside = {label: OUTSIDE_COLOURS[i % len(OUTSIDE_COLOURS)] for i, label in enumerate(outside)}

    def style(self, label: str, stands_in: bool = True) -> Style:
        """`label`'s style; `stands_in` False for a label drawn beside what stands for its curve."""
        curve = curve_of(label)
        if curve is None:
            return Style(self.outside.get(label, OUTSIDE_COLOURS[0]))
        base = AGENT_STYLES[curve]
        if stands_in:
            return base
        place = curve_labels(curve).index(label)  # 0 is the newest revision, which stands for the curve once it has all seeds
        return Style(base.colour, OTHER_MEMBER_LINESTYLES[(place - 1) % len(OTHER_MEMBER_LINESTYLES)])


def palette(results: Path) -> Palette:
    """The palette of every agent with results under `results` (all the tasks the figures read), sorted by label."""
    return Palette(sorted({agent_of(p.parent.name, p) for task in DRAWN_TASKS for p in (Path(results) / task).glob("*/summary.json")}))


def agent_of(folder: str, summary_path: Path | None) -> str:
    """The agent a results folder stands for: a known agent's label when the folder holds a run of one under
    another name (a subset run, `frontier_first20`), else the folder's name (an outside agent's label)."""
    try:
        spec = json.loads(summary_path.read_text()).get("agent") if summary_path is not None else None
        agent = agent_label(spec) if spec else folder
    except (OSError, ValueError, AttributeError, ExploreNavError):  # unreadable, not an object, or a spec this version cannot read
        return folder
    return agent if curve_of(agent) is not None else folder


class DrawnResults(Results):
    """Results as the figures read them: a label counts for its curve once it has results at the noise level,
    whatever its episode length (claims judge 1000-step episodes only); the rule that picks a curve's seeds
    or its single run stays Results.members'. Each summary is read once."""

    def __init__(self, root: Path):
        super().__init__(root)
        self._read: dict[tuple[str, str], dict | None] = {}

    def summary(self, task: str, label: str) -> dict | None:
        if (task, label) not in self._read:
            self._read[task, label] = super().summary(task, label)
        return self._read[task, label]

    def has_results(self, task: str, label: str, eta: str, step: str) -> bool:
        s = self.summary(task, label)
        return s is not None and eta in s["by_eta"]


BASELINE_NAMES = {
    "random": "Random",
    "straight": "Straight",
    "frontier": "Frontier (paper)",
    "frontier_tuned": "Frontier (tuned, ExploreNav)",
    "frontier_pg": "Frontier (tuned) + pose graph",
    "oracle": "Oracle (true layout)",
}


def legend_name(label: str) -> str:
    """The paper's name of a results label (IL+RL Map+RGB, Frontier (paper), ...; a training seed's, its
    curve's), else the label itself."""
    if label in BASELINE_NAMES:
        return BASELINE_NAMES[label]
    seeded = seed_of(label)
    if seeded is not None:
        return seeded[0]
    return next((name for name, labels in CURVES.items() if label in labels), label)


def stand_in_name(m: Members, newest_revision: int) -> str:
    """The legend name of what stands for a paper curve: its revision unless that is revision 1 and no newer one
    is drawn (`newest_revision`), and its seed where one seed stands for a curve that has seeds."""
    seed = seed_of(m.labels[0]) if len(m.labels) == 1 else None
    said = ([f"revision {m.revision}"] if m.revision > 1 or m.revision < newest_revision else []) + ([f"seed {seed[1]}"] if seed else [])
    return legend_name(m.labels[0]) + (f" ({', '.join(said)})" if said else "")


def alone_name(label: str) -> str:
    """The legend name of a label drawn beside what stands for its curve: its revision, and its seed if it has one."""
    seed = seed_of(label)
    return legend_name(label) + f" (revision {revision_of(label)}" + (f", seed {seed[1]})" if seed else ")")
