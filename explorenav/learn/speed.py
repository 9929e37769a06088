"""The model's two speed tricks on a CPU, kept apart from what the model computes.

- `small_batch_kernels`: acting on a few frames at a time, PyTorch's own conv kernels beat
  oneDNN's per-call set-up.
- `FoldedStem`: the first conv of an ImageNet-normalised image, computed without normalising the
  image (the normalisation folded into the conv), with the folded weights cached between calls
  while the weights are unchanged (rollouts).

Both give the same numbers as the plain computation, up to float rounding; tests compare them
(tests/test_learn_model.py).
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from typing import Iterator

import torch
import torch.nn.functional as F
from torch import nn


@contextmanager
def small_batch_kernels() -> Iterator[None]:
    """Acting on a few frames at a time on the CPU: PyTorch's own conv kernels beat
    oneDNN's per-call set-up (batch of 2: 1.6 vs 2.0 ms a forward step)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the flags context warns about TF32 on Intel GPUs
        with torch.backends.mkldnn.flags(enabled=False):
            yield


class FoldedStem:
    """conv(W, (x - m) * s) with zero padding = conv(W * s, x) - conv(W * s, m inside the image, 0 in
    the padding): exact, border included. The second term is one image's worth of work (and,
    without padding, a per-channel constant folded into the bias), and the per-pixel affine
    (as slow as the conv itself on a CPU) disappears. Without gradients (rollouts) the folded
    weights and offset are kept until the conv's weights change (their version counter)."""

    def __init__(self) -> None:
        self._cache: tuple | None = None

    def __call__(self, conv: nn.Conv2d, images: torch.Tensor, shift: torch.Tensor, inv_scale: torch.Tensor) -> torch.Tensor:
        """uint8 (N, H, W, 3) -> conv(normalised images): (N, C, H', W')."""
        x = images.permute(0, 3, 1, 2).float()  # NHWC uint8 -> NCHW float with channels-last strides
        w = conv.weight * inv_scale
        if conv.padding in ((0, 0), 0, "valid"):  # no padding: the offset is one number per channel, a bias
            bias = -(w * shift).sum((1, 2, 3))
            bias = bias if conv.bias is None else conv.bias + bias
            return F.conv2d(x, w, bias, conv.stride)
        key = (conv.weight._version, conv.weight.data_ptr(), tuple(x.shape[-2:]))
        if not torch.is_grad_enabled() and self._cache is not None and self._cache[0] == key:
            w, offset = self._cache[1]  # rollouts: weights unchanged since the last call
        else:
            mean_img = shift.expand(1, 3, *x.shape[-2:])
            # negated on this one image, so the backward of the batch-sized op is a plain pass-through + sum
            offset = -F.conv2d(mean_img, w, None, conv.stride, conv.padding).contiguous(memory_format=torch.channels_last)
            self._cache = (key, (w.detach(), offset.detach())) if not torch.is_grad_enabled() else None
        return F.conv2d(x, w, conv.bias, conv.stride, conv.padding) + offset
