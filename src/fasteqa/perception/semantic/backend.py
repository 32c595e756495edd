"""The built-in ``semantic`` backend: perception from the simulator's label images, no weights.

It reads ``Observation.instance`` (object id per pixel) and ``Observation.room`` (room id per pixel)
and looks the ids up in the object and room tables of the scene it was bound to
(``bind_scene(metadata)``). It serves every role:

- parser: the lexical parser (``lexical.parser.LexicalParser``);
- room classifier: room types in view, confidence = share of the view the room covers;
- target relevance: ``s = 1 - exp(-f / f0)`` with f the share of the view covered by objects whose
  category matches the target (synonyms and broader/narrower categories, see
  ``Lexicon.category_matches``; when the scene labels the target's own category, that label
  only), and for a room-qualified target only objects in a room of that name or type. A room as
  target ("what is in the den?") scores half its own share and half the objects in it. When the
  target's room (its qualifier, or the room its category implies) is in view it adds
  ``s_room = w · (1 - exp(-r / r0))`` of the remaining headroom: ``s + (1 - s) · s_room``.
  Both terms are already probabilities in [0, 1], so they mix with p("yes") without rescaling;
- question relevance p("yes"): the geometric mean of the target scores of the question's targets,
  so that it is high only when every target is visible and big enough;
- captioner: the room types in view (largest share first) and the objects that cover at least
  ``min_object_fraction`` of it, largest first, with their colour and state (from the labels:
  an oracle, like every role of this backend);
- room heatmap: 1 inside the pixels of a room of that name or type, Gaussian-smoothed at the
  borders, 0 elsewhere;
- reasoner: ``reasoner.SemanticReasoner``: answers only from the objects visible in the
  memory views, never from the full object table;
- chooser and detector: ``choice.EvidenceRules``: the option whose view (or point) holds the most
  target evidence; the objects of the instance label image.

Scene tables, per-view pixel counts and the evidence of several views live in ``scene``.
Optional perception noise (missed objects, confused labels) is applied to every view
(``noise.PerceptionNoise``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import gaussian_filter

from fasteqa.errors import ConfigError
from fasteqa.perception import vocabulary as V
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, RoomDetection
from fasteqa.perception.config import NoiseConfig, SemanticConfig
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.semantic.choice import EvidenceRules
from fasteqa.perception.semantic.reasoner import SemanticReasoner
from fasteqa.perception.semantic.scene import SceneBinding, SceneState, ViewFacts, norm, saturate
from fasteqa.records import AnswerResult, MemoryItem, StopDecision
from fasteqa.types import EpisodeTask, Observation, ParsedQuestion, RoomInfo, SceneMetadata, Target

if TYPE_CHECKING:
    from fasteqa.perception.config import PerceptionConfig


class SemanticBackend(EvidenceRules):
    """Serves every perception role from label images; see the module docstring."""

    def __init__(
        self,
        config: SemanticConfig | None = None,
        noise: NoiseConfig | None = None,
        room_vocabulary: Sequence[str] = DEFAULT_ROOM_VOCABULARY,
    ):
        self.config = config or SemanticConfig()
        self.noise_config = noise or NoiseConfig()
        self.room_vocabulary = tuple(room_vocabulary)
        self.parser = LexicalParser(self.room_vocabulary)
        self._binding = SceneBinding(self.parser, self.noise_config)
        self.reasoner = SemanticReasoner(self.config, self._binding)

    @classmethod
    def from_config(
        cls, config: PerceptionConfig, *, settings: SemanticConfig, cache=None, fallback_parser=None
    ) -> SemanticBackend:
        """The registry's constructor convention (no model calls: no cache, no fallback)."""
        return cls(settings, config.noise, config.room_vocabulary)

    def for_role(self, role: str) -> object:
        """The parser is the lexical parser; the judge the lexical judge over the same lexicon."""
        if role == "parser":
            return self.parser
        if role == "judge":
            return self.parser.for_role("judge")
        return self

    # ------------------------------------------------------------------------- SceneAware
    def bind_scene(self, metadata: SceneMetadata) -> None:
        self._binding.bind(metadata)

    # ------------------------------------------------------------------------- TrialAware
    def set_trial(self, trial: int) -> None:
        """Trial t draws its perception noise with seed ``noise.seed + t`` (from the next
        ``bind_scene`` on): the trials of a noisy run are different samples."""
        self._binding.noise = dataclasses.replace(self.noise_config, seed=self.noise_config.seed + int(trial))

    @property
    def scene(self) -> SceneState:
        return self._binding.scene

    # ------------------------------------------------------------------------- parser
    def parse(self, question: str, choices: Sequence[str] | None = None) -> ParsedQuestion:
        return self.parser.parse(question, choices)

    # ------------------------------------------------------------------------- room classifier
    def classify(self, obs: Observation, vocabulary: Sequence[str]) -> list[RoomDetection]:
        scene = self.scene
        facts = scene.facts(obs)
        vocab = [norm(v) for v in vocabulary]
        share: dict[str, float] = {}
        for room_id, pixels in facts.rooms.items():
            label = self._vocabulary_label(scene.rooms[room_id], vocab)
            if label is not None:
                share[label] = share.get(label, 0.0) + pixels / facts.n_pixels
        found = [
            RoomDetection(r, min(c, 1.0)) for r, c in share.items() if c >= self.config.min_room_fraction
        ]
        return sorted(found, key=lambda d: (-d.confidence, d.room))

    def _vocabulary_label(self, room: RoomInfo, vocab: list[str]) -> str | None:
        for candidate in (norm(room.type), norm(room.name)):
            if candidate in vocab:
                return candidate
        kind = self.parser.lexicon.room_type(room.type)
        return kind if kind in vocab else None

    # ------------------------------------------------------------------------- captioner
    def caption(self, obs: Observation, max_objects: int = 8) -> str:
        """What the labels say the view shows: rooms, then objects with colour and state."""
        scene = self.scene
        facts = scene.facts(obs)
        rooms = sorted(facts.rooms.items(), key=lambda kv: (-kv[1], kv[0]))
        names = [
            scene.rooms[rid].type
            for rid, n in rooms
            if rid in scene.rooms and n / facts.n_pixels >= self.config.min_room_fraction
        ]
        names = list(dict.fromkeys(names))
        if not names:
            where = "A view inside the house."
        elif len(names) == 1:
            where = f"A view of a {names[0]}."
        else:
            where = f"A view of a {names[0]}, with part of a {' and a '.join(names[1:])}."
        seen = sorted(facts.objects.items(), key=lambda kv: (-kv[1], kv[0]))
        things = []
        for oid, n in seen:
            if n / facts.n_pixels < self.config.min_object_fraction:
                continue
            o = scene.objects[oid]
            words = " ".join(w for w in (o.color, scene.category(oid)) if w)
            things.append(f"a {words}" + (f" ({o.state})" if o.state else ""))
        if not things:
            return f"{where} No objects are in clear view."
        more = f", and {len(things) - max_objects} more objects" if len(things) > max_objects else ""
        return f"{where} In view: {', '.join(things[:max_objects])}{more}."

    # ------------------------------------------------------------------------- target relevance
    def score(self, obs: Observation, targets: Sequence[str]) -> np.ndarray:
        scene = self.scene
        facts = scene.facts(obs)
        return np.array(
            [self._target_score(scene, facts, scene.target_of(t)) for t in targets], dtype=np.float64
        )

    def _target_score(self, scene: SceneState, facts: ViewFacts, target: Target) -> float:
        cfg = self.config
        canonical = scene.lexicon.canonical_object(target.name)
        if canonical is None and scene.lexicon.room_type(target.name) is not None:
            # The target is a room ("which object is in the home office?"): the room, and the
            # objects in it, in view.
            in_room = sum(
                n
                for oid, n in facts.objects.items()
                if scene.room_matches(target.name, scene.objects[oid].room_id)
            )
            s_room = saturate(self._room_share(scene, facts, target.name), cfg.room_saturation_fraction)
            return 0.5 * s_room + 0.5 * saturate(in_room / facts.n_pixels, cfg.object_saturation_fraction)
        pixels = 0
        for object_id, n in facts.objects.items():
            if not scene.matches(target.name, object_id):
                continue
            if target.room is not None and not scene.room_matches(
                target.room, scene.objects[object_id].room_id
            ):
                continue
            pixels += n
        s_obj = saturate(pixels / facts.n_pixels, cfg.object_saturation_fraction)
        room = target.room or V.IMPLIED_ROOMS.get(canonical or "")
        s_room = 0.0
        if room is not None:
            s_room = cfg.room_in_view_weight * saturate(
                self._room_share(scene, facts, room), cfg.room_saturation_fraction
            )
        return float(min(1.0, s_obj + (1.0 - s_obj) * s_room))

    @staticmethod
    def _room_share(scene: SceneState, facts: ViewFacts, phrase: str) -> float:
        pixels = sum(n for rid, n in facts.rooms.items() if scene.room_matches(phrase, rid))
        return pixels / facts.n_pixels

    # ------------------------------------------------------------------------- question relevance
    def p_yes(self, obs: Observation, question: str) -> float:
        scene = self.scene
        parsed = self.parser.parse(question)
        facts = scene.facts(obs)
        if not parsed.targets:
            return 0.0
        scores = [self._target_score(scene, facts, t) for t in parsed.targets]
        return float(np.exp(np.mean(np.log(np.maximum(scores, 1e-6))))) if min(scores) > 0 else 0.0

    # ------------------------------------------------------------------------- room heatmap
    def heatmap(self, obs: Observation, room: str) -> np.ndarray:
        scene = self.scene
        if obs.room is None:
            raise ConfigError("the semantic backend needs observations with a room label image")
        ids = [rid for rid in np.unique(obs.room).tolist() if scene.room_matches(room, int(rid))]
        mask = np.isin(obs.room, ids).astype(np.float32)
        sigma = self.config.heatmap_sigma_fraction * obs.room.shape[1]
        smooth = gaussian_filter(mask, sigma=sigma, mode="nearest") if sigma > 0 and mask.any() else mask
        return np.clip(smooth * mask, 0.0, 1.0).astype(np.float32)

    # ------------------------------------------------------------------------- reasoner
    def should_stop(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        current: Observation | None = None,
    ) -> StopDecision:
        return self.reasoner.should_stop(question, parsed, memory, current)

    def answer(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        chain_of_thought: bool = True,
    ) -> AnswerResult:
        return self.reasoner.answer(question, parsed, memory, chain_of_thought)
