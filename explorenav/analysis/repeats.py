"""Whether one training run repeats another: the reproduction check of a seeded rerun.

Two runs of one recipe and seed on one code version log the same metrics row for row, whatever machine
load did to their clocks. For each stage both runs have (bc/, ppo/), this reads the two metrics.csv
files as written (learn.metrics checks them) and compares every row they share, value by value as text, leaving out the wall-clock
columns (TIME_COLUMNS). A run still training is checked over the rows it has. Where a stage is finished in
both runs, their policies are compared too, bit for bit (learn.checkpoint.policy_digest: the model config and
every weight), so a rerun is shown to end at the same agent, not only to log the same numbers. The recipes'
differing settings are listed, not judged: a decision run and the shipped recipe that adopts its setting may
differ in name and revision only.
"""

from __future__ import annotations

import json
from pathlib import Path

from explorenav.analysis.compare import flat_settings
from explorenav.errors import ExploreNavError
from explorenav.learn.metrics import read_metrics_table, read_run_recipe, stage_finished

TIME_COLUMNS = ("time_s", "steps_per_s")  # wall-clock: no two runs share them
STAGES = ("bc", "ppo")
POLICY_FILES = ("last.pt", "best.pt")  # a stage's final policy, and BC's chosen one (the one a shipped BC stage keeps)


def repeat_stage(run_csv: Path, reference_csv: Path) -> dict:
    """One stage: {"rows", "reference_rows", "compared", "columns", "only_in_one", "identical", "first_difference"}.
    first_difference: the first shared row and column whose values differ, {row, key, column, run, reference};
    identical: at least one row compared and none differs."""
    run_cols, run_rows = read_metrics_table(run_csv)
    ref_cols, ref_rows = read_metrics_table(reference_csv)
    columns = [c for c in ref_cols if c in run_cols and c not in TIME_COLUMNS]
    compared = min(len(run_rows), len(ref_rows))
    first = None
    for i in range(compared):
        column = next((c for c in columns if run_rows[i][c] != ref_rows[i][c]), None)
        if column is not None:
            key = next((c for c in ("iteration", "epoch") if c in ref_cols), ref_cols[0])
            first = {"row": i + 1, "key": f"{key} {ref_rows[i][key]}", "column": column, "run": run_rows[i][column], "reference": ref_rows[i][column]}
            break
    return {"rows": len(run_rows), "reference_rows": len(ref_rows), "compared": compared, "columns": columns,
            "only_in_one": sorted(set(run_cols) ^ set(ref_cols)), "identical": compared > 0 and first is None, "first_difference": first}  # fmt: skip


def repeat_policies(run: Path, reference: Path, stage: str) -> dict[str, bool] | None:
    """{file: the two policies are the same} for each of POLICY_FILES that both runs' finished `stage` holds;
    None when the stage is not finished in both (a policy saved mid-training is not the end of the run)."""
    from explorenav.learn.checkpoint import policy_digest

    if not (stage_finished(run, stage) and stage_finished(reference, stage)):
        return None
    files = [f for f in POLICY_FILES if (run / stage / f).is_file() and (reference / stage / f).is_file()]
    return {f: policy_digest(run / stage / f) == policy_digest(reference / stage / f) for f in files}


def _settings(run: Path) -> dict[str, object]:
    return flat_settings(read_run_recipe(run))


def repeats(run: Path, reference: Path) -> dict:
    """{"run", "reference", "settings_differ", "stages": {stage: repeat_stage(...) with "policies" (repeat_policies)},
    "identical"}: identical when every stage both have repeats the reference over the rows it has, and ends at the
    same policy where both finished it. A one-line error when the two share no stage with metrics."""
    stages = {s: repeat_stage(run / s / "metrics.csv", reference / s / "metrics.csv") for s in STAGES
              if (run / s / "metrics.csv").is_file() and (reference / s / "metrics.csv").is_file()}  # fmt: skip
    if not stages:
        raise ExploreNavError(f"{run} and {reference} share no stage with metrics ({', '.join(f'{s}/metrics.csv' for s in STAGES)})")
    for stage, report in stages.items():
        report["policies"] = repeat_policies(run, reference, stage)
        report["identical"] = report["identical"] and all((report["policies"] or {}).values())
    a, b = _settings(run), _settings(reference)
    differ = sorted(k for k in a.keys() | b.keys() if json.dumps(a.get(k)) != json.dumps(b.get(k)))
    return {"run": str(run), "reference": str(reference), "settings_differ": differ, "stages": stages,
            "identical": all(s["identical"] for s in stages.values())}  # fmt: skip


def describe(report: dict) -> list[str]:
    """The report as lines for a terminal."""
    lines = [f"{report['run']} against {report['reference']}",
             "recipes: " + (f"differ in {', '.join(report['settings_differ'])}" if report["settings_differ"] else "the same settings")]  # fmt: skip
    for stage, s in report["stages"].items():
        length = f"{s['rows']} rows here, {s['reference_rows']} in the reference" if s["rows"] != s["reference_rows"] else f"{s['rows']} rows in each"
        if s["first_difference"] is not None:
            d = s["first_difference"]
            lines.append(f"{stage}: differs at {d['key']} (row {d['row']}), {d['column']}: {d['run']} against {d['reference']} ({length})")
        elif s["compared"] == 0:
            lines.append(f"{stage}: no row to compare ({length})")
        else:
            lines.append(f"{stage}: identical over {s['compared']} rows ({length}; {', '.join(TIME_COLUMNS)} aside)")
        if s["policies"] is not None:
            same = [f"{stage}/{f}" for f, ok in s["policies"].items() if ok]
            other = [f"{stage}/{f}" for f, ok in s["policies"].items() if not ok]
            lines.append(f"{stage}: finished in both; " + "; ".join(
                ([f"the same policy, bit for bit: {', '.join(same)}"] if same else []) + ([f"another policy: {', '.join(other)}"] if other else [])
                or ["no policy file in both"]))
        if s["only_in_one"]:
            lines.append(f"{stage}: columns in one file only, not compared: {', '.join(s['only_in_one'])}")
    return lines
