"""What every command shares: the consoles, one-line failures, and the output-path check (explorenav.io.check_out)."""

from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console

from explorenav.errors import ExploreNavError
from explorenav.io import check_out  # noqa: F401  (every command checks its outputs with it)



def _console(stderr: bool) -> Console:
    # Off a terminal rich wraps at 80 columns; logs and pipes get whole lines instead.
    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else 10_000)


console = _console(stderr=False)
progress_console = _console(stderr=True)  # progress and status lines: stdout stays data under --json


def report_out(report: dict, out: Path | None, json_only: bool, indent: int = 2) -> bool:
    """A probe's report: written atomically to `out` when given, printed alone on stdout under --json.
    Returns whether it was printed (the command then prints nothing else)."""
    import json

    from explorenav.io import write_text_atomic

    text = json.dumps(report, indent=indent)
    if out is not None:
        write_text_atomic(out, text + "\n")
    if json_only:
        print(text)
    return json_only


def fail(msg: str) -> None:
    """Stop the command with a one-line error (exit code 2, see explorenav.cli.main)."""
    raise ExploreNavError(msg)


AGENT_ARG_HELP = "a keyword argument to an outside agent's factory, KEY=VALUE with VALUE parsed as YAML (repeatable)"
LABEL_HELP = "an outside agent's results label [default: the factory's name; sb3: sb3-STEM]"


def agent_spec(agent: str, agent_args: list[str], label: str | None) -> str:
    """--agent with its --agent-arg and --label folded in: the one string every task and worker takes."""
    from explorenav.agents.spec import outside_spec_with, parse_agent_args

    return outside_spec_with(agent, parse_agent_args(agent_args), label)
