"""TEST DOUBLE for ``habitat_sim``: implements only the calls fasteqa.sim.habitat makes, with
habitat's conventions (y-up; agent faces -z; OpenGL camera looking along -z; sensor ``orientation``
applied as rotateX, rotateY, rotateZ; ``resolution`` = [H, W]; ``hfov`` in degrees; AgentState
rotation arrays in (x, y, z, w) order, returned as quaternion objects with .w .x .y .z).

It is NOT habitat-sim. Its "scene files" are JSON written by the tests:
- ``<id>.basis.glb``: {"boxes": [{"min": [x, y, z], "max": [...], "semantic_id": n, "color": [r, g, b]}]}
  in habitat coordinates; rendering ray-casts these boxes.
- ``<id>.basis.navmesh``: {"walkable": [[x0, z0, x1, z1, y], ...]} axis-aligned walkable rectangles.
- ``<id>.semantic.txt``: HM3D's format (``id,HEX,"category",region``), read only when the
  configuration names an existing scene dataset config, as habitat loads HM3D semantics.
Its geometry code is written independently of fasteqa's frame conversions, so tests that compare
rendered depth with the known boxes check those conversions end to end.
"""

from __future__ import annotations

import heapq
import json
import math
import re
import sys
import types
from enum import Enum
from pathlib import Path

import numpy as np

IS_FAKE = True


class SensorType(Enum):
    COLOR = 2
    DEPTH = 3
    SEMANTIC = 5


class SensorSubType(Enum):
    PINHOLE = 2


class CameraSensorSpec:
    def __init__(self):
        self.uuid = ""
        self.sensor_type = SensorType.COLOR
        self.sensor_subtype = SensorSubType.PINHOLE
        self.resolution = [128, 128]
        self.position = [0.0, 1.5, 0.0]
        self.orientation = [0.0, 0.0, 0.0]
        self.hfov = 90.0


class SimulatorConfiguration:
    def __init__(self):
        self.scene_id = ""
        self.scene_dataset_config_file = "default"
        self.enable_physics = False
        self.gpu_device_id = 0


class AgentConfiguration:
    def __init__(self):
        self.height = 1.5
        self.radius = 0.1
        self.sensor_specifications = []


agent = types.SimpleNamespace(AgentConfiguration=AgentConfiguration)


class Configuration:
    def __init__(self, sim_cfg, agents):
        self.sim_cfg = sim_cfg
        self.agents = agents


