"""Import demonstrations: our own demo files, or EmbodiedQA-style navigation records.

Accepted input, per file: a JSON list of records, or JSON Lines (one record
a line). A record is either

- a demo in our schema (explorenav/demos/schema.py; recognised by its
  "schema" key), kept as it is (its source too); or
- an EmbodiedQA / House3D-style record:

      {"house_id": "train_003",
       "loc": [[x, height, z, yaw_deg], ...],     # len(actions) + 1 poses
       "actions": ["fwd", "left", ...],
       ...}                                      # other keys are ignored

  House3D's world is y-up; the floor plane is (x, z). The mapping chosen
  here is

      x_m = x,  y_m = z,  yaw_rad = radians(yaw_deg) wrapped to (-pi, pi],
      height dropped;

  fwd -> forward, bwd -> backward, left -> turn_left (+9°, counter-clockwise
  in our frame), right -> turn_right (-9°), sleft -> strafe_left,
  sright -> strafe_right. Seen from above with y up, House3D's (x, z) is a
  mirror image of our (x, y); the mapping keeps House3D's numbers and lets
  the actions define the turn sense, so a data set whose `left` decreased its
  yaw would show up as diverging poses at `demos replay` (which checks every
  step), not as silently mirrored demos. Converted demos get source
  "imported" and meta {"format": "eqa", "file", "record"} plus the record's
  scalar extra keys.

Every record is checked; a bad one is reported (file and line, or record
number for JSON lists, with the reason) and skipped, never aborting the
import. Demos shorter than 100 steps are dropped, as the paper did. Reasons:
malformed (bad JSON or a record that does not validate), unknown house (not
in `house_dir`), house changed (our-schema demo whose house file no longer
matches its SHA-256), unknown action, too short. The output, when asked
for, is written atomically once, at the end.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any, Iterator

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from explorenav.demos.schema import MIN_DEMO_STEPS, Demo, read_text, house_index, json_lines, make_demo, parse_demo, write_demos
from explorenav.errors import ExploreNavError, describe_validation_error
from explorenav.sim.pose import wrap_angle

EQA_ACTIONS = {
    "fwd": "forward",
    "bwd": "backward",
    "left": "turn_left",
    "right": "turn_right",
    "sleft": "strafe_left",
    "sright": "strafe_right",
}


class EQARecord(BaseModel):
    """One EmbodiedQA-style navigation record (extra keys allowed and ignored)."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)

    house_id: str = Field(min_length=1)
    loc: list[tuple[float, float, float, float]] = Field(min_length=1)
    actions: list[str]


class _Skip(Exception):
    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason
        self.message = message


def _records(path: Path) -> Iterator[tuple[str, object | ExploreNavError]]:
    """(where, decoded record or error) for a JSON list file or a JSON Lines file."""
    text = read_text(path, "import file")
    stripped = text.lstrip()
    if stripped.startswith("["):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            yield f"{path} line {err.lineno}", ExploreNavError(f"{path} line {err.lineno}: malformed JSON at column {err.colno}: {err.msg} (the whole list is unreadable)")
            return
        for k, rec in enumerate(data, start=1):
            yield f"{path} record {k}", rec
        return
    for lineno, obj in json_lines(path, text):
        yield f"{path} line {lineno}", obj


