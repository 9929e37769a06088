"""Model cards (learn/card.py): a run's training and evaluation in one page."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from learn_helpers import FakeDemoDataset, tiny_sets

from explorenav.errors import ExploreNavError
from explorenav.learn.train import train

torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def demos():
    return FakeDemoDataset(n_demos=4, demo_len=30)


def test_model_card_reports_the_run_and_its_evaluation(two_rooms_path, tmp_path, demos):
    from explorenav.learn.card import write_model_card

    out = tmp_path / "il_rl"
    train(ROOT / "recipes/cpu/il_rl_map_rgb.yaml", tiny_sets(two_rooms_path), out, demo_dataset=demos, progress=False)
    results = tmp_path / "results"
    label = "il_rl-ppo-last"
    summary = {"task": "coverage", "agent": str(out / "ppo/last.pt"), "episodes": 2, "runs": 3, "steps": 1000,
               "by_eta": {"0.00": {"at": {"500": {"mean": 11.0, "min": 10.0, "max": 12.0},
                                          "1000": {"mean": 21.0, "min": 20.0, "max": 22.5}}}}}  # fmt: skip
    (results / "coverage" / label).mkdir(parents=True)
    (results / "coverage" / label / "summary.json").write_text(json.dumps(summary))
    noise = {"task": "noise", "agent": str(out / "ppo/last.pt"), "episodes": 2, "runs": 3, "steps": 1000,
             "by_eta": {"0.00": {"final": {"mean": 21.0, "min": 20.0, "max": 22.5}},
                        "0.10": {"final": {"mean": 15.5, "min": 14.0, "max": 17.0}}}}  # fmt: skip
    (results / "noise" / label).mkdir(parents=True)
    (results / "noise" / label / "summary.json").write_text(json.dumps(noise))
    (results / "decisions" / label).mkdir(parents=True)  # a decision run's `eval --split train`
    (results / "decisions" / label / "summary.json").write_text(json.dumps({**summary, "by_eta": {"0.00": {"at": {"1000": {"mean": 31.0, "min": 31.0, "max": 31.0}}}}}))
    (results / "coverage_train" / label).mkdir(parents=True)  # the study's training-house rollouts
    (results / "coverage_train" / label / "summary.json").write_text(json.dumps({**summary, "runs": 1, "by_eta": {"0.00": {"at": {"1000": {"mean": 33.0, "min": 33.0, "max": 33.0}}}}}))
    (results / "noise_high" / label).mkdir(parents=True)
    (results / "noise_high" / label / "summary.json").write_text(json.dumps({**noise, "runs": 1, "by_eta": {"0.30": {"final": {"mean": 12.5, "min": 12.5, "max": 12.5}}}}))
    (results / "affordance" / label).mkdir(parents=True)
    (results / "affordance" / label / "summary.json").write_text(json.dumps({**summary, "task": "affordance", "by_eta": {"0.00": {"at": {"1000": {"mean": 9.5, "min": 9.0, "max": 10.0}}}}}))
    at = {"1.0": {"top1": 0.25, "top5": 0.5}, "2.0": {"top1": 0.5, "top5": 0.75}}
    curve = {"thresholds_m": [1.0, 2.0], "top1": [0.25, 0.5], "top5": [0.5, 0.75]}
    localization = {"by_features": {"colour-layout": {"at": at, "houses": 2, "queries": 2, "explore_coverage_m2_mean": 30.0, "curve": curve,
                                                      "per_house": {"a": {"top1_1m": 0.0}, "b": {"top1_1m": 0.5}}}}}  # fmt: skip
    spl = {"default_radius": "0.20", "houses": 2, "queries": 4, "max_steps": 500,
           "per_house": {"a": {"with_spl": 0.5, "none_spl": 0.5}, "b": {"with_spl": 0.9, "none_spl": 0.7}},
           "no_exploration": {"by_radius": {"0.20": {"spl": 0.6, "success_rate": 0.75, "path_ratio_mean": 1.2}}},
           "with_exploration": {"by_radius": {"0.20": {"spl": 0.7, "success_rate": 1.0, "path_ratio_mean": 1.1}}}}  # fmt: skip
    for task, payload in (("localization", localization), ("spl", spl)):
        (results / task / label).mkdir(parents=True)
        (results / task / label / "summary.json").write_text(json.dumps(payload))
    (out / "NOTES.md").write_text("## Findings\nhand-written")
    text = write_model_card(out, results).read_text()
    bc_rows = (out / "bc/metrics.csv").read_text().splitlines()
    best = max(float(r.split(",")[6]) for r in bc_rows[1:])
    assert f"best {best:.3f}" in text and "ppo: 160 of 160 env steps" in text
    assert "1000 steps 21.0 (20.0–22.5)" in text and "2 episodes × 3 runs" in text
    assert "η=0.00: 21.0 (20.0–22.5), η=0.10: 15.5 (14.0–17.0)" in text
    assert "TRAINING houses, noise-free (the settings decision's evaluation), 2 episodes × 3 runs (m², mean and min–max over runs): 1000 steps 31.0" in text
    assert "TRAINING houses, noise-free (results/coverage_train: the studies' training-house rollouts), 2 episodes × 1 run (m²): 1000 steps 33.0" in text
    assert "episodes beyond the paper's noise sweep (2 episodes × 1 run, m²): η=0.30: 12.5" in text
    assert "doors drawn but passable, 2 episodes × 3 runs (m², mean and min–max over runs): 1000 steps 9.5 (9.0–10.0)" in text
    assert "within 1 m 0.250 / 0.500, within 2 m 0.500 / 0.750; top-1 within 1 m per house 0.00–0.50" in text
    assert "success within 0.20 m (2 test houses, 4 queries): 0.700 (per house 0.500–0.900; without exploration 0.600)" in text
    assert text.rstrip().endswith("hand-written") and "bc (done), ppo (done)" in text
    assert "- trained in: 1 listed house, open doorways, 80-step episodes, odometry noise η = 0" in text  # the world it met
    assert "- ppo starts from this run's BC stage (`bc/best.pt`)" in text
    with pytest.raises(ExploreNavError, match="not a training run folder"):
        write_model_card(tmp_path / "nowhere", results)


@pytest.mark.parametrize(
    "file,damage,message",
    [
        ("meta.json", lambda t: t[: len(t) // 2], "meta.json: unreadable run meta (JSONDecodeError)"),
        ("meta.json", lambda t: "[1]", "meta.json: not a run meta (no stages by kind)"),
        ("recipe.resolved.yaml", lambda t: "stages: [1\n", "recipe.resolved.yaml: unreadable resolved recipe (ParserError)"),
        ("recipe.resolved.yaml", lambda t: "stages: 3\n", "recipe.resolved.yaml: not a resolved recipe"),
        ("bc/metrics.csv", lambda t: t[: t.index("\n", t.index("\n") + 1) + 9], "bc/metrics.csv line 3: "),
        ("bc/metrics.csv", lambda t: t.replace("\n1,", "\n1,x", 1), "bc/metrics.csv line 2: updates is "),
        ("bc/metrics.csv", lambda t: t.replace("val_accuracy", "val_acc", 1), "bc/metrics.csv: metrics file lacks column 'val_accuracy'"),
    ],
    ids=["meta-truncated", "meta-shape", "recipe-yaml", "recipe-shape", "metrics-truncated", "metrics-not-a-number", "metrics-column"],
)
def test_a_damaged_run_file_gives_a_one_line_error_and_no_card(tmp_path, file, damage, message):
    import shutil

    from explorenav.learn.card import ship_run, write_model_card

    shipped, run = ROOT / "checkpoints/cpu/il_map_rgb_s1", tmp_path / "run"
    for name in ("meta.json", "recipe.resolved.yaml", "bc/metrics.csv"):
        (run / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(shipped / name, run / name)
    write_model_card(run, tmp_path / "results")  # the intact copy makes a card
    (run / "MODEL_CARD.md").unlink()
    (run / file).write_text(damage((run / file).read_text()))
    with pytest.raises(ExploreNavError, match="^" + str(run)) as err:
        write_model_card(run, tmp_path / "results")
    assert message in str(err.value) and "\n" not in str(err.value)
    assert not (run / "MODEL_CARD.md").exists()
    if file != "bc/metrics.csv":
        with pytest.raises(ExploreNavError, match=message.split(":")[0]):
            ship_run(run)


def test_model_card_training_curve_is_window_means_of_the_metrics():
    """Columns every 100 iterations, each the mean of 25, plus the last 25; a metric the run does not log has no row."""
    from explorenav.learn.card import _ppo_lines

    keys = ("true_coverage_m2", "reward_mean", "collisions", "entropy", "explained_variance")
    rows = [{"iteration": str(i), "steps": str(i * 2000), "time_s": str(i * 10.0), "steps_per_s": str(100 + i % 7),
             **{k: str(float(i)) for k in keys}} for i in range(1, 231)]  # fmt: skip
    text = "\n".join(_ppo_lines(rows, 460_000))
    assert "| iterations | 1–25 | 101–125 | 201–225 | 206–230 |" in text
    assert "| true coverage, m² | 13.0 | 113.0 | 213.0 | 218.0 |" in text
    assert "| collisions per episode | 13.0 | 113.0 | 213.0 | 218.0 |" in text
    assert "locations collected" not in text and "curiosity" not in text
    assert "per iteration median 103, 100–106" in text
    assert "| iterations | 1–25 | 101–125 | 201–225 |" in "\n".join(_ppo_lines(rows[:225], None))  # no repeated last column
    short = "\n".join(_ppo_lines(rows[:24], None))  # too short for one window: first and last 10 iterations instead
    assert "iterations |" not in short and "first 5.5 m², last 19.5 m²" in short
    assert "first 5.5" not in text  # the table says it when there is one


def test_card_names_where_ppo_starts():
    from explorenav.learn.card import _ppo_start_line

    assert _ppo_start_line({"init": "scratch", "init_mode": "weights"}, has_bc=False) == "- ppo starts from random weights"
    assert _ppo_start_line({"init": "previous"}, has_bc=False) == "- ppo starts from random weights"  # no stage before it
    assert _ppo_start_line({"init": "previous"}, has_bc=True) == "- ppo starts from this run's BC stage (`bc/best.pt`)"
    assert _ppo_start_line({"init": "runs/a/bc/best.pt", "init_mode": "weights"}, has_bc=False) == "- ppo starts from the weights of `runs/a/bc/best.pt`"
    assert _ppo_start_line({"init": "runs/a/ppo/last.pt", "init_mode": "continue"}, has_bc=False) is None  # its own "continues" line


def test_card_lists_where_a_recipe_departs_from_the_papers_settings():
    from explorenav.learn.card import departure_lines
    from explorenav.learn.recipe import load_recipe

    def lines(path: str) -> list[str]:
        return departure_lines(load_recipe(ROOT / path).model_dump())

    h1000 = lines("recipes/cpu/il_rl_map_rgb_h1000_r2.yaml")
    assert any(line.startswith("- training episode length, steps") and "1,000 (paper: 500)" in line for line in h1000)
    assert "- PPO learning rate: 3e-05 (paper: 1e-05)" in h1000
    assert not any("episodes an iteration" in line for line in h1000)  # revision 2 has the paper's 16
    r1 = lines("recipes/cpu/il_rl_map_rgb.yaml")
    assert "- PPO episodes an iteration (n_envs × rollouts_per_env): 4 (exp4nav: 16)" in r1
    assert not any("training episode length" in line for line in r1)  # 500-step training, as the paper
    paper = lines("recipes/paper/il_rl_map_rgb.yaml")
    assert paper == [paper[0]] and paper[0].startswith("- none of env.max_steps")
