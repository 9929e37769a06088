"""ExploreNav: learned exploration for indoor navigation (Chen, Gupta & Gupta, ICLR 2019), rebuilt."""

__version__ = "0.1.0"

import gymnasium as _gym

if "ExploreNav-v0" not in _gym.registry:
    _gym.register(id="ExploreNav-v0", entry_point="explorenav.env.explore_env:ExploreNavEnv")
