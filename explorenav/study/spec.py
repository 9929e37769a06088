"""Study files: the whole reproduction as one validated YAML plan.

A study lists what to build, train, evaluate and draw; `explorenav.study.jobs`
expands it into jobs with their dependencies, which are found from the files
each job reads and writes (a PPO stage that starts from another run's BC
checkpoint waits for that stage). Every path is relative to the working
directory, as in the recipes. Example (the shipped one is recipes/study/paper.yaml)::

    name: paper
    setup:
      houses: {seed: 0, train: 20, test: 20}
      demos: {count: 693, seed: 0}
    trainings:
      - {name: il_rl_map_rgb, recipe: recipes/cpu/il_rl_map_rgb.yaml, out: checkpoints/cpu/il_rl_map_rgb}
    evaluations:
      - {task: coverage, agents: [random, frontier, il_rl_map_rgb/ppo], steps: 1000, runs: 3}
      - {task: noise, agents: [frontier], noise: [0.15, 0.2, 0.3], runs: 1, results: noise_high}
    figures: {out: paper_figures}

An agent is a baseline name, a checkpoint path, or TRAINING/STAGE: the checkpoint
that stage of a listed training writes (bc: bc/best.pt, ppo: ppo/last.pt), with
an optional #argmax. Unknown keys are one-line errors, as in the recipes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from explorenav.config import read_yaml_mapping, validated
from explorenav.io import safe_name, safe_relative_path

# Names become file and folder names (runs/study/NAME, job logs and locks), and paths are written under the
# working directory: neither may lead outside it ('..', '/').
Name = Annotated[str, AfterValidator(lambda v: safe_name(v, "name"))]
OutPath = Annotated[str, AfterValidator(lambda v: safe_relative_path(v, "output path"))]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HousesSetup(_Strict):
    seed: int = Field(0, ge=0, description="base seed of `explorenav houses generate`")
    train: int = Field(20, ge=1, description="training houses")
    test: int = Field(20, ge=1, description="test houses (the benchmark)")


class DemosSetup(_Strict):
    count: int = Field(693, ge=1, description="oracle demos (`explorenav demos generate`), then replayed into the dataset")
    seed: int = Field(0, ge=0, description="demo seed")
    file: str = Field("data/demos/oracle_train.jsonl", description="demo file")
    dataset: str = Field("data/demos/dataset", description="replayed dataset folder (the bc stages' `demos`)")
    passable_dataset: str | None = Field(
        None, description="also replay the demos with door panels drawn but passable into this folder (for agents that meet doors)"
    )


class Setup(_Strict):
    houses: HousesSetup = HousesSetup()
    demos: DemosSetup | None = Field(DemosSetup(), description="null when no training has a bc stage")


class Training(_Strict):
    name: Name = Field(..., description="how evaluations refer to it (NAME/bc, NAME/ppo)")
    recipe: str = Field(..., description="recipe file")
    out: OutPath = Field(..., description="run folder (explorenav train --out)")
    set: tuple[str, ...] = Field((), description="recipe overrides, as train --set")


class Evaluation(_Strict):
    task: Literal["coverage", "noise", "affordance", "spl", "localization"]
    agents: tuple[str, ...] = Field(..., min_length=1, description="baseline names, checkpoint paths or TRAINING/STAGE")
    steps: int = Field(1000, ge=1, description="coverage tasks: steps per episode")
    runs: int = Field(3, ge=1, description="coverage tasks: passes over the episode set")
    episodes: int | None = Field(None, ge=1, description="coverage tasks: the first N benchmark episodes (null: all 100)")
    noise: tuple[float, ...] | None = Field(None, description="noise task: eta values (null: the default sweep 0-10%)")
    houses: int | None = Field(None, ge=1, description="spl/localization: the first N test houses")
    queries: int | None = Field(None, ge=1, description="spl/localization: the first K queries per house")
    split: Literal["test", "train"] = Field("test", description="the test houses, or the training houses with their own episode or "
                                            "query set (eval --split train; results/TASK_train/LABEL)")  # fmt: skip
    features: str | None = Field(None, description="localization: the image descriptor (eval --features; null: the default)")
    results: OutPath | None = Field(None, description="results subfolder instead of the task's name (results/RESULTS/LABEL)")
    workers: int = Field(2, ge=1, description="worker processes of the job (its CPU requirement)")
    save_frames: bool = Field(False, description="coverage tasks: record every episode's frames (eval --save-frames)")
    map_study: OutPath | None = Field(None, description="noise task with save_frames: then `explorenav map study` on each agent's noisy "
                                  "episodes, into results/MAP_STUDY/LABEL (pose graph and reconstruction, docs/slam.md)")  # fmt: skip

    @model_validator(mode="after")
    def _options_fit_task(self) -> "Evaluation":
        coverage = self.task in ("coverage", "noise", "affordance")
        if self.noise is not None and self.task != "noise":
            raise ValueError("noise applies to task noise only")
        if self.noise is not None and (not self.noise or len(set(self.noise)) != len(self.noise) or not all(0 <= e <= 1 for e in self.noise)):
            raise ValueError("noise: distinct eta values in [0, 1]")
        if not coverage and self.episodes is not None:
            raise ValueError(f"episodes applies to the coverage tasks, not {self.task}")
        if coverage and (self.houses is not None or self.queries is not None):
            raise ValueError(f"houses and queries apply to spl and localization, not {self.task}")
        if self.features is not None and self.task != "localization":
            raise ValueError(f"features applies to localization, not {self.task}")
        if self.save_frames and not coverage:
            raise ValueError(f"save_frames applies to the coverage tasks, not {self.task}")
        if self.map_study is not None and (self.task != "noise" or not self.save_frames):
            raise ValueError("map_study needs task noise with save_frames: true (it reads the recorded frames)")
        return self


class Figures(_Strict):
    out: OutPath = Field("paper_figures", description="`explorenav figures --out`")


class Study(_Strict):
    name: Name = Field(..., description="names the state folder and the records file")
    results: OutPath = Field("results", description="results root of the evaluations")
    state_dir: OutPath | None = Field(None, description="job logs and locks [default: runs/study/NAME]")
    records: OutPath | None = Field(None, description="measured job times, for estimates [default: RESULTS/study/NAME/records.jsonl]")
    setup: Setup = Setup()
    trainings: tuple[Training, ...] = ()
    evaluations: tuple[Evaluation, ...] = ()
    figures: Figures | None = Figures()

    @model_validator(mode="after")
    def _names_unique(self) -> "Study":
        names = [t.name for t in self.trainings]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"trainings: name {dup[0]!r} is used twice")
        outs = [str(Path(t.out)) for t in self.trainings]
        dup = sorted({o for o in outs if outs.count(o) > 1})
        if dup:
            raise ValueError(f"trainings: out {dup[0]!r} is used twice")
        return self

    @property
    def state_path(self) -> Path:
        return Path(self.state_dir or Path("runs") / "study" / self.name)

    @property
    def records_path(self) -> Path:
        return Path(self.records or Path(self.results) / "study" / self.name / "records.jsonl")


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; every problem is a one-line ExploreNavError."""
    data = read_yaml_mapping(path, "study", "name, setup, trainings, evaluations, figures")
    return validated(Study, data, f"study {path}")
