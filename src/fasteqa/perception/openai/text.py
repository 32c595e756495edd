"""Target relevance and the room heatmap of a text-only ``openai`` endpoint (``vision`` false),
from the views' captions (``captions``).

- target relevance: for each target, p("yes") that the caption shows it (the
  ``target_relevance_text`` prompt; logprobs, else the Yes/No reply, like question relevance).
  It is a probability already, so it mixes with question relevance's p("yes") in the memory score.
- room heatmap: a caption holds no positions, so the map is flat, 1 everywhere: a relevant room
  the room classifier names counts as the room in front of the robot (the local step looks around
  there instead of walking to the room's centroid in the view). No request is made.

An endpoint with vision serves neither role (use ``hf`` or ``semantic``): a chat model gives no
calibrated image-text similarity and no dense map.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from fasteqa.types import Observation


class YesAsker(Protocol):
    """What ``CaptionRelevance`` needs of its backend (``OpenAIBackend``)."""

    max_concurrency: int

    def yes_probability(self, role: str, name: str, obs: Observation, **fields) -> float: ...


class CaptionRelevance:
    """Target relevance (``score``) and the flat room heatmap (``heatmap``) of a text-only endpoint;
    its requests go through ``backend`` (client, cache, usage under ``target_relevance``)."""

    def __init__(self, backend: YesAsker):
        self.backend = backend

    @property
    def max_concurrency(self) -> int:
        return self.backend.max_concurrency

    def score(self, obs: Observation, targets: Sequence[str]) -> np.ndarray:
        """(len(targets),) float64 in [0, 1]: p("yes") that the caption shows each target."""
        b = self.backend
        return np.array(
            [b.yes_probability("target_relevance", "target_relevance", obs, target=t) for t in targets],
            dtype=np.float64,
        )

    def heatmap(self, obs: Observation, room: str) -> np.ndarray:
        """(H, W) float32 ones: a caption does not say where in the view the room is."""
        return np.ones(obs.shape, dtype=np.float32)
