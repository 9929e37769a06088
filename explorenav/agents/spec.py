"""Agent specs as the command line writes them: a baseline name, a checkpoint PATH[#MODE], or an outside agent.

Outside agents (docs/python.md) are `package.module:factory`, `path/to/file.py:factory`
or `sb3:PATH.zip[#MODE]`. Their factory's keyword arguments and a chosen results label
travel inside the spec itself, as a JSON object after it (`outside_spec_with`):
`my_agent.py:BumpTurn{"args": {"turns": 3}, "label": "bump3"}`. So a spec stays one
string that a results file, a spawned worker or a study's command line carries whole.

Pure string and path logic, so every layer can name agents and their results
folders; building an agent from a spec is explorenav.tasks.agents.make_agent.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from explorenav.errors import ExploreNavError

# A checkpoint spec is PATH or PATH#MODE: actions sampled from the policy (the paper's
# evaluation, the default) or its argmax.
ACTION_MODES = ("sample", "argmax")


def is_checkpoint_spec(spec: str) -> bool:
    """A spec naming an ExploreNav policy file rather than a baseline or an outside agent."""
    if outside_spec(spec) is not None:
        return False
    path = spec.partition("#")[0]
    return path.endswith(".pt") or "/" in path


def checkpoint_spec(spec: str) -> tuple[Path, str]:
    """PATH[#MODE] -> (path, mode); a one-line error for an unknown mode."""
    path, _, mode = spec.partition("#")
    mode = mode or "sample"
    if mode not in ACTION_MODES:
        raise ExploreNavError(f"{spec}: unknown action mode {mode!r} (use PATH, PATH#sample or PATH#argmax)")
    return Path(path), mode


def agent_label(spec: str) -> str:
    """A short folder-safe name for results: the baseline name, the run folder of a checkpoint, or an
    outside agent's label (OutsideSpec.label)."""
    outside = outside_spec(spec)
    if outside is not None:
        return outside.label
    if not is_checkpoint_spec(spec):
        return spec
    p, mode = checkpoint_spec(spec)
    run = p.parent.parent.name if p.parent.name in ("bc", "ppo") else p.parent.name
    label = f"{run}-{p.parent.name}-{p.stem}" if p.parent.name in ("bc", "ppo") else p.stem
    return label if mode == "sample" else f"{label}-{mode}"


# -- outside agents ---------------------------------------------------------------------------------
SB3_PREFIX = "sb3:"
_MODULE = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")  # package.module
_FACTORY = re.compile(r"[A-Za-z_]\w*")  # a module-level name
_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")  # one folder name, no path separators, not hidden


@dataclass(frozen=True)
class OutsideSpec:
    """An agent ExploreNav does not ship: a factory in a module or a .py file, or a Stable-Baselines3 policy.

    kind: "module", "file" or "sb3"; target: the module name, the .py path or the .zip path, as written;
    factory: the module-level name to call ("" for sb3); mode: sb3's ACTION_MODES entry ("sample" for the
    others); args: keyword arguments to the factory (plain JSON values); label: the results label.
    """

    kind: str
    target: str
    factory: str
    mode: str = "sample"
    args: dict[str, Any] = field(default_factory=dict)
    chosen_label: str | None = None

    @property
    def base(self) -> str:
        """The spec without its arguments and label: what names the code."""
        if self.kind == "sb3":
            return f"{SB3_PREFIX}{self.target}" + ("" if self.mode == "sample" else f"#{self.mode}")
        return f"{self.target}:{self.factory}"

    @property
    def label(self) -> str:
        """The chosen label, else the factory's name (sb3: `sb3-STEM`, `-argmax` added for argmax actions)."""
        if self.chosen_label is not None:
            return self.chosen_label
        if self.kind != "sb3":
            return self.factory
        label = f"sb3-{Path(self.target).stem}"
        return label if self.mode == "sample" else f"{label}-{self.mode}"


def outside_spec(spec: str) -> OutsideSpec | None:
    """The outside agent `spec` names, or None for a baseline or checkpoint spec; one-line errors for a
    malformed outside spec (bad factory name, action mode, arguments or label)."""
    base, brace, options = spec.partition("{")
    if base.startswith(SB3_PREFIX):
        path, _, mode = base[len(SB3_PREFIX):].partition("#")
        mode = mode or "sample"
        if mode not in ACTION_MODES or not path.endswith(".zip"):
            raise ExploreNavError(f"{base}: expected sb3:PATH.zip, sb3:PATH.zip#sample or sb3:PATH.zip#argmax")
        found = OutsideSpec("sb3", os.path.normpath(path), "", mode)  # ./a.zip and a.zip: one agent, one results folder
    else:
        target, colon, factory = base.rpartition(":")
        if not colon or not (target.endswith(".py") or _MODULE.fullmatch(target)):
            return None
        if not _FACTORY.fullmatch(factory):
            raise ExploreNavError(f"{base}: {factory!r} is not a name to import (expected {target}:FACTORY, a class or function)")
        is_file = target.endswith(".py")
        found = OutsideSpec("file" if is_file else "module", os.path.normpath(target) if is_file else target, factory)
    if not brace:
        return found
    try:
        extra = json.loads(brace + options)
    except json.JSONDecodeError as err:
        raise ExploreNavError(f"{spec}: the agent's options after {base} are not a JSON object ({err.msg})") from None
    unknown = set(extra) - {"args", "label"} if isinstance(extra, dict) else {"(not an object)"}
    if unknown:
        raise ExploreNavError(f"{spec}: unknown agent option {sorted(unknown)[0]!r} (use args and label)")
    return _with(found, extra.get("args", {}), extra.get("label"), spec)


def _with(found: OutsideSpec, args: Any, label: Any, where: str) -> OutsideSpec:
    if not isinstance(args, dict) or not all(isinstance(k, str) and k.isidentifier() for k in args):
        raise ExploreNavError(f"{where}: agent arguments must map keyword names to values, got {args!r}")
    if args and found.kind == "sb3":
        raise ExploreNavError(f"{where}: an sb3 policy takes no --agent-arg (its settings are in its .zip)")
    if "seed" in args:
        raise ExploreNavError(f"{where}: --agent-arg seed: the benchmark seeds each episode's agent itself (docs/python.md)")
    try:
        json.dumps(args, allow_nan=False)
    except (TypeError, ValueError):
        raise ExploreNavError(f"{where}: agent arguments must be plain values (numbers, strings, booleans, lists, mappings), got {args!r}") from None
    if label is not None and (not isinstance(label, str) or not _LABEL.fullmatch(label)):
        raise ExploreNavError(f"{where}: --label {label!r} must be one folder name (letters, digits, _ . + -, not starting with . or -)")
    return OutsideSpec(found.kind, found.target, found.factory, found.mode, dict(args), label)


def outside_spec_with(spec: str, args: dict[str, Any] | None = None, label: str | None = None) -> str:
    """`spec` with the factory's keyword arguments and a results label put inside it (the module
    docstring's form); `spec` itself unchanged when there are none. One-line errors when `spec` is not
    an outside agent, already carries options, or the arguments or label are unusable."""
    if not args and label is None:
        return spec
    found = outside_spec(spec)
    if found is None:
        raise ExploreNavError(f"--agent-arg and --label apply to outside agents (package.module:factory, path/file.py:factory, sb3:PATH.zip), not {spec!r}")
    if spec.partition("{")[1]:
        raise ExploreNavError(f"{spec}: give the agent's arguments and label either inside the spec or with --agent-arg/--label, not both")
    found = _with(found, args or {}, label, spec)
    options = {k: v for k, v in (("args", found.args), ("label", found.chosen_label)) if v}
    return found.base + json.dumps(options, sort_keys=True, separators=(",", ":"))


def parse_agent_args(items: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """`--agent-arg KEY=VALUE` items -> {KEY: VALUE}, each VALUE parsed as YAML (`3` an int, `[1, 2]` a
    list, `left` a string); one-line errors for a malformed item or a repeated key."""
    import yaml

    args: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ExploreNavError(f"--agent-arg {item!r}: expected KEY=VALUE with KEY a keyword name")
        if key in args:
            raise ExploreNavError(f"--agent-arg {key}: given twice")
        try:
            args[key] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ExploreNavError(f"--agent-arg {key}: {text!r} is not a YAML value ({getattr(err, 'problem', err)})") from None
    return args