def _convert_eqa(data: dict, where: str, path: Path, houses: dict[str, Path], sha: dict[str, str]) -> Demo:
    try:
        rec = EQARecord.model_validate(data)
    except ValidationError as err:
        raise _Skip("malformed", f"{where}: malformed EmbodiedQA record: {describe_validation_error(err)}") from None
    if rec.house_id not in houses:
        raise _Skip("unknown house", f"{where}: unknown house {rec.house_id!r} (no such house in the house folder)")
    actions = []
    for i, a in enumerate(rec.actions):
        if a not in EQA_ACTIONS:
            raise _Skip("unknown action", f"{where}: unknown action {a!r} at actions[{i}] (expected one of {', '.join(EQA_ACTIONS)})")
        actions.append(EQA_ACTIONS[a])
    if len(rec.loc) != len(actions) + 1:
        raise _Skip("malformed", f"{where}: malformed EmbodiedQA record: {len(rec.loc)} loc entries for {len(actions)} actions (need one more)")
    poses = [(x, z, wrap_angle(math.radians(yaw_deg))) for x, _height, z, yaw_deg in rec.loc]
    extras = {k: v for k, v in (rec.model_extra or {}).items() if isinstance(v, (str, int, float, bool)) or v is None}
    meta = {"format": "eqa", "file": path.name, "record": where.rsplit(" ", 1)[-1], **{f"eqa_{k}": v for k, v in extras.items()}}
    try:
        return make_demo(rec.house_id, sha[rec.house_id], poses, actions, "imported", meta)
    except ValidationError as err:
        raise _Skip("malformed", f"{where}: malformed EmbodiedQA record: {describe_validation_error(err)}") from None


def _check_ours(data: dict, where: str, houses: dict[str, Path], sha: dict[str, str]) -> Demo:
    try:
        demo = parse_demo(data, where)
    except ExploreNavError as err:
        raise _Skip("malformed", str(err)) from None
    if demo.house_id not in houses:
        raise _Skip("unknown house", f"{where}: unknown house {demo.house_id!r} (no such house in the house folder)")
    if demo.house_sha256 != sha[demo.house_id]:
        raise _Skip("house changed", f"{where}: house {demo.house_id!r} ({houses[demo.house_id]}) changed since the demo was made (SHA-256 differs)")
    return demo


def import_demos(files: list[str | Path], house_dir: str | Path, min_steps: int = MIN_DEMO_STEPS, out: str | Path | None = None) -> tuple[list[Demo], dict]:
    """Validate and convert every record of `files`; returns (kept demos, report).

    report: {"files", "house_dir", "records", "kept", "dropped",
    "dropped_by_reason": {reason: n}, "problems": [{"where", "reason", "message"}],
    "kept_by_source": {source: n}, "out", "written"}. With `out`, the kept
    demos are written there atomically at the end (not when none is kept).
    A missing or unreadable input file raises ExploreNavError before anything is written.
    """
    from explorenav.io import file_sha256

    if not files:
        raise ExploreNavError("no files to import")
    paths = [Path(f) for f in files]
    for p in paths:
        if not p.is_file():
            raise ExploreNavError(f"{p}: import file not found")
    houses = house_index(house_dir)
    sha = {hid: file_sha256(p) for hid, p in houses.items()}
    kept: list[Demo] = []
    problems: list[dict[str, Any]] = []
    records = 0
    for path in paths:
        for where, obj in _records(path):
            records += 1
            try:
                if isinstance(obj, ExploreNavError):
                    raise _Skip("malformed", str(obj))
                if not isinstance(obj, dict):
                    raise _Skip("malformed", f"{where}: malformed record (a JSON object is expected, got {type(obj).__name__})")
                demo = _check_ours(obj, where, houses, sha) if "schema" in obj else _convert_eqa(obj, where, path, houses, sha)
                if len(demo) < min_steps:
                    raise _Skip("too short", f"{where}: only {len(demo)} steps (demos under {min_steps} steps are dropped)")
                kept.append(demo)
            except _Skip as skip:
                problems.append({"where": where, "reason": skip.reason, "message": skip.message})
    report = {
        "files": [str(p) for p in paths],
        "house_dir": str(house_dir),
        "records": records,
        "kept": len(kept),
        "dropped": len(problems),
        "dropped_by_reason": dict(sorted(Counter(p["reason"] for p in problems).items())),
        "kept_by_source": dict(sorted(Counter(d.source for d in kept).items())),
        "problems": problems,
        "out": str(out) if out is not None else None,
        "written": False,
    }
    if out is not None and kept:
        write_demos(out, kept)
        report["written"] = True
    return kept, report
