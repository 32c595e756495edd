"""What the semantic backend knows: the scene it is bound to (``SceneBinding``, shared by the
backend and its reasoner), the bound scene's tables (``SceneState``, with perception noise and
category and room matching), what one view shows (``ViewFacts``) and what a set of views shows
(``Evidence``: the objects seen with enough pixels, the rooms seen, the distinct views).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from fasteqa.errors import ConfigError
from fasteqa.perception.config import NoiseConfig
from fasteqa.perception.lexical.lexicon import tokenize
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.semantic.noise import PerceptionNoise, view_key
from fasteqa.types import ObjectInfo, Observation, RoomInfo, SceneMetadata, Target


@dataclass(frozen=True, eq=False)
class ViewFacts:
    """What one view shows: pixel counts per object id (after noise) and per room id.

    objects: {object id: pixels}; rooms: {room id: pixels}; n_pixels: pixels of the view."""

    n_pixels: int
    objects: dict[int, int]
    rooms: dict[int, int]
    pose_key: tuple[int, int, int]

    def object_fraction(self, object_id: int) -> float:
        return self.objects.get(object_id, 0) / self.n_pixels


class SceneState:
    """The object and room tables of the bound scene, with noise and category matching."""

    def __init__(self, metadata: SceneMetadata, parser: LexicalParser, noise: NoiseConfig):
        self.metadata = metadata
        self.lexicon = parser.lexicon
        self.parser = parser
        self.objects = {o.id: o for o in metadata.objects}
        self.rooms = {r.id: r for r in metadata.rooms}
        self.room_names = {norm(r.name) for r in metadata.rooms}
        self.noise = PerceptionNoise(noise, metadata.scene_id, [o.category for o in metadata.objects])
        self.scene_categories = {
            self.lexicon.canonical_object(c) or norm(c)
            for c in (*metadata.categories, *(o.category for o in metadata.objects))
        }
        self._last: tuple[Observation, ViewFacts] | None = None
        self._match = lru_cache(maxsize=4096)(self._match_uncached)
        self._room_match = lru_cache(maxsize=1024)(self._room_match_uncached)

    # ------------------------------------------------------------------------- per view
    def facts(self, obs: Observation) -> ViewFacts:
        """Pixel counts of the objects (unknown ids and noise misses dropped) and rooms in ``obs``."""
        if self._last is not None and self._last[0] is obs:  # several roles look at the same view
            return self._last[1]
        facts = self._facts(obs)
        self._last = (obs, facts)
        return facts

    def _facts(self, obs: Observation) -> ViewFacts:
        if obs.instance is None or obs.room is None:
            raise ConfigError(
                "the semantic backend needs observations with instance and room label images; "
                "use a simulator that provides them or another perception backend"
            )
        ids, counts = np.unique(obs.instance, return_counts=True)
        objects = {
            int(i): int(c)
            for i, c in zip(ids, counts, strict=True)
            if int(i) in self.objects and not self.noise.missed(int(i), obs.pose)
        }
        rids, rcounts = np.unique(obs.room, return_counts=True)
        rooms = {int(i): int(c) for i, c in zip(rids, rcounts, strict=True) if int(i) in self.rooms}
        return ViewFacts(int(obs.instance.size), objects, rooms, view_key(obs.pose))

    # ------------------------------------------------------------------------- tables
    def category(self, object_id: int) -> str:
        """The category the object is perceived as (noise may confuse it)."""
        o = self.objects[object_id]
        return self.noise.category(o.id, o.category)

    def object_room(self, obj: ObjectInfo) -> RoomInfo | None:
        return self.rooms.get(obj.room_id)

    def matches(self, target_name: str, object_id: int) -> bool:
        """Whether the object (as perceived) is an instance of ``target_name``."""
        return self._match(target_name, self.category(object_id))

    def names_category(self, target_name: str, category: str) -> bool:
        """Whether an object of ``category`` would be an instance of ``target_name``."""
        return self._match(target_name, category)

    def _match_uncached(self, target_name: str, category: str) -> bool:
        target = self.lexicon.canonical_object(target_name)
        if target is None:  # outside the vocabulary: the same words
            return norm(target_name) == norm(category)
        if target in self.scene_categories:
            # The scene labels this category itself ("shelf" next to "bookshelf"): its labels are
            # distinct categories, so only the same label matches.
            return (self.lexicon.canonical_object(category) or norm(category)) == target
        return self.lexicon.category_matches(target_name, category)

    def room_matches(self, phrase: str, room_id: int) -> bool:
        """Whether the room ``room_id`` is what ``phrase`` ("master bedroom", "bath") refers to.

        A phrase that names a room of the scene matches that room only ("bedroom" when a room is
        called so); otherwise the room's type, or the phrase's room type ("bath"), must match."""
        return self._room_match(norm(phrase), room_id)

    def _room_match_uncached(self, phrase: str, room_id: int) -> bool:
        room = self.rooms.get(room_id)
        if room is None:
            return False
        if phrase in self.room_names:  # the name of a room of this scene: that room only
            return phrase == norm(room.name)
        if phrase == norm(room.type):
            return True
        kind = self.lexicon.room_type(phrase)
        return kind is not None and (kind == norm(room.type) or kind == self.lexicon.room_type(room.type))

    def target_of(self, text: str) -> Target:
        """A target text ("bed in the master bedroom") back to a Target; rooms stay rooms."""
        return _target_of(self.parser, text)


class SceneBinding:
    """The scene the semantic backend is bound to; the backend and its reasoner share one."""

    def __init__(self, parser: LexicalParser, noise: NoiseConfig):
        self.parser = parser
        self.noise = noise
        self._scene: SceneState | None = None

    def bind(self, metadata: SceneMetadata) -> None:
        self._scene = SceneState(metadata, self.parser, self.noise)

    @property
    def scene(self) -> SceneState:
        """The bound scene's state; ConfigError before ``bind``."""
        if self._scene is None:
            raise ConfigError("the semantic backend was used before bind_scene(metadata)")
        return self._scene


