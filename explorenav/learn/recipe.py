"""Training recipes: YAML files validated into typed settings.

A recipe has these top-level sections::

    revision: 2             # settings revision (default 1: the first shipped runs); a changed setting is a new one
    seed: 0                 # every random stream of the run derives from it
    device: cpu             # cpu or cuda (the CLI's --device overrides it)
    env: {...}              # explorenav.config.EnvConfig (houses, episode length, reward alpha/beta, noise)
    model: {...}            # ModelConfig: input variant, encoder, ImageNet weights
    stages:                 # run in order; each is a BCStage or a PPOStage, told apart by `kind`
      - kind: bc
        ...
      - kind: ppo
        ...

Unknown or mistyped keys fail with one line naming the key, through
`explorenav.config.validated` (e.g. ``recipe r.yaml: stages.1.ppo.lrr: unknown key``).

Overrides (``--set key.sub=value``): the value is parsed as YAML (so ``1e-5``,
``null``, ``[a, b]`` work) and the whole recipe is validated again, so the
value is typed by the schema. Keys address the recipe's nested mapping;
``stages.N.key`` addresses stage N, and ``bc.key`` / ``ppo.key`` the recipe's
only stage of that kind. Relative paths in a recipe (house_dir, demos,
weights) are relative to the working directory, as every CLI path is.

This module imports no torch: validating a recipe is cheap.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, model_validator

from explorenav.config import EnvConfig, read_yaml_mapping, validated
from explorenav.errors import ExploreNavError


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# -- model ------------------------------------------------------------------------------------------
class ModelConfig(_Strict):
    """The policy network (paper App. C.3). Sizes default to the paper's."""

    variant: Literal["map_rgb", "rgb", "map"] = Field(
        "map_rgb", description="inputs: map_rgb = RGB + coarse map + fine map; rgb = RGB only; map = both maps only"
    )
    encoder: Literal["resnet18", "small"] = Field(
        "resnet18", description="per-input image encoder: resnet18 (paper) or small (3 strided convs, for CPU)"
    )
    imagenet_weights: str | None = Field(
        None, description="torchvision resnet18 ImageNet state dict (.pth) loaded into every encoder; resnet18 only"
    )
    use_bump: bool = Field(False, description="also feed the bump bit beside the image features (the paper feeds images only)")
    feature_size: int = Field(128, gt=0, description="each encoder's final fc width (paper: 512 -> 128)")
    hidden_size: int = Field(128, gt=0, description="fusion fc width and GRU hidden size (paper: 128)")
    head_size: int = Field(32, gt=0, description="hidden width of the policy and value heads (paper: 128-32-6, 128-32-1)")

    @model_validator(mode="after")
    def _weights_need_resnet(self) -> "ModelConfig":
        if self.imagenet_weights is not None and self.encoder != "resnet18":
            raise ValueError("imagenet_weights needs encoder resnet18")
        return self


# -- stages -----------------------------------------------------------------------------------------
class BCStage(_Strict):
    """Behavioural cloning: truncated-BPTT cross-entropy on demonstrated actions (paper §3.4, App. C.5)."""

    kind: Literal["bc"]
    demos: str = Field("data/demos/dataset", description="demo dataset folder (explorenav demos replay), read by DemoDataset")
    epochs: int = Field(20, gt=0, description="passes over the training windows")
    batch_windows: int = Field(32, gt=0, description="windows per optimiser step (exp4nav: 50-64 sequences)")
    window_segments: int = Field(4, gt=0, description="consecutive seq_len segments per window; the GRU state is carried across them")
    seq_len: int = Field(20, gt=0, description="truncated-BPTT segment length, steps (paper: RNN length 20)")
    lr: float = Field(2.5e-4, gt=0, description="Adam learning rate (exp4nav)")
    adam_eps: float = Field(1e-5, gt=0, description="Adam epsilon")
    max_grad_norm: float | None = Field(None, gt=0, description="clip the gradient norm; null = no clipping")
    loader_workers: int = Field(0, ge=0, description="processes decoding demo windows (~0.25 ms a step each); 0 = in the trainer")
    max_updates: int | None = Field(None, gt=0, description="stop after this many optimiser steps in total (budgets for smoke runs)")
    max_windows_per_epoch: int | None = Field(None, gt=0, description="use at most this many training windows per epoch")
    max_val_windows: int | None = Field(None, gt=0, description="use at most this many validation windows")
    torch_threads: int | None = Field(None, gt=0, description="torch intra-op threads; null = all cores")


