"""Training runs side by side: what settings were chosen on (docs/learning.md, revision 2).

For each run folder, from its own files only:
  - the recipe settings that differ between the runs compared (recipe.resolved.yaml);
  - PPO training statistics over a window of env steps (ppo/metrics.csv): the mean over the
    iterations whose step counter falls in (lo, hi] of true coverage (m², the training episodes'
    end-of-episode coverage), collisions per episode, approx KL, clip fraction and explained variance;
  - its evaluation summary, when one exists under RESULTS/LABEL (e.g. `eval --split train` into
    results/decisions/; several roots: the first that has the label): mean coverage at 500 and 1000 steps,
    collisions an episode, and the paired test of the best evaluated run (most coverage at 1000 steps)
    against it: per-house final coverage, the claims' two-sided sign test
    (explorenav.analysis.claims.paired_houses), so "best" is shown or not by the same rule as every
    verdict. Two evaluations are paired only on one episode set (same_episodes).
The window is the same for every run, so runs with other batch sizes compare at equal env steps;
or (`last`) each run's own last N env steps, so runs of other lengths compare at their ends.
"""

from __future__ import annotations

import json
from pathlib import Path

from explorenav.analysis.claims import paired_houses
from explorenav.analysis.curves import Results
from explorenav.config import validated
from explorenav.errors import ExploreNavError
from explorenav.io import read_summary
from explorenav.learn.metrics import RUN_RECIPE_FILE, read_metrics, read_run_recipe
from explorenav.learn.recipe import Recipe, recipe_dict

METRIC_COLUMNS = ("true_coverage_m2", "collisions", "approx_kl", "clip_frac", "explained_variance")


def flat_settings(d, prefix: str = "") -> dict[str, object]:
    """A recipe's nested settings as {"ppo.lr": 1e-4, "stages.0.kind": "bc", ...}."""
    if isinstance(d, dict):
        return {k: v for key, value in d.items() for k, v in flat_settings(value, f"{prefix}{key}.").items()}
    if isinstance(d, list):
        return {k: v for i, value in enumerate(d) for k, v in flat_settings(value, f"{prefix}{i}.").items()}
    return {prefix[:-1]: d}


def window_means(metrics_csv: Path, lo: int | None, hi: int | None, last: int | None = None) -> dict[str, float]:
    """Mean of METRIC_COLUMNS over the rows with lo < steps <= hi, or (`last`) over the run's last `last`
    env steps; with the window's bounds ("lo", "hi"). A one-line error when no row falls in it."""
    every = read_metrics(metrics_csv, ("steps", *METRIC_COLUMNS))
    if last is not None:
        hi = max((int(r["steps"]) for r in every), default=0)
        lo = hi - last
    rows = [r for r in every if lo < int(r["steps"]) <= hi]
    if not rows:
        raise ExploreNavError(f"{metrics_csv}: no iteration between {lo:,} and {hi:,} env steps")
    return {c: sum(float(r[c]) for r in rows) / len(rows) for c in METRIC_COLUMNS} | {"iterations": len(rows), "lo": lo, "hi": hi}


def compare_runs(runs: list[Path], lo: int | None, hi: int | None, results: Path | list[Path], last: int | None = None) -> dict:
    """{"window": [lo, hi] or {"last": N}, "settings": keys that differ, "runs": [{run, settings, train, eval, results}]};
    each run's "train" holds its own window's bounds (lo, hi); "results": the root its evaluation came from
    (the first of `results` that has RUN-ppo-last)."""
    roots = [Path(results)] if isinstance(results, (str, Path)) else [Path(r) for r in results]
    recipes = {}
    for run in runs:
        if not (run / RUN_RECIPE_FILE).is_file() or not (run / "ppo" / "metrics.csv").is_file():
            raise ExploreNavError(f"{run}: not a PPO run folder (needs {RUN_RECIPE_FILE} and ppo/metrics.csv)")
        recipe = recipe_dict(validated(Recipe, read_run_recipe(run), str(run / RUN_RECIPE_FILE)))  # keys added since: their defaults
        ppo = next(st for st in recipe["stages"] if st["kind"] == "ppo")
        recipes[run] = flat_settings({k: v for k, v in recipe.items() if k not in ("stages", "device")} | {"ppo": ppo})
    keys = sorted({k for r in recipes.values() for k in r} - {"device"})
    differ = [k for k in keys if len({json.dumps(r.get(k)) for r in recipes.values()}) > 1 and k not in ("ppo.init", "ppo.total_steps")]
    rows, summaries = [], {}
    for run in runs:
        label = f"{run.name}-ppo-last"
        root = next((r for r in roots if (r / label / "summary.json").is_file()), None)
        evaluation = None
        if root is not None:
            summaries[str(run)] = read_summary(root / label / "summary.json")
            clean = summaries[str(run)]["by_eta"]["0.00"]
            evaluation = {step: clean["at"][step]["mean"] for step in ("500", "1000") if step in clean["at"]}
            if "collisions_mean" in clean:
                evaluation["collisions"] = clean["collisions_mean"]
        rows.append({"run": str(run), "label": label, "settings": {k: recipes[run].get(k) for k in differ},
                     "train": window_means(run / "ppo" / "metrics.csv", lo, hi, last), "eval": evaluation,
                     "results": None if root is None else str(root)})  # fmt: skip
    _pair_with_best(rows, summaries)
    return {"window": {"last": last} if last is not None else [lo, hi], "settings": differ, "runs": rows}


