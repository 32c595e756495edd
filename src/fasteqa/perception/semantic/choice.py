"""The chooser and detector roles of the semantic backend: rules over what the views show.

The rules read the bound scene's facts per view (``scene.ViewFacts``: objects and rooms with their
pixels) and the per-pixel object and room ids (``EvidenceRules.label_maps``). The semantic backend
takes both from the simulator's label images (an oracle); the learned backend from its perceived
instances (``learned.scene.PerceivedScene``), through the same code.

Detector: one ``Detection`` per object of the view's facts that covers at least
``min_object_fraction`` of the view: the category as perceived, the object's pixels as the mask,
score 1 (the labels are certain; the learned backend gives its network's mean probability),
``instance`` = the object id. Largest first, ties by id. ``classes`` keeps the objects whose
category matches one of the names as a target would (synonyms, broader and narrower categories).

Chooser: every option gets a target evidence value e >= 0 for the question's targets (``targets``;
when none are given, those the lexical parser finds in ``prompt``):

- an option with its own view (a snapshot, a frontier glimpse): the sum over the targets of the
  target relevance role's score of that view (the target's objects' share of the view, saturating,
  plus its room in view), counted as 0 below ``MIN_VIEW_EVIDENCE``;
- else a point drawn on the shared view (``pixel``, on ``views[0]``): the target pixels of that view
  weighted by a Gaussian of their image distance to the point (sigma = ``POINT_SIGMA_FRACTION`` of
  the image width), over the view's pixels. A target object's pixels weigh 1, the pixels of the
  target's room (its qualifier, or the room its category implies) ``room_in_view_weight``;
- else a world point (``position``): the target objects seen in the shared views (at least
  ``min_object_fraction`` of a view) weighted by a Gaussian of their horizontal distance to the
  point (sigma = ``near_distance_m``);
- the option's text (a category name, as in a class prefilter) scores 1 when it names one of the
  targets' categories and ``room_in_view_weight`` when it names a target's room: it decides
  between options of equal evidence above, and alone for options that are only text. The text of
  an option with its own view is not read (a snapshot listing the target's class but not showing
  it is no evidence: 3D-Mem's model picks a snapshot only when it holds enough information).

The ranking sorts by (e, text score) descending, ties by option order (deterministic); the choice is
the first. Probabilities are the evidence values normalised to sum 1 (the text scores when no option
has evidence; uniform when none has either). With ``want_answer`` the answer is the reason: which
option, and the targets it shows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fasteqa.perception import vocabulary as V
from fasteqa.perception.base import Choice, ChoiceOption, Detection
from fasteqa.perception.semantic.scene import ViewFacts, norm
from fasteqa.types import Observation, Target

POINT_SIGMA_FRACTION = 0.15
"""Sigma of the Gaussian around a point drawn on a view, as a share of the image width."""

MIN_VIEW_EVIDENCE = 0.02
"""Target evidence below this in an option's own view counts as none: a sliver of a target at the
edge of a snapshot is not "enough information" to choose it over exploring."""


class EvidenceRules:
    """``choose`` and ``detect`` for a backend with ``scene`` (a ``SceneState``), ``config`` (a
    ``SemanticConfig``), ``parser`` and ``_target_score(scene, facts, target)`` (the semantic
    backend and its learned subclass)."""

    # ------------------------------------------------------------------------- label maps
    def label_maps(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) object ids and (H, W) room ids of ``obs`` (the simulator's label images)."""
        self.scene.facts(obs)  # the labels exist (ConfigError otherwise)
        return obs.instance, obs.room

    def _object_masks(self, obs: Observation, facts: ViewFacts, ids: Sequence[int]) -> dict[int, np.ndarray]:
        instance, _ = self.label_maps(obs)
        return {oid: instance == oid for oid in ids}

    # ------------------------------------------------------------------------- detector
    def detect(self, obs: Observation, classes: Sequence[str] | None = None) -> list[Detection]:
        """The objects in view; see the module docstring."""
        scene = self.scene
        facts = scene.facts(obs)
        keep = [
            oid
            for oid, n in sorted(facts.objects.items(), key=lambda kv: (-kv[1], kv[0]))
            if n / facts.n_pixels >= self.config.min_object_fraction
            and (classes is None or any(scene.matches(c, oid) for c in classes))
        ]
        masks = self._object_masks(obs, facts, keep)
        return [
            Detection(scene.category(oid), masks[oid], self._detection_score(obs, oid, masks[oid]), oid)
            for oid in keep
        ]

    def _detection_score(self, obs: Observation, object_id: int, mask: np.ndarray) -> float:
        return 1.0

    # ------------------------------------------------------------------------- chooser
    def choose(
        self,
        prompt: str,
        options: Sequence[ChoiceOption],
        views: Sequence[Observation] = (),
        targets: Sequence[str] = (),
        want_answer: bool = False,
    ) -> Choice:
        """The option with the most target evidence; see the module docstring."""
        if not options:
            return Choice(None, "no options to choose from" if want_answer else "")
        scene = self.scene
        wanted = [scene.target_of(t) for t in targets] or list(self.parser.parse(prompt).targets)
        evidence = np.array([self._evidence(o, views, wanted) for o in options], dtype=np.float64)
        own_view = np.array([o.view is not None for o in options])
        evidence[own_view & (evidence < MIN_VIEW_EVIDENCE)] = 0.0
        # An option with its own image is judged by what the image shows, never by its text.
        text = np.array(
            [0.0 if o.view is not None else self._text_score(o.text, wanted) for o in options],
            dtype=np.float64,
        )
        ranking = tuple(sorted(range(len(options)), key=lambda i: (-evidence[i], -text[i], i)))
        weights = evidence if evidence.sum() > 0 else text
        if weights.sum() > 0:
            probabilities = tuple(float(p) for p in weights / weights.sum())
        else:
            probabilities = (1.0 / len(options),) * len(options)
        best = ranking[0]
        answer = self._reason(options[best], evidence[best], text[best], wanted) if want_answer else ""
        return Choice(best, answer, probabilities, ranking)

    def _evidence(self, option: ChoiceOption, views: Sequence[Observation], targets: list[Target]) -> float:
        if not targets:
            return 0.0
        scene = self.scene
        if option.view is not None:
            facts = scene.facts(option.view)
            return float(sum(self._target_score(scene, facts, t) for t in targets))
        if option.pixel is not None and views:
            return self._point_evidence(views[0], option.pixel, targets)
        if option.position is not None and views:
            return self._position_evidence(views, option.position, targets)
        return 0.0

    def _target_objects(self, facts: ViewFacts, target: Target) -> list[int]:
        """The objects of ``facts`` that are instances of ``target`` (and in its room)."""
        scene = self.scene
        return [
            oid
            for oid in facts.objects
            if scene.matches(target.name, oid)
            and (target.room is None or scene.room_matches(target.room, scene.objects[oid].room_id))
        ]

    def _point_evidence(self, obs: Observation, pixel: tuple[int, int], targets: list[Target]) -> float:
        scene = self.scene
        facts = scene.facts(obs)
        _, room = self.label_maps(obs)
        H, W = room.shape
        u, v = float(pixel[0]), float(pixel[1])
        sigma = POINT_SIGMA_FRACTION * W
        rows, cols = np.mgrid[0:H, 0:W]
        weight = np.exp(-((cols - u) ** 2 + (rows - v) ** 2) / (2.0 * sigma * sigma))
        total = 0.0
        for t in targets:
            target_pixels = np.zeros((H, W), np.float64)
            room_name = t.room or V.IMPLIED_ROOMS.get(scene.lexicon.canonical_object(t.name) or "")
            if room_name is not None:
                ids = [rid for rid in facts.rooms if scene.room_matches(room_name, rid)]
                target_pixels[np.isin(room, ids)] = self.config.room_in_view_weight
            for mask in self._object_masks(obs, facts, self._target_objects(facts, t)).values():
                target_pixels[mask] = 1.0
            total += float((weight * target_pixels).sum()) / (H * W)
        return total

    def _position_evidence(
        self, views: Sequence[Observation], position: tuple[float, float, float], targets: list[Target]
    ) -> float:
        scene = self.scene
        seen: set[int] = set()
        for obs in views:
            facts = scene.facts(obs)
            for t in targets:
                seen.update(
                    oid
                    for oid in self._target_objects(facts, t)
                    if facts.object_fraction(oid) >= self.config.min_object_fraction
                )
        sigma = self.config.near_distance_m
        x, y = float(position[0]), float(position[1])
        total = 0.0
        for oid in sorted(seen):
            ox, oy = scene.objects[oid].position[:2]
            total += float(np.exp(-((ox - x) ** 2 + (oy - y) ** 2) / (2.0 * sigma * sigma)))
        return total

    def _text_score(self, text: str, targets: list[Target]) -> float:
        if not text.strip() or not targets:
            return 0.0
        scene = self.scene
        words = norm(text)
        kind = scene.lexicon.room_type(words)
        best = 0.0
        for t in targets:
            if scene.names_category(t.name, words):
                return 1.0
            room = t.room or V.IMPLIED_ROOMS.get(scene.lexicon.canonical_object(t.name) or "")
            if room is not None and (
                norm(room) == words or (kind is not None and kind == scene.lexicon.room_type(room))
            ):
                best = self.config.room_in_view_weight
        return best

    @staticmethod
    def _reason(option: ChoiceOption, evidence: float, text: float, targets: list[Target]) -> str:
        names = ", ".join(t.text for t in targets) or "(no targets)"
        if evidence > 0:
            return f"{option.label}: the most evidence of {names} ({evidence:.3f})"
        if text > 0:
            return f"{option.label}: names {names}"
        return f"{option.label}: no option shows {names}; the first is taken"
