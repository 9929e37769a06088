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

from explorenav.io import write_text_atomic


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
            for line in jsonl.read_text().splitlines():
                if line.strip():
                    row = json.loads(line)
                    if row.get(step_key, math.inf) <= resume_upto:
                        self.rows.append(row)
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
