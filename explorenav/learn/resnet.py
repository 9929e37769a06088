"""ResNet-18 (He et al. 2016), written here, with torchvision's parameter names.

The module tree matches torchvision.models.resnet18 exactly (conv1, bn1,
layer1.0.conv1, ..., layer2.0.downsample.0, ..., fc), so a torchvision
ImageNet state dict loads with `load_state_dict`; torchvision itself is never
imported. Input: (N, 3, H, W) float, normalised with ImageNet mean/std.
Output: (N, num_classes). With H = W = 80 the last feature map is 3 x 3.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from explorenav.errors import ExploreNavError
from explorenav.io import load_torch_file

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def imagenet_affine(device: torch.device | str | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """(shift, inv_scale), each (1, 3, 1, 1): ImageNet normalisation of 0-255 pixels is (x - shift) * inv_scale."""
    shift = torch.tensor(IMAGENET_MEAN, device=device).view(1, 3, 1, 1) * 255.0
    return shift, 1.0 / (torch.tensor(IMAGENET_STD, device=device).view(1, 3, 1, 1) * 255.0)


def imagenet_normalize(images: torch.Tensor, affine: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
    """uint8 (N, H, W, 3) -> float (N, 3, H, W), normalised as torchvision's ImageNet models expect;
    `affine`: imagenet_affine()'s tensors, when the caller keeps them (as module buffers)."""
    shift, inv_scale = affine if affine is not None else imagenet_affine(images.device)
    return (images.permute(0, 3, 1, 2).float() - shift) * inv_scale


class BasicBlock(nn.Module):
    """Two 3x3 convs with a residual connection; `downsample` (1x1 conv + BN) when the shape changes."""

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """torchvision-compatible ResNet-18; `fc` maps the 512 pooled features to `num_classes`."""

    def __init__(self, num_classes: int = 1000):
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = nn.Sequential(BasicBlock(64, 64), BasicBlock(64, 64))
        self.layer2 = nn.Sequential(BasicBlock(64, 128, 2), BasicBlock(128, 128))
        self.layer3 = nn.Sequential(BasicBlock(128, 256, 2), BasicBlock(256, 256))
        self.layer4 = nn.Sequential(BasicBlock(256, 512, 2), BasicBlock(512, 512))
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        self.fc = nn.Linear(512, num_classes)
        for m in self.modules():  # torchvision's initialisation
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    @property
    def stem(self) -> nn.Conv2d:
        """The first convolution (explorenav.learn.policy folds input normalisation into it)."""
        return self.conv1

    def features_after_stem(self, y: torch.Tensor) -> torch.Tensor:
        """conv1's output (N, 64, H/2, W/2) -> (N, 512) pooled features."""
        x = self.maxpool(self.relu(self.bn1(y)))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return torch.flatten(self.avgpool(x), 1)

    def forward_after_stem(self, y: torch.Tensor) -> torch.Tensor:
        return self.fc(self.features_after_stem(y))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) -> (N, 512) pooled features."""
        return self.features_after_stem(self.conv1(x))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.features(x))


def resnet18(num_classes: int = 1000) -> ResNet18:
    return ResNet18(num_classes)


def load_imagenet_weights(model: ResNet18, path: str | Path) -> ResNet18:
    """Load a torchvision resnet18 state dict into `model`, keeping `model.fc` (whatever its size).

    The file is a plain state dict as torchvision saves it (e.g. resnet18-f37072fd.pth,
    ``torch.save(torchvision.models.resnet18(weights="IMAGENET1K_V1").state_dict(), path)``),
    or a dict holding one under "state_dict". The file's fc.* entries are ignored.
    Every other parameter and buffer must be present with the right shape.
    """
    path = Path(path)
    if not path.is_file():
        raise ExploreNavError(
            f"ImageNet weights {path}: no such file (save torchvision's resnet18 ImageNet state dict there, "
            "or set the weights to null for random initialisation)"
        )
    state = load_torch_file(path, "ImageNet weights", "torch state dict")
    if isinstance(state, dict) and isinstance(state.get("state_dict"), dict):
        state = state["state_dict"]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ExploreNavError(f"ImageNet weights {path}: expected a state dict of tensors (torchvision resnet18 format)")
    state = {k.removeprefix("module."): v for k, v in state.items() if not k.removeprefix("module.").startswith("fc.")}
    own = {k: v for k, v in model.state_dict().items() if not k.startswith("fc.")}
    missing = sorted(set(own) - set(state))
    if missing:
        raise ExploreNavError(f"ImageNet weights {path}: not a resnet18 state dict, missing {missing[0]} (and {len(missing) - 1} more)")
    unexpected = sorted(set(state) - set(own))
    if unexpected:
        raise ExploreNavError(f"ImageNet weights {path}: not a resnet18 state dict, unexpected key {unexpected[0]}")
    for k, v in own.items():
        if tuple(state[k].shape) != tuple(v.shape):
            raise ExploreNavError(f"ImageNet weights {path}: {k} has shape {tuple(state[k].shape)}, resnet18 needs {tuple(v.shape)}")
    model.load_state_dict(state, strict=False)
    return model