def same_episodes(a: dict, b: dict) -> bool:
    """Whether two evaluation summaries ran one episode set without noise: the same episodes_digest of their
    η = 0 rows when both name one. A row from before the digest: the same episode indices, length and doors,
    and the same mean coverage at step 0 (the first view of each episode's start, before any action: it
    tells the training houses' episodes from the test houses')."""
    digests = [s["by_eta"].get("0.00", {}).get("episodes_digest") for s in (a, b)]
    if None not in digests:
        return digests[0] == digests[1]

    def key(s: dict):
        clean = s["by_eta"].get("0.00", {})
        start = clean.get("curve", {}).get("mean", [None])[0]
        return s.get("steps"), s.get("door_mode"), start, clean.get("final_by_episode", {}).get("index")
    return key(a) == key(b)


def _pair_with_best(rows: list[dict], summaries: dict[str, dict]) -> None:
    """Give each evaluated row "vs_best": the best row's lead over it, paired by house (None for the best);
    not paired (p None) when the two ran different episode sets. `summaries`: run -> its evaluation summary."""
    evaluated = [r for r in rows if r["eval"] and "1000" in r["eval"]]
    for r in rows:
        r["vs_best"] = None
    if len(evaluated) < 2:
        return
    best = max(evaluated, key=lambda r: r["eval"]["1000"])
    root = lambda r: Results(Path(r["results"]).parent)  # noqa: E731
    task = lambda r: Path(r["results"]).name  # noqa: E731
    best_houses = root(best).house_means(best["label"], task(best))
    for r in evaluated:
        if r is not best:
            other = root(r).house_means(r["label"], task(r)) if same_episodes(summaries[best["run"]], summaries[r["run"]]) else None
            t = paired_houses(best["label"], best_houses, r["label"], other)
            r["vs_best"] = {"best": best["run"], "up": t.up, "down": t.down, "p": t.p, "shown": t.shown}


def markdown(report: dict) -> str:
    """The comparison as a Markdown table."""
    mm = lambda steps: f"{steps / 1e6:g}"  # noqa: E731
    own = isinstance(report["window"], dict)  # each run's own last N steps: a window column
    window = f"last {mm(report['window']['last'])}M" if own else f"{mm(report['window'][0])}–{mm(report['window'][1])}M"
    head = ["run", *report["settings"], *(["window, M env steps"] if own else []), f"train coverage m² ({window})", "collisions", "approx KL", "clip frac",
            "expl. var.", "eval 500 / 1000 steps m²", "eval collisions", "best's lead (houses up / down, p)"]  # fmt: skip
    roots = {r["results"] for r in report["runs"] if r["results"]}
    if len(roots) > 1:
        head.append("results")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in report["runs"]:
        t, e = r["train"], r["eval"]
        ev = f"{e.get('500', float('nan')):.1f} / {e.get('1000', float('nan')):.1f}" if e else "—"
        coll = f"{e['collisions']:.1f}" if e and "collisions" in e else "—"
        v = r.get("vs_best")
        lead = "best" if e and v is None and any(x.get("vs_best") for x in report["runs"]) else "—"
        if v is not None:
            lead = f"{v['up']} / {v['down']}, p = {v['p']:.2g}" if v["p"] is not None else "not paired"
        cells = [Path(r["run"]).name, *(str(r["settings"][k]) for k in report["settings"]), *([f"{mm(t['lo'])}–{mm(t['hi'])}"] if own else []),
                 f"{t['true_coverage_m2']:.1f}",
                 f"{t['collisions']:.1f}", f"{t['approx_kl']:.2g}", f"{t['clip_frac']:.3f}", f"{t['explained_variance']:.2f}", ev,
                 coll, lead]  # fmt: skip
        if len(roots) > 1:
            cells.append(r["results"] or "—")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
