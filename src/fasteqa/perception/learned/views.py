"""A set of labelled views for training and evaluating the learned network (arrays only).

The runner renders them from procedural houses (``fasteqa.runner.perception_views``); this module
only holds, saves and loads them, so that perception never touches the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from fasteqa.errors import ConfigError


@dataclass(eq=False)
class LabelledViews:
    """N views at the network's input size (h, w).

    rgb (N, h, w, 3) uint8 (box-averaged from the camera frame); depth (N, h, w) float16 metres;
    category, room, color, state, surface (N, h, w) uint8 labels (0 = none, see ``labels``); instance
    (N, h, w) int32 object id (0 = none) to group the pixels of one object; house (N,) int64
    seed of the house each view comes from."""

    rgb: np.ndarray
    depth: np.ndarray
    category: np.ndarray
    room: np.ndarray
    color: np.ndarray
    state: np.ndarray
    surface: np.ndarray
    instance: np.ndarray
    house: np.ndarray

    def __len__(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def size(self) -> tuple[int, int]:
        """(w, h)."""
        return int(self.rgb.shape[2]), int(self.rgb.shape[1])

    @staticmethod
    def concatenate(parts: list[LabelledViews]) -> LabelledViews:
        if not parts:
            raise ConfigError("no views to concatenate")
        return LabelledViews(
            **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(LabelledViews)}
        )

    def inputs(self, index: np.ndarray | slice = slice(None)) -> np.ndarray:
        """(n, 4, h, w) float32 network inputs of the views ``index`` (default all), with the
        scaling of ``labels.network_input``; only the RGB and depth of those views are read."""
        from fasteqa.perception.learned.labels import DEPTH_SCALE_M

        rgb, depth = self.rgb[index], self.depth[index]
        x = np.empty((len(rgb), 4, *rgb.shape[1:3]), dtype=np.float32)
        x[:, :3] = rgb.transpose(0, 3, 1, 2) / np.float32(255.0)
        x[:, 3] = depth.astype(np.float32) / np.float32(DEPTH_SCALE_M)
        return x

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, **{f.name: getattr(self, f.name) for f in fields(self)})
        tmp.replace(path)

    @staticmethod
    def load(path: str | Path) -> LabelledViews:
        try:
            with np.load(path) as z:
                return LabelledViews(**{f.name: z[f.name] for f in fields(LabelledViews)})
        except (OSError, KeyError, ValueError) as e:
            raise ConfigError(f"{path}: not a labelled view set ({e})") from e
