"""Outside agents: a factory from a module or a .py file, or a Stable-Baselines3 policy, behind the Agent protocol.

A factory is a class or function; called with the spec's keyword arguments (and
`seed=`, the episode's agent seed, when it takes a `seed` parameter) it returns
an object with `reset(obs, info)` and `act(obs) -> int`. It is imported from the
spec alone, so a spawned worker process builds the same agent as the process
that planned the work (docs/python.md).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

from explorenav.agents.base import Agent
from explorenav.agents.spec import OutsideSpec, outside_spec
from explorenav.errors import ExploreNavError
from explorenav.io import file_sha256
from explorenav.sim.actions import NUM_ACTIONS


def _one_line(err: BaseException) -> str:
    return f"{type(err).__name__}: {' '.join(str(err).split())}"


def source_file(found: OutsideSpec) -> Path:
    """The file whose bytes stand for the agent's code: the .py file, the module's file, or the .zip."""
    if found.kind != "module":
        path = Path(found.target)
        if not path.is_file():
            raise ExploreNavError(f"{found.base}: {path} not found")
        return path
    _cwd_importable()
    try:
        module_spec = importlib.util.find_spec(found.target)
    except (ImportError, ValueError) as err:
        raise ExploreNavError(f"{found.base}: cannot import {found.target} ({_one_line(err)})") from None
    if module_spec is None:
        raise ExploreNavError(f"{found.base}: no module named {found.target!r} (run from the folder that holds it, or install it)")
    if not module_spec.origin or not os.path.isfile(module_spec.origin):
        raise ExploreNavError(f"{found.base}: module {found.target} has no source file to fingerprint")
    return Path(module_spec.origin)


def _cwd_importable() -> None:
    """Modules in the working folder import as with `python -m`: a console script's sys.path lacks it.
    Spawned workers start with this process's sys.path, so they find the same modules."""
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.append(os.getcwd())


def outside_identity(spec: str) -> dict:
    """What an outside agent's results are fingerprinted by: its factory, arguments and the SHA-256 of
    its source file (sb3: the .zip's SHA-256 and action mode, as a checkpoint). `owner_key` drops the
    source hash: an edited file is the same agent, whose episodes are stale."""
    found = outside_spec(spec)
    digest = file_sha256(source_file(found))
    if found.kind == "sb3":
        return {"sb3_sha256": digest, "action_mode": found.mode}
    return {"factory": found.base, "args": found.args, "source_sha256": digest}


def owner_key(identity: dict) -> dict:
    """The part of an agent identity that says whose results a folder holds (not which version of its code)."""
    return {k: v for k, v in identity.items() if k != "source_sha256"}


@functools.lru_cache(maxsize=16)
def _module_from_file(path: str, digest: str):
    """Import a .py file once per content; the module is registered in sys.modules under a name of its
    own, so classes defined in it pickle and compare as usual."""
    name = f"explorenav_outside_{hashlib.sha256(path.encode()).hexdigest()[:12]}_{digest[:12]}"
    module_spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module
    try:
        module_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def load_factory(found: OutsideSpec) -> Callable[..., Any]:
    """The factory an outside spec names; one-line errors when it cannot be imported or is not callable."""
    path = source_file(found)
    try:
        if found.kind == "file":
            module = _module_from_file(str(path.resolve()), file_sha256(path))
        else:
            module = importlib.import_module(found.target)
    except Exception as err:  # the user's code: any import-time failure is their file's, named in one line
        raise ExploreNavError(f"{found.base}: importing {found.target} failed: {_one_line(err)}") from None
    factory = getattr(module, found.factory, None)
    if factory is None:
        raise ExploreNavError(f"{found.base}: {found.target} defines no {found.factory!r}")
    if not callable(factory):
        raise ExploreNavError(f"{found.base}: {found.factory} is not a class or function")
    return factory


def takes_seed(factory: Callable[..., Any]) -> bool:
    """Whether the factory accepts `seed=` (a parameter of that name, or **kwargs)."""
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == "seed" or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


class CheckedAgent:
    """An outside agent with its actions checked: an act() that returns no action id is a one-line error
    naming the agent, not a failure deep in the simulator."""

    def __init__(self, agent: Any, label: str):
        self.agent, self.name = agent, label

    def reset(self, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.agent.reset(obs, info)

    def act(self, obs: dict[str, Any]) -> int:
        action = self.agent.act(obs)
        if isinstance(action, np.ndarray) and action.size == 1:
            action = action.reshape(()).item()
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < NUM_ACTIONS:
            raise ExploreNavError(f"agent {self.name}: act() returned {action!r}, not an action id in 0..{NUM_ACTIONS - 1}")
        return int(action)

    def episode_extras(self) -> dict:
        extras = getattr(self.agent, "episode_extras", None)  # optional, as for the built-in agents
        return extras() if extras is not None else {}


def build_outside_agent(spec: str, seed: int) -> Agent:
    """The agent an outside spec names, for one episode whose agent stream is `seed`
    (explorenav.seeding.agent_seed); one-line errors for a factory that fails or an object without
    the protocol."""
    found = outside_spec(spec)
    if found.kind == "sb3":
        from explorenav.agents.sb3 import SB3Agent

        agent = SB3Agent(source_file(found), seed=seed, deterministic=found.mode == "argmax")
    else:
        factory = load_factory(found)
        kwargs = {**found.args, **({"seed": seed} if takes_seed(factory) else {})}
        try:
            agent = factory(**kwargs)
        except Exception as err:  # the user's factory, called with the user's arguments
            raise ExploreNavError(f"{found.base}: {found.factory}(**{kwargs}) failed: {_one_line(err)}") from None
        missing = [m for m in ("reset", "act") if not callable(getattr(agent, m, None))]
        if missing:
            raise ExploreNavError(f"{found.base}: {found.factory}(...) returned a {type(agent).__name__} without {' and '.join(missing)}(); "
                                  "an agent has reset(obs, info) and act(obs) -> int")  # fmt: skip
    return CheckedAgent(agent, found.label)