@lru_cache(maxsize=1024)
def _target_of(parser: LexicalParser, text: str) -> Target:
    parsed = parser.parse(text)
    return parsed.targets[0] if parsed.targets else Target(text)


def norm(text: str) -> str:
    """Lower-case words joined by single spaces ("Living_Room" -> "living room")."""
    return " ".join(tokenize(text.replace("_", " ")))


def saturate(fraction: float, f0: float) -> float:
    """1 - exp(-fraction / f0): 0 for nothing, 0.63 at f0, -> 1 for large shares."""
    return 1.0 - math.exp(-max(fraction, 0.0) / f0)


@dataclass
class Verdict:
    """What the reasoner concludes: scores per choice index (None = no usable evidence), the open
    phrase, whether the evidence suffices to stop, and notes for the reasoning text."""

    scores: dict[int, float] | None = None
    phrase: str | None = None
    confident: bool = False
    notes: list[str] = field(default_factory=list)


@dataclass
class Sighting:
    """An object seen in at least one memory view with enough pixels."""

    info: ObjectInfo
    category: str  # as perceived (noise may confuse it)
    room: RoomInfo | None
    best_fraction: float
    views: set = field(default_factory=set)


class Evidence:
    """Everything the views show: sightings by object id, rooms seen, distinct views."""

    def __init__(
        self,
        scene: SceneState,
        observations: Sequence[Observation],
        min_fraction: float,
        min_room_fraction: float = 0.05,
    ):
        self.scene = scene
        self.sightings: dict[int, Sighting] = {}
        self.rooms_seen: dict[int, float] = {}
        self.room_views: dict[int, set] = {}  # room id -> views where it covers min_room_fraction
        self.views: set = set()
        for obs in observations:
            facts = scene.facts(obs)
            self.views.add(facts.pose_key)
            for rid, n in facts.rooms.items():
                self.rooms_seen[rid] = max(self.rooms_seen.get(rid, 0.0), n / facts.n_pixels)
                if n / facts.n_pixels >= min_room_fraction:
                    self.room_views.setdefault(rid, set()).add(facts.pose_key)
            for oid in facts.objects:
                frac = facts.object_fraction(oid)
                if frac < min_fraction:
                    continue
                s = self.sightings.get(oid)
                if s is None:
                    info = scene.objects[oid]
                    s = self.sightings[oid] = Sighting(
                        info, scene.category(oid), scene.object_room(info), frac
                    )
                s.best_fraction = max(s.best_fraction, frac)
                s.views.add(facts.pose_key)

    def of(self, target: Target) -> list[Sighting]:
        """Sightings matching the target (and its room qualifier), most visible first."""
        out = [
            s
            for oid, s in self.sightings.items()
            if self.scene.matches(target.name, oid)
            and (target.room is None or self.scene.room_matches(target.room, s.info.room_id))
        ]
        return sorted(out, key=lambda s: (-s.best_fraction, s.info.id))

    def views_of_room(self, phrase: str) -> int:
        """Distinct views in which a room matching ``phrase`` covers enough of the view."""
        keys: set = set()
        for rid, views in self.room_views.items():
            if self.scene.room_matches(phrase, rid):
                keys |= views
        return len(keys)

    def near(self, anchors: list[Sighting], radius_m: float) -> list[Sighting]:
        """Other sightings within ``radius_m`` (horizontal) of any anchor, most visible first."""
        ids = {a.info.id for a in anchors}
        out = [
            s
            for s in self.sightings.values()
            if s.info.id not in ids
            and any(math.dist(s.info.position[:2], a.info.position[:2]) <= radius_m for a in anchors)
        ]
        return sorted(out, key=lambda s: (-s.best_fraction, s.info.id))
