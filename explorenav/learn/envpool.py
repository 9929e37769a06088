"""Lock-step ExploreNav-v0 environments for training, in worker processes or in this process.

All envs share one episode length and never terminate early, so they are
reset together and stepped together: one `reset(seeds)` then `max_steps`
calls of `step(actions)`. Each worker process hosts a contiguous slice of the
envs (a GROUP) and answers each command for its whole slice at once over a
pipe, so the per-step cost in the trainer is one send and one receive per worker.

The groups can also be driven one at a time (`send(g, ...)`, then `recv(g)`),
so the learner computes the next actions of one group while the other groups'
workers are still stepping: the rollout pipelining of explorenav.learn.ppo.

Only the observation keys the learner needs travel back (uint8 images stay
uint8), with the reward and a few info scalars:
  obs      dict key -> (E, ...) numpy array
  rewards  (E,) float32
  infos    list of E dicts: coverage_m2, true_coverage_m2, collisions (+ extrinsic_* when used)

A pool given a `policy` (model settings) can also PLAY: each group's worker
holds a copy of the network (explorenav.learn.acting.Actor, one torch thread)
and plays its envs' whole episodes in one command. Only then is torch
imported in the workers; otherwise they start fast without it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from typing import Any

import numpy as np

from explorenav.errors import ExploreNavError
from explorenav.procs import end_processes

INFO_KEYS = ("coverage_m2", "true_coverage_m2", "collisions", "extrinsic_collected", "extrinsic_locations")


def make_env(env_kwargs: dict, extrinsic: dict | None):
    """One ExploreNav-v0 env, wrapped with the extrinsic reward when `extrinsic` is given."""
    from explorenav.env.explore_env import ExploreNavEnv

    env = ExploreNavEnv(**env_kwargs)
    if extrinsic is not None:
        from explorenav.learn.rewards import ExtrinsicReward

        env = ExtrinsicReward(env, **extrinsic)
    return env


class EnvSlice:
    """A few envs stepped together; the unit both the in-process pool and each worker run."""

    def __init__(self, env_kwargs: dict, n: int, extrinsic: dict | None, keys: tuple[str, ...]):
        self.envs = [make_env(env_kwargs, extrinsic) for _ in range(n)]
        self.keys = keys

    def _pack(self, results: list[tuple[dict, float, dict]]):
        obs = {k: np.stack([r[0][k] for r in results]) for k in self.keys}
        rewards = np.array([r[1] for r in results], dtype=np.float32)
        infos = [{k: float(r[2][k]) for k in INFO_KEYS if k in r[2]} for r in results]
        return obs, rewards, infos

    def reset(self, seeds: list[int]):
        out = []
        for env, s in zip(self.envs, seeds):
            obs, info = env.reset(seed=int(s))
            out.append((obs, 0.0, info))
        return self._pack(out)

    def step(self, actions: list[int]):
        out = []
        for env, a in zip(self.envs, actions):
            obs, r, _, _, info = env.step(int(a))
            out.append((obs, r, info))
        return self._pack(out)

    def close(self):
        for env in self.envs:
            env.close()




def _actor(policy: dict, worker: bool):
    """A copy of the policy (imports torch); a worker's runs on one thread: one core per worker."""
    import torch

    from explorenav.learn.acting import Actor

    if worker:
        torch.set_num_threads(1)
    return Actor(**policy)


def _worker(conn, env_kwargs: dict, n: int, extrinsic: dict | None, keys: tuple[str, ...], policy: dict | None, parent: int) -> None:
    from explorenav.procs import watch_parent

    watch_parent(parent)
    try:
        import cv2

        cv2.setNumThreads(1)  # one core per worker; no hidden thread pools
        envs = EnvSlice(env_kwargs, n, extrinsic, keys)
        actor = _actor(policy, worker=True) if policy is not None else None
        conn.send(("ok", None))
    except BaseException:  # noqa: BLE001 - report any start-up failure to the trainer
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, KeyboardInterrupt):
            break
        try:
            if cmd == "reset":
                conn.send(("ok", envs.reset(arg)))
            elif cmd == "step":
                conn.send(("ok", envs.step(arg)))
            elif cmd == "play":
                state, seeds, steps, rng_seeds = arg
                actor.load(state)
                conn.send(("ok", actor.play(envs, seeds, steps, rng_seeds, keys)))
            elif cmd == "close":
                envs.close()
                conn.send(("ok", None))
                break
        except BaseException:  # noqa: BLE001
            conn.send(("error", traceback.format_exc()))
    conn.close()


