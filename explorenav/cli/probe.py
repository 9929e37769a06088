"""`explorenav probe`: measurements that explain a training outcome before a run is spent on it."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from explorenav.cli.common import console, fail, report_out

probe_app = typer.Typer(no_args_is_help=True, add_completion=False, rich_markup_mode=None, help="Diagnostic measurements.")


@probe_app.command("curiosity")
def curiosity_cmd(
    agent: Path = typer.Option(..., help="policy checkpoint whose rollouts are probed (e.g. the BC stage curiosity starts from)"),
    house_dir: Path = typer.Option(Path("data/houses"), help="houses root"),
    split: str = typer.Option("train", help="house split (train: settings are chosen on the training houses)"),
    episodes: int = typer.Option(16, min=1, help="episodes played, one training house after another"),
    steps: int = typer.Option(500, min=1, help="steps per episode"),
    features: list[str] = typer.Option(["small"], metavar="NAME", help="frozen features: small (random small CNN) or resnet18 (random ResNet-18); repeatable"),
    epochs: list[int] = typer.Option([1], metavar="N", help="forward-model passes over each batch; repeatable (every features x epochs pair is probed on the same rollouts)"),
    batch_size: int = typer.Option(1024, min=1, help="forward-model minibatch, transitions"),
    batch_episodes: int = typer.Option(4, min=1, help="episodes per batch (a PPO iteration's episodes)"),
    holdout: int = typer.Option(4, min=1, help="last episodes the forward model is measured on, never trained on"),
    passes: int = typer.Option(1, min=1, help="passes over the training episodes (more: the model of a longer run)"),
    seed: int = typer.Option(0, min=0, help="seed of the episodes and the forward model"),
    rollouts: Optional[Path] = typer.Option(None, help="cache of the played rollouts (.npz): read when it exists, else written after playing"),
    out: Optional[Path] = typer.Option(None, help="also write the report to this JSON file"),
    json_: bool = typer.Option(False, "--json", help="print only the JSON report on stdout"),
) -> None:
    """Forward-model error (the curiosity reward) by action and by bump on a policy's rollouts: of fresh forward
    models trained on them as PPO would, and of the agent's own reward model where its checkpoint holds one."""
    from explorenav.config import validated
    from explorenav.learn.curiosity_probe import error_by_group, load_rollouts, own_reward_model, play, probe, save_rollouts
    from explorenav.learn.recipe import CuriosityConfig

    for name in features:
        if name not in ("small", "resnet18"):
            fail(f"--features must be small or resnet18, got {name!r}")
    if any(e < 1 for e in epochs):
        fail("--epochs must be at least 1")
    if holdout >= episodes:
        fail(f"--holdout {holdout} leaves none of the {episodes} episodes to train the forward model on")
    cfgs = [validated(CuriosityConfig, {"features": f, "epochs": e, "batch_size": batch_size}, "probe curiosity") for f in features for e in epochs]
    own = own_reward_model(agent)  # also checks the checkpoint before any episode is played
    data = load_rollouts(rollouts, episodes, steps) if rollouts is not None and rollouts.is_file() else None
    if data is None:
        data = play(str(agent), str(house_dir), split, episodes, steps, seed)
        if rollouts is not None:
            save_rollouts(rollouts, data)
    report = {"agent": str(agent), "split": split, "episodes": episodes, "steps": steps, "batch_size": batch_size,
              "batch_episodes": batch_episodes, "holdout": holdout, "passes": passes,
              "probes": [{"epochs": c.epochs, **probe(data, c, batch_episodes, holdout, passes, seed)} for c in cfgs]}  # fmt: skip
    if own is not None:  # the reward the agent was paid at the end of its training, on the same held-out episodes
        report["own_model"] = {"features": own.cfg.features, **error_by_group(own, data, slice(episodes - holdout, episodes))}
    if report_out(report, out, json_):
        return
    for p in report["probes"]:
        _print_errors(f"{p['features']} features ({p['feature_ms_per_frame']} ms a frame), {p['epochs']} epochs", p)
    if own is not None:
        _print_errors(f"the agent's own forward model ({report['own_model']['features']} features)", report["own_model"])


def _print_errors(title: str, p: dict) -> None:
    console.print(f"{title}: mean forward-model error {p['mean_error']:.4g} over {p['transitions']} held-out transitions")
    for group in ("by_action", "by_bump", "by_action_bumped"):
        for name, g in p[group].items():
            err = "—" if g["mean_error"] is None else f"{g['mean_error']:.4g}"
            console.print(f"  {name:>12}: error {err:>9}  n {g['count']:>6}  share of reward {100 * g['share_of_reward']:5.1f}%", highlight=False)


@probe_app.command("paths")
def paths_cmd(
    agent: Path = typer.Option(..., help="PolicyNet checkpoint (bc/best.pt or ppo/last.pt) played through both loops"),
    house_dir: Path = typer.Option(Path("data/houses"), help="houses root"),
    split: str = typer.Option("train", help="house split (train: where PPO's metrics.csv coverage was measured)"),
    episodes: int = typer.Option(16, min=1, help="episodes per path: episode i resets with seed SEED*100000+i (the env draws house and start)"),
    steps: int = typer.Option(500, min=1, help="steps per episode"),
    group: int = typer.Option(8, min=1, help="envs stepped together (the training path's group, the evaluation's batch); divides --episodes"),
    seed: int = typer.Option(0, min=0, help="seed of the episodes and of the training path's action streams"),
    out: Optional[Path] = typer.Option(None, help="also write the report to this JSON file"),
    json_: bool = typer.Option(False, "--json", help="print only the JSON report on stdout"),
) -> None:
    """The same episodes through PPO's training rollout and through the evaluation loop: coverage and collisions of each."""
    from explorenav.cli.common import check_out, progress_console
    from explorenav.houses.schema import house_files
    from explorenav.learn.checkpoint import load_checkpoint
    from explorenav.tasks.paths_probe import probe_paths

    if episodes % group:
        fail(f"--episodes {episodes} is not a multiple of --group {group}")
    check_out(out, "file")
    load_checkpoint(agent, "policy checkpoint")  # a missing or foreign checkpoint: one line, before any episode
    house_files(house_dir / split)  # a split without houses: likewise

    def said(name: str, p: dict) -> None:
        if not json_:
            progress_console.print(f"{name} (G={p['group']}): coverage {p['mean_coverage_m2']:.2f} m², "
                                   f"collisions {p['mean_collisions']:.1f} over {episodes} episodes, {p['wall_s']:.0f} s", highlight=False)  # fmt: skip

    report = probe_paths(agent, house_dir, split, episodes, steps, group, seed, on_path=said)
    if report_out(report, out, json_):
        return
    d = report["difference_evaluation_minus_training"]
    console.print(f"batched equals single: {report['batched_equals_single']}, same houses: {report['same_houses']}", highlight=False)
    for key, unit in (("coverage_m2", " m²"), ("collisions", "")):
        console.print(f"evaluation - training {key}: mean {d[key]['mean']:+.3f}{unit}, higher in {d[key]['higher']}, "
                      f"lower in {d[key]['lower']} episodes (sign test p = {d[key]['sign_test_p']:.3g})", highlight=False)  # fmt: skip
