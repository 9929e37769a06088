"""The paper's figures, regenerated from whatever results exist.

Each figure is written as PNG and PDF with a CSV of exactly the numbers
plotted beside it. A figure whose inputs are missing is skipped and named,
never drawn from placeholders.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from explorenav.agents import agent_label  # noqa: E402
from explorenav.figures.claims import CURVES, write_claims  # noqa: E402
from explorenav.io import atomic_path, write_text_atomic  # noqa: E402
from explorenav.seeding import agent_seed  # noqa: E402

AGENT_ORDER = ("random", "straight", "frontier", "frontier_tuned", "frontier_pg", "oracle")
# legend and CSV name of a curve, where not the agent label
CURVE_NAMES = {"frontier_pg": "frontier_tuned + pose graph"}


BASELINE_NAMES = {
    "random": "Random",
    "straight": "Straight",
    "frontier": "Frontier (paper)",
    "frontier_tuned": "Frontier (tuned, ExploreNav)",
    "frontier_pg": "Frontier (tuned) + pose graph",
    "oracle": "Oracle (true layout)",
}


def legend_name(label: str) -> str:
    """The paper's name of a results label (IL+RL Map+RGB, Frontier (paper), ...), else the label itself."""
    if label in BASELINE_NAMES:
        return BASELINE_NAMES[label]
    return next((name for name, labels in CURVES.items() if label in labels), label)


def _counts(episodes: int | None, runs: int) -> str:
    """'100 ep. × 3 runs', '1 run'."""
    r = f"{runs} run{'s' if runs != 1 else ''}"
    return f"{episodes} ep. × {r}" if episodes else r


def _save(fig, out: Path, name: str, header: tuple, rows: list) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        with atomic_path(out / f"{name}.{ext}") as tmp:
            # no timestamps: the same results give the same bytes
            meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
            fig.savefig(tmp, format=ext, dpi=150, bbox_inches="tight", metadata=meta)
        paths.append(out / f"{name}.{ext}")
    plt.close(fig)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    write_text_atomic(out / f"{name}.csv", buf.getvalue())
    return paths + [out / f"{name}.csv"]


def _summaries(results: Path, task: str) -> dict[str, dict]:
    """agent label -> summary.json of results/TASK/AGENT, in a stable order."""
    found = {p.parent.name: json.loads(p.read_text()) for p in sorted((results / task).glob("*/summary.json"))}
    rank = {a: i for i, a in enumerate(AGENT_ORDER)}
    return dict(sorted(found.items(), key=lambda kv: (rank.get(kv[0], len(rank)), kv[0])))


def _curves_figure(summaries: dict[str, dict], title: str, out: Path, name: str) -> list[Path]:
    fig, ax = plt.subplots(figsize=(5, 3.6))
    rows = []
    for agent, s in summaries.items():
        c = s["by_eta"]["0.00"]["curve"]
        t = np.arange(len(c["mean"]))
        ax.plot(t, c["mean"], label=f"{legend_name(agent)} ({_counts(s.get('episodes'), s['runs'])})")
        ax.fill_between(t, c["min"], c["max"], alpha=0.25)
        rows += [(agent, int(k), c["mean"][k], c["min"][k], c["max"][k]) for k in t]
    ax.set_xlabel("time step")
    ax.set_ylabel("coverage (m²)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out, name, ("agent", "step", "mean_m2", "min_m2", "max_m2"), rows)


def coverage_vs_time(results: Path, out: Path) -> list[Path] | str:
    s = _summaries(results, "coverage")
    if not s:
        return f"no results in {results / 'coverage'} (run `explorenav eval --task coverage --agent NAME`)"
    return _curves_figure(s, "Coverage on test houses (mean, min–max over runs)", out, "coverage_vs_time")


def affordance(results: Path, out: Path) -> list[Path] | str:
    s = _summaries(results, "affordance")
    if not s:
        return f"no results in {results / 'affordance'} (run `explorenav eval --task affordance --agent NAME`)"
    return _curves_figure(s, "Doors drawn but passable", out, "affordance_mismatch")


def coverage_vs_noise(results: Path, out: Path) -> list[Path] | str:
    summaries = _summaries(results, "noise")
    if not summaries:
        return f"no results in {results / 'noise'} (run `explorenav eval --task noise --agent NAME`)"
    fig, ax = plt.subplots(figsize=(5, 3.6))
    rows = []
    for agent, s in summaries.items():
        etas = sorted(s["by_eta"], key=float)
        x = np.array([100 * float(e) for e in etas])
        m = np.array([s["by_eta"][e]["final"]["mean"] for e in etas])
        lo = np.array([s["by_eta"][e]["final"]["min"] for e in etas])
        hi = np.array([s["by_eta"][e]["final"]["max"] for e in etas])
        base = agent_label(s.get("agent", agent))  # the agent's own name, whatever folder holds the run
        curve = CURVE_NAMES.get(base, base)
        ax.errorbar(x, m, yerr=[m - lo, hi - m], marker="o", capsize=3, label=f"{legend_name(base)} ({_counts(s['episodes'], s['runs'])})")
        rows += [(agent, curve, e, s["steps"], s["episodes"], s["runs"], mm, ll, hh) for e, mm, ll, hh in zip(etas, m, lo, hi)]
    ax.set_xlabel("noise η (%)")
    ax.set_ylabel("coverage at episode end (m²)")
    ax.set_title("Coverage under odometry noise")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out, "coverage_vs_noise", ("agent", "curve", "eta", "steps", "episodes", "runs", "mean_m2", "min_m2", "max_m2"), rows)


