"""Atomic file writes: a reader never sees a half-written file."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any, Iterator

_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it over `path` on success.

    On any exception the temporary file is removed and `path` is untouched. The data is
    fsynced before the rename (and the folder after it), so a crash or power cut leaves
    the old file or the new one, never an empty one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix or ".tmp", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp_path, path)
        _fsync_dir(path.parent)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files `atomic_path(path)` left behind when a writer was killed; returns them.

    Call it where only this process writes `path` (a run's own checkpoint, at start or resume).
    """
    path = Path(path)
    if not path.parent.is_dir():
        return []
    stale = [p for p in path.parent.glob(f".{path.name}.*{path.suffix or '.tmp'}") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def remove_dead_partials(directory: str | os.PathLike, name: str) -> list[Path]:
    """Delete `.NAME.partial-PID-*` folders beside `directory/NAME` whose writer process PID is gone."""
    import shutil

    found = []
    for p in Path(directory).glob(f".{name}.partial-*"):
        pid = p.name.rsplit(".partial-", 1)[1].split("-", 1)[0]
        if p.is_dir() and pid.isdigit() and not Path(f"/proc/{pid}").exists():
            shutil.rmtree(p, ignore_errors=True)
            found.append(p)
    return found


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # some platforms cannot open a folder
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def canonical_json(obj: Any) -> str:
    """Stable JSON text: sorted keys, fixed indentation, trailing newline."""
    return json.dumps(obj, sort_keys=True, indent=1) + "\n"


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    write_text_atomic(path, canonical_json(obj))


def read_json_object(path: str | os.PathLike) -> dict | None:
    """The JSON object in file `path`, or None when it is missing, unreadable, not JSON or not an object: for
    the checks of whether a result file is current, where such a file is simply made again."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        return None
    return data if isinstance(data, dict) else None


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes: pins the exact house a demo or benchmark refers to."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")  # a file or folder name as it is: no separator, no leading dot


def safe_name(name: str, what: str) -> str:
    """`name` when it can become a file or folder name as it is (SAFE_NAME, no '..'), else ValueError naming
    `what`: a house id or a study name is joined to an output folder, and '../x' would write outside it."""
    if not SAFE_NAME.fullmatch(name) or ".." in name:
        raise ValueError(f"{what} {name!r} cannot name a file: use letters, digits, '_', '.' and '-', starting with a letter or digit, no '..'")
    return name


def safe_relative_path(path: str, what: str) -> str:
    """`path` when it is relative and has no '..' part, so that it stays inside the folder it is relative to;
    else ValueError naming `what`."""
    parts = Path(path).parts
    if not parts or Path(path).is_absolute() or ".." in parts:
        raise ValueError(f"{what} {path!r} must be a relative path that stays inside its folder (no leading '/', no '..')")
    return path


def check_inside(path: str | os.PathLike, folder: str | os.PathLike) -> Path:
    """`path` when it lies inside `folder` (both resolved, links followed); else a one-line ExploreNavError.
    Every output path built from a name read in a file is checked so before anything is written."""
    from explorenav.errors import ExploreNavError

    path = Path(path)
    if not path.resolve().is_relative_to(Path(folder).resolve()):
        raise ExploreNavError(f"{path}: outside its output folder {folder}; refusing to write there")
    return path


def append_jsonl(path: str | os.PathLike, obj: Any) -> None:
    """Append one JSON line and sync it: a reader sees whole lines (a torn last one only after a crash)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        f.write(json.dumps(obj) + "\n")
        f.flush()
        os.fsync(f.fileno())


def check_out(out: Path | None, kind: str, option: str = "--out") -> None:
    """Before any work (a one-line ExploreNavError otherwise): `out` must be able to become a `kind` ("folder" or "file")."""
    from explorenav.errors import ExploreNavError

    if out is None:
        return
    if kind == "folder" and out.exists() and not out.is_dir():
        raise ExploreNavError(f"{option} {out}: exists and is not a folder")
    if kind == "file" and out.is_dir():
        raise ExploreNavError(f"{option} {out}: is a folder, not a file")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ExploreNavError(f"{option} {out}: {parent} is a file, not a folder")
            break


DOWNSTREAM_RESULT_TASKS = ("localization", "spl")  # results/TASK*/ whose summaries hold no by_eta rows


def is_finite_number(v: Any) -> bool:
    """A JSON number that is one: int or float, not bool, not NaN or infinite (Python's json reads both)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


NUMBER, WHOLE, TEXT, NUMBERS = "number", "whole number", "text", "list of numbers"
_RADIUS_ROW = {"spl": NUMBER, "success_rate": NUMBER, "path_ratio_mean": NUMBER}
_TOP = {"top1": NUMBER, "top5": NUMBER}
# What the readers of a downstream summary take (figures.downstream, analysis.claims, learn.card); a dict
# of one "*" key is a table whose every value has that shape.
_DOWNSTREAM_SHAPES = {
    "spl": {"houses": WHOLE, "queries": WHOLE, "max_steps": WHOLE, "default_radius": TEXT,
            "no_exploration": {"by_radius": {"*": _RADIUS_ROW}}, "with_exploration": {"by_radius": {"*": _RADIUS_ROW}},
            "per_house": {"*": {"with_spl": NUMBER, "none_spl": NUMBER}}},
    "localization": {"by_features": {"*": {"houses": WHOLE, "queries": WHOLE, "explore_coverage_m2_mean": NUMBER,
                                           "curve": {"thresholds_m": NUMBERS, "top1": NUMBERS, "top5": NUMBERS},
                                           "at": {"1.0": _TOP, "2.0": _TOP}, "per_house": {"*": {"top1_1m": NUMBER}}}}},
}


def shape_problem(value: Any, shape: Any, where: str = "") -> str | None:
    """Where `value` departs from `shape` (see _DOWNSTREAM_SHAPES), e.g. "per_house.test_003.with_spl is not a
    number"; None when it fits. Keys the shape does not name are not looked at; a shape `[SUB]` is a list
    whose every item has shape SUB."""
    here = where or "the top level"
    if isinstance(shape, list):
        if not isinstance(value, list):
            return f"{here} is not a list"
        for i, item in enumerate(value):
            if (problem := shape_problem(item, shape[0], f"{where}[{i}]")) is not None:
                return problem
        return None
    if isinstance(shape, dict):
        if not isinstance(value, dict):
            return f"{here} is not an object"
        if list(shape) == ["*"]:
            if not value:
                return f"{here} is empty"
            items = [(k, shape["*"]) for k in value]
        else:
            if missing := [k for k in shape if k not in value]:
                return f"{where + '.' if where else ''}{missing[0]} is missing"
            items = list(shape.items())
        for key, sub in items:
            if (problem := shape_problem(value[key], sub, f"{where}.{key}" if where else str(key))) is not None:
                return problem
        return None
    fits = {NUMBER: is_finite_number(value), WHOLE: isinstance(value, int) and not isinstance(value, bool), TEXT: isinstance(value, str),
            NUMBERS: isinstance(value, list) and all(map(is_finite_number, value))}[shape]  # fmt: skip
    return None if fits else f"{here} is not a {shape}"


def read_summary(path: str | os.PathLike) -> dict:
    """An evaluation's results/TASK/LABEL/summary.json, read and checked; a one-line ExploreNavError naming
    the file when it is not JSON, not an object, or (a coverage task's) has no by_eta rows, each with its
    final mean or an `at` table of means by step (what the readers of a row take). Readers of shipped or hand-made
    results then never stop on a traceback."""
    from explorenav.errors import ExploreNavError

    path = Path(path)
    fix = "run its evaluation again, or remove it"
    try:
        s = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ExploreNavError(f"{path}: not a readable results summary ({type(e).__name__}: {e}); {fix}") from None
    if not isinstance(s, dict):
        raise ExploreNavError(f"{path}: not a results summary (a JSON {type(s).__name__}, not an object); {fix}")
    if path.parent.parent.name.startswith(DOWNSTREAM_RESULT_TASKS):
        task = next(t for t in DOWNSTREAM_RESULT_TASKS if path.parent.parent.name.startswith(t))
        if (where := shape_problem(s, _DOWNSTREAM_SHAPES[task])) is not None:
            raise ExploreNavError(f"{path}: not a {task} results summary ({where}); {fix}")
        if task == "spl" and not all(s["default_radius"] in s[c]["by_radius"] for c in ("no_exploration", "with_exploration")):
            raise ExploreNavError(f"{path}: not a spl results summary (default_radius {s['default_radius']!r} has no by_radius row); {fix}")
        return s
    rows = s.get("by_eta")
    mean = lambda v: isinstance(v, dict) and isinstance(v.get("mean"), (int, float))  # noqa: E731
    table = lambda v: isinstance(v, dict) and all(map(mean, v.values()))  # noqa: E731
    good = lambda r: isinstance(r, dict) and ("at" in r or "final" in r) and ("at" not in r or table(r["at"])) \
        and ("final" not in r or mean(r["final"]))  # noqa: E731
    if not isinstance(rows, dict) or not rows or not all(good(r) for r in rows.values()):
        raise ExploreNavError(f"{path}: not a coverage results summary (no by_eta rows, each with its final mean or an `at` table of means by step); {fix}")
    for eta, row in rows.items():
        if (why := _per_episode_problem(row)) is not None:
            raise ExploreNavError(f"{path}: by_eta {eta}: {why}; {fix}")
    return s


def _per_episode_problem(row: dict) -> str | None:
    """What is wrong with a by_eta row's per-episode tables (final_by_episode, at_by_episode), which the
    paired tests read; None when they are absent or whole: distinct episode indices >= 0, and per run one
    number per index."""
    per = row.get("final_by_episode")
    if per is None:
        return None if "at_by_episode" not in row else "at_by_episode without final_by_episode"
    index = per.get("index") if isinstance(per, dict) else None
    if not isinstance(index, list) or not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in index) \
            or len(set(index)) != len(index):  # fmt: skip
        return "final_by_episode.index is not a list of distinct episode indices"
    tables = {"final_by_episode.runs": per.get("runs")}
    at = row.get("at_by_episode", {})
    if not isinstance(at, dict):
        return "at_by_episode is not a table by step"
    tables |= {f"at_by_episode.{step}": runs for step, runs in at.items()}
    for name, runs in tables.items():
        if not isinstance(runs, list) or not runs or not all(isinstance(r, list) and len(r) == len(index) and all(map(is_finite_number, r)) for r in runs):
            return f"{name} is not, per run, one number for each of the {len(index)} episodes"
    return None


def load_torch_file(path: str | os.PathLike, what: str, kind: str) -> Any:
    """`torch.load` of tensors and plain data only, on the CPU; a one-line ExploreNavError naming `what` and
    `kind` ("checkpoint", "torch state dict") when the file is corrupt, truncated, or holds other objects."""
    import pickle

    import torch  # here: io is imported by modules that never need torch

    from explorenav.errors import ExploreNavError

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:  # torch's refusal to unpickle anything but tensors and plain data
        raise ExploreNavError(f"{what} {path}: not a readable {kind} (not a torch file, or it holds objects other than tensors "
                              "and plain data; files are loaded weights-only, never as arbitrary pickles)") from None
    except Exception as err:  # noqa: BLE001 - corrupt or truncated files
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ExploreNavError(f"{what} {path}: not a readable {kind} (corrupt or truncated: {first[:160]})") from None
