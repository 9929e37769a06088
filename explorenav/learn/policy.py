"""The paper's exploration policy network (App. C.3, exp4nav).

    RGB (80x80x3) ─ encoder ─ fc 128 ┐
    coarse map    ─ encoder ─ fc 128 ├─ concat (384) ─ fc 128 ─ ELU ─ GRU 128 ─┬─ fc 32 ─ ELU ─ fc 6  (action logits)
    fine map      ─ encoder ─ fc 128 ┘                                          └─ fc 32 ─ ELU ─ fc 1  (value)

Variants drop inputs: ``map_rgb`` (all three), ``rgb`` (RGB only), ``map``
(both maps). Encoders: ``resnet18`` (paper; ImageNet-pretrained when
`imagenet_weights` is given, fine-tuned end to end; its fc is 512 -> 128) or
``small`` (3 strided convs, ~1.1 MMAC per 80x80 image, for CPU training).
Optionally (`use_bump`) the bump bit is appended to the concatenated features.

Input normalisation: every image arrives as uint8 (N, H, W, 3) and is mapped
to (x / 255 - mean) / std with the ImageNet mean and std, maps included, as
exp4nav does. The affine is folded, exactly, into the first convolution (see
ImageEncoder.stem): on a CPU the per-pixel normalisation alone cost ~40% of a
PPO update. The permute NHWC -> NCHW leaves a channels-last tensor, which is
what the CPU convolution kernels want, so no copy is made.

BatchNorm (ResNet-18 only) always uses its stored running statistics (eval
mode, also while training; the affine weights are trained): rollouts (one
frame per env) and PPO updates (whole chunks) then compute the same function,
and the old/new probability ratio of PPO is meaningful.

Shapes: obs values are (T, B, ...) for `forward_sequence` and (B, ...) for
`forward_step`; hidden state (1, B, hidden_size); episode_start bool, True
where a new episode begins at that step (the hidden state is zeroed there
before the step is processed). Logits (…, 6), values (…,).
"""

from __future__ import annotations

import torch
from torch import nn

from explorenav.constants import CROP_SIZE_PX
from explorenav.learn.recipe import ModelConfig
from explorenav.learn.resnet import ResNet18, imagenet_affine, imagenet_normalize, load_imagenet_weights
from explorenav.learn.speed import FoldedStem
from explorenav.sim.actions import NUM_ACTIONS

IMAGE_KEYS: dict[str, tuple[str, ...]] = {
    "map_rgb": ("rgb", "coarse_map", "fine_map"),
    "rgb": ("rgb",),
    "map": ("coarse_map", "fine_map"),
}


def obs_keys(cfg: ModelConfig) -> tuple[str, ...]:
    """Observation keys the network reads, in order."""
    return IMAGE_KEYS[cfg.variant] + (("bump",) if cfg.use_bump else ())


RELU_GAIN = 2.0**0.5


def orthogonal_init(layer: nn.Conv2d | nn.Linear, gain: float) -> None:
    """Orthogonal weights, zero bias (exp4nav / pytorch-a2c-ppo). PyTorch's default init shrinks the
    small CNN's features ~40x over its layers (std 0.03 at the GRU input): BC then stalls at the
    majority action, unable to overfit even 16 demo segments."""
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)


