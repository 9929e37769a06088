"""The `explorenav` command line: one module per command group, each command parsing its
arguments and calling one function of the package."""

from __future__ import annotations

import sys
import typing
from pathlib import PurePath

import typer
from rich.console import Console
from rich.markup import escape

from explorenav.cli.bench import bench_app
from explorenav.cli.demos import demos_app
from explorenav.cli.episodes import evaluate, rollout
from explorenav.cli.figures import figures
from explorenav.cli.houses import houses_app
from explorenav.cli.learn import card_cmd, compare_cmd, repeats_cmd, train_cmd
from explorenav.cli.probe import probe_app
from explorenav.cli.probe_horizon import horizon_cmd as _probe_horizon  # noqa: F401 (registers `probe horizon`)
from explorenav.cli.slam import map_app
from explorenav.cli.study import study_app
from explorenav.errors import ExploreNavError


def _usage_name(arg) -> str:
    """Usage lines show a required argument as RUN, an optional one as [RUN] (typer 0.29 writes {RUN})."""
    name = arg.display_name_raw if arg.required else f"[{arg.display_name_raw}]"
    return name + ("..." if arg.nargs != 1 else "")


typer.core.TyperArgument._usage_display_name = _usage_name
_typer_display_type = typer.core._TyperParameter.display_type


def _display_type(param, ctx) -> str:
    """A repeatable option or a list argument shows its element's type, <str> or <path> (typer 0.29 writes <list[str]>):
    each value is given on its own."""
    desc = param.type_descriptor
    if desc.is_list and not desc.is_choice:
        (element,) = typing.get_args(desc.annotation)
        return f"<{desc.path_type}>" if isinstance(element, type) and issubclass(element, PurePath) else f"<{param._bare_type(element)}>"
    return _typer_display_type(param, ctx)


typer.core._TyperParameter.display_type = _display_type

app = typer.Typer(no_args_is_help=True, add_completion=False, rich_markup_mode=None, help="ExploreNav: learned exploration for indoor navigation.")
app.add_typer(houses_app, name="houses")
app.command("rollout")(rollout)
app.add_typer(demos_app, name="demos")
app.command("eval")(evaluate)
app.add_typer(map_app, name="map")
app.command("train")(train_cmd)
app.command("card")(card_cmd)
app.command("compare")(compare_cmd)
app.command("repeats")(repeats_cmd)
app.command("figures")(figures)
app.add_typer(study_app, name="study")
app.add_typer(bench_app, name="bench")
app.add_typer(probe_app, name="probe")


def main() -> None:
    try:
        app()
    except ExploreNavError as err:
        # escaped and without emoji codes: a message may name `explorenav[sb3]` or `module:X:`
        Console(stderr=True, emoji=False).print(f"[bold red]error:[/] {escape(str(err))}", highlight=False, soft_wrap=True)
        sys.exit(2)
