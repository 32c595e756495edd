"""Perceived scene: what the learned network has seen so far in this episode, as object and room
tables with the same shape as the simulator's, so that the semantic backend's reasoning serves
both (the oracle differs only in where its facts come from).

Per view (``PerceivedScene.facts``):

1. the network predicts category, room type, colour and state per pixel (``LearnedModel``);
2. each category's predicted mask is split into connected segments; segments below
   ``min_segment_fraction`` of the view are dropped;
3. each segment is back-projected with the depth image into world points; its centre, extent,
   colour and state probabilities (the heads' mean over the segment's pixels) and room type (the
   most frequent predicted room type on its pixels) are measured;
4. a segment joins the perceived object of the same category whose centre is within
   ``max(object_merge_m, extent_merge_factor x its size)`` (horizontal), else starts a new
   object; a joined object's centre, size, colour and state are pixel-weighted running means; an
   object counts in a view's facts once it was seen in ``min_object_views`` distinct views;
5. rooms likewise: each room type covering at least ``min_room_fraction`` of the view joins the
   perceived room of that type whose centre is within ``room_merge_m``, else a new room; the
   objects' room is the perceived room of their segment's room type in that view; a room's wall
   paint and floor finish are the surface head's summed probabilities over its wall and floor
   pixels.

The result per view is a ``ViewFacts`` over perceived ids (objects and rooms) and tables of
``ObjectInfo`` / ``RoomInfo`` built from measurements only: nothing is read from the simulator.
The perceived ids per pixel (``label_maps``) are kept too: the detector's masks and the chooser's
target pixels.
Rooms are named by their type (a network cannot read "master" off a wall): a question about the
"master bedroom" matches every perceived bedroom.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import ndimage

from fasteqa.perception.config import NoiseConfig
from fasteqa.perception.learned.inference import LearnedModel
from fasteqa.perception.learned.labels import centres, sample_labels
from fasteqa.perception.learned.metrics import ViewPrediction, upsample
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.semantic.noise import PerceptionNoise, view_key
from fasteqa.perception.semantic.scene import SceneState, ViewFacts
from fasteqa.types import ObjectInfo, Observation, RoomInfo, SceneMetadata


@dataclass
class _Track:
    """A perceived object or room being accumulated over views."""

    id: int
    label: str
    pixels: float = 0.0
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    low: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    high: np.ndarray = field(default_factory=lambda: np.full(3, -np.inf))
    color: np.ndarray | None = None
    state: np.ndarray | None = None
    wall: np.ndarray | None = None
    floor: np.ndarray | None = None
    room_votes: dict[int, float] = field(default_factory=dict)
    views: set = field(default_factory=set)
    pending: list = field(default_factory=list)
    """(view's object counts, pixels) of the views seen in before it was confirmed."""

    def add(self, points: np.ndarray, weight: float, color=None, state=None, room: int | None = None) -> None:
        w0 = self.pixels
        self.pixels = w0 + weight
        self.centre = (self.centre * w0 + points.mean(axis=0) * weight) / self.pixels
        lo, hi = np.percentile(points, 5, axis=0), np.percentile(points, 95, axis=0)
        self.low, self.high = np.minimum(self.low, lo), np.maximum(self.high, hi)
        if color is not None:
            self.color = _accumulate(self.color, color * weight)
        if state is not None:
            self.state = _accumulate(self.state, state * weight)
        if room is not None:
            self.room_votes[room] = self.room_votes.get(room, 0.0) + weight

    @property
    def size(self) -> np.ndarray:
        return np.maximum(self.high - self.low, 0.05)


def _accumulate(total: np.ndarray | None, more: np.ndarray) -> np.ndarray:
    """A running sum that starts at the first value added."""
    return more if total is None else total + more


def _upsample_nearest(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A label image at ``shape`` (H, W): each pixel takes the cell it falls in."""
    (h, w), (H, W) = image.shape[:2], shape
    return image[np.ix_(np.arange(H) * h // H, np.arange(W) * w // W)]


def backproject(obs: Observation, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """World points (h, w, 3) of the pixel centres at ``size`` and their validity (depth > 0)."""
    w, h = size
    H, W = obs.depth.shape
    rows, cols = centres(H, h), centres(W, w)  # the pixels ``sample_labels`` reads
    z = sample_labels(obs.depth, size).astype(np.float64)
    K = np.asarray(obs.K, dtype=np.float64)
    x = (cols[None, :] - K[0, 2]) / K[0, 0] * z
    y = (rows[:, None] - K[1, 2]) / K[1, 1] * z
    cam = np.stack([x, y, z, np.ones_like(z)], axis=-1)
    world = cam @ np.asarray(obs.T_world_camera, dtype=np.float64).T
    return world[..., :3], z > 0


class PerceivedScene(SceneState):
    """``SceneState`` whose object and room tables grow from what the network perceives.

    It sets every attribute ``SceneState``'s methods read (tables, lexicon, noise, match caches)
    without its constructor, which builds them from a simulator's metadata. ``config`` is the
    backend's ``LearnedConfig``."""

    def __init__(self, model: LearnedModel, parser: LexicalParser, config, scene_id: str = "scene"):
        self.model = model
        self.config = config
        self.lexicon = parser.lexicon
        self.parser = parser
        self.objects: dict[int, ObjectInfo] = {}
        self.rooms: dict[int, RoomInfo] = {}
        self.room_names: set[str] = set()
        categories = model.classes["category"][1:]
        self.noise = PerceptionNoise(NoiseConfig(), scene_id, categories)
        self.scene_categories = {self.lexicon.canonical_object(c) or c for c in categories}
        self.metadata = SceneMetadata(scene_id=scene_id, bounds=np.zeros((3, 2)))
        self._objects: list[_Track] = []
        self._rooms: list[_Track] = []
        self._views: dict[tuple, tuple[ViewFacts, ViewPrediction]] = {}
        self._maps: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._last = None
        self._n_wall = sum(1 for c in model.classes["surface"] if c.startswith("wall "))
        self._match = lru_cache(maxsize=4096)(self._match_uncached)
        self._room_match = lru_cache(maxsize=1024)(self._room_match_uncached)

    # ------------------------------------------------------------------------- per view
    def prediction(self, obs: Observation) -> ViewPrediction:
        """The network's output for ``obs`` (computed once per view)."""
        return self._view(obs)[1]

    def _facts(self, obs: Observation) -> ViewFacts:
        return self._view(obs)[0]

    def confirmed_ids(self) -> set[int]:
        """The ids of the perceived objects seen in at least ``min_object_views`` views (those
        the views' facts count; ``objects`` also holds the ones still waiting)."""
        return {t.id for t in self._objects if len(t.views) >= self.config.min_object_views}

    def label_maps(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) perceived object ids (0: none) and perceived room ids (-1: none) of ``obs``,
        nearest-neighbour upsampled from the network's input size. Objects not yet confirmed
        (``min_object_views``) have their ids here but are in no view's facts."""
        self._view(obs)
        objects, rooms = self._maps[self._key(obs)]
        return _upsample_nearest(objects, obs.depth.shape), _upsample_nearest(rooms, obs.depth.shape)

    @staticmethod
    def _key(obs: Observation) -> tuple:
        return (*view_key(obs.pose), round(float(obs.T_world_camera[2, 3]) * 100))

    def _view(self, obs: Observation) -> tuple[ViewFacts, ViewPrediction]:
        key = self._key(obs)
        if key not in self._views:
            pred = self.model.predict(obs.rgb, obs.depth)
            self._views[key] = (self._perceive(obs, pred, key), pred)
        return self._views[key]

    def _perceive(self, obs: Observation, pred: ViewPrediction, key) -> ViewFacts:
        cfg = self.config
        size = self.model.size
        shape = (size[1], size[0])
        n_pixels = shape[0] * shape[1]
        points, valid = backproject(obs, size)
        cat = upsample(pred.category_map(), shape)
        room_map = upsample(pred.room_map(), shape)
        room_names = self.model.classes["room"]
        surface_probs = upsample(pred.surface, shape)
        surface_map = surface_probs.argmax(axis=0)
        object_ids = np.zeros(shape, np.int16)  # kept per view: small ids, small arrays
        room_id_map = np.full(shape, -1, np.int16)
        # Rooms in view: each predicted type with enough pixels joins or starts a perceived room.
        room_ids: dict[int, int] = {}
        rooms: dict[int, int] = {}
        for label, n in enumerate(np.bincount(room_map.ravel(), minlength=len(room_names))):
            if label == 0 or n / n_pixels < cfg.min_room_fraction:
                continue
            mask = (room_map == label) & valid
            if mask.sum() < 10:
                continue
            track = self._join(self._rooms, room_names[label], points[mask], cfg.room_merge_m, 0.0)
            track.add(points[mask], float(n))
            self._add_surfaces(track, surface_probs, surface_map, room_map == label)
            room_ids[label] = track.id
            room_id_map[room_map == label] = track.id
            rooms[track.id] = rooms.get(track.id, 0) + int(n)
            self._publish_room(track)
        # Objects in view: connected segments per category.
        objects: dict[int, int] = {}
        names = self.model.classes["category"]
        color = upsample(pred.color, shape)
        state = upsample(pred.state, shape)
        for label in np.unique(cat).tolist():
            if label == 0:
                continue
            segments, n_seg = ndimage.label(cat == label)
            for s in range(1, n_seg + 1):
                mask = segments == s
                n = int(mask.sum())
                if n / n_pixels < cfg.min_segment_fraction:
                    continue
                good = mask & valid
                if good.sum() < 3:
                    continue
                pts = points[good]
                extent = float(np.ptp(pts[:, :2], axis=0).max())
                track = self._join(
                    self._objects, names[label], pts, cfg.object_merge_m, cfg.extent_merge_factor, extent
                )
                room_label = int(
                    np.bincount(room_map[mask].ravel(), minlength=len(room_names))[1:].argmax() + 1
                )
                track.add(
                    pts,
                    float(n),
                    color[1:, mask].mean(axis=1),
                    state[:, mask].mean(axis=1),
                    room_ids.get(room_label),
                )
                self._count(track, objects, n, key)
                self._publish_object(track)
                object_ids[mask] = track.id
        self._maps[key] = (object_ids, room_id_map)
        return ViewFacts(n_pixels, objects, rooms, key[:3])

    def _count(self, track: _Track, objects: dict[int, int], n: int, key) -> None:
        """Count the segment in the view's objects once the object was seen in
        ``min_object_views`` distinct views; until then its sightings wait (a one-view blob is
        more often a mistake than an object), and are added to their views when it is confirmed."""
        track.views.add(key)
        if len(track.views) < self.config.min_object_views:
            track.pending.append((objects, n))
            return
        for counts, m in track.pending:
            counts[track.id] = counts.get(track.id, 0) + m
        track.pending.clear()
        objects[track.id] = objects.get(track.id, 0) + n

    def _join(
        self,
        tracks: list[_Track],
        label: str,
        pts: np.ndarray,
        merge_m: float,
        factor: float,
        extent: float = 0.0,
    ) -> _Track:
        centre = pts.mean(axis=0)[:2]
        best, best_d = None, np.inf
        for t in tracks:
            if t.label != label:
                continue
            radius = max(merge_m, factor * max(extent, float(t.size[:2].max())))
            d = float(np.hypot(*(t.centre[:2] - centre)))
            if d <= radius and d < best_d:
                best, best_d = t, d
        if best is None:
            best = _Track(len(tracks) + 1, label)
            tracks.append(best)
        return best

    def _add_surfaces(self, t: _Track, probs: np.ndarray, labels: np.ndarray, in_room: np.ndarray) -> None:
        """Accumulate the wall-paint and floor-finish probabilities of the room's wall and floor
        pixels (those the surface head gives a wall or a floor class)."""
        walls = slice(1, 1 + self._n_wall)
        floors = slice(1 + self._n_wall, probs.shape[0])
        for attr, classes in (("wall", walls), ("floor", floors)):
            mask = in_room & (labels >= classes.start) & (labels < classes.stop)
            if mask.sum() >= 5:
                setattr(t, attr, _accumulate(getattr(t, attr), probs[classes, mask].sum(axis=1)))

    def _publish_room(self, t: _Track) -> None:
        (x0, y0), (x1, y1) = t.low[:2], t.high[:2]
        names = self.model.classes["surface"]
        wall = names[1 + int(t.wall.argmax())].removeprefix("wall ") if t.wall is not None else None
        floor = None
        if t.floor is not None:
            floor = names[1 + self._n_wall + int(t.floor.argmax())].removeprefix("floor ")
        polygon = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        self.rooms[t.id] = RoomInfo(t.id, t.label, t.label, polygon, floor_color=floor, wall_color=wall)
        self.room_names.add(t.label)

    def _publish_object(self, t: _Track) -> None:
        colors = self.model.classes["color"][1:]
        states = self.model.classes["state"]
        color = colors[int(t.color.argmax())] if t.color is not None else None
        state = None
        if t.state is not None and t.state[1:].sum() > t.state[0]:  # the state head says it has one
            state = states[1 + int(t.state[1:].argmax())]
        room = max(t.room_votes, key=lambda r: (t.room_votes[r], -r)) if t.room_votes else -1
        sx, sy, sz = (float(v) for v in t.size)
        self.objects[t.id] = ObjectInfo(
            t.id, t.label, room, tuple(float(v) for v in t.centre), (sx, sy, sz), color=color, state=state
        )