class SmallCNN(nn.Module):
    """Compact CPU encoder: 4x4/4 (patchify, no padding), 3x3/2, 3x3/2 convs (16, 32, 32 channels) + ReLU,
    then fc -> out_size. An 80x80 image gives 20x20, 10x10, 5x5 maps; ~1.1 MMAC per image."""

    def __init__(self, out_size: int, image_size: int = CROP_SIZE_PX, channels: tuple[int, int, int] = (16, 32, 32)):
        super().__init__()
        c1, c2, c3 = channels
        self.convs = nn.Sequential(
            nn.Conv2d(3, c1, 4, 4), nn.ReLU(inplace=True),
            nn.Conv2d(c1, c2, 3, 2, 1), nn.ReLU(inplace=True),
            nn.Conv2d(c2, c3, 3, 2, 1), nn.ReLU(inplace=True),
        )  # fmt: skip
        with torch.no_grad():
            n = self.convs(torch.zeros(1, 3, image_size, image_size)).numel()
        self.fc = nn.Linear(n, out_size)
        for m in (*self.convs, self.fc):
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                orthogonal_init(m, RELU_GAIN)

    @property
    def stem(self) -> nn.Conv2d:
        return self.convs[0]

    def forward_after_stem(self, y: torch.Tensor) -> torch.Tensor:
        return self.fc(torch.flatten(self.convs[1:](y), 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_after_stem(self.stem(x))


class ImageEncoder(nn.Module):
    """uint8 (N, H, W, 3) -> (N, out_size): ImageNet normalisation, then a ResNet-18 or the small CNN."""

    def __init__(self, kind: str, out_size: int, image_size: int, imagenet_weights: str | None = None):
        super().__init__()
        shift, inv_scale = imagenet_affine()
        self.register_buffer("shift", shift, persistent=False)
        self.register_buffer("inv_scale", inv_scale, persistent=False)
        self._folded = FoldedStem()
        if kind == "resnet18":
            self.net: nn.Module = ResNet18(num_classes=out_size)
            if imagenet_weights:
                load_imagenet_weights(self.net, imagenet_weights)
        elif kind == "small":
            self.net = SmallCNN(out_size, image_size)
        else:
            raise ValueError(f"unknown encoder {kind!r}")

    def train(self, mode: bool = True) -> "ImageEncoder":
        super().train(mode)
        for m in self.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.eval()
        return self

    def normalize(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 (N, H, W, 3) -> (N, 3, H, W) float (x - mean) / std: the reference the fast path must equal."""
        return imagenet_normalize(images, (self.shift, self.inv_scale))

    def stem(self, images: torch.Tensor) -> torch.Tensor:
        """The first conv of normalize(images), with the normalisation folded into it (learn.speed.FoldedStem)."""
        return self._folded(self.net.stem, images, self.shift, self.inv_scale)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.net.forward_after_stem(self.stem(images))


class PolicyNet(nn.Module):
    """Encoders -> fc + ELU -> GRU -> policy and value heads. See the module docstring for shapes."""

    def __init__(self, cfg: ModelConfig, rgb_size: int = CROP_SIZE_PX, load_pretrained: bool = True):
        super().__init__()
        self.cfg = cfg
        self.rgb_size = rgb_size
        self.image_keys = IMAGE_KEYS[cfg.variant]
        self.obs_keys = obs_keys(cfg)
        weights = cfg.imagenet_weights if load_pretrained else None
        self.encoders = nn.ModuleDict(
            {
                k: ImageEncoder(cfg.encoder, cfg.feature_size, rgb_size if k == "rgb" else CROP_SIZE_PX, weights)
                for k in self.image_keys
            }
        )
        fused_in = cfg.feature_size * len(self.image_keys) + (1 if cfg.use_bump else 0)
        self.fuse = nn.Sequential(nn.Linear(fused_in, cfg.hidden_size), nn.ELU())
        self.gru = nn.GRU(cfg.hidden_size, cfg.hidden_size)
        self.policy_head = nn.Sequential(nn.Linear(cfg.hidden_size, cfg.head_size), nn.ELU(), nn.Linear(cfg.head_size, NUM_ACTIONS))
        self.value_head = nn.Sequential(nn.Linear(cfg.hidden_size, cfg.head_size), nn.ELU(), nn.Linear(cfg.head_size, 1))
        for name, p in self.gru.named_parameters():
            if "weight" in name:
                nn.init.orthogonal_(p)
            else:
                nn.init.zeros_(p)
        for layer in (self.fuse[0], self.policy_head[0], self.value_head[0]):
            orthogonal_init(layer, RELU_GAIN)
        orthogonal_init(self.value_head[-1], 1.0)
        orthogonal_init(self.policy_head[-1], 0.01)  # near-uniform initial policy (exp4nav)

    @property
    def hidden_size(self) -> int:
        return self.cfg.hidden_size

    def initial_state(self, batch: int, device: torch.device | str | None = None) -> torch.Tensor:
        """Zero hidden state (1, batch, hidden_size)."""
        return torch.zeros(1, batch, self.cfg.hidden_size, device=device)

    def features(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """(N, ...) observations -> (N, hidden_size) fused features (before the GRU)."""
        parts = [self.encoders[k](obs[k]) for k in self.image_keys]
        if self.cfg.use_bump:
            parts.append(obs["bump"].float().reshape(-1, 1))
        return self.fuse(torch.cat(parts, dim=1))

    def forward_sequence(
        self, obs: dict[str, torch.Tensor], hidden: torch.Tensor, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(T, B, ...) obs, (1, B, H) hidden, (T, B) bool starts -> logits (T, B, 6), values (T, B), hidden (1, B, H)."""
        T, B = episode_start.shape
        flat = {k: obs[k].reshape(T * B, *obs[k].shape[2:]) for k in self.obs_keys}
        x = self.features(flat).view(T, B, -1)
        keep = (~episode_start).to(x.dtype)  # (T, B): 0 where the hidden state resets
        # split the sequence where any env starts an episode after t = 0; run the GRU on each piece
        cuts = [0] + [t for t in range(1, T) if bool(episode_start[t].any())] + [T]
        outs = []
        h = hidden
        for t0, t1 in zip(cuts[:-1], cuts[1:]):
            h = h * keep[t0].view(1, B, 1)
            out, h = self.gru(x[t0:t1], h)
            outs.append(out)
        out = torch.cat(outs, dim=0) if len(outs) > 1 else outs[0]
        return self.policy_head(out), self.value_head(out).squeeze(-1), h

    def forward_step(
        self, obs: dict[str, torch.Tensor], hidden: torch.Tensor, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, ...) obs, (1, B, H) hidden, (B,) bool starts -> logits (B, 6), values (B,), hidden (1, B, H)."""
        seq = {k: obs[k].unsqueeze(0) for k in self.obs_keys}
        logits, values, h = self.forward_sequence(seq, hidden, episode_start.view(1, -1))
        return logits[0], values[0], h


def obs_to_tensors(obs: dict, keys: tuple[str, ...], device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    """numpy observation arrays -> torch tensors on `device`, uint8 images stay uint8 (no float copy)."""
    import numpy as np

    return {k: torch.from_numpy(np.ascontiguousarray(obs[k])).to(device, non_blocking=True) for k in keys}
