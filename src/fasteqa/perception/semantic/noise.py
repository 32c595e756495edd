"""Optional perception noise for the semantic backend: missed detections and label confusion.

Every decision is a pseudo-random number derived by hashing (seed, scene, object id, view), so a
run is reproducible and the same view always gives the same result, independent of call order:
- miss: an object visible in a view is dropped from that view with probability ``miss_rate``
  (the view is identified by its pose rounded to 10 cm and 1 degree);
- confusion: an object is perceived, in every view, as another object category present in the
  scene with probability ``confusion_rate`` (the same wrong category each time).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence

from fasteqa.perception.config import NoiseConfig
from fasteqa.types import Pose


def _uniform(*parts: object) -> float:
    """A deterministic number in [0, 1) from the parts."""
    digest = hashlib.sha256(":".join(str(p) for p in parts).encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2.0**64


def view_key(pose: Pose) -> tuple[int, int, int]:
    """The pose rounded to 10 cm and 1 degree (yaw wrapped to [0, 360))."""
    yaw_deg = math.degrees(pose.yaw_rad) % 360.0
    return round(pose.x * 10.0), round(pose.y * 10.0), round(yaw_deg) % 360


class PerceptionNoise:
    """Noise decisions for one scene."""

    def __init__(self, config: NoiseConfig, scene_id: str, categories: Sequence[str]):
        self.config = config
        self.scene_id = scene_id
        self.categories = tuple(sorted(set(categories)))

    def missed(self, object_id: int, pose: Pose) -> bool:
        """Whether ``object_id`` is dropped from the view taken at ``pose``."""
        if self.config.miss_rate <= 0.0:
            return False
        u = _uniform(self.config.seed, self.scene_id, "miss", object_id, *view_key(pose))
        return u < self.config.miss_rate

    def category(self, object_id: int, true_category: str) -> str:
        """The category the object is perceived as (``true_category`` unless confused)."""
        if self.config.confusion_rate <= 0.0:
            return true_category
        if _uniform(self.config.seed, self.scene_id, "confuse", object_id) >= self.config.confusion_rate:
            return true_category
        others = [c for c in self.categories if c != true_category]
        if not others:
            return true_category
        pick = _uniform(self.config.seed, self.scene_id, "as", object_id)
        return others[int(pick * len(others))]
