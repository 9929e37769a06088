"""Recurrent PPO for the exploration policy (paper §3.4 / App. C.3, exp4nav's settings).

Every hyperparameter is a field of `explorenav.learn.recipe.PPOStage`, defaulted to
the paper / exp4nav value and explained there. One ITERATION reads top to bottom:

  1. rollout   every env plays `rollouts_per_env` full episodes of T = env.max_steps steps
               (exp4nav: 8 envs x 2 = 16 episodes x 500 steps = 8000 steps), all N episodes
               at once (each env worker hosts rollouts_per_env simulators), actions sampled from
               the policy's softmax, one random stream per episode, in the one rollout loop
               (explorenav.learn.acting.play_rollout).
               `acting`: on a CPU each worker plays its episodes with a copy of the policy;
               on a GPU the learner acts, batched over each worker's episodes and pipelined
               across workers. The buffer is time-major, its shapes those of the env's
               observation space (explorenav.env.explore_env.observation_space):
               obs (T+1, N, ...) uint8, actions/logp/rewards (T, N), values (T+1, N);
               N = n_envs * rollouts_per_env episodes, one per column.
  2. reward    coverage: the env reward as is; extrinsic: computed in the env workers
               (explorenav.learn.rewards); curiosity: forward-model error over the whole
               batch, then the forward model is trained on it (explorenav.learn.curiosity).
  3. GAE       gamma 0.999, lambda 0.95; the 500-step time limit is bootstrapped with V(s_T)
               (`bootstrap_truncated`), since the episode is cut, not over.
  4. update    `epochs` passes; each pass walks the episodes in seq_len-step chunks
               (T/seq_len = 25 chunks of (20, N)), one Adam step per chunk, the GRU state
               carried across chunks (detached) and zeroed at episode starts; advantages
               normalised within the chunk; clipped surrogate + value_coef * Huber value loss
               - entropy_coef * entropy; no gradient clipping unless max_grad_norm is set.
  5. log, checkpoint (atomically, at iteration boundaries only).

Determinism and resume: the random streams of iteration i (env reset seeds, action
sampling, curiosity minibatch order) are derived from (seed, i) alone, so a run resumed
from the checkpoint written after iteration k replays iterations k+1.. exactly as an
uninterrupted run would (on the CPU, with the same thread and worker counts): no step is lost or
repeated. A non-finite loss stops the run with a one-line error and keeps the last
good checkpoint (one is written before the first iteration).
"""

from __future__ import annotations

import math
import time
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from explorenav.errors import ExploreNavError
from explorenav.io import remove_stale_temps
from explorenav.env.explore_env import observation_space
from explorenav.learn.acting import EpisodeColumns, PoolGroup, action_seeds, play_rollout, state_arrays
from explorenav.learn.checkpoint import load_checkpoint, save_checkpoint
from explorenav.learn.envpool import EnvPool
from explorenav.learn.metrics import STEP_KEYS, MetricsLog
from explorenav.progress import LiveProgress
from explorenav.learn.policy import PolicyNet
from explorenav.learn.speed import small_batch_kernels
from explorenav.learn.recipe import PPOStage, Recipe
from explorenav.learn.stage import StageRun, StageTrainer, make_adam, stream_seed

# Stream tags for np.random.SeedSequence([seed, TAG, iteration, ...]); STREAM_ACTIONS = 2 (acting).
STREAM_ENV, STREAM_CURIOSITY = 1, 3


def episode_seeds(seed: int, iteration: int, rollout: int, n_envs: int) -> list[int]:
    """Reset seeds of the envs' episodes in rollout `rollout` of iteration `iteration` (< 2**32)."""
    return [stream_seed(seed, STREAM_ENV, iteration, rollout, e) % (2**32) for e in range(n_envs)]


