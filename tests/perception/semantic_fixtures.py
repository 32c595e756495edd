"""A small hand-built scene and synthetic label-image views for the semantic backend's tests."""

from __future__ import annotations

import numpy as np

from fasteqa.records import MemoryItem
from fasteqa.types import ObjectInfo, Observation, Pose, RoomInfo, SceneMetadata

H, W = 48, 64


def _square(x0: float, y0: float, x1: float, y1: float) -> tuple[tuple[float, float], ...]:
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


ROOMS = (
    RoomInfo(1, "bedroom", "master bedroom", _square(0, 0, 4, 4), "beige", "white"),
    RoomInfo(2, "bedroom", "guest bedroom", _square(4, 0, 8, 4), "brown", "blue"),
    RoomInfo(3, "kitchen", "kitchen", _square(0, 4, 4, 8), "gray", "white"),
    RoomInfo(4, "living room", "living room", _square(4, 4, 8, 8), "brown", "green"),
    RoomInfo(5, "bathroom", "bathroom", _square(8, 0, 10, 4), "white", "blue"),
)

OBJECTS = (
    ObjectInfo(1, "bed", 1, (2.0, 2.0, 0.3), (2.0, 1.8, 0.6), color="white"),
    ObjectInfo(2, "bed", 2, (6.0, 2.0, 0.3), (1.9, 0.9, 0.5), color="blue"),
    ObjectInfo(3, "lamp", 1, (2.0, 3.2, 0.8), (0.3, 0.3, 0.5), color="yellow", state="on"),
    ObjectInfo(4, "chair", 3, (1.0, 5.0, 0.45), (0.5, 0.5, 0.9), color="brown"),
    ObjectInfo(5, "chair", 3, (1.8, 5.0, 0.45), (0.5, 0.5, 0.9), color="brown"),
    ObjectInfo(6, "chair", 3, (2.6, 5.0, 0.45), (0.5, 0.5, 0.9), color="brown"),
    ObjectInfo(7, "sofa", 4, (6.0, 7.0, 0.4), (2.2, 0.9, 0.8), color="red"),
    ObjectInfo(8, "armchair", 4, (7.2, 6.0, 0.4), (0.9, 0.9, 0.8), color="red"),
    ObjectInfo(9, "tv", 4, (6.0, 4.3, 1.0), (1.2, 0.1, 0.7), color="black", state="off"),
    ObjectInfo(10, "bathtub", 5, (9.0, 1.0, 0.3), (1.7, 0.8, 0.6), color="white"),
    ObjectInfo(11, "toilet", 5, (9.0, 3.0, 0.4), (0.4, 0.7, 0.8), color="white"),
    ObjectInfo(12, "nightstand", 1, (3.3, 2.0, 0.3), (0.5, 0.4, 0.6), color="brown"),
    ObjectInfo(13, "plant", 4, (7.5, 7.5, 0.5), (0.4, 0.4, 1.0), color="green"),
    ObjectInfo(14, "stove", 3, (3.5, 7.5, 0.45), (0.6, 0.6, 0.9), color="gray"),
)

CATEGORIES = ("background", "wall", "floor", "ceiling", "door") + tuple(sorted({o.category for o in OBJECTS}))


def scene(extra_objects: tuple[ObjectInfo, ...] = ()) -> SceneMetadata:
    """The test scene; ``extra_objects`` adds objects (e.g. to show they change nothing unseen)."""
    return SceneMetadata(
        scene_id="test:1",
        bounds=np.array([[0.0, 10.0], [0.0, 8.0], [0.0, 2.5]]),
        rooms=ROOMS,
        objects=OBJECTS + extra_objects,
        categories=CATEGORIES,
    )


def view(
    rooms: tuple[int, ...],
    objects: tuple[int, ...] = (),
    pose: Pose | None = None,
    object_px: int = 10,
    metadata: SceneMetadata | None = None,
) -> Observation:
    """A view whose columns are split into bands, one per room in ``rooms``; each object is an
    ``object_px`` square in its room's band (objects of rooms not listed get a band too)."""
    metadata = metadata or scene()
    by_id = {o.id: o for o in metadata.objects}
    bands = list(rooms)
    for oid in objects:
        if by_id[oid].room_id not in bands:
            bands.append(by_id[oid].room_id)
    room = np.full((H, W), -1, dtype=np.int32)
    instance = np.zeros((H, W), dtype=np.int32)
    semantic = np.zeros((H, W), dtype=np.int32)
    edges = np.linspace(0, W, len(bands) + 1).astype(int)
    room[: H // 6] = -1  # a strip of nothing (outside) at the top
    for k, rid in enumerate(bands):
        room[H // 6 :, edges[k] : edges[k + 1]] = rid
    slot: dict[int, int] = {}
    for oid in objects:
        o = by_id[oid]
        k = bands.index(o.room_id)
        n = slot.get(k, 0)
        slot[k] = n + 1
        r0 = H // 6 + 2 + (n // 2) * (object_px + 1)
        c0 = edges[k] + 1 + (n % 2) * (object_px + 1)
        instance[r0 : r0 + object_px, c0 : c0 + object_px] = oid
        cats = metadata.categories
        semantic[r0 : r0 + object_px, c0 : c0 + object_px] = (
            cats.index(o.category) if o.category in cats else 0
        )
        room[r0 : r0 + object_px, c0 : c0 + object_px] = o.room_id
    pose = pose or Pose(float(len(objects)), float(sum(objects) % 7), 0.1 * sum(rooms))
    T = np.eye(4)
    T[:2, 3] = pose.x, pose.y
    K = np.array([[W / 2, 0, W / 2], [0, W / 2, H / 2], [0, 0, 1.0]])
    return Observation(
        rgb=np.zeros((H, W, 3), np.uint8),
        depth=np.ones((H, W), np.float32),
        T_world_camera=T,
        K=K,
        pose=pose,
        instance=instance,
        semantic=semantic,
        room=room,
    )


def memory(*views: Observation) -> list[MemoryItem]:
    """Memory items for the views (target 0, one step each)."""
    return [MemoryItem(0, step, obs, 0.5, 0.5, 0.5) for step, obs in enumerate(views)]


def spread(obs_list: list[Observation]) -> list[Observation]:
    """The same views, each at a different pose (distinct views)."""
    out = []
    for k, o in enumerate(obs_list):
        out.append(
            Observation(
                o.rgb,
                o.depth,
                o.T_world_camera,
                o.K,
                Pose(0.5 * k, 0.3 * k, 0.7 * k),
                o.instance,
                o.semantic,
                o.room,
            )
        )
    return out
