"""Recipes: every shipped file validates; bad keys and values are one-line errors naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from explorenav.errors import ExploreNavError
from explorenav.learn.recipe import apply_overrides, load_recipe, recipe_yaml

ROOT = Path(__file__).resolve().parent.parent
RECIPES = sorted(p for p in ROOT.joinpath("recipes").rglob("*.yaml") if p.parent.name != "study")
CURVES = {
    "il_rl_map_rgb", "rl_map_rgb", "il_map_rgb", "il_rl_rgb", "rl_rgb", "il_rgb",
    "il_rl_map", "rl_map", "il_map", "il_rl_curiosity", "il_rl_extrinsic_1", "il_rl_extrinsic_4",
}  # fmt: skip


def test_one_recipe_per_curve_and_profile():
    for profile in ("cpu", "paper"):
        names = {p.stem for p in RECIPES if p.parent.name == profile}
        assert names >= CURVES, CURVES - names


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_recipe_validates_and_matches_its_name(path):
    r = load_recipe(path)
    kinds = [s.kind for s in r.stages]
    name = path.stem
    ppo = r.stage("ppo")
    # a cpu Map+RGB IL+RL variant reuses the shipped IL+RL Map+RGB run's BC stage instead of its own
    shares_bc = ppo is not None and ppo.init == "checkpoints/cpu/il_rl_map_rgb/bc/best.pt"
    if shares_bc:
        assert "cpu" in path.parts and name.startswith("il_rl") and (ROOT / ppo.init).is_file()
    # a continuation carries the shipped run's finished PPO stage to a larger budget
    continues = ppo is not None and ppo.init_mode == "continue"
    if continues:
        assert ppo.init == "checkpoints/cpu/il_rl_map_rgb/ppo/last.pt" and (ROOT / ppo.init).is_file() and ppo.total_steps == 3_200_000
    assert kinds == (["ppo"] if shares_bc or continues or name.startswith("rl_") else ["bc", "ppo"] if name.startswith("il_rl") else ["bc"])
    variant = "map_rgb" if not name.endswith(("_rgb", "_map")) or "_map_rgb" in name else name.rsplit("_", 1)[-1]
    assert r.model.variant == variant
    assert r.env.noise_eta == (0.10 if name.endswith("_noise10") else 0.0)
    if ppo is not None:
        assert (ppo.entropy_coef, ppo.clip, ppo.gamma, ppo.gae_lambda, ppo.epochs, ppo.seq_len) == (0.01, 0.2, 0.999, 0.95, 5, 20)
        assert ppo.value_loss == "huber" and ppo.value_coef == 1.0 and ppo.max_grad_norm is None
        # revision 1: the paper's lr, 4 episodes an iteration on the cpu; revision 2: the paper's 16 (docs/learning.md)
        assert (ppo.lr, ppo.rollouts_per_env) == (1e-5, 2) if r.revision == 1 else ppo.n_envs * ppo.rollouts_per_env == 16
        kind = "curiosity" if "curiosity" in name else "extrinsic" if "extrinsic" in name else "coverage"
        assert ppo.reward.kind == kind
        if kind == "extrinsic":
            assert ppo.reward.extrinsic.density_per_m2 == float(name[-1])
    if "paper" in path.parts:
        assert r.device == "cuda" and r.model.encoder == "resnet18"
        assert ppo is None or (ppo.n_envs == 8 and ppo.total_steps == 3_200_000)
    else:
        assert r.device == "cpu" and r.model.encoder == "small"
        assert ppo is None or ppo.n_envs == 2
    assert r.env.max_steps == (1000 if "_h1000" in name else 500)  # _h1000: trained on the test horizon (beyond the paper, issue 41)
    load_recipe(path, []).model_dump()  # round-trips
    assert "stages" in recipe_yaml(r)


def _write(tmp_path, text: str) -> Path:
    p = tmp_path / "r.yaml"
    p.write_text(text)
    return p


BASE = "seed: 0\nmodel: {encoder: small}\nstages:\n  - {kind: ppo, total_steps: 8000}\n"


@pytest.mark.parametrize(
    "text, key",
    [
        ("seed: 0\nmodle: {}\nstages: [{kind: ppo}]\n", "modle: unknown key"),
        ("model: {encoder: small, varient: rgb}\nstages: [{kind: ppo}]\n", "model.varient: unknown key"),
        ("stages: [{kind: ppo, lrr: 0.1}]\n", "stages.0.ppo.lrr: unknown key"),
        ("stages: [{kind: bc}, {kind: ppo, reward: {kind: extrinsic, extrinsic: {densty: 2}}}]\n", "stages.1.ppo.reward.extrinsic.densty: unknown key"),
        ("stages: [{kind: ppo, lr: fast}]\n", "stages.0.ppo.lr"),
        ("stages: [{kind: ppx}]\n", "stages.0"),
        ("env: {max_step: 3}\nstages: [{kind: ppo}]\n", "env.max_step: unknown key"),
        ("model: {encoder: tiny}\nstages: [{kind: ppo}]\n", "model.encoder"),
        ("model: {encoder: small, imagenet_weights: w.pth}\nstages: [{kind: ppo}]\n", "imagenet_weights needs encoder resnet18"),
        ("stages: [{kind: ppo}, {kind: ppo}]\n", "each stage kind may appear once"),
        ("stages: []\n", "stages"),
        ("device: tpu\nstages: [{kind: ppo}]\n", "device"),
    ],
)
def test_bad_recipe_is_one_line_error_naming_the_key(tmp_path, text, key):
    with pytest.raises(ExploreNavError) as err:
        load_recipe(_write(tmp_path, text))
    msg = str(err.value)
    assert key in msg and "\n" not in msg and str(tmp_path) in msg


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ExploreNavError, match="no such file"):
        load_recipe(tmp_path / "nope.yaml")
    with pytest.raises(ExploreNavError, match="not valid YAML"):
        load_recipe(_write(tmp_path, "stages: [unclosed\n"))
    with pytest.raises(ExploreNavError, match="expected a mapping"):
        load_recipe(_write(tmp_path, "- a\n- b\n"))


def test_overrides_are_typed_by_the_schema(tmp_path):
    p = _write(tmp_path, BASE)
    r = load_recipe(p, ["ppo.lr=3e-4", "env.max_steps=40", "env.houses=[a.json, b.json]", "model.variant=rgb", "stages.0.n_envs=3", "seed=7", "ppo.total_steps=240"])
    ppo = r.stage("ppo")
    assert ppo.lr == 3e-4 and isinstance(ppo.lr, float) and ppo.n_envs == 3
    assert r.env.max_steps == 40 and r.env.houses == ("a.json", "b.json") and r.model.variant == "rgb" and r.seed == 7
    r = load_recipe(p, ["ppo.reward.kind=curiosity", "ppo.reward.curiosity.scale=2", "ppo.max_grad_norm=0.5", "ppo.workers=null"])
    assert r.stage("ppo").reward.curiosity.scale == 2.0 and r.stage("ppo").max_grad_norm == 0.5 and r.stage("ppo").workers is None


@pytest.mark.parametrize(
    "item, key",
    [
        ("ppo.lrr=1", "stages.0.ppo.lrr: unknown key"),
        ("ppo.lr=abc", "stages.0.ppo.lr"),
        ("bc.epochs=3", "--set bc.epochs: the recipe has no bc stage"),
        ("lr", "expected key.sub=value"),
        ("stages.4.lr=1", "not a stage index"),
        ("seed.x=1", "seed is a value, not a section"),
        ("modell.variant=rgb", "modell: unknown key"),
        ("env.max_steps=-1", "env.max_steps"),
        ("ppo.total_steps=150", "not a whole number of iterations"),  # was rounded up silently
    ],
)
def test_bad_override_is_one_line_error(tmp_path, item, key):
    with pytest.raises(ExploreNavError) as err:
        load_recipe(_write(tmp_path, BASE), [item])
    assert key in str(err.value) and "\n" not in str(err.value)


def test_overrides_do_not_touch_the_input():
    data = {"stages": [{"kind": "ppo"}]}
    out = apply_overrides(data, ["ppo.lr=0.1"])
    assert out["stages"][0]["lr"] == 0.1 and "lr" not in data["stages"][0]
