"""`explorenav compare`: training runs side by side over one env-step window."""

from __future__ import annotations

import json

import pytest
import yaml

from explorenav.errors import ExploreNavError
from explorenav.analysis.compare import compare_runs, markdown
from explorenav.analysis.repeats import describe, repeats
from explorenav.learn.recipe import load_recipe, recipe_dict

COLUMNS = "iteration,steps,true_coverage_m2,collisions,approx_kl,clip_frac,explained_variance"


def _run(root, name, lr, batch_steps, coverages):
    run = root / name
    (run / "ppo").mkdir(parents=True)
    recipe = recipe_dict(load_recipe("recipes/cpu/decisions/il_rl_map_rgb.yaml", [f"ppo.lr={lr}"]))
    (run / "recipe.resolved.yaml").write_text(yaml.safe_dump(recipe))
    rows = [f"{i + 1},{(i + 1) * batch_steps},{c},{i},0.01,0.1,0.5" for i, c in enumerate(coverages)]
    (run / "ppo" / "metrics.csv").write_text("\n".join([COLUMNS, *rows]) + "\n")
    return run


def test_runs_compare_at_equal_env_steps_whatever_their_batch(tmp_path):
    a = _run(tmp_path, "a", 1e-4, 8000, [10.0, 20.0, 30.0])  # steps 8k, 16k, 24k
    b = _run(tmp_path, "b", 1e-5, 4000, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])  # steps 4k ... 24k
    results = tmp_path / "results"
    (results / "a-ppo-last").mkdir(parents=True)
    (results / "a-ppo-last" / "summary.json").write_text(json.dumps({"by_eta": {"0.00": {"final": {"mean": 70.0}, "at": {"500": {"mean": 50.0}, "1000": {"mean": 70.0}}}}}))
    report = compare_runs([a, b], 8000, 24000, results)
    assert report["settings"] == ["ppo.lr"]  # the only setting that differs
    ta, tb = (r["train"] for r in report["runs"])
    assert ta["true_coverage_m2"] == 25.0 and ta["iterations"] == 2  # iterations at 16k and 24k
    assert tb["true_coverage_m2"] == 4.5 and tb["iterations"] == 4  # 12k, 16k, 20k, 24k
    assert report["runs"][0]["eval"] == {"500": 50.0, "1000": 70.0} and report["runs"][1]["eval"] is None
    table = markdown(report)
    assert "| a | 0.0001 | 25.0 |" in table and "| 50.0 / 70.0 |" in table and table.rstrip().endswith("| — |")
    with pytest.raises(ExploreNavError, match="no iteration between 100,000 and 200,000 env steps"):
        compare_runs([a], 100_000, 200_000, results)
    with pytest.raises(ExploreNavError, match="not a PPO run folder"):
        compare_runs([tmp_path / "nothing"], 0, 1, results)


def test_last_n_compares_runs_of_other_lengths_each_at_its_own_end(tmp_path):
    short = _run(tmp_path, "short", 1e-4, 8000, [10.0, 20.0, 30.0])  # ends at 24k
    long = _run(tmp_path, "long", 1e-5, 8000, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])  # ends at 48k
    report = compare_runs([short, long], None, None, tmp_path / "results", last=16000)
    ts, tl = (r["train"] for r in report["runs"])
    assert (ts["lo"], ts["hi"], ts["true_coverage_m2"]) == (8000, 24000, 25.0)  # 16k and 24k
    assert (tl["lo"], tl["hi"], tl["true_coverage_m2"]) == (32000, 48000, 5.5)  # 40k and 48k
    assert report["window"] == {"last": 16000}
    table = markdown(report)
    assert "window, M env steps" in table and "| short | 0.0001 | 0.008–0.024 | 25.0 |" in table


def _summary(final_by_house: list[float], at_1000: float, collisions: float) -> dict:
    from explorenav.analysis.curves import STARTS_PER_HOUSE

    finals = [v for v in final_by_house for _ in range(STARTS_PER_HOUSE)]
    return {"by_eta": {"0.00": {"final": {"mean": at_1000}, "at": {"500": {"mean": at_1000 / 2}, "1000": {"mean": at_1000}}, "collisions_mean": collisions,
                                "final_by_episode": {"index": list(range(len(finals))), "runs": [finals]}}}}


