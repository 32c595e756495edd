"""Triangle meshes for the renderer: the ``Mesh`` type shared by the asset models and the
primitive shapes, and simple shape generators (boxes, cylinders, polygons).

Object-local frame of a model ("canonical frame"): the model fills the unit box
x, y in [-0.5, 0.5], z in [0, 1]; it faces +x (its front, e.g. a TV screen or the seat side of a
sofa, looks along +x) and stands on z = 0. The renderer scales it to ``ObjectInfo.size_m``
(local x, y, z extents), rotates it by ``yaw_rad`` about +z and puts its box centre at
``ObjectInfo.position``; so an object with yaw 0 faces world +x (as placement.py places them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Material roles: "main" takes the object's palette colour; "light" glows when the object is
# "on" (lamp shades, bulbs); "screen" is dark when off and bright when on; "other" keeps its colour.
ROLES = ("main", "other", "light", "screen")


@dataclass(frozen=True, eq=False)
class Material:
    """A surface material: diffuse colour (RGB floats 0..1), optional texture (h, w, 3) uint8."""

    name: str
    color: tuple[float, float, float]
    role: str = "other"
    texture: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Mesh:
    """An indexed triangle mesh whose every vertex belongs to exactly one material.

    positions, normals: (N, 3) float32; uvs: (N, 2) float32 (texture coordinates, may repeat
    beyond 0..1); faces: (M, 3) int32 vertex indices; vertex_material: (N,) int32 index into
    ``materials``.
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    vertex_material: np.ndarray
    materials: tuple[Material, ...]

    @property
    def n_triangles(self) -> int:
        return int(self.faces.shape[0])


# ----------------------------------------------------------------------------- shape generators

_BOX_FACES = (  # (normal axis, sign) per face; winding is not relied on (two-sided lighting)
    (0, 1.0),
    (0, -1.0),
    (1, 1.0),
    (1, -1.0),
    (2, 1.0),
    (2, -1.0),
)


def box(lo, hi, skip: tuple[int, ...] = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An axis-aligned box [lo, hi]: (positions (24, 3), normals (24, 3), faces (12, 3)).

    skip: indices into the face order (+x, -x, +y, -y, +z, -z) of faces to leave out.
    """
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    pos, nrm, faces = [], [], []
    for k, (axis, sign) in enumerate(_BOX_FACES):
        if k in skip:
            continue
        a, b = [i for i in range(3) if i != axis]
        if sign < 0:
            a, b = b, a
        corners = []
        for ua, ub in ((0, 0), (1, 0), (1, 1), (0, 1)):
            p = np.empty(3)
            p[axis] = hi[axis] if sign > 0 else lo[axis]
            p[a] = hi[a] if ua else lo[a]
            p[b] = hi[b] if ub else lo[b]
            corners.append(p)
        n0 = len(pos)
        pos.extend(corners)
        n = np.zeros(3)
        n[axis] = sign
        nrm.extend([n] * 4)
        faces.extend([(n0, n0 + 1, n0 + 2), (n0, n0 + 2, n0 + 3)])
    return (np.asarray(pos, np.float32), np.asarray(nrm, np.float32), np.asarray(faces, np.int32))


def cylinder(center, radius, half_length: float, axis: int = 2, segments: int = 12):
    """A closed cylinder (elliptic if radius is a pair) along ``axis`` centred at ``center``."""
    c = np.asarray(center, np.float64)
    ra, rb = (radius, radius) if np.isscalar(radius) else radius
    a, b = [i for i in range(3) if i != axis]
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.zeros((segments, 3))
    ring[:, a] = ra * np.cos(t)
    ring[:, b] = rb * np.sin(t)
    side_n = np.zeros((segments, 3))
    side_n[:, a] = np.cos(t) / max(ra, 1e-9)
    side_n[:, b] = np.sin(t) / max(rb, 1e-9)
    side_n /= np.linalg.norm(side_n, axis=1, keepdims=True)
    top = ring.copy()
    top[:, axis] += half_length
    bot = ring.copy()
    bot[:, axis] -= half_length
    up = np.zeros(3)
    up[axis] = 1.0
    i = np.arange(segments)
    j = (i + 1) % segments
    side_faces = np.concatenate(
        [np.stack([i, j, segments + j], 1), np.stack([i, segments + j, segments + i], 1)]
    )
    cap_top = np.stack([np.full(segments - 2, 0), np.arange(1, segments - 1), np.arange(2, segments)], 1)
    cap_bot = cap_top[:, ::-1]
    pos = np.concatenate([bot, top, top, bot]) + c
    nrm = np.concatenate([side_n, side_n, np.tile(up, (segments, 1)), np.tile(-up, (segments, 1))])
    faces = np.concatenate([side_faces, cap_top + 2 * segments, cap_bot + 3 * segments])
    return pos.astype(np.float32), nrm.astype(np.float32), faces.astype(np.int32)


def triangulate_polygon(points) -> np.ndarray:
    """Ear-clipping triangulation of a simple polygon (K, 2) in either orientation: faces (K-2, 3)."""
    p = np.asarray(points, np.float64)
    idx = list(range(len(p)))
    area = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    if area < 0:
        idx.reverse()
    faces = []

    def cross(o, a, b):
        return (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])

    guard = 0
    while len(idx) > 3 and guard < 10 * len(p) ** 2:
        guard += 1
        n = len(idx)
        for k in range(n):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % n]
            if cross(i0, i1, i2) <= 1e-12:
                continue
            inside = any(
                cross(i0, i1, q) >= 0 and cross(i1, i2, q) >= 0 and cross(i2, i0, q) >= 0
                for q in idx
                if q not in (i0, i1, i2)
            )
            if not inside:
                faces.append((i0, i1, i2))
                idx.pop(k)
                break
        else:  # degenerate (collinear) remainder: fan it
            break
    for k in range(1, len(idx) - 1):
        faces.append((idx[0], idx[k], idx[k + 1]))
    return np.asarray(faces, np.int32).reshape(-1, 3)


class MeshBuilder:
    """Accumulates parts with a material each and returns one ``Mesh``."""

    def __init__(self) -> None:
        self._parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []
        self._materials: list[Material] = []
        self._index: dict[str, int] = {}

    def material(self, name: str, color, role: str = "other") -> int:
        if name not in self._index:
            self._index[name] = len(self._materials)
            self._materials.append(Material(name, tuple(float(c) for c in color), role))
        return self._index[name]

    def add(self, part: tuple[np.ndarray, np.ndarray, np.ndarray], material: int) -> None:
        self._parts.append((*part, material))

    def build(self) -> Mesh:
        pos, nrm, faces, mats = [], [], [], []
        n = 0
        for p, nr, f, m in self._parts:
            pos.append(p)
            nrm.append(nr)
            faces.append(f + n)
            mats.append(np.full(len(p), m, np.int32))
            n += len(p)
        positions = np.concatenate(pos).astype(np.float32)
        return Mesh(
            positions=positions,
            normals=np.concatenate(nrm).astype(np.float32),
            uvs=np.zeros((len(positions), 2), np.float32),
            faces=np.concatenate(faces).astype(np.int32),
            vertex_material=np.concatenate(mats),
            materials=tuple(self._materials),
        )