class Quaternion:
    """Stands in for numpy-quaternion's quaternion (attributes w, x, y, z)."""

    def __init__(self, w, x, y, z):
        self.w, self.x, self.y, self.z = float(w), float(x), float(y), float(z)

    def matrix(self) -> np.ndarray:
        w, x, y, z = self.w, self.x, self.y, self.z
        return np.array(
            [
                [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
            ]
        )


class AgentState:
    def __init__(self, position=None, rotation=None):
        self.position = np.zeros(3) if position is None else position
        self.rotation = Quaternion(1, 0, 0, 0) if rotation is None else rotation


class ShortestPath:
    def __init__(self):
        self.requested_start = np.zeros(3)
        self.requested_end = np.zeros(3)
        self.points = []
        self.geodesic_distance = math.inf


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


class _Agent:
    def __init__(self, specs):
        self.specs = specs
        self.state = AgentState(np.zeros(3, np.float32), Quaternion(1, 0, 0, 0))
        self.set_state_calls = 0

    def set_state(self, state, reset_sensors=True, infer_sensor_states=True, is_initial=False):
        rot = state.rotation
        if isinstance(rot, (list, tuple, np.ndarray)):
            x, y, z, w = (float(v) for v in rot)  # habitat's quat_from_coeffs order
            rot = Quaternion(w, x, y, z)
        n = math.sqrt(rot.w**2 + rot.x**2 + rot.y**2 + rot.z**2)
        if abs(n - 1) > 1e-4:
            raise ValueError("rotation is not unit length")
        pos = np.asarray(state.position, dtype=np.float32)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError("position must be 3 finite numbers")
        self.state = AgentState(pos.copy(), rot)
        self.set_state_calls += 1

    def get_state(self):
        return AgentState(self.state.position.copy(), self.state.rotation)

    def sensor_pose(self, spec) -> tuple[np.ndarray, np.ndarray]:
        """World (habitat) position and rotation of a sensor node: agent * T(position) * Rz Ry Rx."""
        R_a = self.state.rotation.matrix()
        ox, oy, oz = spec.orientation
        R_local = _rot("z", oz) @ _rot("y", oy) @ _rot("x", ox)
        p = np.asarray(self.state.position, np.float64) + R_a @ np.asarray(spec.position, np.float64)
        return p, R_a @ R_local


class PathFinder:
    def __init__(self):
        self.rects = np.zeros((0, 5))
        self._rng = np.random.default_rng(12345)

    @property
    def is_loaded(self) -> bool:
        return len(self.rects) > 0

    def load_nav_mesh(self, path: str) -> bool:
        if not Path(path).is_file():
            return False
        self.rects = np.asarray(json.loads(Path(path).read_text())["walkable"], dtype=np.float64)
        return True

    def seed(self, seed: int) -> None:
        self._rng = np.random.default_rng(int(seed))

    @property
    def navigable_area(self) -> float:
        r = self.rects
        return float(np.sum((r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1])))

    def get_bounds(self):
        r = self.rects
        lo = np.array([r[:, 0].min(), r[:, 4].min(), r[:, 1].min()], np.float32)
        hi = np.array([r[:, 2].max(), r[:, 4].max(), r[:, 3].max()], np.float32)
        return lo, hi

    def get_random_navigable_point(self, max_tries=10, island_index=-1):
        r = self.rects
        area = (r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1])
        i = self._rng.choice(len(r), p=area / area.sum())
        x = self._rng.uniform(r[i, 0], r[i, 2])
        z = self._rng.uniform(r[i, 1], r[i, 3])
        return np.array([x, r[i, 4], z], np.float32)

    def _storey(self, pt) -> float:
        """The walkable height nearest to pt's y."""
        ys = np.unique(self.rects[:, 4])
        return float(ys[np.argmin(np.abs(ys - float(pt[1])))])

    def is_navigable(self, pt, max_y_delta=0.5) -> bool:
        p = np.asarray(pt, np.float64)
        r = self.rects
        inside = (r[:, 0] <= p[0]) & (p[0] <= r[:, 2]) & (r[:, 1] <= p[2]) & (p[2] <= r[:, 3])
        return bool(np.any(inside & (np.abs(r[:, 4] - p[1]) <= max_y_delta)))

    def snap_point(self, point, island_index=-1):
        p = np.asarray(point, np.float64)
        best, best_d = None, math.inf
        for x0, z0, x1, z1, y in self.rects:
            q = np.array([min(max(p[0], x0), x1), y, min(max(p[2], z0), z1)])
            d = float(np.linalg.norm(q - p))
            if d < best_d:
                best, best_d = q, d
        return np.asarray(best, np.float32)

    def _segment_free(self, a, b, y) -> bool:
        """Every point of segment a-b (x, z), sampled each centimetre, is in a rectangle at height y."""
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / 0.01) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        x, z = a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t
        r = self.rects[np.abs(self.rects[:, 4] - y) < 1e-3]
        e = 1e-5
        inside = (r[:, 0] - e <= x) & (x <= r[:, 2] + e) & (r[:, 1] - e <= z) & (z <= r[:, 3] + e)
        return bool(np.all(np.any(inside, axis=1)))

    def try_step(self, start, end):
        """Moves toward end; at an obstacle slides along the axis-aligned wall (x first, then z)."""
        s, e = np.asarray(start, np.float64), np.asarray(end, np.float64)
        y = self._storey(s)
        a, b = (s[0], s[2]), (e[0], e[2])
        if self._segment_free(a, b, y):
            return np.array([b[0], y, b[1]], np.float32)
        p = a
        if self._segment_free(p, (b[0], p[1]), y):
            p = (b[0], p[1])
        if self._segment_free(p, (p[0], b[1]), y):
            p = (p[0], b[1])
        return np.array([p[0], y, p[1]], np.float32)

    def find_path(self, path) -> bool:
        """Exact shortest path in the union of rectangles: visibility graph over their corners."""
        s = self.snap_point(path.requested_start)
        e = self.snap_point(path.requested_end)
        y = float(s[1])
        if abs(float(e[1]) - y) > 1e-3:
            path.geodesic_distance, path.points = math.inf, []
            return False
        rects = self.rects[np.abs(self.rects[:, 4] - y) < 1e-3]
        nodes = [(float(s[0]), float(s[2])), (float(e[0]), float(e[2]))]
        nodes += [(float(x), float(z)) for x0, z0, x1, z1, _ in rects for x in (x0, x1) for z in (z0, z1)]
        dist = [math.inf] * len(nodes)
        prev = [-1] * len(nodes)
        dist[0] = 0.0
        heap = [(0.0, 0)]
        while heap:
            d, i = heapq.heappop(heap)
            if d > dist[i]:
                continue
            if i == 1:
                break
            for j in range(len(nodes)):
                if j == i:
                    continue
                w = math.dist(nodes[i], nodes[j])
                if d + w < dist[j] and self._segment_free(nodes[i], nodes[j], y):
                    dist[j], prev[j] = d + w, i
                    heapq.heappush(heap, (d + w, j))
        path.geodesic_distance = dist[1]
        if not math.isfinite(dist[1]):
            path.points = []
            return False
        pts, k = [], 1
        while k != -1:
            pts.append(np.array([nodes[k][0], y, nodes[k][1]], np.float32))
            k = prev[k]
        path.points = pts[::-1]
        return True


class _Category:
    def __init__(self, name):
        self._name = name

    def name(self, mapping=""):
        return self._name


class _AABB:
    def __init__(self, lo, hi):
        lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
        self.center = (lo + hi) / 2
        self.sizes = hi - lo


class _Region:
    def __init__(self, rid):
        self.id = str(rid)
        self.category = _Category("")  # HM3D regions have no room label
        self.aabb = None
        self.objects = []


