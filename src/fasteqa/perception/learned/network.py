"""The network behind the ``learned`` backend: a compact fully convolutional encoder-decoder.

Input: one RGB-D view at the recipe's input size (default 160x120), 4 channels: RGB in [0, 1]
and depth / 5 m (depth helps tell a rug from a floor and a wall from a wardrobe at the same
colour; measured in the model card). Outputs, all logits:

- ``category`` (B, 28, H/2, W/2): object category per pixel (background + the catalogue's 27);
- ``room`` (B, 13, H/2, W/2): room type per pixel (none + the 12 room types);
- ``color`` (B, 13, H/2, W/2): the colour of the object a pixel belongs to (none + 12 colours);
- ``state`` (B, 3, H/2, W/2): none / on / off (lamps and TVs);
- ``surface`` (B, 20, H/2, W/2): none / the wall paint / the floor finish of a wall or floor pixel;
- ``dominant_room`` (B, 12): the room type covering most of the view;
- ``presence`` (B, 27): which categories are in view (multi-label).

This module imports torch; it is used for training and export only. Inference runs the exported
ONNX graph through onnxruntime (``inference.py``) so that the agent does not need torch.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from fasteqa.perception.learned.network_outputs import OUTPUTS  # noqa: F401  (re-exported)


def _block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class _Down(nn.Sequential):
    def __init__(self, c_in: int, c_out: int):
        super().__init__(_block(c_in, c_out, 2), _block(c_out, c_out))


class _Up(nn.Module):
    def __init__(self, c_in: int, c_skip: int, c_out: int):
        super().__init__()
        self.fuse = nn.Sequential(_block(c_in + c_skip, c_out), _block(c_out, c_out))

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return self.fuse(torch.cat([x, skip], dim=1))


class PerceptionNet(nn.Module):
    """U-Net-like: four stride-2 stages, three decoder stages back to half resolution, pixel
    heads there and per-view heads on the pooled bottleneck."""

    def __init__(
        self,
        n_categories: int,
        n_rooms: int,
        n_colors: int,
        n_states: int,
        n_surfaces: int,
        width: int = 32,
        in_channels: int = 4,
    ):
        super().__init__()
        w = width
        self.d1 = _Down(in_channels, w)  # 1/2
        self.d2 = _Down(w, int(1.5 * w))  # 1/4
        self.d3 = _Down(int(1.5 * w), 2 * w)  # 1/8
        self.d4 = _Down(2 * w, 3 * w)  # 1/16
        self.u3 = _Up(3 * w, 2 * w, 2 * w)
        self.u2 = _Up(2 * w, int(1.5 * w), int(1.5 * w))
        self.u1 = _Up(int(1.5 * w), w, w)
        self.category = nn.Conv2d(w, n_categories, 1)
        self.room = nn.Conv2d(w, n_rooms, 1)
        self.color = nn.Conv2d(w, n_colors, 1)
        self.state = nn.Conv2d(w, n_states, 1)
        self.surface = nn.Conv2d(w, n_surfaces, 1)
        self.view = nn.Sequential(nn.Linear(3 * w + 2 * w, 2 * w), nn.ReLU(inplace=True))
        self.dominant_room = nn.Linear(2 * w, n_rooms - 1)
        self.presence = nn.Linear(2 * w, n_categories - 1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, ...]:
        e1 = self.d1(x)
        e2 = self.d2(e1)
        e3 = self.d3(e2)
        e4 = self.d4(e3)
        f = self.u1(self.u2(self.u3(e4, e3), e2), e1)
        pooled = torch.cat([e4.mean(dim=(2, 3)), e4.amax(dim=(2, 3))[:, : 2 * e4.shape[1] // 3]], dim=1)
        v = self.view(pooled)
        return (
            self.category(f),
            self.room(f),
            self.color(f),
            self.state(f),
            self.surface(f),
            self.dominant_room(v),
            self.presence(v),
        )