# -- rollout buffer ---------------------------------------------------------------------------------
@dataclass
class RolloutBuffer:
    """One iteration's experience, time-major; column j = episode j (rollout j // E, env j % E).

    obs[k]      (T+1, N, ...) as the env gives it (uint8 images, float32 bump); row T = final obs
    actions     (T, N) int64      logp (T, N) float32: log pi_old(a_t | history)
    values      (T+1, N) float32: V_old(s_t); row T = V(s_T), the bootstrap value
    rewards     (T, N) float32    starts (T, N) bool: True at t = 0 (episode start)
    advantages, returns (T, N) float32, filled by compute_gae
    """

    obs: dict[str, torch.Tensor]
    actions: torch.Tensor
    logp: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor
    starts: torch.Tensor
    advantages: torch.Tensor | None = None
    returns: torch.Tensor | None = None
    episode_stats: list[dict] = field(default_factory=list)

    @classmethod
    def allocate(cls, T: int, N: int, obs_space, keys: tuple[str, ...], device) -> "RolloutBuffer":
        """Zeroed storage for the observation keys `keys` of `obs_space` (a gymnasium Dict space)."""
        starts = torch.zeros(T, N, dtype=torch.bool, device=device)
        starts[0] = True
        boxes = {k: obs_space[k] for k in keys}
        return cls(
            obs={k: torch.zeros(T + 1, N, *b.shape, dtype=_torch_dtype(b.dtype), device=device) for k, b in boxes.items()},
            actions=torch.zeros(T, N, dtype=torch.int64, device=device),
            logp=torch.zeros(T, N, device=device),
            values=torch.zeros(T + 1, N, device=device),
            rewards=torch.zeros(T, N, device=device),
            starts=starts,
        )


def _torch_dtype(dtype: np.dtype) -> torch.dtype:
    return torch.from_numpy(np.zeros(0, dtype)).dtype


def compute_gae(rewards: torch.Tensor, values: torch.Tensor, gamma: float, lam: float, bootstrap: bool):
    """Generalised advantage estimation over whole episodes, one per column.

    rewards (T, N), values (T+1, N) (row T: V(s_T)) -> advantages (T, N), returns = advantages + V (T, N).
    With bootstrap=False the episode end is treated as terminal (V(s_T) = 0).
    """
    T = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    next_adv = torch.zeros_like(rewards[0])
    next_value = values[T] if bootstrap else torch.zeros_like(values[T])
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * next_value - values[t]
        next_adv = delta + gamma * lam * next_adv
        adv[t] = next_adv
        next_value = values[t]
    return adv, adv + values[:T]


def ppo_loss(logits, values, actions, old_logp, advantages, returns, cfg: PPOStage):
    """Clipped-surrogate PPO loss of one chunk; all inputs (Tc, N[, 6]). Returns (loss, stats dict of floats)."""
    if cfg.normalize_advantages and advantages.numel() > 1:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    logp_all = torch.log_softmax(logits, dim=-1)
    logp = logp_all.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    ratio = torch.exp(logp - old_logp)
    pg_loss = -torch.min(ratio * advantages, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * advantages).mean()
    if cfg.value_loss == "huber":
        v_loss = F.smooth_l1_loss(values, returns)
    else:
        v_loss = F.mse_loss(values, returns)
    entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
    loss = pg_loss + cfg.value_coef * v_loss - cfg.entropy_coef * entropy
    with torch.no_grad():
        log_ratio = logp - old_logp
        stats = {
            "pg_loss": pg_loss.item(),
            "value_loss": v_loss.item(),
            "entropy": entropy.item(),
            "approx_kl": ((ratio - 1) - log_ratio).mean().item(),
            "clip_frac": ((ratio - 1).abs() > cfg.clip).float().mean().item(),
        }
    return loss, stats


