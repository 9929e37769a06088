"""The demonstration file format, version 1: JSON Lines, one demo per line.

A demo is one exploration trajectory in one house, by a person, by the oracle
explorer, or imported from another data set:

    {"schema": "explorenav.demo", "version": 1,
     "house_id": "train_003",
     "house_sha256": "<64 hex: SHA-256 of the house file the demo was made in>",
     "start_pose": [x_m, y_m, yaw_rad],
     "actions": ["forward", "turn_left", ...],
     "poses": [[x_m, y_m, yaw_rad], ...],
     "source": "oracle" | "human" | "imported",
     "meta": {... free-form ...}}

Units and frames are those of the house files (explorenav/houses/schema.py):
metres, world frame x east / y north, yaw radians counter-clockwise from +x.
`actions` are the six primitive names of explorenav.sim.actions (forward,
backward, strafe_left, strafe_right, turn_left, turn_right). `poses` are the
TRUE poses, one before the first action and one after every action, so
len(poses) == len(actions) + 1 and poses[0] == start_pose; a bumped move
repeats the previous pose. Floats are written at full precision (Python's
shortest round-trip repr), so the poses of a simulated demo are bit-exact
and `explorenav.demos.replay` can demand they replay exactly.

`house_sha256` pins the house file: a demo replayed in an edited or
regenerated house is refused instead of silently meaning something else.
Readers report the first problem of a bad line with the file name and the
1-based line number; blank lines are ignored.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any, Iterator, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from explorenav.errors import ExploreNavError, describe_validation_error
from explorenav.io import write_text_atomic
from explorenav.sim.actions import ACTION_NAMES

DEMO_SCHEMA = "explorenav.demo"
DEMO_VERSION = 1
MIN_DEMO_STEPS = 100  # the paper drops human trajectories shorter than this (App. C.5)

Pose = tuple[float, float, float]


class Demo(BaseModel):
    """One demonstration (see the module docstring for the meaning of each field)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)

    schema_: Literal["explorenav.demo"] = Field(DEMO_SCHEMA, alias="schema")
    version: Literal[1] = DEMO_VERSION
    house_id: str = Field(min_length=1)
    house_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    start_pose: Pose
    actions: list[str]
    poses: list[Pose] = Field(min_length=1)
    source: Literal["oracle", "human", "imported"]
    meta: dict[str, Any] = {}

    @field_validator("actions")
    @classmethod
    def _known_actions(cls, actions: list[str]) -> list[str]:
        known = set(ACTION_NAMES)
        for i, a in enumerate(actions):
            if a not in known:
                raise ValueError(f"actions[{i}] is unknown action {a!r} (expected one of {', '.join(ACTION_NAMES)})")
        return actions

    @model_validator(mode="after")
    def _consistent(self) -> "Demo":
        if len(self.poses) != len(self.actions) + 1:
            raise ValueError(f"has {len(self.poses)} poses for {len(self.actions)} actions (need one more pose than actions)")
        if tuple(self.poses[0]) != tuple(self.start_pose):
            raise ValueError("poses[0] differs from start_pose")
        return self

    def __len__(self) -> int:
        return len(self.actions)

    def to_json_dict(self) -> dict:
        return self.model_dump(mode="json", by_alias=True)

    def to_line(self) -> str:
        """One compact JSON line (no trailing newline)."""
        return json.dumps(self.to_json_dict(), separators=(",", ":"), allow_nan=False)

    def key(self) -> str:
        """A content hash (house, start, actions): the same demo always gets the same key."""
        text = json.dumps([self.house_id, self.house_sha256, list(self.start_pose), self.actions], separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def make_demo(house_id: str, house_sha256: str, poses: list, actions: list[str], source: str, meta: dict | None = None) -> Demo:
    """Build and validate a demo from a pose list (poses[0] is the start)."""
    poses = [tuple(float(v) for v in p) for p in poses]
    return Demo.model_validate(
        {
            "schema": DEMO_SCHEMA,
            "version": DEMO_VERSION,
            "house_id": house_id,
            "house_sha256": house_sha256,
            "start_pose": poses[0],
            "actions": list(actions),
            "poses": poses,
            "source": source,
            "meta": meta or {},
        }
    )


def parse_demo(data: object, where: str) -> Demo:
    """Validate one decoded JSON object as a demo; errors are prefixed by `where` (e.g. 'f.jsonl line 7')."""
    if not isinstance(data, dict):
        raise ExploreNavError(f"{where}: not a demo (a JSON object is expected, got {type(data).__name__})")
    if data.get("schema") != DEMO_SCHEMA:
        raise ExploreNavError(f"{where}: not a demo (schema is {data.get('schema')!r}, want {DEMO_SCHEMA!r})")
    if data.get("version") != DEMO_VERSION:
        raise ExploreNavError(f"{where}: unsupported demo schema version {data.get('version')!r} (this ExploreNav reads {DEMO_VERSION})")
    try:
        return Demo.model_validate(data)
    except ValidationError as err:
        raise ExploreNavError(f"{where}: invalid demo: {describe_validation_error(err)}") from None


def read_text(path: Path, what: str = "demo file") -> str:
    try:
        return path.read_text()
    except FileNotFoundError:
        raise ExploreNavError(f"{path}: {what} not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as err:
        raise ExploreNavError(f"{path}: cannot read {what} ({err.__class__.__name__})") from None


def json_lines(path: Path, text: str) -> Iterator[tuple[int, object | ExploreNavError]]:
    """(1-based line number, decoded object or the error naming file and line) for each non-blank line."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            yield lineno, json.loads(line)
        except json.JSONDecodeError as err:
            yield lineno, ExploreNavError(f"{path} line {lineno}: malformed JSON at column {err.colno}: {err.msg}")


def iter_demo_file(path: str | Path) -> Iterator[tuple[int, Demo | ExploreNavError]]:
    """Every demo line of a file as (line number, Demo or the error for that line); never raises for a bad line."""
    path = Path(path)
    for lineno, obj in json_lines(path, read_text(path)):
        if isinstance(obj, ExploreNavError):
            yield lineno, obj
            continue
        try:
            yield lineno, parse_demo(obj, f"{path} line {lineno}")
        except ExploreNavError as err:
            yield lineno, err


def read_demos(path: str | Path) -> list[Demo]:
    """All demos of a file; the first bad line raises ExploreNavError naming the file and line."""
    demos = []
    for _, item in iter_demo_file(path):
        if isinstance(item, ExploreNavError):
            raise item
        demos.append(item)
    if not demos:
        raise ExploreNavError(f"{path}: contains no demos")
    return demos


def read_demo_lines(path: str | Path) -> list[tuple[int, Demo]]:
    """Like read_demos, keeping each demo's line number."""
    out = []
    for lineno, item in iter_demo_file(path):
        if isinstance(item, ExploreNavError):
            raise item
        out.append((lineno, item))
    if not out:
        raise ExploreNavError(f"{path}: contains no demos")
    return out


def write_demos(path: str | Path, demos: list[Demo]) -> None:
    """Write demos as JSON Lines, atomically (a reader sees the old file or the whole new one)."""
    path = Path(path)
    if path.exists() and path.is_dir():
        raise ExploreNavError(f"{path}: is a directory, expected a demo file path")
    write_text_atomic(path, "".join(d.to_line() + "\n" for d in demos))


def pose_error(a: Pose, b: Pose) -> tuple[float, float]:
    """(position error m, absolute heading error rad) between two poses."""
    dyaw = math.atan2(math.sin(a[2] - b[2]), math.cos(a[2] - b[2]))
    return math.hypot(a[0] - b[0], a[1] - b[1]), abs(dyaw)


def house_index(house_dir: str | Path) -> dict[str, Path]:
    """house id -> house file, for every house file of a folder."""
    from explorenav.houses.schema import house_files, load_house

    out: dict[str, Path] = {}
    for p in house_files(house_dir):
        out[load_house(p).id] = p
    return out