class CuriosityConfig(_Strict):
    """Forward-model curiosity (Pathak et al. 2017 with Burda et al. 2018's changes): forward model only,
    in a FIXED feature space of the RGB image; reward = scale * 0.5 * mean squared prediction error."""

    features: Literal["small", "resnet18"] = Field(
        "small", description="frozen feature encoder: small = random small CNN (revision 1); resnet18 = ResNet-18, random unless `weights`"
    )
    weights: str | None = Field(
        None, description="torchvision resnet18 ImageNet state dict -> ImageNet features (paper; implies features resnet18)"
    )
    feature_size: int = Field(512, gt=0, description="width of the random features (ImageNet ResNet-18 gives 512)")
    scale: float = Field(1.0, gt=0, description="multiplier of the (normalised) prediction error")
    normalize: bool = Field(True, description="divide rewards by a running std of their discounted return (Burda et al.)")
    lr: float = Field(1e-4, gt=0, description="Adam learning rate of the forward model")
    epochs: int = Field(1, gt=0, description="passes of the forward model over each rollout batch")
    batch_size: int = Field(1024, gt=0, description="forward-model minibatch, transitions")
    hidden: int = Field(512, gt=0, description="forward-model MLP hidden width")


class ExtrinsicConfig(_Strict):
    """Reward-yielding locations (paper §4.3 ablation): a square lattice over the house's free floor,
    spacing 1/sqrt(density), random offset per episode; each pays `value` once when the agent's TRUE
    position comes within `radius_m`."""

    density_per_m2: float = Field(1.0, gt=0, description="locations per m² of traversable area (paper: 1 or 4)")
    radius_m: float = Field(0.5, gt=0, description="a location pays when the agent's centre is this close")
    value: float | None = Field(
        None, gt=0, description="reward per location; null = 0.2 / density, what covering that area pays (alpha per m²)"
    )


class RewardConfig(_Strict):
    kind: Literal["coverage", "curiosity", "extrinsic"] = Field(
        "coverage", description="coverage: the env reward (alpha * new cells - beta * bump, paper §3.3); curiosity; extrinsic"
    )
    bump_penalty: bool = Field(True, description="curiosity/extrinsic: also subtract env.reward_beta per bump")
    curiosity: CuriosityConfig = CuriosityConfig()
    extrinsic: ExtrinsicConfig = ExtrinsicConfig()


class PPOStage(_Strict):
    """Recurrent PPO (paper §3.4, App. C.3; exp4nav defaults). One iteration = every env runs
    `rollouts_per_env` full episodes of env.max_steps steps, then `epochs` passes of truncated BPTT
    over seq_len-step chunks of all those episodes at once."""

    kind: Literal["ppo"]
    total_steps: int = Field(3_200_000, gt=0, description="env steps to train for (paper: 6400 episodes x 500 = 3.2M)")
    n_envs: int = Field(8, gt=0, description="parallel environments (exp4nav: 8), by default one worker process each")
    rollouts_per_env: int = Field(2, gt=0, description="full episodes per env per iteration (exp4nav: 2), played at once: each env hosts this many simulators")
    workers: int | None = Field(None, ge=0, description="env worker processes, pipelined against the policy; null = one per env; 0 = envs in this process")
    epochs: int = Field(5, gt=0, description="passes over each iteration's batch (exp4nav: 5)")
    seq_len: int = Field(20, gt=0, description="truncated-BPTT chunk, steps; hidden state carried, detached, across chunks")
    lr: float = Field(1e-5, gt=0, description="Adam learning rate (paper: 1e-5)")
    adam_eps: float = Field(1e-5, gt=0, description="Adam epsilon")
    clip: float = Field(0.2, gt=0, description="PPO ratio clip")
    gamma: float = Field(0.999, gt=0, le=1, description="discount")
    gae_lambda: float = Field(0.95, ge=0, le=1, description="GAE lambda")
    entropy_coef: float = Field(0.01, ge=0, description="entropy bonus coefficient (paper: 0.01)")
    value_coef: float = Field(1.0, ge=0, description="value loss coefficient (exp4nav: 1)")
    value_loss: Literal["huber", "mse"] = Field("huber", description="huber = smooth L1 (exp4nav)")
    max_grad_norm: float | None = Field(None, gt=0, description="clip the gradient norm; null = no clipping (exp4nav)")
    normalize_advantages: bool = Field(True, description="normalise advantages within each chunk (exp4nav)")
    bootstrap_truncated: bool = Field(True, description="bootstrap V(s_T) at the time limit instead of treating it as terminal")
    init: str = Field(
        "previous", description="previous = the preceding stage's checkpoint if any, else scratch; scratch; or a checkpoint path"
    )
    init_mode: Literal["weights", "continue"] = Field(
        "weights",
        description="weights: take only the init checkpoint's weights; continue: a ppo checkpoint's whole state too (optimiser, "
        "counters, RNG, reward state), so this run goes on where that one stopped, its iterations counting towards total_steps "
        "(a finished run carried to a larger budget in a new folder)",
    )
    checkpoint_every: int = Field(1, gt=0, description="write ppo/last.pt every this many iterations (and at the end)")
    acting: Literal["auto", "workers", "learner"] = Field(
        "auto",
        description="where the policy acts in the rollout: workers = a copy in each env worker plays its episodes "
        "(one process per core: fastest on a CPU); learner = the learner acts for every worker, batched and pipelined "
        "(for a GPU); auto = workers on a cpu device, learner on cuda. Same action streams either way",
    )
    torch_threads: int | None = Field(None, gt=0, description="torch intra-op threads in the trainer; null = all cores")
    update_threads: int | None = Field(
        None, gt=0, description="threads for the update phase only (the env workers idle then); null = torch_threads"
    )
    reward: RewardConfig = RewardConfig()