class EnvPool:
    """`n_envs` envs in `workers` processes (0 = all in this process), reset and stepped in lock-step."""

    def __init__(self, env_kwargs: dict, n_envs: int, workers: int | None = None, extrinsic: dict | None = None,
                 keys: tuple[str, ...] = ("rgb", "coarse_map", "fine_map", "bump"), policy: dict | None = None):  # fmt: skip
        """policy: Actor(**policy) settings ({"model": ModelConfig dict, "rgb_size": int}) to `play` with."""
        self.n_envs = n_envs
        self.keys = tuple(keys)
        workers = n_envs if workers is None else min(workers, n_envs)
        self.local: EnvSlice | None = None
        self.conns: list = []
        self.procs: list = []
        self.pending: list = []  # in-process pool: the result of the last send, until recv
        self.local_actor = None
        if workers == 0:
            self.local = EnvSlice(env_kwargs, n_envs, extrinsic, self.keys)
            self.local_actor = _actor(policy, worker=True) if policy is not None else None
            self.groups = [slice(0, n_envs)]
            self.pending = [None]
            return
        ctx = mp.get_context("spawn")
        sizes = [n_envs // workers + (1 if i < n_envs % workers else 0) for i in range(workers)]
        bounds = np.cumsum([0, *sizes])
        self.groups = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        for size in sizes:
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, env_kwargs, size, extrinsic, self.keys, policy, os.getpid()), daemon=True)
            p.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(p)
        for conn in self.conns:
            self._recv(conn)

    def _recv(self, conn) -> Any:
        try:
            status, payload = conn.recv()
        except EOFError:
            self.close()
            raise ExploreNavError("an env worker process died (see its output above)") from None
        if status == "error":
            self.close()
            last = payload.strip().splitlines()[-1]
            raise ExploreNavError(f"env worker failed: {last}")
        return payload

    def send(self, group: int, cmd: str, per_env: list) -> None:
        """Start `cmd` ("reset" with seeds, "step" with actions) on group `group`'s envs (self.groups[group])."""
        arg = [int(x) for x in per_env]
        if self.local is not None:
            self.pending[group] = getattr(self.local, cmd)(arg)
        else:
            self.conns[group].send((cmd, arg))

    def send_play(self, group: int, state: dict, seeds: list[int], steps: int, rng_seeds: list[int]) -> None:
        """Start whole episodes on group `group` with the policy weights `state` (acting.state_arrays);
        `recv(group)` then returns its acting.EpisodeColumns."""
        arg = (state, [int(s) for s in seeds], int(steps), [int(s) for s in rng_seeds])
        if self.local is not None:
            self.local_actor.load(state)
            self.pending[group] = self.local_actor.play(self.local, *arg[1:], self.keys)
        else:
            self.conns[group].send(("play", arg))

    def recv(self, group: int) -> tuple[dict[str, np.ndarray], np.ndarray, list[dict]]:
        """Wait for group `group`'s answer: (obs (G, ...), rewards (G,), infos) for its G envs."""
        if self.local is not None:
            out, self.pending[group] = self.pending[group], None
            return out
        return self._recv(self.conns[group])

    def _broadcast(self, cmd: str, per_env: list):
        for g, cols in enumerate(self.groups):
            self.send(g, cmd, per_env[cols])
        parts = [self.recv(g) for g in range(len(self.groups))]
        if len(parts) == 1:
            return parts[0]
        obs = {k: np.concatenate([p[0][k] for p in parts]) for k in self.keys}
        rewards = np.concatenate([p[1] for p in parts])
        infos = [info for p in parts for info in p[2]]
        return obs, rewards, infos

    def reset(self, seeds: list[int]) -> tuple[dict[str, np.ndarray], np.ndarray, list[dict]]:
        """Reset every env with its seed; returns (obs, zero rewards, infos)."""
        return self._broadcast("reset", list(seeds))

    def step(self, actions) -> tuple[dict[str, np.ndarray], np.ndarray, list[dict]]:
        return self._broadcast("step", list(actions))

    def close(self) -> None:
        if self.local is not None:
            self.local.close()
            self.local = None
        for conn in self.conns:
            try:
                conn.send(("close", None))
                if conn.poll(10):
                    conn.recv()
            except (OSError, EOFError, BrokenPipeError):
                pass
            conn.close()
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        end_processes(self.procs)
        self.conns, self.procs = [], []

    def __enter__(self) -> "EnvPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
