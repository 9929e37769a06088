"""Typed, validated settings shared by the env, the CLI and the recipes."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from explorenav.constants import DEFAULT_IMAGE_SIZE, REWARD_ALPHA_PER_CELL, REWARD_BETA_BUMP, TRAIN_EPISODE_STEPS
from explorenav.errors import ExploreNavError, describe_validation_error
from explorenav.houses.geometry import DoorMode

DEFAULT_HOUSE_ROOT = "data/houses"


class EnvConfig(BaseModel):
    """Settings of one ExploreNav-v0 environment."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    house_dir: str = Field(DEFAULT_HOUSE_ROOT, description="root holding one folder of house files per split")
    split: str = Field("train", description="subfolder of house_dir to draw houses from")
    houses: tuple[str, ...] | None = Field(None, description="explicit house files; overrides house_dir/split")
    door_mode: DoorMode = Field("open", description="open: no panel; passable: drawn, not solid; closed: drawn and solid")
    noise_eta: float = Field(0.0, ge=0.0, le=1.0, description="odometry noise level eta (0.1 = 10%)")
    max_steps: int = Field(TRAIN_EPISODE_STEPS, gt=0, description="episode length; episodes never end early")
    image_size: int = Field(DEFAULT_IMAGE_SIZE, ge=16, le=512, description="square RGB-D resolution, pixels")
    reward_alpha: float = Field(REWARD_ALPHA_PER_CELL, description="reward per newly covered 0.05 m cell")
    reward_beta: float = Field(REWARD_BETA_BUMP, description="penalty per bump")


def validated(model: type[BaseModel], values: dict, what: str) -> BaseModel:
    """Build `model` from `values`, turning the first validation error into one line naming `what`."""
    try:
        return model.model_validate(values)
    except ValidationError as err:
        raise ExploreNavError(f"{what}: {describe_validation_error(err)}") from None


def read_yaml_mapping(path, what: str, sections: str) -> dict:
    """The top-level mapping of a YAML settings file (a recipe, a study); one-line errors naming
    `what` and the file for a missing file, bad YAML (with its line) or a top level that is not a
    mapping of `sections`."""
    from pathlib import Path

    import yaml

    path = Path(path)
    if not path.is_file():
        raise ExploreNavError(f"{what} {path}: no such file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ExploreNavError(f"{what} {path}: not valid YAML{where}: {getattr(err, 'problem', err)}") from None
    if not isinstance(data, dict):
        raise ExploreNavError(f"{what} {path}: expected a mapping of sections ({sections})")
    return data
