"""ExploreNav: learned exploration for indoor navigation (Chen, Gupta & Gupta, ICLR 2019), rebuilt.

Importing it registers ExploreNav-v0 with gymnasium (`gymnasium.make("explorenav:ExploreNav-v0")`
imports it for you). `explorenav.evaluate(...)` runs the benchmark as `explorenav eval` does
(explorenav.api.evaluate; docs/python.md).
"""

import importlib
from typing import Any

import gymnasium as _gym

__version__ = "0.1.0"

if "ExploreNav-v0" not in _gym.registry:
    _gym.register(id="ExploreNav-v0", entry_point="explorenav.env.explore_env:ExploreNavEnv")


def __getattr__(name: str) -> Any:
    # `explorenav.evaluate` is loaded on first use, by name: every submodule's import runs this file
    # first, so the API (which imports most of them) must not be imported from here when it loads.
    if name == "evaluate":
        return importlib.import_module("explorenav.api").evaluate
    raise AttributeError(f"module 'explorenav' has no attribute {name!r}")


__all__ = ["__version__", "evaluate"]
