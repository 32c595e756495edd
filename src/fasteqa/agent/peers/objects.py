"""3D-Mem's object map: detections back-projected with depth and merged into map objects.

Each detection's mask is back-projected through the view's depth into world points; its centre is
their median. A detection with an instance id (the oracle's object id, the learned backend's fused
instance) joins the map object of that instance; one without joins the nearest object of its class
within ``merge_distance_m``, or starts a new one. An object's class is the majority vote of its
detections, its centre the mean of theirs. Detections farther than ``max_distance_m`` from the
camera on the floor plane are ignored, as 3D-Mem drops far objects.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fasteqa.perception.base import Detection
from fasteqa.types import Observation


@dataclass(eq=False)
class MapObject:
    """One object of the map: its class votes, summed centre and number of detections."""

    id: int
    votes: Counter = field(default_factory=Counter)
    centre_sum: np.ndarray = field(default_factory=lambda: np.zeros(3))
    detections: int = 0

    @property
    def label(self) -> str:
        return self.votes.most_common(1)[0][0]

    @property
    def centre(self) -> np.ndarray:
        """(3,) world metres."""
        return self.centre_sum / max(self.detections, 1)

    @property
    def xy(self) -> tuple[float, float]:
        c = self.centre
        return float(c[0]), float(c[1])

    def add(self, label: str, centre: np.ndarray) -> None:
        self.votes[label] += 1
        self.centre_sum = self.centre_sum + centre
        self.detections += 1


def mask_centre(obs: Observation, mask: np.ndarray, min_pixels: int) -> np.ndarray | None:
    """(3,) world median of the mask's pixels with valid depth, None with fewer than
    ``min_pixels`` of them."""
    depth = np.asarray(obs.depth, dtype=np.float64)
    vs, us = np.nonzero(np.asarray(mask, dtype=bool) & np.isfinite(depth) & (depth > 0))
    if len(us) < min_pixels:
        return None
    z = depth[vs, us]
    K = np.asarray(obs.K, dtype=np.float64)
    cam = np.stack([(us + 0.5 - K[0, 2]) / K[0, 0] * z, (vs + 0.5 - K[1, 2]) / K[1, 1] * z, z], axis=1)
    T = np.asarray(obs.T_world_camera, dtype=np.float64)
    world = cam @ T[:3, :3].T + T[:3, 3]
    return np.median(world, axis=0)


class ObjectMap:
    """The objects detected so far (module docstring)."""

    def __init__(self, max_distance_m: float = 3.5, merge_distance_m: float = 0.5, min_pixels: int = 50):
        self.max_distance_m, self.merge_distance_m = max_distance_m, merge_distance_m
        self.min_pixels = min_pixels
        self.objects: dict[int, MapObject] = {}
        self._by_instance: dict[int, int] = {}

    def add_view(self, obs: Observation, detections: Sequence[Detection]) -> tuple[dict[int, float], set]:
        """Merge one view's detections; ({object id: confidence} of what the view saw, the ids of
        the objects it added to the map)."""
        cam = np.asarray(obs.T_world_camera, dtype=np.float64)[:2, 3]
        seen: dict[int, float] = {}
        new: set[int] = set()
        for det in detections:
            centre = mask_centre(obs, det.mask, self.min_pixels)
            if centre is None or math.dist(centre[:2], cam) > self.max_distance_m:
                continue
            obj = self._match(det, centre)
            if obj is None:
                obj = MapObject(len(self.objects) + 1)
                self.objects[obj.id] = obj
                new.add(obj.id)
                if det.instance is not None:
                    self._by_instance[int(det.instance)] = obj.id
            obj.add(det.label, centre)
            seen[obj.id] = max(seen.get(obj.id, 0.0), float(det.score))
        return seen, new

    def _match(self, det: Detection, centre: np.ndarray) -> MapObject | None:
        if det.instance is not None:
            oid = self._by_instance.get(int(det.instance))
            return None if oid is None else self.objects[oid]
        best, best_d = None, self.merge_distance_m
        for obj in self.objects.values():
            if obj.label != det.label:
                continue
            d = float(np.linalg.norm(obj.centre - centre))
            if d <= best_d:
                best, best_d = obj, d
        return best

    def centres_xy(self) -> dict[int, tuple[float, float]]:
        return {o.id: o.xy for o in self.objects.values()}

    def near(self, xy: tuple[float, float], radius_m: float) -> set[int]:
        """Ids of the objects whose centre lies within ``radius_m`` of ``xy`` (floor plane)."""
        return {o.id for o in self.objects.values() if math.dist(o.xy, xy) <= radius_m}

    def labels(self, ids: Sequence[int] | set[int]) -> list[str]:
        """The sorted distinct classes of the objects ``ids``."""
        return sorted({self.objects[i].label for i in ids})
