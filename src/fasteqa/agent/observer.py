"""Hooks for watching an episode (recorders, progress bars) without touching the loop."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from fasteqa.records import EpisodeResult, StepRecord
from fasteqa.types import Observation

if TYPE_CHECKING:
    from fasteqa.mapping import Frontier, Maps2D


class EpisodeObserver(Protocol):
    """Called by ``Agent.run`` after every step and once at the end. Keep ``on_step`` cheap:
    it runs on the agent's hot path (store arrays, draw later)."""

    def on_step(
        self,
        record: StepRecord,
        obs: Observation,
        maps: Maps2D | None,
        doorways: Sequence[Frontier],
        frontiers: Sequence[Frontier],
    ) -> None: ...

    def on_end(self, result: EpisodeResult) -> None: ...
