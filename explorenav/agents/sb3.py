"""A Stable-Baselines3 policy trained on ExploreNav-v0 (`--agent sb3:PATH.zip[#argmax]`) behind the Agent protocol.

Any actor-critic policy saved by `model.save(PATH)`: PPO or A2C (MultiInputPolicy)
and sb3-contrib's RecurrentPPO (MultiInputLstmPolicy), whose LSTM state starts
at zero each episode. The policy is rebuilt from the .zip's saved spaces and
weights, without the algorithm, so nothing else of training is needed. Actions
are sampled from the policy's distribution with the episode's own agent stream
(as checkpoints are evaluated), or its most likely action with `#argmax`.
Needs the `[sb3]` extra (`pip install 'explorenav[sb3]'`).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from explorenav.errors import ExploreNavError
from explorenav.io import file_sha256
from explorenav.sim.actions import NUM_ACTIONS

SB3_EXTRA = "explorenav[sb3]"


def _require_sb3() -> None:
    try:
        import sb3_contrib  # noqa: F401  (its classes must be importable to read a recurrent policy's .zip)
        import stable_baselines3  # noqa: F401
    except ImportError as err:
        raise ExploreNavError(f"sb3 agents need the [sb3] extra ({err.name} is not installed): pip install '{SB3_EXTRA}'") from None


@functools.lru_cache(maxsize=4)
def load_sb3_policy(path: str, digest: str):
    """(policy, recurrent) from an SB3 .zip, once per file content in a process; one-line errors for a file that is
    not an SB3 model, or a policy not trained on ExploreNav-v0's spaces."""
    _require_sb3()
    import torch
    from gymnasium import spaces
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.save_util import load_from_zip_file

    torch.set_num_threads(1)  # one episode at a time, in parallel worker processes: one thread each is fastest
    try:
        data, params, _ = load_from_zip_file(path, device="cpu")
    except Exception as err:  # a corrupt or foreign zip: SB3 raises many kinds
        raise ExploreNavError(f"sb3:{path}: not a Stable-Baselines3 model ({type(err).__name__}: {' '.join(str(err).split())})") from None
    policy_class = data.get("policy_class")
    if not (isinstance(policy_class, type) and issubclass(policy_class, ActorCriticPolicy)):
        raise ExploreNavError(f"sb3:{path}: its policy {policy_class!r} is not an actor-critic policy (PPO, A2C or RecurrentPPO)")
    obs_space, action_space = data["observation_space"], data["action_space"]
    if not (isinstance(action_space, spaces.Discrete) and action_space.n == NUM_ACTIONS and isinstance(obs_space, spaces.Dict)):
        raise ExploreNavError(f"sb3:{path}: not trained on ExploreNav-v0 (spaces {obs_space}, {action_space})")
    policy = policy_class(obs_space, action_space, lambda _: 0.0, use_sde=data.get("use_sde", False), **data.get("policy_kwargs", {}))
    policy.load_state_dict(params["policy"])
    policy.set_training_mode(False)
    return policy, issubclass(policy_class, RecurrentActorCriticPolicy)


class SB3Agent:
    """One episode at a time; `seed`: the episode's agent stream (explorenav.seeding.agent_seed)."""

    def __init__(self, path: str | Path, seed: int = 0, deterministic: bool = False):
        self.policy, self.recurrent = load_sb3_policy(str(path), file_sha256(path))
        self.rng = np.random.default_rng(seed)
        self.deterministic = deterministic
        self.name = f"sb3:{path}"

    def reset(self, obs: dict[str, Any], info: dict[str, Any]) -> None:
        missing = set(self.policy.observation_space.spaces) - set(obs)
        if missing:
            raise ExploreNavError(f"{self.name}: the policy reads observation keys ExploreNav-v0 lacks: {', '.join(sorted(missing))}")
        self.lstm_state = None  # zeros at the first act: a new episode
        self.episode_start = True

    def act(self, obs: dict[str, Any]) -> int:
        import torch

        with torch.no_grad():
            x, _ = self.policy.obs_to_tensor({k: obs[k] for k in self.policy.observation_space.spaces})
            if self.recurrent:
                if self.lstm_state is None:
                    zeros = torch.zeros(self.policy.lstm_hidden_state_shape)
                    self.lstm_state = (zeros, zeros.clone())
                starts = torch.tensor([float(self.episode_start)])
                dist, self.lstm_state = self.policy.get_distribution(x, self.lstm_state, starts)
            else:
                dist = self.policy.get_distribution(x)
            probs = dist.distribution.probs[0].double().numpy()
        self.episode_start = False
        if self.deterministic:
            return int(np.argmax(probs))
        return int(self.rng.choice(NUM_ACTIONS, p=probs / probs.sum()))
