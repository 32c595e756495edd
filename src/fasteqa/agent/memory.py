"""Bounded memory: per target, the k most relevant observations (paper §4.3).

rel(o, T_m) = λ·rel_CLIP(o, T_m) + (1 - λ)·p_VLM("yes" | o, Q). Both terms are probabilities in
[0, 1] (the perception backends normalise them), so the mix compares like with like. The memory
never holds more than M·k items, whatever the length of the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fasteqa.agent.config import MemoryConfig
from fasteqa.records import MemoryItem
from fasteqa.types import Observation


@dataclass(frozen=True)
class MemoryScorer:
    """The relevance mix; λ = 0 is the paper's "without CLIP", λ = 1 "without VLM scoring"."""

    lam: float = 0.7

    def __call__(self, clip_score: float, vqa_score: float) -> float:
        return self.lam * clip_score + (1.0 - self.lam) * vqa_score


class BoundedMemory:
    """Top-k views per target, near-identical views deduplicated (the better one stays) unless
    ``MemoryConfig.dedup`` is off."""

    def __init__(self, n_targets: int, config: MemoryConfig, scorer: MemoryScorer | None = None):
        self.config = config
        self.scorer = scorer or MemoryScorer(config.lam)
        self._items: list[list[MemoryItem]] = [[] for _ in range(max(1, n_targets))]

    @property
    def n_targets(self) -> int:
        return len(self._items)

    @property
    def capacity(self) -> int:
        return self.n_targets * self.config.k

    def __len__(self) -> int:
        return sum(len(items) for items in self._items)

    def items(self, target_index: int | None = None) -> tuple[MemoryItem, ...]:
        """Kept items of one target (best first) or of all targets, grouped by target."""
        if target_index is not None:
            return tuple(self._items[target_index])
        return tuple(item for items in self._items for item in items)

    def views(self) -> tuple[MemoryItem, ...]:
        """All kept items, one per distinct step (the M·k images shown to the reasoner)."""
        seen: dict[int, MemoryItem] = {}
        for item in sorted(self.items(), key=lambda i: -i.score):
            seen.setdefault(item.step, item)
        return tuple(sorted(seen.values(), key=lambda i: i.step))

    def best_score(self) -> float:
        return max((i.score for i in self.items()), default=0.0)

    def update(self, step: int, obs: Observation, clip_scores, vqa_score: float | None) -> bool:
        """Offer one observation to every target's memory. True when any memory changed.
        ``clip_scores`` None (the view was not scored per target: a policy that senses no target
        relevance, explore-eqa): its score is p(yes) alone; ``vqa_score`` None: the CLIP score
        alone; both None: the view is not offered."""
        if clip_scores is None and vqa_score is None:
            return False
        small: Observation | None = None
        changed = False
        for m, items in enumerate(self._items):
            clip = float(clip_scores[m]) if clip_scores is not None and m < len(clip_scores) else 0.0
            vqa = 0.0 if vqa_score is None else float(vqa_score)
            if clip_scores is None:
                score = vqa
            elif vqa_score is None:
                score = clip
            else:
                score = self.scorer(clip, vqa)
            if len(items) == self.config.k and score <= items[-1].score:
                continue
            twin = next(
                (i for i, it in enumerate(items) if self._near_identical(it.observation, obs)), None
            ) if self.config.dedup else None
            if twin is not None and items[twin].score >= score:
                continue
            if small is None:
                small = obs.downsampled(self.config.downsample)
            item = MemoryItem(m, step, small, score, clip, vqa)
            if twin is not None:
                items.pop(twin)
            items.append(item)
            items.sort(key=lambda i: (-i.score, i.step))
            del items[self.config.k :]
            changed = True
        return changed

    def _near_identical(self, a: Observation, b: Observation) -> bool:
        if a.pose.distance_to(b.pose) > self.config.dedup_distance_m:
            return False
        dyaw = math.atan2(
            math.sin(a.pose.yaw_rad - b.pose.yaw_rad), math.cos(a.pose.yaw_rad - b.pose.yaw_rad)
        )
        return abs(math.degrees(dyaw)) <= self.config.dedup_yaw_deg

    def summary(self) -> tuple[tuple[int, int, float], ...]:
        """(target_index, step, score) of every kept item, for step records."""
        return tuple((i.target_index, i.step, round(i.score, 4)) for i in self.items())