def house_layouts(houses: Path, out: Path) -> list[Path] | str:
    from explorenav.houses.draw import layout_image
    from explorenav.houses.schema import load_house

    train, test = sorted((houses / "train").glob("*.json")), sorted((houses / "test").glob("*.json"))
    if len(train) < 3 or len(test) < 3:
        return f"need at least 3 train and 3 test houses in {houses} (run `explorenav houses generate`)"
    picks = [(p, "train") for p in train[:3]] + [(p, "test") for p in test[:3]]
    fig, axes = plt.subplots(1, 6, figsize=(13, 2.6))
    rows = []
    for ax, (path, split) in zip(axes, picks):
        house = load_house(path)
        ax.imshow(layout_image(house), cmap="gray", vmin=0, vmax=255)
        ax.set_title(f"{house.id}\n{house.meta.traversable_area_m2:.0f} m²", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        rows.append((house.id, split, house.meta.traversable_area_m2))
    paths = _save(fig, out, "house_layouts", ("house_id", "split", "traversable_area_m2"), rows)

    areas = {split: [load_house(p).meta.traversable_area_m2 for p in files] for split, files in (("train", train), ("test", test))}
    fig, ax = plt.subplots(figsize=(5, 3.4))
    bins = np.arange(0, 700, 50)
    for split, a in areas.items():
        ax.hist(a, bins=bins, alpha=0.6, label=f"{split} (mean {np.mean(a):.1f} m²)")
    ax.set_xlabel("traversable area (m²)")
    ax.set_ylabel("houses")
    ax.legend(fontsize=8)
    ax.set_title("Area of training and test houses")
    rows = [(split, i, a) for split, vals in areas.items() for i, a in enumerate(vals)]
    return paths + _save(fig, out, "house_area_histogram", ("split", "index", "traversable_area_m2"), rows)


def map_snapshots(houses: Path, out: Path, agent_name: str = "frontier", steps: int = 1000) -> list[Path] | str:
    """One episode on test_000: the true map at four times, and the policy inputs at t and t+10."""
    from explorenav.agents import make_agent
    from explorenav.env.explore_env import ExploreNavEnv
    from explorenav.houses.schema import load_house
    from explorenav.mapping.egocentric import topdown_rgb

    path = houses / "test" / "test_000.json"
    if not path.exists():
        return f"{path} missing (run `explorenav houses generate --split test`)"
    house = load_house(path)
    env = ExploreNavEnv(houses=(str(path),), max_steps=steps)
    agent = make_agent(agent_name, seed=agent_seed(0), house=house)
    obs, info = env.reset(seed=0)
    agent.reset(obs, info)
    snap_at, snaps, inputs, rows = {steps // 10, steps // 4, steps // 2, steps}, {}, {}, []
    input_t = 100
    for t in range(1, steps + 1):
        obs, _, _, _, info = env.step(agent.act(obs))
        if t in (input_t, input_t + 10):
            inputs[t] = {k: obs[k].copy() for k in ("rgb", "coarse_map", "fine_map")}
        if t in snap_at:
            snaps[t] = topdown_rgb(env.true_map.labels).copy()
            rows.append((agent_name, house.id, t, round(info["true_coverage_m2"], 2)))
    env.close()
    fig, axes = plt.subplots(1, len(snaps), figsize=(3 * len(snaps), 3))
    for ax, (t, img) in zip(axes, sorted(snaps.items())):
        ax.imshow(img)
        ax.set_title(f"t = {t}: {dict((r[2], r[3]) for r in rows)[t]:.0f} m²", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    paths = _save(fig, out, "map_snapshots", ("agent", "house_id", "step", "true_coverage_m2"), rows)
    fig, axes = plt.subplots(2, 3, figsize=(7, 4.8))
    for r, t in enumerate(sorted(inputs)):
        for c, key in enumerate(("rgb", "coarse_map", "fine_map")):
            axes[r, c].imshow(inputs[t][key])
            axes[r, c].set_title(f"{key}, t = {t}", fontsize=8)
            axes[r, c].set_xticks([])
            axes[r, c].set_yticks([])
    known = [(t, key, int((inputs[t][key] != 255).any(axis=2).sum())) for t in sorted(inputs) for key in ("coarse_map", "fine_map")]
    return paths + _save(fig, out, "policy_inputs", ("step", "input", "known_pixels"), known)


TRAINING_CURVE_WINDOW_EPISODES = 100  # smoothing window of the training curve


def training_curves(runs: Path | list[Path], out: Path) -> list[Path] | str:
    """Mean episode true coverage against env steps, one line per PPO run under `runs` (one root or several).

    Each PPO iteration logs the mean of its few episodes (4 in the cpu recipes), so the
    solid line is a trailing mean over the last TRAINING_CURVE_WINDOW_EPISODES episodes;
    the per-iteration means are drawn faint behind it.
    """
    roots = [Path(runs)] if isinstance(runs, (str, Path)) else [Path(r) for r in runs]
    files = sorted({(f, f.parent.parent.relative_to(root)) for root in roots for f in root.glob("**/ppo/metrics.csv")})
    if not files:
        return f"no PPO metrics under {', '.join(map(str, roots))} (run `explorenav train --recipe ...`)"
    fig, ax = plt.subplots(figsize=(5, 3.6))
    rows = []
    for f, run in files:
        with open(f) as fh:
            data = [(int(r["steps"]), int(r["episodes"]), float(r["true_coverage_m2"])) for r in csv.DictReader(fh)]
        if not data:
            continue
        steps = np.array([d[0] for d in data])
        per_iter = np.diff([0] + [d[1] for d in data])  # episodes in each iteration
        cov = np.array([d[2] for d in data])
        k = max(1, round(TRAINING_CURVE_WINDOW_EPISODES / max(1, int(per_iter.max()))))
        c = np.cumsum(np.insert(cov * per_iter, 0, 0.0))
        n = np.cumsum(np.insert(per_iter, 0, 0))
        lo = np.maximum(np.arange(1, len(cov) + 1) - k, 0)
        smooth = (c[1:] - c[lo]) / (n[1:] - n[lo])
        label = legend_name(f"{run.name}-ppo-last")
        faint = f"per-iteration mean of {int(per_iter.max())} episodes (faint)" if not rows else None
        line = ax.plot(steps, cov, alpha=0.2, linewidth=0.7, label=faint)[0]
        ax.plot(steps, smooth, color=line.get_color(), label=f"{label}: mean of the last {k * int(per_iter.max())} episodes")
        rows += [(str(run), int(st), round(float(cv), 3), round(float(sm), 3)) for st, cv, sm in zip(steps, cov, smooth)]
    if not rows:
        plt.close(fig)
        return f"PPO metrics under {', '.join(map(str, roots))} are empty"
    ax.set_xlabel("env steps (millions)")
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1e6:g}"))
    ax.set_ylabel("mean episode coverage (m², 500 steps)")
    ax.set_title("Training curve (train houses)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, out, "training_curve", ("run", "steps", "true_coverage_m2", "smoothed_m2"), rows)


FIGURES: dict[str, Callable] = {
    "coverage_vs_time": lambda r, h, ru, o: coverage_vs_time(r, o),
    "coverage_vs_noise": lambda r, h, ru, o: coverage_vs_noise(r, o),
    "affordance_mismatch": lambda r, h, ru, o: affordance(r, o),
    "house_layouts": lambda r, h, ru, o: house_layouts(h, o),
    "map_snapshots": lambda r, h, ru, o: map_snapshots(h, o),
    "training_curve": lambda r, h, ru, o: training_curves(ru, o),
    "claims": lambda r, h, ru, o: write_claims(r, o),
}


def make_all(results: Path, houses: Path, runs: Path | list[Path], out: Path) -> dict[str, list[Path] | str]:
    """Draw every figure it can; a string value names what is missing."""
    return {name: fn(results, houses, runs, out) for name, fn in FIGURES.items()}
