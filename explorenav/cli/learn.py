"""`explorenav train` and `explorenav card`: training runs and their model cards."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from explorenav.cli.common import check_out, console, fail


def train_cmd(
    recipe: Path = typer.Option(..., help="YAML recipe (see recipes/)"),
    set_: list[str] = typer.Option(
        [], "--set", help="override a recipe key, the value read as YAML and validated: env.noise_eta=0.1, model.variant=rgb, "
        "ppo.lr=3e-5 or bc.epochs=5 (ppo. and bc. name the recipe's stage of that kind), stages.0.epochs=2; repeatable"
    ),
    out: Optional[Path] = typer.Option(None, help="run folder [default: runs/RECIPE_NAME]"),
    resume: bool = typer.Option(False, help="continue the run in --out from its last checkpoint"),
    device: Optional[str] = typer.Option(None, help="cpu or cuda [default: the recipe's]"),
    imagenet_weights: Optional[Path] = typer.Option(
        None, help="torchvision ResNet-18 ImageNet state dict: loaded into the policy's resnet18 encoders and/or the curiosity features"
    ),
    until: Optional[str] = typer.Option(None, help="stop once this stage (bc or ppo) is done"),
) -> None:
    """Behavioural cloning and/or PPO as a recipe says; checkpoints resume after a kill."""
    from explorenav.learn.train import train

    if device not in (None, "cpu", "cuda"):
        fail(f"--device must be cpu or cuda, got {device!r}")
    check_out(out, "folder")
    if until not in (None, "bc", "ppo"):
        fail(f"--until must be bc or ppo, got {until!r}")
    summary = train(recipe, set_, out, resume, device, imagenet_weights=imagenet_weights, until=until)
    console.print_json(data=summary)


def card_cmd(
    run: Path = typer.Argument(..., metavar="RUN", help="training run folder (explorenav train --out)"),
    results: Path = typer.Option(Path("results"), help="results root of `explorenav eval`"),
    ship: bool = typer.Option(
        False, "--ship", help="first make RUN what ships: finished stages' checkpoints weights only (the same agents, so every "
        "result stays current; a run continued with ppo.init_mode continue needs its resumable file), a finished bc stage's bc/last.pt removed",
    ),
) -> None:
    """Write RUN/MODEL_CARD.md: recipe, steps, wall time, BC accuracy, training coverage, eval results."""
    from explorenav.learn.card import ship_run, write_model_card

    if ship:
        for line in ship_run(run) or [f"{run}: nothing to change (finished stages already weights only)"]:
            console.print(line, highlight=False)
    console.print(f"wrote {write_model_card(run, results)}")


def compare_cmd(
    runs: list[Path] = typer.Argument(..., metavar="RUN...", help="training run folders (explorenav train --out)"),
    steps: str = typer.Option("300000:400000", help="env-step window LO:HI of the training statistics, the same for every run; or last:N, each run's own last N env steps (runs of other lengths)"),
    results: list[Path] = typer.Option([Path("results/decisions")], help="evaluation results root whose LABEL folders (RUN-ppo-last) are shown; repeatable, the first that has a run's label is read"),
    json_: bool = typer.Option(False, "--json", help="print only JSON on stdout"),
) -> None:
    """Training runs side by side: the settings that differ, training statistics over one window, evaluations."""
    import json

    from explorenav.analysis.compare import compare_runs, markdown

    lo, sep, hi = steps.partition(":")
    if lo == "last" and hi.isdigit() and int(hi) > 0:
        report = compare_runs(runs, None, None, results, last=int(hi))
    elif not sep or not lo.isdigit() or not hi.isdigit() or int(lo) >= int(hi):
        fail(f"--steps must be LO:HI env steps with LO < HI, or last:N with N > 0, got {steps!r}")
    else:
        report = compare_runs(runs, int(lo), int(hi), results)
    if json_:
        print(json.dumps(report, indent=1))
    else:
        print(markdown(report), end="")


def repeats_cmd(
    run: Path = typer.Argument(..., help="the training run folder to check (explorenav train --out); it may still be training"),
    reference: Path = typer.Argument(..., help="the run it should repeat: same recipe settings and seed"),
    json_: bool = typer.Option(False, "--json", help="print only JSON on stdout"),
) -> None:
    """Whether RUN repeats REFERENCE: each stage's metrics row for row, wall-clock columns aside. Exit status 1 when a row differs."""
    import json

    from explorenav.analysis.repeats import describe, repeats

    report = repeats(run, reference)
    if json_:
        print(json.dumps(report, indent=1))
    else:
        for line in describe(report):
            console.print(line, highlight=False)
    if not report["identical"]:
        raise typer.Exit(1)