class _Object:
    def __init__(self, sid, name, region, box):
        self.semantic_id = sid
        self.id = f"0_{region.id if region else -1}_{sid}"
        self.category = _Category(name)
        self.region = region
        self.aabb = _AABB(box["min"], box["max"]) if box else None


class SemanticScene:
    def __init__(self, objects=(), regions=()):
        self.objects = list(objects)
        self.regions = list(regions)


def _read_semantic_txt(path: Path, boxes_by_id) -> SemanticScene:
    regions, objects = {}, []
    for line in path.read_text().splitlines()[1:]:
        m = re.match(r'^(\d+),([0-9A-Fa-f]{6}),"(.*)",(-?\d+)$', line.strip())
        if not m:
            continue
        sid, name, rid = int(m.group(1)), m.group(3), int(m.group(4))
        region = regions.setdefault(rid, _Region(rid)) if rid >= 0 else None
        obj = _Object(sid, name, region, boxes_by_id.get(sid))
        objects.append(obj)
        if region:
            region.objects.append(obj)
    for r in regions.values():
        boxes = [boxes_by_id[o.semantic_id] for o in r.objects if o.semantic_id in boxes_by_id]
        if boxes:
            r.aabb = _AABB(np.min([b["min"] for b in boxes], 0), np.max([b["max"] for b in boxes], 0))
    return SemanticScene(objects, [regions[k] for k in sorted(regions)])


class Simulator:
    def __init__(self, cfg: Configuration):
        sc = cfg.sim_cfg
        glb = Path(sc.scene_id)
        if not glb.is_file():
            raise RuntimeError(f"fake habitat_sim: no scene file {glb}")
        self.boxes = json.loads(glb.read_text())["boxes"]
        self.specs = list(cfg.agents[0].sensor_specifications)
        self.pathfinder = PathFinder()
        self._agent = _Agent(self.specs)
        self.closed = False
        self.render_calls = 0
        stem = glb.name.removesuffix(".basis.glb")
        txt = glb.with_name(f"{stem}.semantic.txt")
        dataset = sc.scene_dataset_config_file
        if dataset not in ("", "default") and Path(dataset).is_file() and txt.is_file():
            union: dict[int, dict] = {}
            for b in self.boxes:  # an object's aabb covers all boxes with its semantic id
                u = union.setdefault(b["semantic_id"], {"min": list(b["min"]), "max": list(b["max"])})
                u["min"] = list(np.minimum(u["min"], b["min"]))
                u["max"] = list(np.maximum(u["max"], b["max"]))
            self.semantic_scene = _read_semantic_txt(txt, union)
        else:
            self.semantic_scene = SemanticScene()
        self._lo = np.array([b["min"] for b in self.boxes], np.float64)
        self._hi = np.array([b["max"] for b in self.boxes], np.float64)

    def get_agent(self, agent_id: int):
        return self._agent

    initialize_agent = get_agent

    def get_sensor_observations(self):
        if self.closed:
            raise RuntimeError("fake habitat_sim: simulator closed")
        self.render_calls += 1
        return {spec.uuid: self._render(spec) for spec in self.specs}

    def _render(self, spec):
        h, w = int(spec.resolution[0]), int(spec.resolution[1])
        f = (w / 2) / math.tan(math.radians(float(spec.hfov)) / 2)
        u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        d_cam = np.stack([(u - w / 2) / f, -(v - h / 2) / f, -np.ones_like(u)], -1).reshape(-1, 3)
        origin, R = self._agent.sensor_pose(spec)
        d = d_cam @ R.T
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t0 = (self._lo[None] - origin) * inv[:, None]
            t1 = (self._hi[None] - origin) * inv[:, None]
        t_near = np.nanmax(np.minimum(t0, t1), axis=2)
        t_far = np.nanmin(np.maximum(t0, t1), axis=2)
        hit = (t_far >= t_near) & (t_far > 1e-6)
        t = np.where(hit, np.maximum(t_near, 0.0), np.inf)
        k = np.argmin(t, axis=1)
        tk = t[np.arange(len(k)), k]
        found = np.isfinite(tk)
        if spec.sensor_type == SensorType.DEPTH:
            return np.where(found, tk, 0.0).astype(np.float32).reshape(h, w)  # |d_cam.z| = 1: z-depth
        if spec.sensor_type == SensorType.SEMANTIC:
            ids = np.array([b["semantic_id"] for b in self.boxes], np.uint32)
            return np.where(found, ids[k], 0).astype(np.uint32).reshape(h, w)
        colors = np.array([b.get("color", [128, 128, 128]) for b in self.boxes], np.float64)
        shade = 1.0 / (1.0 + 0.05 * np.where(found, tk, 0.0))
        rgb = np.where(found[:, None], colors[k] * shade[:, None], 0.0)
        rgba = np.concatenate([rgb, np.full((len(k), 1), 255.0)], 1)
        return rgba.astype(np.uint8).reshape(h, w, 4)

    def close(self):
        self.closed = True


def install() -> types.ModuleType:
    """Register this module as ``habitat_sim`` in sys.modules and return it."""
    mod = sys.modules[__name__]
    sys.modules["habitat_sim"] = mod
    return mod
