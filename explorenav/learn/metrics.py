"""Training logs (the live progress display is explorenav.progress).

MetricsLog keeps one row per iteration (PPO) or epoch (BC) and rewrites
`metrics.csv` and `metrics.jsonl` atomically after every row, so a reader (or
a resumed run) never sees a torn file; on resume the rows after the
checkpoint being resumed from are dropped, so no row is ever repeated.
TensorBoard event files are written too when `torch.utils.tensorboard` (and
the tensorboard package, the [tensorboard] extra) can be imported; otherwise a
one-line hint says how to get them.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from explorenav.errors import ExploreNavError
from explorenav.io import is_finite_number, write_text_atomic


_HINTED = []


def _hint_tensorboard() -> None:
    """Say once per process how to get TensorBoard event files beside the CSV and JSON Lines."""
    if not _HINTED:
        import sys

        _HINTED.append(True)
        print("hint: `pip install tensorboard` (the project's [tensorboard] extra) to also write TensorBoard event files", file=sys.stderr)


def _finite_or_none(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


class MetricsLog:
    """Rows of scalars keyed by `step_key` (e.g. "iteration"), mirrored to CSV, JSONL and TensorBoard."""

    def __init__(self, directory: str | Path, step_key: str, resume_upto: int | None = None, tensorboard: bool = True):
        self.dir = Path(directory)
        self.step_key = step_key
        self.rows: list[dict[str, Any]] = []
        jsonl = self.dir / "metrics.jsonl"
        if resume_upto is not None and jsonl.is_file():
            self.rows = read_log_rows(jsonl, step_key, resume_upto)
        self.tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.tb = SummaryWriter(str(self.dir / "tb"), purge_step=(resume_upto + 1) if resume_upto is not None else None)
            except Exception:  # noqa: BLE001 - tensorboard is optional
                self.tb = None
                _hint_tensorboard()

    def append(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        self.flush()
        if self.tb is not None:
            step = int(row[self.step_key])
            for k, v in row.items():
                if isinstance(v, (int, float)) and k != self.step_key and math.isfinite(v):
                    self.tb.add_scalar(k, v, step)
            self.tb.flush()

    def flush(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        # strict JSON: a non-finite value (e.g. validation accuracy with no validation split) is null
        write_text_atomic(self.dir / "metrics.jsonl", "".join(json.dumps({k: _finite_or_none(v) for k, v in r.items()}) + "\n" for r in self.rows))
        # The trainer's own order (step key first), from its newest row: rows reloaded on resume from
        # older files may hold their keys sorted.
        columns: list[str] = [self.step_key] if self.rows and self.step_key in self.rows[-1] else []
        for r in reversed(self.rows):
            columns.extend(k for k in r if k not in columns)
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        write_text_atomic(self.dir / "metrics.csv", buf.getvalue())

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


STEP_KEYS = {"bc": "epoch", "ppo": "iteration"}  # the counter a stage's log rows (and meta.json's stage entry) are keyed by


def read_log_rows(jsonl: str | Path, step_key: str, upto: int) -> list[dict[str, Any]]:
    """The rows of a MetricsLog's metrics.jsonl up to `step_key` == `upto` (the checkpoint a run resumes
    from; later rows were logged after it and are dropped); a one-line ExploreNavError naming the file and
    line when one is not a row."""
    jsonl = Path(jsonl)
    try:
        lines = jsonl.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise ExploreNavError(f"{jsonl}: unreadable metrics log ({type(err).__name__}); the run cannot resume its log") from None
    rows = []
    for number, line in enumerate(lines, 1):
        if line.strip():
            try:
                row = json.loads(line)
            except ValueError:
                row = None
            if not isinstance(row, dict) or not is_finite_number(row.get(step_key)):
                raise ExploreNavError(f"{jsonl} line {number}: not a metrics row with a numeric {step_key!r}; the run cannot resume its log")
            if row[step_key] <= upto:
                rows.append(row)
    return rows


BC_COLUMNS = ("epoch", "updates", "time_s", "train_accuracy", "val_accuracy")
PPO_COLUMNS = ("iteration", "steps", "episodes", "time_s", "steps_per_s", "true_coverage_m2")


def read_metrics(path: str | Path, required: tuple[str, ...] = ()) -> list[dict[str, str]]:
    """The rows of a metrics.csv that MetricsLog wrote, as the CSV's strings, checked: every cell a number
    or empty (a column this row did not log), every row as long as the header, and each `required` column
    in the header and set in every row. [] when the file is missing; a one-line ExploreNavError naming the
    file and line when it is unreadable, truncated or edited."""
    return read_metrics_table(path, required)[1]


def read_metrics_table(path: str | Path, required: tuple[str, ...] = ()) -> tuple[list[str], list[dict[str, str]]]:
    """(header, rows) of a metrics.csv, checked as read_metrics does; ([], []) when the file is missing."""
    path = Path(path)
    if not path.is_file():
        return [], []
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            header = reader.fieldnames
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise ExploreNavError(f"{path}: unreadable metrics file ({type(err).__name__}: {err})") from None
    if header is None:
        raise ExploreNavError(f"{path}: empty metrics file (no header)")
    if missing := [c for c in required if c not in header]:
        raise ExploreNavError(f"{path}: metrics file lacks column {missing[0]!r}")
    for line, row in enumerate(rows, start=2):
        if None in row or None in row.values():
            fields = sum(v is not None for k, v in row.items() if k is not None) + len(row.get(None) or [])
            raise ExploreNavError(f"{path} line {line}: {fields} fields for a header of {len(header)} (a truncated or edited metrics file)")
        for column, value in row.items():
            if value == "" and column in required:
                raise ExploreNavError(f"{path} line {line}: no value for {column!r}")
            try:
                value == "" or float(value)
            except ValueError:
                raise ExploreNavError(f"{path} line {line}: {column} is {value[:40]!r}, not a number") from None
    return list(header), rows


RUN_META_FILE = "meta.json"  # RUN/meta.json: the run's stages, counters and resumes
RUN_RECIPE_FILE = "recipe.resolved.yaml"  # RUN/recipe.resolved.yaml: the recipe RUN trains, overrides applied


def read_run_files(run: str | Path) -> tuple[dict, dict]:
    """(resolved recipe, meta) of the training run folder `run`, as the trainer wrote them; a one-line
    ExploreNavError when either is missing, unreadable, or not of their shape (stages by kind)."""
    run = Path(run)
    if not (run / RUN_RECIPE_FILE).is_file() or not (run / RUN_META_FILE).is_file():
        raise ExploreNavError(f"{run}: not a training run folder (no {RUN_RECIPE_FILE} / {RUN_META_FILE})")
    return read_run_recipe(run), read_run_meta(run)


def read_run_recipe(run: str | Path) -> dict:
    """RUN/recipe.resolved.yaml as a dict, checked to be a resolved recipe (a model, stages by kind); a
    one-line ExploreNavError when it is missing, unreadable or of another shape."""
    import yaml

    recipe_file = Path(run) / RUN_RECIPE_FILE
    if not recipe_file.is_file():
        raise ExploreNavError(f"{run}: not a training run folder (no {RUN_RECIPE_FILE})")
    try:
        recipe = yaml.safe_load(recipe_file.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ExploreNavError(f"{recipe_file}: unreadable resolved recipe ({type(err).__name__})") from None
    stages = recipe.get("stages") if isinstance(recipe, dict) else None
    if not isinstance(stages, list) or not all(isinstance(st, dict) and "kind" in st for st in stages) or "model" not in recipe:
        raise ExploreNavError(f"{recipe_file}: not a resolved recipe (no model, or stages without a kind)")
    return recipe


def stage_finished(run: str | Path, stage: str) -> bool:
    """Whether RUN/meta.json exists and says `stage` (a kind: bc, ppo) is done; a damaged meta.json is a
    one-line error (read_run_meta)."""
    return (Path(run) / RUN_META_FILE).is_file() and read_run_meta(run)["stages"].get(stage, {}).get("status") == "done"


def read_run_meta(run: str | Path) -> dict:
    """RUN/meta.json, checked to be a run meta (stages by kind); a one-line ExploreNavError when it is
    unreadable or of another shape. The caller checks that it exists."""
    meta_file = Path(run) / RUN_META_FILE
    try:
        meta = json.loads(meta_file.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ExploreNavError(f"{meta_file}: unreadable run meta ({type(err).__name__})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("stages"), dict) or not all(isinstance(v, dict) for v in meta["stages"].values()):
        raise ExploreNavError(f"{meta_file}: not a run meta (no stages by kind)")
    return meta