def test_the_best_evaluated_run_is_paired_by_house_against_each_other_run(tmp_path):
    """The lead of the run with most coverage at 1000 steps over each other run, by the claims' sign test:
    shown over a run it beats in all 6 houses, not shown over one it beats in 4 of 6."""
    runs = [_run(tmp_path, n, lr, 8000, [1.0, 2.0]) for n, lr in (("hi", 1e-4), ("lo", 3e-5), ("near", 1e-5))]
    results = tmp_path / "results" / "decisions"
    for name, houses in (("hi", [10, 10, 10, 10, 10, 10]), ("lo", [5, 5, 5, 5, 5, 5]), ("near", [9, 9, 9, 9, 11, 11])):
        (results / f"{name}-ppo-last").mkdir(parents=True)
        (results / f"{name}-ppo-last" / "summary.json").write_text(json.dumps(_summary(houses, sum(houses) / 6, 3.0)))
    report = compare_runs(runs, 0, 16000, results)
    hi, lo, near = report["runs"]
    assert hi["vs_best"] is None and hi["eval"]["collisions"] == 3.0
    assert (lo["vs_best"]["up"], lo["vs_best"]["down"], lo["vs_best"]["shown"]) == (6, 0, True)
    assert (near["vs_best"]["up"], near["vs_best"]["down"], near["vs_best"]["shown"]) == (4, 2, False)
    table = markdown(report)
    assert "| best |" in table and "6 / 0, p = 0.031" in table and "4 / 2, p = 0.69" in table


def test_evaluations_from_several_roots_pair_only_on_one_episode_set(tmp_path):
    """The first root that has a run's label is read; two evaluations pair only when they ran one episode set
    (here told apart by the step-0 coverage of the episodes' starts, as the training and test houses are)."""
    runs = [_run(tmp_path, n, lr, 8000, [1.0, 2.0]) for n, lr in (("hi", 1e-4), ("lo", 3e-5), ("far", 1e-5))]
    decisions, train, test = (tmp_path / "results" / t for t in ("decisions", "coverage_train", "coverage"))
    for root, name, houses, start in ((decisions, "hi", [10] * 6, 1.2), (train, "lo", [5] * 6, 1.2), (test, "far", [5] * 6, 1.5),
                                      (test, "hi", [1] * 6, 1.5)):  # fmt: skip
        summary = _summary(houses, sum(houses) / 6, 3.0)
        summary["by_eta"]["0.00"]["curve"] = {"mean": [start, start + 1]}
        (root / f"{name}-ppo-last").mkdir(parents=True)
        (root / f"{name}-ppo-last" / "summary.json").write_text(json.dumps(summary))
    report = compare_runs(runs, 0, 16000, [decisions, train, test])
    hi, lo, far = report["runs"]
    assert hi["results"] == str(decisions) and hi["eval"]["1000"] == 10  # decisions first: not the test houses' "hi"
    assert (lo["vs_best"]["up"], lo["vs_best"]["down"], lo["vs_best"]["shown"]) == (6, 0, True) and lo["results"] == str(train)
    assert far["vs_best"]["p"] is None  # another episode set: not paired
    table = markdown(report)
    assert table.splitlines()[0].endswith("| results |") and "not paired" in table


