"""Training logs and the live progress display.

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
import time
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


class LiveProgress:
    """Progress of a long stage: steps done / total, rate, ETA and a line of the latest metrics.

    On a terminal, a rich progress bar; otherwise (nohup, a pipe, a log file) a plain line on
    stderr every LINE_EVERY_S seconds and at the end, never wrapped.
    """

    LINE_EVERY_S = 60.0

    def __init__(self, title: str, total: int, done: int = 0, enabled: bool = True, unit: str = "steps"):
        import sys

        self.enabled = enabled
        self.title = title
        self.total = total
        self.unit = unit
        self.start_done = self.done = done
        self.info = ""
        self.t0 = self.last_line = time.perf_counter()
        self.progress = None
        self.plain = enabled and not sys.stdout.isatty()
        if enabled and not self.plain:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.progress = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                TextColumn("{task.fields[info]}"), transient=False,
            )  # fmt: skip
            self.progress.start()
            self.task = self.progress.add_task(title, total=total, completed=done, rate="", info="")

    def _rate(self) -> float:
        dt = time.perf_counter() - self.t0
        return (self.done - self.start_done) / dt if dt > 0 else 0.0

    def update(self, done: int, info: str | None = None) -> None:
        if not self.enabled:
            return
        self.done = done
        if info is not None:
            self.info = info
        if self.plain:
            if time.perf_counter() - self.last_line >= self.LINE_EVERY_S:
                self._line()
            return
        fields = {"rate": f"{self._rate():,.0f} {self.unit}/s"}
        if info is not None:
            fields["info"] = info
        self.progress.update(self.task, completed=done, **fields)

    def _line(self) -> None:
        import sys

        self.last_line = time.perf_counter()
        rate = self._rate()
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        clock = lambda s: "?" if not math.isfinite(s) else f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m{int(s % 60):02d}s"  # noqa: E731
        pct = 100.0 * self.done / self.total if self.total else 100.0
        print(
            f"{self.title}: {self.done:,}/{self.total:,} {self.unit} ({pct:.1f}%), {rate:,.1f} {self.unit}/s, "
            f"elapsed {clock(time.perf_counter() - self.t0)}, ETA {clock(eta)}" + (f"; {self.info}" if self.info else ""),
            file=sys.stderr,
            flush=True,
        )

    def close(self) -> None:
        if self.plain:
            self._line()
            self.plain = False
        if self.progress is not None:
            self.progress.stop()
            self.progress = None
