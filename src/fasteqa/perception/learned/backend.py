"""The ``learned`` backend: every per-view role from a network trained on rendered procedural
views (pixels in, no simulator labels), never an oracle.

- room classifier, target relevance, question relevance, captioner and reasoner: the semantic
  backend's rules over *perceived* facts (``scene.PerceivedScene``: predicted masks back-projected
  with depth and fused into object and room instances across the episode's views), so the two
  backends differ only in where their facts come from;
- room heatmap: the network's soft probability of the room's type per pixel, upsampled to the
  view (a real heatmap for the paper's post-processing to threshold);
- chooser and detector: the semantic backend's rules (``semantic.choice.EvidenceRules``) over the
  perceived instances: a detection is a fused object confirmed in ``min_object_views`` views,
  its mask the pixels perceived as that object, its score the network's mean probability of the
  object's category over them;
- parser and judge: the lexical ones (neither reads the scene).

The network runs once per distinct view (``LearnedModel``, onnxruntime on the CPU).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import zoom

from fasteqa.config import check_count, check_positive, check_range
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY
from fasteqa.perception.config import NoiseConfig, SemanticConfig
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.semantic.backend import SemanticBackend
from fasteqa.perception.semantic.reasoner import SemanticReasoner
from fasteqa.perception.semantic.scene import SceneBinding, norm
from fasteqa.types import Observation, SceneMetadata

if TYPE_CHECKING:
    from fasteqa.perception.config import PerceptionConfig
    from fasteqa.perception.learned.inference import LearnedModel
    from fasteqa.perception.learned.scene import PerceivedScene


@dataclass(frozen=True)
class LearnedConfig(SemanticConfig):
    """The ``learned`` backend: the model, its threads, and how perceived segments become objects.
    The inherited fields are the semantic backend's rules, applied to perceived facts."""

    model: str = "default"
    """The network: ``default`` (shipped with the package), an .onnx file with its .json card
    beside it, or a ``fasteqa perception train`` output directory."""
    threads: int = 1
    """onnxruntime threads (1: safe on a machine shared with other work)."""
    min_segment_fraction: float = 0.002
    """A predicted segment smaller than this share of the view is ignored (speckle)."""
    object_merge_m: float = 0.5
    """A segment joins a perceived object of its category within this horizontal distance..."""
    extent_merge_factor: float = 0.5
    """... or within this factor of the larger of the two horizontal sizes (a bed seen in parts)."""
    min_object_views: int = 2
    """A perceived object counts (in every view it was seen in) once seen in this many views."""
    room_merge_m: float = 4.0
    """A room type in view joins the perceived room of that type whose centre is this close."""
    min_object_fraction: float = 0.003
    """Reasoner: a perceived object counts as seen when it covers this share of a memory view."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_count("learned.threads", self.threads)
        check_range("learned.min_segment_fraction", self.min_segment_fraction, 0.0, 1.0)
        check_positive("learned.object_merge_m", self.object_merge_m)
        check_range("learned.extent_merge_factor", self.extent_merge_factor, 0.0, 10.0)
        check_positive("learned.room_merge_m", self.room_merge_m)
        check_count("learned.min_object_views", self.min_object_views)


class PerceivedBinding(SceneBinding):
    """A fresh ``PerceivedScene`` per episode; of the metadata only the scene id is read."""

    def __init__(self, parser: LexicalParser, model: LearnedModel, config: LearnedConfig):
        super().__init__(parser, NoiseConfig())
        self.model = model
        self.config = config

    def bind(self, metadata: SceneMetadata) -> None:
        from fasteqa.perception.learned.scene import PerceivedScene

        self._scene = PerceivedScene(self.model, self.parser, self.config, metadata.scene_id)

    @property
    def scene(self) -> PerceivedScene:
        if self._scene is None:  # used without an episode start (a single view): start one
            self.bind(SceneMetadata(scene_id="scene", bounds=np.zeros((3, 2))))
        return self._scene  # type: ignore[return-value]


class LearnedBackend(SemanticBackend):
    """Serves every per-view role from the learned network; see the module docstring."""

    def __init__(
        self, config: LearnedConfig | None = None, room_vocabulary: Sequence[str] = DEFAULT_ROOM_VOCABULARY
    ):
        from fasteqa.perception.learned.inference import LearnedModel

        self.config = config or LearnedConfig()
        self.noise_config = NoiseConfig()
        self.room_vocabulary = tuple(room_vocabulary)
        self.parser = LexicalParser(self.room_vocabulary)
        self.model = LearnedModel(self.config.model, threads=self.config.threads)
        self._binding = PerceivedBinding(self.parser, self.model, self.config)
        self.reasoner = SemanticReasoner(self.config, self._binding)

    @classmethod
    def from_config(
        cls, config: PerceptionConfig, *, settings: LearnedConfig, cache=None, fallback_parser=None
    ) -> LearnedBackend:
        return cls(settings, config.room_vocabulary)

    def bind_scene(self, metadata: SceneMetadata) -> None:
        """A new episode: forget what was perceived (only ``metadata.scene_id`` is read)."""
        self._binding.bind(metadata)

    def set_trial(self, trial: int) -> None:
        """The network is deterministic: every trial perceives the same."""

    def label_maps(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """The perceived object and room ids per pixel (``PerceivedScene.label_maps``)."""
        return self.scene.label_maps(obs)

    def _detection_score(self, obs: Observation, object_id: int, mask: np.ndarray) -> float:
        """The network's mean probability of the object's category over its mask."""
        pred = self.scene.prediction(obs)
        label = self.model.classes["category"].index(self.scene.objects[object_id].category)
        p = pred.category[label]
        H, W = mask.shape
        up = p[np.ix_(np.arange(H) * p.shape[0] // H, np.arange(W) * p.shape[1] // W)]
        return float(np.clip(up[mask].mean(), 0.0, 1.0)) if mask.any() else 0.0

    def heatmap(self, obs: Observation, room: str) -> np.ndarray:
        """P(room type of ``room``) per pixel, at the view's size."""
        pred = self.scene.prediction(obs)
        names = self.model.classes["room"]
        kind = self.parser.lexicon.room_type(room) or norm(room)
        wanted = [i for i, n in enumerate(names) if i > 0 and (n == kind or n == norm(room))]
        if not wanted:
            return np.zeros(obs.depth.shape, np.float32)
        p = pred.room[wanted].sum(axis=0)
        H, W = obs.depth.shape
        up = zoom(p, (H / p.shape[0], W / p.shape[1]), order=1, grid_mode=True, mode="nearest")
        return np.clip(up[:H, :W], 0.0, 1.0).astype(np.float32)