def test_repeats_checks_a_rerun_row_for_row_with_the_clocks_aside(tmp_path):
    from typer.testing import CliRunner

    from explorenav.cli import app

    header = "iteration,steps,time_s,steps_per_s,true_coverage_m2,pg_loss"

    def run(name, rows):
        (tmp_path / name / "ppo").mkdir(parents=True)
        (tmp_path / name / "ppo" / "metrics.csv").write_text("\n".join([header, *rows]) + "\n")
        (tmp_path / name / "recipe.resolved.yaml").write_text("seed: 0\nmodel: {}\nstages: [{kind: ppo, lr: 0.0001}]\n")
        return tmp_path / name

    ref = run("ref", ["1,8000,37.8,211.5,13.886,-0.0055", "2,16000,76.1,208.6,19.451,-0.0127", "3,24000,114.9,206.4,22.723,-0.0084"])
    again = run("again", ["1,8000,55.0,145.4,13.886,-0.0055", "2,16000,99.9,160.2,19.451,-0.0127"])  # slower clocks, still training
    off = run("off", ["1,8000,37.8,211.5,13.886,-0.0055", "2,16000,76.1,208.6,19.452,-0.0127", "3,24000,114.9,206.4,22.723,-0.0084"])
    report = repeats(again, ref)
    assert report["identical"] and report["stages"]["ppo"]["compared"] == 2 and report["settings_differ"] == []
    assert "ppo: identical over 2 rows (2 rows here, 3 in the reference;" in "\n".join(describe(report))
    report = repeats(off, ref)
    assert not report["identical"]
    assert report["stages"]["ppo"]["first_difference"] == {"row": 2, "key": "iteration 2", "column": "true_coverage_m2", "run": "19.452", "reference": "19.451"}
    r = CliRunner().invoke(app, ["repeats", str(off), str(ref), "--json"])
    assert r.exit_code == 1 and json.loads(r.stdout)["stages"]["ppo"]["first_difference"]["row"] == 2
    assert CliRunner().invoke(app, ["repeats", str(again), str(ref)]).exit_code == 0
    with pytest.raises(ExploreNavError, match="share no stage with metrics"):
        repeats(tmp_path / "nothing", ref)
    (again / "recipe.resolved.yaml").write_text("seed: 0\nppo: {lr: 0.0001}\n")  # no stages: not a resolved recipe
    with pytest.raises(ExploreNavError, match="again/recipe.resolved.yaml: not a resolved recipe"):
        repeats(again, ref)
    (off / "ppo" / "metrics.csv").write_bytes(b"\xff\xfe\x00iteration")
    with pytest.raises(ExploreNavError, match="off/ppo/metrics.csv: unreadable metrics file"):
        repeats(off, ref)


def test_repeats_compares_the_policies_of_a_stage_both_runs_finished(tmp_path):
    import torch

    from explorenav.learn.checkpoint import save_checkpoint

    def run(name, weight, status="done"):
        (tmp_path / name / "ppo").mkdir(parents=True)
        (tmp_path / name / "ppo" / "metrics.csv").write_text("iteration,steps,true_coverage_m2\n1,8000,13.886\n")
        (tmp_path / name / "recipe.resolved.yaml").write_text("seed: 0\nmodel: {}\nstages: [{kind: ppo}]\n")
        (tmp_path / name / "meta.json").write_text(json.dumps({"stages": {"ppo": {"status": status}}}))
        save_checkpoint(tmp_path / name / "ppo" / "last.pt", {"model_config": {"hidden": 2}, "model": {"w": torch.tensor([1.0, weight])}})
        return tmp_path / name

    ref, same, other, training = run("ref", 2.0), run("same", 2.0), run("other", 2.0 + 2.5e-7), run("training", 3.0, "running")
    report = repeats(same, ref)
    assert report["identical"] and report["stages"]["ppo"]["policies"] == {"last.pt": True}
    assert "ppo: finished in both; the same policy, bit for bit: ppo/last.pt" in describe(report)
    report = repeats(other, ref)  # the same metrics rows, another last weight: not a repeat
    assert not report["identical"] and report["stages"]["ppo"]["first_difference"] is None
    assert "ppo: finished in both; another policy: ppo/last.pt" in describe(report)
    report = repeats(training, ref)  # its last.pt is a mid-training save: not compared
    assert report["identical"] and report["stages"]["ppo"]["policies"] is None
    (ref / "ppo" / "last.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ExploreNavError, match="ref/ppo/last.pt"):
        repeats(same, ref)


def test_a_damaged_evaluation_summary_is_a_one_line_error(tmp_path):
    run = _run(tmp_path, "a", 1e-4, 8000, [10.0, 20.0, 30.0])
    (tmp_path / "results" / "a-ppo-last").mkdir(parents=True)
    (tmp_path / "results" / "a-ppo-last" / "summary.json").write_text('{"by_eta": ')
    with pytest.raises(ExploreNavError, match="a-ppo-last/summary.json: not a readable results summary"):
        compare_runs([run], 0, 24000, tmp_path / "results")
