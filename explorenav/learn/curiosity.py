"""Curiosity reward: forward-model prediction error in a FIXED feature space (paper §4.1 baseline).

Pathak et al. (2017) with the changes of Burda et al. (2018) that the paper
uses: forward model only (no inverse model), learnt in the feature space of a
frozen encoder of the RGB image, so the features cannot collapse:

  phi    frozen: ResNet-18 pooled features (512), ImageNet when `weights` names a torchvision
         resnet18 state dict (the paper), randomly initialised with `features: resnet18` (Burda et
         al. showed fixed random features work); `features: small`: a random frozen small CNN.
  f      MLP [phi(s_t), onehot(a_t)] -> hidden -> hidden -> phi(s_{t+1}) estimate, trained online
         with Adam on each rollout batch AFTER its rewards are computed.
  r_t    scale * 0.5 * mean_d (f(phi(s_t), a_t) - phi(s_{t+1}))_d^2, divided (when `normalize`)
         by a running std of the discounted intrinsic return (Burda et al.).

Shapes: rgb (T+1, N, H, W, 3) uint8, actions (T, N) int64 -> rewards (T, N) float32.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from explorenav.learn.policy import ImageEncoder
from explorenav.learn.recipe import CuriosityConfig
from explorenav.sim.actions import NUM_ACTIONS


class RunningMeanStd:
    """Streaming mean and variance (Chan et al. parallel update), float64."""

    def __init__(self):
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).ravel()
        if x.size == 0:
            return
        b_mean, b_var, b_count = float(x.mean()), float(x.var()), x.size
        delta, total = b_mean - self.mean, self.count + b_count
        self.mean += delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta**2 * self.count * b_count / total
        self.var, self.count = m2 / total, total

    def state_dict(self) -> dict:
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load_state_dict(self, s: dict) -> None:
        self.mean, self.var, self.count = float(s["mean"]), float(s["var"]), float(s["count"])


class FrozenFeatures(nn.Module):
    """uint8 RGB (N, H, W, 3) -> (N, D) features, never trained."""

    def __init__(self, cfg: CuriosityConfig, rgb_size: int):
        super().__init__()
        if cfg.weights or cfg.features == "resnet18":
            self.encoder = ImageEncoder("resnet18", 1, rgb_size, cfg.weights)  # fc unused: pooled 512 features
            self.dim = 512
            self._pooled = True
        else:
            self.encoder = ImageEncoder("small", cfg.feature_size, rgb_size)
            self.dim = cfg.feature_size
            self._pooled = False
        self.requires_grad_(False)
        self.eval()

    def train(self, mode: bool = True) -> "FrozenFeatures":
        return super().train(False)

    @torch.no_grad()
    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        if not self._pooled:
            return self.encoder(rgb)
        return self.encoder.net.features_after_stem(self.encoder.stem(rgb))


class Curiosity:
    """Forward-model curiosity: `rewards(rgb, actions)` then `update(...)` on each rollout batch."""

    def __init__(self, cfg: CuriosityConfig, gamma: float, device: torch.device, rgb_size: int):
        self.cfg = cfg
        self.gamma = gamma
        self.device = device
        self.phi = FrozenFeatures(cfg, rgb_size).to(device)
        d = self.phi.dim
        self.model = nn.Sequential(
            nn.Linear(d + NUM_ACTIONS, cfg.hidden), nn.ELU(), nn.Linear(cfg.hidden, cfg.hidden), nn.ELU(), nn.Linear(cfg.hidden, d)
        ).to(device)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=cfg.lr)
        self.ret_rms = RunningMeanStd()

    @torch.no_grad()
    def features(self, rgb: torch.Tensor, batch: int = 512) -> torch.Tensor:
        """(T+1, N, H, W, 3) uint8 -> (T+1, N, D)."""
        flat = rgb.reshape(-1, *rgb.shape[2:])
        out = torch.cat([self.phi(flat[i : i + batch]) for i in range(0, len(flat), batch)])
        return out.view(*rgb.shape[:2], -1)

    def prediction_error(self, feats: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """feats (T+1, N, D), actions (T, N) -> per-transition 0.5 * mean squared error (T, N)."""
        onehot = F.one_hot(actions, NUM_ACTIONS).to(feats.dtype)
        pred = self.model(torch.cat([feats[:-1], onehot], dim=-1))
        return 0.5 * (pred - feats[1:]).pow(2).mean(-1)

    def rewards(self, rgb: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(scaled, normalised rewards (T, N), the features for `update`)."""
        feats = self.features(rgb)
        with torch.no_grad():
            err = self.prediction_error(feats, actions)
        r = (self.cfg.scale * err).cpu().numpy().astype(np.float64)
        if self.cfg.normalize:
            ret = np.zeros(r.shape[1])
            returns = np.empty_like(r)
            for t in range(r.shape[0]):
                ret = ret * self.gamma + r[t]
                returns[t] = ret
            self.ret_rms.update(returns)
            r = r / np.sqrt(self.ret_rms.var + 1e-8)
        return torch.as_tensor(r, dtype=torch.float32, device=actions.device), feats

    def update(self, feats: torch.Tensor, actions: torch.Tensor, generator: torch.Generator) -> float:
        """Train the forward model on this batch's transitions; returns the mean loss."""
        T, N = actions.shape
        x = feats[:-1].reshape(T * N, -1)
        y = feats[1:].reshape(T * N, -1)
        a = F.one_hot(actions.reshape(-1), NUM_ACTIONS).to(x.dtype)
        losses = []
        for _ in range(self.cfg.epochs):
            order = torch.randperm(T * N, generator=generator).to(x.device)
            for i in range(0, T * N, self.cfg.batch_size):
                idx = order[i : i + self.cfg.batch_size]
                pred = self.model(torch.cat([x[idx], a[idx]], dim=-1))
                loss = 0.5 * (pred - y[idx]).pow(2).mean()
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                self.opt.step()
                losses.append(loss.item())
        return float(np.mean(losses)) if losses else float("nan")

    def state_dict(self) -> dict:
        return {"phi": self.phi.state_dict(), "model": self.model.state_dict(), "opt": self.opt.state_dict(), "ret_rms": self.ret_rms.state_dict()}

    def load_state_dict(self, s: dict) -> None:
        """A run's whole curiosity state, to resume it (optimiser included)."""
        self.load_reward_model(s)
        self.opt.load_state_dict(s["opt"])

    def load_reward_model(self, s: dict) -> None:
        """What pays the reward: frozen features, forward model, return statistics (a shipped run keeps these)."""
        self.phi.load_state_dict(s["phi"])
        self.model.load_state_dict(s["model"])
        self.ret_rms.load_state_dict(s["ret_rms"])