# -- the trainer ------------------------------------------------------------------------------------
class PPOTrainer(StageTrainer):
    """Runs one PPO stage of a recipe in `out_dir` (ppo/last.pt, ppo/metrics.{csv,jsonl})."""

    stage = "ppo"
    cfg: PPOStage

    def __init__(self, recipe: Recipe, out_dir: str | Path, run: StageRun = StageRun(), init_checkpoint: str | Path | None = None):
        """init_checkpoint: the weights to start from (ppo.init), unless the run resumes."""
        super().__init__(recipe, out_dir, run)
        self.ckpt_path = self.dir / "last.pt"
        remove_stale_temps(self.ckpt_path)  # a write killed half-way
        env = recipe.env
        self.T = env.max_steps
        self.E = self.cfg.n_envs
        self.N = self.E * self.cfg.rollouts_per_env
        self.iter_steps = self.T * self.N
        self.n_iterations = max(1, math.ceil(self.cfg.total_steps / self.iter_steps))
        self.total_steps = self.n_iterations * self.iter_steps
        resumed = run.resume and self.ckpt_path.is_file()
        self._build(init_checkpoint, resumed)
        self.metrics = MetricsLog(self.dir, STEP_KEYS["ppo"], resume_upto=self.iteration if resumed else None)
        if not resumed:
            self.metrics.flush()
        keys = set(self.net.obs_keys) | {"bump"}
        if self.curiosity is not None:
            keys.add("rgb")
        self.keys = tuple(sorted(keys))
        self.buf = RolloutBuffer.allocate(self.T, self.N, observation_space(env.image_size), self.keys, self.device)
        self.timers = dict.fromkeys(("env_s", "policy_s", "rollout_s", "reward_s", "update_s", "checkpoint_s"), 0.0)
        self.acting = self.cfg.acting if self.cfg.acting != "auto" else ("workers" if self.device.type == "cpu" else "learner")
        self.pool: EnvPool | None = None
        self.progress: LiveProgress | None = None
        if not resumed:
            self.save()  # the "last good checkpoint" exists from the start

    def _build(self, init_checkpoint: str | Path | None, resumed: bool) -> None:
        """The network, optimiser and curiosity model, from the run's checkpoint, ppo.init or scratch; the counters."""
        recipe, env = self.recipe, self.recipe.env
        torch.manual_seed(recipe.seed)
        fresh = not resumed and init_checkpoint is None  # otherwise the weights come from a checkpoint
        self.net = PolicyNet(recipe.model, rgb_size=env.image_size, load_pretrained=fresh).to(self.device).eval()
        self.opt = make_adam(self.net.parameters(), self.cfg.lr, self.cfg.adam_eps)
        self.curiosity = None
        if self.cfg.reward.kind == "curiosity":
            from explorenav.learn.curiosity import Curiosity

            self.curiosity = Curiosity(self.cfg.reward.curiosity, self.cfg.gamma, self.device, env.image_size)
        self.iteration = 0  # iterations completed
        self.steps = 0  # env steps completed
        self.updates = 0  # optimiser steps completed
        if resumed:
            self._load(self.ckpt_path)
        elif init_checkpoint is not None and self.cfg.init_mode == "continue":
            self._load(Path(init_checkpoint))  # train.preflight checked that it leaves steps to run
        elif init_checkpoint is not None:
            data = load_checkpoint(init_checkpoint, "init checkpoint")
            try:
                self.net.load_state_dict(data["model"])
            except RuntimeError as err:
                raise ExploreNavError(f"init checkpoint {init_checkpoint}: does not fit this recipe's model ({str(err).splitlines()[0][:120]})") from None

    # -- checkpoints ---------------------------------------------------------------------------------
    def _counters(self) -> dict:
        return {"iteration": self.iteration, "steps": self.steps, "updates": self.updates, "elapsed_s": self.elapsed_s,
                "n_iterations": self.n_iterations, "total_steps": self.total_steps}  # fmt: skip

    def save(self) -> None:
        t0 = time.perf_counter()
        extra = {
            "curiosity": self.curiosity.state_dict() if self.curiosity is not None else None,
            "env_seed_rule": "reset seed of env e, rollout r, iteration i = SeedSequence([seed, 1, i, r, e]) mod 2**32",
            "action_rule": "episode column j of iteration i samples from default_rng(stream_seed(seed, 2, i, j))",
            "next_env_seeds": [episode_seeds(self.recipe.seed, self.iteration, r, self.E) for r in range(self.cfg.rollouts_per_env)],
        }
        save_checkpoint(self.ckpt_path, self.payload(self._counters(), extra))
        self.timers["checkpoint_s"] += time.perf_counter() - t0
        if self.on_checkpoint is not None:
            self.on_checkpoint(self._counters())

    def _load(self, path: Path) -> None:
        data = self.restore(path)
        c = data["counters"]
        self.iteration, self.steps, self.updates, self.elapsed_s = c["iteration"], c["steps"], c["updates"], c["elapsed_s"]
        if self.curiosity is not None and data["extra"].get("curiosity"):
            self.curiosity.load_state_dict(data["extra"]["curiosity"])

    # -- 1. rollout ----------------------------------------------------------------------------------
    @torch.no_grad()
    def collect(self, iteration: int) -> None:
        """Fill self.buf with this iteration's episodes (see RolloutBuffer), played by
        acting.play_rollout: in the env workers (acting "workers") or here, pipelined over the
        workers' groups ("learner"). env_s: waiting on the envs; policy_s: the rest."""
        pool, t_start = self.pool, time.perf_counter()
        seeds = self._iteration_seeds(iteration)
        rng_seeds = action_seeds(self.recipe.seed, iteration, range(self.N))
        if self.acting == "workers":
            parts, env_s = self._play_in_workers(seeds, rng_seeds)
        else:
            groups = [PoolGroup(pool, g) for g in range(len(pool.groups))]
            on_step = lambda t: self.progress.update(self.steps + (t + 1) * self.N) if self.progress is not None and t % 50 == 49 else None  # noqa: E731
            with small_batch_kernels() if self.device.type == "cpu" else nullcontext():
                part, env_s = play_rollout(self.net, groups, [seeds[c] for c in pool.groups], self.T, rng_seeds, self.keys, self.device, on_step)
            parts = [(slice(0, self.N), part)]
        self.buf.episode_stats = []
        for cols, part in parts:
            self._store(cols, part)
        total = time.perf_counter() - t_start
        self.timers["env_s"] += env_s
        self.timers["policy_s"] += total - env_s
        self.timers["rollout_s"] += total
        if self.acting == "workers" and self.progress is not None:
            self.progress.update(self.steps + self.iter_steps)

    def _iteration_seeds(self, iteration: int) -> list[int]:
        return [s for r in range(self.cfg.rollouts_per_env) for s in episode_seeds(self.recipe.seed, iteration, r, self.E)]

    def _play_in_workers(self, seeds: list[int], rng_seeds: list[int]) -> tuple[list[tuple[slice, EpisodeColumns]], float]:
        """Each group's worker plays its whole episodes with a copy of the policy; the trainer only
        sends the weights and collects the columns. Returns them and the seconds spent waiting."""
        pool, state = self.pool, state_arrays(self.net)
        t0 = time.perf_counter()
        for g, cols in enumerate(pool.groups):
            pool.send_play(g, state, seeds[cols], self.T, rng_seeds[cols])
        env_s = time.perf_counter() - t0  # an in-process pool plays here
        parts = []
        for g, cols in enumerate(pool.groups):
            t0 = time.perf_counter()
            parts.append((cols, pool.recv(g)))
            env_s += time.perf_counter() - t0
        return parts, env_s

    def _store(self, cols: slice, part: EpisodeColumns) -> None:
        """Copy episode columns into the buffer's columns `cols`."""
        buf = self.buf
        for k in self.keys:
            buf.obs[k][:, cols] = torch.from_numpy(part.obs[k])
        buf.actions[:, cols] = torch.from_numpy(part.actions)
        buf.logp[:, cols] = torch.from_numpy(part.logp)
        buf.values[:, cols] = torch.from_numpy(part.values)
        buf.rewards[:, cols] = torch.from_numpy(part.rewards)
        buf.episode_stats += part.stats

    # -- 2. reward -----------------------------------------------------------------------------------
    def shape_rewards(self, iteration: int) -> dict:
        """Replace the env reward when the recipe asks for curiosity. Returns stats for the log."""
        if self.curiosity is None:
            return {}
        t0 = time.perf_counter()
        buf = self.buf
        r, feats = self.curiosity.rewards(buf.obs["rgb"], buf.actions)
        if self.cfg.reward.bump_penalty:
            r = r - self.recipe.env.reward_beta * buf.obs["bump"][1:, :, 0]
        buf.rewards.copy_(r)
        gen = torch.Generator().manual_seed(stream_seed(self.recipe.seed, STREAM_CURIOSITY, iteration))
        fm_loss = self.curiosity.update(feats, buf.actions, gen)
        self.timers["reward_s"] += time.perf_counter() - t0
        return {"curiosity_reward_mean": float(r.mean()), "forward_model_loss": fm_loss}

    # -- 4. update -----------------------------------------------------------------------------------
    def update(self, iteration: int) -> dict:
        """GAE, then `epochs` passes of one Adam step per seq_len chunk (module docstring, step 4)."""
        cfg = self.cfg
        t_start = time.perf_counter()
        if cfg.update_threads is not None:
            torch.set_num_threads(cfg.update_threads)
        try:
            return self._update(iteration)
        finally:
            if cfg.update_threads is not None:
                torch.set_num_threads(self.threads)
            self.timers["update_s"] += time.perf_counter() - t_start

    def _update(self, iteration: int) -> dict:
        cfg, buf = self.cfg, self.buf
        buf.advantages, buf.returns = compute_gae(buf.rewards, buf.values, cfg.gamma, cfg.gae_lambda, cfg.bootstrap_truncated)
        self.net.train()
        sums: dict[str, float] = {}
        n = 0
        for epoch in range(cfg.epochs):
            hidden = self.net.initial_state(self.N, self.device)
            for c, t0 in enumerate(range(0, self.T, cfg.seq_len)):
                t1 = min(t0 + cfg.seq_len, self.T)
                obs = {k: buf.obs[k][t0:t1] for k in self.net.obs_keys}
                logits, values, hidden = self.net.forward_sequence(obs, hidden, buf.starts[t0:t1])
                loss, stats = ppo_loss(logits, values, buf.actions[t0:t1], buf.logp[t0:t1], buf.advantages[t0:t1], buf.returns[t0:t1], cfg)
                self.optimise(loss, f"at iteration {iteration + 1}, epoch {epoch + 1}, chunk {c + 1}", f"{self.ckpt_path} (after iteration {self.iteration})")
                hidden = hidden.detach()
                for k, v in stats.items():
                    sums[k] = sums.get(k, 0.0) + v
                n += 1
        self.net.eval()
        with torch.no_grad():
            v, ret = buf.values[: self.T], buf.returns
            var = ret.var()
            explained = float(1 - (ret - v).var() / var) if var > 0 else float("nan")
        return {**{k: s / max(n, 1) for k, s in sums.items()}, "explained_variance": explained}

    def open_pool(self) -> None:
        """Start the env workers (spawned processes; a second or two) unless they are running."""
        if self.pool is not None:
            return
        extrinsic = None
        if self.cfg.reward.kind == "extrinsic":
            x = self.cfg.reward.extrinsic
            extrinsic = {"density_per_m2": x.density_per_m2, "radius_m": x.radius_m, "value": x.value, "bump_penalty": self.cfg.reward.bump_penalty}
        workers = self.E if self.cfg.workers is None else self.cfg.workers
        policy = {"model": self.recipe.model.model_dump(mode="json"), "rgb_size": self.recipe.env.image_size} if self.acting == "workers" else None
        self.pool = EnvPool(self.recipe.env.model_dump(), self.N, workers, extrinsic, self.keys, policy)

    # -- the loop ------------------------------------------------------------------------------------
    def run(self, max_iterations: int | None = None) -> dict:
        """Train until n_iterations (or `max_iterations` more); returns the last metrics row."""
        self.progress = LiveProgress("ppo", self.total_steps, self.steps, self.progress_enabled) if self.progress_enabled else None
        row: dict = {}
        stop = self.n_iterations if max_iterations is None else min(self.n_iterations, self.iteration + max_iterations)
        try:
            if self.iteration < stop:
                self.open_pool()
            while self.iteration < stop:
                i = self.iteration
                t0 = time.perf_counter()
                self.phase("rollout", self.collect, i)
                shaped = self.phase("reward", self.shape_rewards, i)
                losses = self.phase("update", self.update, i)
                dt = time.perf_counter() - t0
                self.iteration += 1
                self.steps += self.iter_steps
                self.elapsed_s += dt
                row = self._row(dt, shaped, losses)
                self.metrics.append(row)
                if self.iteration % self.cfg.checkpoint_every == 0 or self.iteration == self.n_iterations:
                    self.save()
                if self.progress is not None:
                    self.progress.update(self.steps, self._summary(row))
                for cb in self.callbacks:
                    cb.on_iteration_end(self)
                if "after_iteration" in self.hooks:
                    self.hooks["after_iteration"](self)
        finally:
            self.close()
        return row

    def _row(self, dt: float, shaped: dict, losses: dict) -> dict:
        eps = self.buf.episode_stats
        mean = lambda k: float(np.mean([e[k] for e in eps])) if eps and k in eps[0] else float("nan")  # noqa: E731
        row = {
            "iteration": self.iteration,
            "steps": self.steps,
            "updates": self.updates,
            "episodes": self.iteration * self.N,
            "time_s": round(self.elapsed_s, 3),
            "steps_per_s": round(self.iter_steps / dt, 2),
            "reward_mean": round(float(self.buf.rewards.sum(0).mean()), 5),
            "env_return_mean": round(mean("env_return"), 5),
            "true_coverage_m2": round(mean("true_coverage_m2"), 3),
            "coverage_m2": round(mean("coverage_m2"), 3),
            "collisions": round(mean("collisions"), 2),
        }
        if self.cfg.reward.kind == "extrinsic":
            row["extrinsic_collected"] = round(mean("extrinsic_collected"), 2)
            row["extrinsic_locations"] = round(mean("extrinsic_locations"), 2)
        row.update({k: round(v, 6) for k, v in shaped.items()})
        row.update({k: round(v, 6) for k, v in losses.items()})
        return row

    @staticmethod
    def _summary(row: dict) -> str:
        return (
            f"R {row['reward_mean']:.3f}  cov {row['true_coverage_m2']:.1f} m²  "
            f"pg {row['pg_loss']:.3f} v {row['value_loss']:.4f} H {row['entropy']:.2f}"
        )

    def close(self) -> None:
        if self.progress is not None:
            self.progress.close()
            self.progress = None
        if self.pool is not None:
            self.pool.close()
            self.pool = None
        self.metrics.close()
