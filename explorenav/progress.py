"""Progress of long work: a rich bar on a terminal, plain lines on stderr elsewhere.

Training, evaluations and the downstream tasks run for minutes to hours, often
under nohup or the study runner, where a live bar prints nothing: off a
terminal, a plain line (done/total, rate, elapsed, ETA) goes to stderr at the
start, every minute and at the end, never wrapped.
"""

from __future__ import annotations

import math
import sys
import time


def _rate_text(rate: float) -> str:
    """Three significant digits below 100 a second (0.0731 houses/s), else whole numbers with separators."""
    return f"{rate:.3g}" if rate < 100 else f"{rate:,.0f}"


class LiveProgress:
    """Progress of a long stage: steps done / total, rate, ETA and a line of the latest metrics.

    On a terminal, a rich progress bar; otherwise (nohup, a pipe, a log file) a plain line on
    stderr at the start, every LINE_EVERY_S seconds and at the end, never wrapped.
    """

    LINE_EVERY_S = 60.0

    def __init__(self, title: str, total: int, done: int = 0, enabled: bool = True, unit: str = "steps", console=None):
        self.enabled = enabled
        self.title = title
        self.total = total
        self.unit = unit
        self.start_done = self.done = done
        self.info = ""
        self.t0 = self.last_line = time.perf_counter()
        self.progress = None
        self.plain = enabled and not (console.file if console is not None else sys.stdout).isatty()
        if enabled and not self.plain:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.progress = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                TextColumn("{task.fields[info]}"), transient=False, console=console,
            )  # fmt: skip
            self.progress.start()
            self.task = self.progress.add_task(title, total=total, completed=done, rate="", info="")
        if self.plain:
            self._line()  # a first line at once: a short run would otherwise say nothing until it ends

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
        fields = {"rate": f"{_rate_text(self._rate())} {self.unit}/s"}
        if info is not None:
            fields["info"] = info
        self.progress.update(self.task, completed=done, **fields)

    def _line(self) -> None:
        self.last_line = time.perf_counter()
        rate = self._rate()
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        clock = lambda s: "?" if not math.isfinite(s) else f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m{int(s % 60):02d}s"  # noqa: E731
        pct = 100.0 * self.done / self.total if self.total else 100.0
        print(
            f"{self.title}: {self.done:,}/{self.total:,} {self.unit} ({pct:.1f}%), {_rate_text(rate)} {self.unit}/s, "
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
