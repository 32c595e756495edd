"""Frozen dataclasses passed between stages.

Frames and units (docs/formats.md §1): world frame z-up, metres, right-handed; yaw about +z with 0 = +x.
``T_world_camera`` is a 4x4 camera-to-world matrix in the OpenCV camera convention (x right, y down,
z forward). Depth is z-depth in metres (float32), 0 where nothing was hit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Question types the parser and the reasoners know (ParsedQuestion.question_type).
QUESTION_TYPES = (
    "count",
    "existence",
    "location",
    "state",
    "identification",
    "attribute",
    "comparison",
    "other",
)

# The room types FAST-EQA reasons about: the procedural houses are built from these, and they are
# the default room vocabulary R of the perception backends.
ROOM_TYPES = (
    "hallway",
    "entryway",
    "living room",
    "dining room",
    "kitchen",
    "bedroom",
    "bathroom",
    "home office",
    "laundry room",
    "storage room",
    "gym",
    "garage",
)

# Multiple-choice options are lettered A, B, C, ... in order (prompts, answers, reports).
CHOICE_LETTERS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"


def choice_letter(index: int) -> str:
    """The letter of option ``index`` (0 -> "A")."""
    return CHOICE_LETTERS[index]


def format_choices(choices: tuple[str, ...] | list[str] | None, sep: str = "  ") -> str:
    """ "A. first  B. second ..." (empty for open questions)."""
    return sep.join(f"{choice_letter(i)}. {c}" for i, c in enumerate(choices or ()))


@dataclass(frozen=True)
class Pose:
    """Agent pose on the floor: position (x, y) in metres, world frame, and yaw in radians."""

    x: float
    y: float
    yaw_rad: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y], dtype=np.float64)

    def distance_to(self, other: Pose) -> float:
        return math.hypot(self.x - other.x, self.y - other.y)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a W x H image, in pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> Intrinsics:
        """fx = fy = (W/2)/tan(hfov/2), principal point at the image centre (docs/formats.md §1)."""
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, f, f, width / 2.0, height / 2.0)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class Observation:
    """One RGB-D frame with optional ground-truth label images.

    rgb: (H, W, 3) uint8. depth: (H, W) float32, metres, 0 = no hit.
    instance: (H, W) int32 object id (``ObjectInfo.id``), 0 = no object (walls, floor, ceiling).
    semantic: (H, W) int32 index into ``SceneMetadata.categories``.
    room: (H, W) int32 room id (``RoomInfo.id``), -1 = outside any room.
    T_world_camera: (4, 4) float64. K: (3, 3) float64. pose: the agent's pose when it was taken.
    Label images are None where a backend cannot provide them.
    caption: a short text description of the view (the ``captioner`` role's), set by the agent
    when a role works from captions instead of pixels; None otherwise. Downsampled copies keep it.
    """

    rgb: np.ndarray
    depth: np.ndarray
    T_world_camera: np.ndarray
    K: np.ndarray
    pose: Pose
    instance: np.ndarray | None = None
    semantic: np.ndarray | None = None
    room: np.ndarray | None = None
    caption: str | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.depth.shape[0]), int(self.depth.shape[1])

    @property
    def hfov_rad(self) -> float:
        """The horizontal field of view, from K and the image width."""
        return 2.0 * math.atan2(self.depth.shape[1] / 2.0, float(self.K[0, 0]))

    def downsampled(self, factor: int) -> Observation:
        """Every ``factor``-th pixel (nearest neighbour, so label images stay valid); K scaled."""
        if factor <= 1:
            return self
        s = slice(None, None, factor)
        K = self.K.copy()
        K[0, :] /= factor
        K[1, :] /= factor

        def sub(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else np.ascontiguousarray(a[s, s])

        return Observation(
            rgb=sub(self.rgb),
            depth=sub(self.depth),
            T_world_camera=self.T_world_camera.copy(),
            K=K,
            pose=self.pose,
            instance=sub(self.instance),
            semantic=sub(self.semantic),
            room=sub(self.room),
            caption=self.caption,
        )


# ----------------------------------------------------------------------------- scene metadata


@dataclass(frozen=True)
class RoomInfo:
    """A room: id, type from the room vocabulary ("bedroom"), display name ("master bedroom")."""

    id: int
    type: str
    name: str
    polygon: tuple[tuple[float, float], ...]
    floor_color: str | None = None
    wall_color: str | None = None

    @property
    def area_m2(self) -> float:
        p = np.asarray(self.polygon, dtype=np.float64)
        x, y = p[:, 0], p[:, 1]
        return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)

    @property
    def center(self) -> tuple[float, float]:
        p = np.asarray(self.polygon, dtype=np.float64)
        return float(p[:, 0].mean()), float(p[:, 1].mean())

    def contains(self, x: float, y: float) -> bool:
        """Point-in-polygon test (even-odd rule)."""
        inside = False
        pts = self.polygon
        j = len(pts) - 1
        for i in range(len(pts)):
            xi, yi = pts[i]
            xj, yj = pts[j]
            if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
                inside = not inside
            j = i
        return inside


@dataclass(frozen=True)
class ObjectInfo:
    """A piece of furniture or an object. position is the centre of its bounding box (metres)."""

    id: int
    category: str
    room_id: int
    position: tuple[float, float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0
    color: str | None = None
    state: str | None = None
    model: str | None = None


@dataclass(frozen=True)
class DoorwayInfo:
    """An opening between two rooms; kind is "door" (0.8-1.1 m) or "opening" (open plan)."""

    id: int
    center: tuple[float, float]
    width_m: float
    rooms: tuple[int, int]
    kind: str = "door"
    state: str | None = None  # "open" / "closed" for doors that have a leaf


@dataclass(frozen=True, eq=False)
class NavGrid:
    """Navigability on a regular grid: navigable[i, j] is the cell whose lower-left corner is
    origin + (i, j) * resolution_m (i along x, j along y). Already eroded by the agent radius."""

    navigable: np.ndarray
    origin: tuple[float, float]
    resolution_m: float

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        return (
            int(math.floor((x - self.origin[0]) / self.resolution_m)),
            int(math.floor((y - self.origin[1]) / self.resolution_m)),
        )

    def to_world(self, i: int, j: int) -> tuple[float, float]:
        return (
            self.origin[0] + (i + 0.5) * self.resolution_m,
            self.origin[1] + (j + 0.5) * self.resolution_m,
        )


@dataclass(frozen=True, eq=False)
class SceneMetadata:
    """Ground truth a simulator knows about its scene. Fields it cannot know are empty.

    bounds: (3, 2) float64 array [[xmin, xmax], [ymin, ymax], [zmin, zmax]] in metres.
    categories: semantic id -> category name (index 0 is "background").
    """

    scene_id: str
    bounds: np.ndarray
    rooms: tuple[RoomInfo, ...] = ()
    objects: tuple[ObjectInfo, ...] = ()
    doorways: tuple[DoorwayInfo, ...] = ()
    categories: tuple[str, ...] = ("background",)
    nav_grid: NavGrid | None = None

    def room(self, room_id: int) -> RoomInfo:
        for r in self.rooms:
            if r.id == room_id:
                return r
        raise KeyError(f"no room with id {room_id} in {self.scene_id}")

    def object(self, object_id: int) -> ObjectInfo:
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(f"no object with id {object_id} in {self.scene_id}")

    def room_at(self, x: float, y: float) -> RoomInfo | None:
        for r in self.rooms:
            if r.contains(x, y):
                return r
        return None


# ----------------------------------------------------------------------------- questions


@dataclass(frozen=True)
class HabitatStart:
    """A start pose in habitat's y-up frame: position [x, y, z], rotation quaternion [w, x, y, z]."""

    position: tuple[float, float, float]
    rotation_wxyz: tuple[float, float, float, float]


@dataclass(frozen=True)
class Question:
    """One benchmark question. ``answer`` is a letter for multiple choice, text for open questions."""

    question_id: str
    scene_id: str
    question: str
    choices: tuple[str, ...] | None = None
    answer: str | None = None
    category: str = "other"
    targets: tuple[str, ...] = ()
    rooms: tuple[str, ...] = ()
    init_pose: Pose | None = None
    habitat_start: HabitatStart | None = None
    gt_path_length_m: float | None = None
    evidence: tuple[int, ...] = ()
    extra_answers: tuple[str, ...] = ()
    benchmark: str = "procedural"
    floor: str | None = None
    label: str | None = None  # the benchmark's own category label, verbatim ("Counting")
    generator: int | None = None
    """Version of the procedural house generator the question was made in (a procedural row's
    ``generator``, 1 when the row has none); None for other questions, whose houses follow the
    run's ``house.generator_version``."""

    @property
    def is_multiple_choice(self) -> bool:
        return bool(self.choices)

    def task(self, init_pose: Pose | None = None) -> EpisodeTask:
        """What the agent is given (``init_pose``: the start the simulator resolved, else the
        question's own)."""
        return EpisodeTask(
            self.question_id, self.scene_id, self.question, self.choices, init_pose or self.init_pose
        )

    def ground_truth(self) -> GroundTruth:
        """What only the runner and the metrics see."""
        return GroundTruth(
            self.answer,
            self.category,
            self.targets,
            self.rooms,
            self.evidence,
            self.gt_path_length_m,
            self.extra_answers,
            self.label,
        )


@dataclass(frozen=True)
class EpisodeTask:
    """What the agent receives for one episode: the question as asked, its options, the scene and
    where to start. No answer, evidence or ground-truth path: those stay in ``GroundTruth``."""

    question_id: str
    scene_id: str
    question: str
    choices: tuple[str, ...] | None = None
    init_pose: Pose | None = None
    """Start pose in our world frame (None: the simulator's default start)."""

    @property
    def is_multiple_choice(self) -> bool:
        return bool(self.choices)


@dataclass(frozen=True)
class GroundTruth:
    """The benchmark's answer and annotations of a question (runner and metrics only)."""

    answer: str | None = None
    """A letter for multiple choice, text for open questions."""
    category: str = "other"
    targets: tuple[str, ...] = ()
    rooms: tuple[str, ...] = ()
    evidence: tuple[int, ...] = ()
    """Object ids whose sight answers the question (the simulator's instance ids)."""
    gt_path_length_m: float | None = None
    extra_answers: tuple[str, ...] = ()
    label: str | None = None


@dataclass(frozen=True)
class Target:
    """A visual target: the thing to look for, with a room qualifier when the question has one."""

    name: str
    room: str | None = None

    @property
    def text(self) -> str:
        return f"{self.name} in the {self.room}" if self.room else self.name


@dataclass(frozen=True)
class ParsedQuestion:
    """What the question parser extracts: targets T, relevant room types R and the question type."""

    targets: tuple[Target, ...]
    rooms: tuple[str, ...]
    question_type: str = "other"
    source: str = "lexical"  # which parser produced it ("lexical", a model name, "fallback")
