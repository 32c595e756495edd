"""A procedural house baked for the renderer: walls, floors, ceilings and furniture in one
interleaved vertex buffer with per-room and per-object index ranges, plus the texture atlas.

Object models come in through ``get_mesh(obj) -> mesh.Mesh`` (canonical frame, see mesh.py) and
are scaled to ``ObjectInfo.size_m``, rotated by ``yaw_rad`` and centred on ``position``; their
"main" material takes the object's palette colour (textures kept, modulated), "light" materials
glow when the object is "on", "screen" materials are bright when on and dark when off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fasteqa.errors import SceneError
from fasteqa.sim.procedural.mesh import Mesh, box, triangulate_polygon

# ----------------------------------------------------------------------------- baked house geometry

VERTEX_DTYPE = np.dtype(
    [
        ("pos", "<f4", 3),
        ("normal", "<f4", 3),
        ("uv", "<f4", 2),
        ("color", "<f4", 3),
        ("tile", "<f4", 4),
        ("emissive", "<f4"),
        ("ids", "<i4", 3),
    ]
)
"""One interleaved vertex as the renderer's shader reads it ("3f 3f 2f 3f 4f 1f 3i").

tile: texture rectangle (x0, y0, w, h) in the atlas, w = 0 when untextured; ids: (instance id,
semantic id, room id)."""

ATLAS_CELL_PX = 128


def pack_vertices(positions, normals, uvs, colors, tiles, emissive, ids) -> np.ndarray:
    """Interleave per-vertex arrays (broadcasting per-part constants) into ``VERTEX_DTYPE``."""
    n = len(positions)
    v = np.zeros(n, VERTEX_DTYPE)
    v["pos"] = positions
    v["normal"] = normals
    v["uv"] = uvs
    v["color"] = colors
    v["tile"] = tiles
    v["emissive"] = emissive
    v["ids"] = ids
    return v


class TextureAtlas:
    """Packs textures (h, w, 3) uint8 of at most ``ATLAS_CELL_PX`` per side into one image."""

    def __init__(self) -> None:
        self._tiles: list[np.ndarray] = []
        self._index: dict[int, int] = {}

    def add(self, texture: np.ndarray) -> int:
        key = id(texture)
        if key not in self._index:
            if texture.shape[0] > ATLAS_CELL_PX or texture.shape[1] > ATLAS_CELL_PX:
                raise ValueError(f"texture {texture.shape} larger than {ATLAS_CELL_PX} px")
            self._index[key] = len(self._tiles)
            self._tiles.append(texture)
        return self._index[key]

    def build(self) -> tuple[np.ndarray, list[tuple[float, float, float, float]]]:
        """(atlas (H, W, 3) uint8 with row 0 at texture coordinate t = 0, tile rectangles)."""
        if not self._tiles:
            return np.full((1, 1, 3), 255, np.uint8), []
        cols = int(np.ceil(np.sqrt(len(self._tiles))))
        rows = int(np.ceil(len(self._tiles) / cols))
        atlas = np.zeros((rows * ATLAS_CELL_PX, cols * ATLAS_CELL_PX, 3), np.uint8)
        H, W = atlas.shape[:2]
        rects = []
        for k, tex in enumerate(self._tiles):
            r, c = divmod(k, cols)
            y0, x0 = r * ATLAS_CELL_PX, c * ATLAS_CELL_PX
            h, w = tex.shape[:2]
            atlas[y0 : y0 + h, x0 : x0 + w] = tex[::-1]  # image rows top-down -> t bottom-up
            rects.append((x0 / W, y0 / H, w / W, h / H))
        return atlas, rects


_WALL_EXTERIOR_RGB = (0.8, 0.78, 0.74)
_CEILING_RGB = (0.94, 0.94, 0.92)
_DEFAULT_FLOOR_RGB = (0.6, 0.5, 0.4)
_DEFAULT_WALL_RGB = (0.9, 0.88, 0.84)
_TRIM_RGB = (0.93, 0.92, 0.88)
TRIM_WIDTH_M = 0.06
TRIM_DEPTH_M = 0.015
_LIGHT_ON_RGB = (1.0, 0.93, 0.72)
_SCREEN_ON_RGB = (0.6, 0.78, 1.0)
_SCREEN_OFF_RGB = (0.03, 0.03, 0.04)


@dataclass(frozen=True, eq=False)
class HouseGeometry:
    """A house baked for drawing: one vertex and one index buffer; furniture first, then structure.

    vertices: (N,) VERTEX_DTYPE; indices: (3M,) uint32; atlas: (h, w, 3) uint8. Index ranges are
    (first index, count): room_structure per room id (its floor, ceiling and the wall faces on its
    side), always (structure of rooms the house does not list), exterior (outside wall faces).
    object_ranges: (K, 2) int64 per object; object_rooms: (K,) room id of each (-2 = not in a known
    room: always drawn); object_lo, object_hi: (K, 3) world bounding boxes.
    portals: room id -> list of (box lo (3,), box hi (3,), other room id) for each doorway.
    """

    vertices: np.ndarray
    indices: np.ndarray
    atlas: np.ndarray
    room_structure: dict
    always: tuple[int, int]
    exterior: tuple[int, int]
    object_ranges: np.ndarray
    object_rooms: np.ndarray
    object_lo: np.ndarray
    object_hi: np.ndarray
    portals: dict
    rooms: tuple

    @property
    def n_triangles(self) -> int:
        return int(len(self.indices) // 3)

    def room_at(self, x: float, y: float) -> int | None:
        for r in self.rooms:
            if r.contains(x, y):
                return r.id
        return None

    def draw_ranges(self, objects: np.ndarray | None, rooms=None) -> list[tuple[int, int]]:
        """Merged (first, count) index ranges to draw: the objects where ``objects`` ((K,) bool) is
        True (None = all) and the structure of ``rooms`` (ids; None = all, exterior included)."""
        if objects is None and rooms is None:
            return [(0, len(self.indices))] if len(self.indices) else []
        obj = self.object_ranges if objects is None else self.object_ranges[np.asarray(objects, bool)]
        if rooms is None:
            structure = [*self.room_structure.values(), self.always, self.exterior]
        else:
            structure = [self.room_structure[r] for r in rooms if r in self.room_structure] + [self.always]
        merged: list[list[int]] = []
        # objects (in front of walls) first, then structure in the given room order (nearest first)
        for first, count in sorted(tuple(r) for r in obj) + structure:
            if count == 0:
                continue
            if merged and merged[-1][0] + merged[-1][1] == first:
                merged[-1][1] += count
            else:
                merged.append([int(first), int(count)])
        return [(a, b) for a, b in merged]


class HouseMeshBuilder:
    """Bakes walls, floors, ceilings and furniture of a house into a ``HouseGeometry``.

    palette: colour name -> RGB; get_mesh(obj) -> Mesh gives each object's model (canonical frame).
    """

    def __init__(self, house, palette, get_mesh) -> None:
        self.house = house
        self.palette = palette
        self.get_mesh = get_mesh
        self.semantic = {name: i for i, name in enumerate(house.categories)}
        self.atlas = TextureAtlas()
        self._chunks: dict = {}
        self._room_ids = {r.id for r in house.rooms}
        self._objects: list[tuple[int, np.ndarray, np.ndarray]] = []  # (room id, box lo, box hi)
        self._textured: list[tuple[np.ndarray, np.ndarray]] = []  # (vertex array, texture ids)

    def rgb(self, name: str | None, default) -> np.ndarray:
        if name is None:
            return np.asarray(default, np.float32)
        if name not in self.palette:
            raise SceneError(f"colour {name!r} is not in the palette")
        return np.asarray(self.palette[name], np.float32)

    def sem(self, category: str) -> int:
        if category not in self.semantic:
            raise SceneError(f"category {category!r} is not in house.categories")
        return self.semantic[category]

    def _room_chunk(self, room_id: int):
        """Structure chunk of a room side: its room, "exterior" (-1) or "always" (unknown room)."""
        if room_id < 0:
            return "exterior"
        return ("room", room_id) if room_id in self._room_ids else "always"

    def _add(self, chunk, verts: np.ndarray, faces: np.ndarray) -> None:
        self._chunks.setdefault(chunk, []).append((verts, faces))

    def _quad(self, chunk, corners, normal, rgb, ids) -> None:
        corners = np.asarray(corners, np.float32)
        v = pack_vertices(corners, normal, 0.0, rgb, 0.0, 0.0, ids)
        self._add(chunk, v, np.array([[0, 1, 2], [0, 2, 3]], np.int32))

    def add_wall(self, w) -> None:
        p0, p1 = np.asarray(w.p0, np.float64), np.asarray(w.p1, np.float64)
        length = float(np.linalg.norm(p1 - p0))
        if length < 1e-6 or w.z1 <= w.z0:
            return
        d = (p1 - p0) / length
        nl = np.array([-d[1], d[0]])
        h = w.thickness_m / 2.0
        rgbs = [
            self.rgb(c, _DEFAULT_WALL_RGB) if r >= 0 else np.asarray(_WALL_EXTERIOR_RGB, np.float32)
            for c, r in zip(w.colors, w.rooms, strict=True)
        ]
        wall = self.sem("wall")
        z0, z1 = w.z0, w.z1

        def q(a, b, za, zb):
            return [(*a, za), (*b, za), (*b, zb), (*a, zb)]

        for side, sign in ((0, 1.0), (1, -1.0)):
            off = sign * h * nl
            self._quad(
                self._room_chunk(w.rooms[side]),
                q(p0 + off, p1 + off, z0, z1),
                (*(sign * nl), 0.0),
                rgbs[side],
                (0, wall, w.rooms[side]),
            )
        k = 0 if w.rooms[0] >= 0 else 1
        cap_rgb, cap_room = rgbs[k], w.rooms[k]
        cap = self._room_chunk(cap_room)
        for p, s in ((p0, -1.0), (p1, 1.0)):
            self._quad(cap, q(p + h * nl, p - h * nl, z0, z1), (*(s * d), 0.0), cap_rgb, (0, wall, cap_room))
        corners = [p0 + h * nl, p1 + h * nl, p1 - h * nl, p0 - h * nl]
        if z1 < self.house.wall_height_m - 1e-3:
            self._quad(cap, [(*c, z1) for c in corners], (0, 0, 1.0), cap_rgb, (0, wall, cap_room))
        if z0 > 1e-3:
            self._quad(cap, [(*c, z0) for c in corners], (0, 0, -1.0), cap_rgb, (0, wall, cap_room))

    def add_room_surfaces(self, room) -> None:
        poly = np.asarray(room.polygon, np.float64)
        faces = triangulate_polygon(poly)
        n = len(poly)
        for z, normal, rgb, cat in (
            (0.0, (0, 0, 1.0), self.rgb(room.floor_color, _DEFAULT_FLOOR_RGB), "floor"),
            (self.house.wall_height_m, (0, 0, -1.0), np.asarray(_CEILING_RGB, np.float32), "ceiling"),
        ):
            pos = np.column_stack([poly, np.full(n, z)]).astype(np.float32)
            v = pack_vertices(pos, normal, pos[:, :2], rgb, 0.0, 0.0, (0, self.sem(cat), room.id))
            self._add(self._room_chunk(room.id), v, faces)

    def add_object(self, obj) -> None:
        mesh: Mesh = self.get_mesh(obj)
        size = np.asarray(obj.size_m, np.float64)
        c, s = np.cos(obj.yaw_rad), np.sin(obj.yaw_rad)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        local = mesh.positions.astype(np.float64) * size - np.array([0.0, 0.0, size[2] / 2.0])
        pos = local @ R.T + np.asarray(obj.position, np.float64)
        nrm = (mesh.normals.astype(np.float64) / np.maximum(size, 1e-6)) @ R.T
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        tint = self.rgb(obj.color, (0.5, 0.5, 0.5)) if obj.color is not None else None
        on = obj.state == "on"
        mat_rgb = np.zeros((len(mesh.materials), 3), np.float32)
        mat_emissive = np.zeros(len(mesh.materials), np.float32)
        mat_tex = np.full(len(mesh.materials), -1, np.int64)
        for i, m in enumerate(mesh.materials):
            rgb = np.asarray(m.color, np.float32)
            tinted = tint is not None and m.role in ("main", "light")
            if tinted:
                rgb = tint
            if m.texture is not None:
                mat_tex[i] = self.atlas.add(m.texture)
                mean = np.maximum(m.texture.reshape(-1, 3).mean(0) / 255.0, 0.05)
                rgb = np.clip(rgb / mean, 0.0, 3.0) if tinted else np.ones(3)
            if m.role == "light" and on:
                rgb, mat_emissive[i] = 0.3 * rgb + 0.7 * np.asarray(_LIGHT_ON_RGB), 1.0
                mat_tex[i] = -1
            elif m.role == "screen":
                rgb = np.asarray(_SCREEN_ON_RGB if on else _SCREEN_OFF_RGB, np.float32)
                mat_emissive[i] = 1.0 if on else 0.0
                mat_tex[i] = -1
            mat_rgb[i] = rgb
        vm = mesh.vertex_material
        v = pack_vertices(
            pos.astype(np.float32),
            nrm.astype(np.float32),
            mesh.uvs,
            mat_rgb[vm],
            0.0,
            mat_emissive[vm],
            (obj.id, self.sem(obj.category), obj.room_id),
        )
        self._textured.append((v, mat_tex[vm]))
        known = any(r.id == obj.room_id for r in self.house.rooms)
        self._objects.append((obj.room_id if known else -2, pos.min(0), pos.max(0)))
        self._add(("object", len(self._objects) - 1), v, mesh.faces)

    def add_door_frame(self, door) -> None:
        """Trim around a door opening on both wall faces (semantic "door"), if its lintel is found."""
        c = np.asarray(door.center, np.float64)
        for w in self.house.walls:
            p0, p1 = np.asarray(w.p0, np.float64), np.asarray(w.p1, np.float64)
            length = float(np.linalg.norm(p1 - p0))
            if w.z0 < 0.5 or length < 1e-6:
                continue
            d = (p1 - p0) / length
            s = float(np.dot(c - p0, d))
            if (
                not -1e-3 <= s <= length + 1e-3
                or abs(d[0] * (c - p0)[1] - d[1] * (c - p0)[0]) > w.thickness_m
            ):
                continue
            nl = np.array([-d[1], d[0]])
            half, tw, td, top = door.width_m / 2.0, TRIM_WIDTH_M, TRIM_DEPTH_M, w.z0
            pieces = [
                ((-half - tw, 0.0), (-half, top + tw)),
                ((half, 0.0), (half + tw, top + tw)),
                ((-half - tw, top), (half + tw, top + tw)),
            ]  # (u0, z0), (u1, z1) along the wall
            for side, sign in ((0, 1.0), (1, -1.0)):
                if w.rooms[side] < 0:
                    continue
                v0 = sign * w.thickness_m / 2.0
                for (u0, z0), (u1, z1) in pieces:
                    pos, nrm, faces = box(
                        (u0, min(v0, v0 + sign * td), z0), (u1, max(v0, v0 + sign * td), z1)
                    )
                    world = c + pos[:, :1] * d + pos[:, 1:2] * nl
                    wn = nrm[:, :1] * d + nrm[:, 1:2] * nl
                    v = pack_vertices(
                        np.column_stack([world, pos[:, 2]]),
                        np.column_stack([wn, nrm[:, 2]]),
                        0.0,
                        _TRIM_RGB,
                        0.0,
                        0.0,
                        (0, self.sem("door"), w.rooms[side]),
                    )
                    self._add(self._room_chunk(w.rooms[side]), v, faces)
            return

    def add_portals(self) -> dict:
        portals: dict = {}
        hgt = self.house.wall_height_m
        for d in self.house.doorways:
            half = d.width_m / 2.0 + 0.2
            lo = np.array([d.center[0] - half, d.center[1] - half, 0.0])
            hi = np.array([d.center[0] + half, d.center[1] + half, hgt])
            a, b = d.rooms
            portals.setdefault(a, []).append((lo, hi, b))
            portals.setdefault(b, []).append((lo, hi, a))
        return portals

    def build(self) -> HouseGeometry:
        house = self.house
        for w in house.walls:
            self.add_wall(w)
        for r in house.rooms:
            self.add_room_surfaces(r)
        for d in house.doorways:
            if d.kind == "door":
                self.add_door_frame(d)
        for o in house.objects:
            self.add_object(o)
        atlas, rects = self.atlas.build()
        for v, tex in self._textured:  # fill atlas rectangles now that the atlas is packed
            has = tex >= 0
            if np.any(has):
                v["tile"][has] = np.asarray(rects, np.float32)[tex[has]]
        # furniture first, then the structure behind it: early depth rejection skips hidden wall pixels
        rooms = [("room", r.id) for r in house.rooms]
        order = [("object", k) for k in range(len(self._objects))] + rooms + ["always", "exterior"]
        verts, idx, spans, n_vert, n_idx = [], [], {}, 0, 0
        for key in order:
            first = n_idx
            for v, f in self._chunks.get(key, []):
                verts.append(v)
                idx.append((f + n_vert).astype(np.uint32).ravel())
                n_vert += len(v)
                n_idx += f.size
            spans[key] = (first, n_idx - first)
        k = len(self._objects)
        return HouseGeometry(
            vertices=np.concatenate(verts) if verts else np.zeros(0, VERTEX_DTYPE),
            indices=np.concatenate(idx) if idx else np.zeros(0, np.uint32),
            atlas=atlas,
            room_structure={r.id: spans[("room", r.id)] for r in house.rooms},
            always=spans["always"],
            exterior=spans["exterior"],
            object_ranges=np.array([spans[("object", i)] for i in range(k)], np.int64).reshape(k, 2),
            object_rooms=np.array([o[0] for o in self._objects], np.int64),
            object_lo=np.array([o[1] for o in self._objects], np.float64).reshape(k, 3),
            object_hi=np.array([o[2] for o in self._objects], np.float64).reshape(k, 3),
            portals=self.add_portals(),
            rooms=tuple(house.rooms),
        )