Stage = Annotated[Union[BCStage, PPOStage], Field(discriminator="kind")]


class Recipe(_Strict):
    revision: int = Field(
        1, ge=1, description="the recipe's settings revision: 1 = the first shipped runs; a changed setting is a new revision (model cards name it)"
    )
    seed: int = Field(0, ge=0, description="master seed of the run")
    device: Literal["cpu", "cuda"] = Field("cpu", description="torch device of the learner")
    env: EnvConfig = EnvConfig()
    model: ModelConfig = ModelConfig()
    stages: tuple[Stage, ...] = Field(..., min_length=1, description="bc and/or ppo, run in order")

    @model_validator(mode="after")
    def _stage_kinds_unique(self) -> "Recipe":
        kinds = [s.kind for s in self.stages]
        if len(set(kinds)) != len(kinds):
            raise ValueError(f"each stage kind may appear once (got {', '.join(kinds)})")
        ppo = self.stage("ppo")
        if ppo is not None:
            per_iteration = ppo.n_envs * ppo.rollouts_per_env * self.env.max_steps
            if ppo.total_steps % per_iteration:
                raise ValueError(
                    f"ppo.total_steps {ppo.total_steps} is not a whole number of iterations of {per_iteration} steps "
                    f"(n_envs x rollouts_per_env x env.max_steps); use a multiple of {per_iteration}"
                )
        return self

    def stage(self, kind: str) -> BCStage | PPOStage | None:
        return next((s for s in self.stages if s.kind == kind), None)


# -- loading ----------------------------------------------------------------------------------------
def read_recipe_dict(path: str | Path) -> dict:
    """The raw mapping of a recipe file; one-line errors for a missing file or bad YAML."""
    return read_yaml_mapping(path, "recipe", "seed, device, env, model, stages")


def apply_overrides(data: dict, sets: list[str] | tuple[str, ...]) -> dict:
    """A copy of `data` with each ``key.sub=value`` applied (value parsed as YAML)."""
    import copy

    data = copy.deepcopy(data)
    for item in sets or ():
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ExploreNavError(f"--set {item!r}: expected key.sub=value")
        try:
            value = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError:
            value = text
        parts = key.split(".")
        if parts[0] in ("bc", "ppo"):
            stages = data.get("stages") or []
            idx = [i for i, s in enumerate(stages) if isinstance(s, dict) and s.get("kind") == parts[0]]
            if len(idx) != 1:
                raise ExploreNavError(f"--set {key}: the recipe has no {parts[0]} stage")
            parts = ["stages", str(idx[0]), *parts[1:]]
        if len(parts) < 2 and parts[0] in ("env", "model", "stages"):
            raise ExploreNavError(f"--set {key}: name a key inside the {parts[0]} section")
        node: Any = data
        for depth, part in enumerate(parts[:-1]):
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise ExploreNavError(f"--set {key}: {where} is not a stage index (0..{len(node) - 1})")
                node = node[int(part)]
            elif isinstance(node, dict):
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]
            else:
                raise ExploreNavError(f"--set {key}: {'.'.join(parts[:depth])} is not a section")
            if not isinstance(node, (dict, list)):
                raise ExploreNavError(f"--set {key}: {where} is a value, not a section")
        if isinstance(node, list):
            raise ExploreNavError(f"--set {key}: name a key inside a stage (stages.N.key)")
        node[parts[-1]] = value
    return data


def load_recipe(path: str | Path, sets: list[str] | tuple[str, ...] = ()) -> Recipe:
    """Read, override and validate a recipe; every problem is a one-line ExploreNavError."""
    data = apply_overrides(read_recipe_dict(path), sets)
    what = f"recipe {path}" + (" with --set overrides" if sets else "")
    return validated(Recipe, data, what)


def recipe_yaml(recipe: Recipe) -> str:
    """The fully resolved recipe (every default filled in) as YAML."""
    return yaml.safe_dump(recipe_dict(recipe), sort_keys=False)


def recipe_dict(recipe: Recipe) -> dict:
    return recipe.model_dump(mode="json")
