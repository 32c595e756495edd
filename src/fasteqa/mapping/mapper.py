"""The mapping facade the agent uses: integrate frames, update 2D maps, doorways, frontiers, paths.

Typical step::

    mapper.integrate(obs.depth, obs.K, obs.T_world_camera)
    maps = mapper.update((pose.x, pose.y))
    goals = mapper.doorways() or mapper.frontiers()
    path = mapper.plan((pose.x, pose.y), goals[0].center_xy)
    x, y, yaw = mapper.step_toward(path)

World frame z-up, metres; 2D cell [i, j] covers origin + [i, i+1) x [j, j+1) * voxel_size_m
(i along x, j along y).
"""

from __future__ import annotations

import math

import numpy as np

from fasteqa.errors import SceneError
from fasteqa.mapping.candidate_masks import CandidateMasks, doorway_cells
from fasteqa.mapping.clusters import cluster_centres, concatenated, solid_fractions
from fasteqa.mapping.config import MappingConfig
from fasteqa.mapping.doorways import doorway_score, grid_dbscan, patch_fraction, sized_groups
from fasteqa.mapping.free_space import GridMaps, grow_box, lattice_box, nearest_true, shift_box, union_box
from fasteqa.mapping.frontiers import frontier_cells, frontier_clusters, frontier_score, split_cluster
from fasteqa.mapping.maps import Frontier, Maps2D, PlannedPath
from fasteqa.mapping.paths import astar, simplify, walk
from fasteqa.mapping.tsdf import TSDFVolume


class Mapper:
    """TSDF mapping, 2D maps, doorway and frontier queues and path planning over ``bounds``
    ((3, 2) metres, z from the floor). Arrays in, arrays out: no simulator, no perception.

    ``Mapper(bounds)`` maps a fixed box (a camera outside it is a SceneError);
    ``Mapper.around(xy, floor_z)`` is the agent's own map: it starts around the agent and grows
    whenever a view reaches beyond it, so nothing about the scene needs to be known in advance."""

    def __init__(self, bounds: np.ndarray, config: MappingConfig | None = None, grow: bool = False):
        self.config = config if config is not None else MappingConfig()
        self.grow = grow
        """Whether the map grows to hold every view (``around``) instead of staying fixed."""
        self.volume = TSDFVolume(bounds, self.config)
        self.grid = GridMaps(self.volume, self.config)
        self.origin = (float(self.volume.origin[0]), float(self.volume.origin[1]))
        # snap_radius_m in cells: how far goals and the start are snapped onto reachable cells.
        self._snap_cells = int(math.ceil(self.config.snap_radius_m / self.config.voxel_size_m))
        self._dirty: tuple[int, int, int, int] | None = None
        self._maps: Maps2D | None = None
        self._agent_cell: tuple[int, int] | None = None
        # mark_visited points and their radii: clusters centred within the radius are done.
        self._visited: list[tuple[float, float]] = []
        self._visited_r: list[float] = []
        self._trail: list[tuple[float, float]] = []  # agent positions, for the "far from visited" term
        self._walks: list[np.ndarray] = []  # paths walked since the last update (world metres)
        self._doorways: list[Frontier] | None = None
        self._frontiers: list[Frontier] | None = None
        self._candidates = CandidateMasks(self.grid.shape, *doorway_cells(self.config))

    @classmethod
    def around(cls, xy: tuple[float, float], floor_z: float, config: MappingConfig | None = None) -> Mapper:
        """A growing map that starts around ``xy`` (metres) on the floor at height ``floor_z``.
        Its cells lie on the world lattice of ``voxel_size_m``, so growth never moves a cell."""
        cfg = config if config is not None else MappingConfig()
        r = cfg.grow_step_m + cfg.voxel_size_m
        z = (floor_z, floor_z + cfg.map_height_m)
        bounds = np.array([[xy[0] - r, xy[0] + r], [xy[1] - r, xy[1] + r], z])
        return cls(lattice_box(bounds, cfg.voxel_size_m), cfg, grow=True)

    def _cover(self, T_world_camera: np.ndarray, max_depth_m: float) -> None:
        """Grow the map (``grow`` only) so that it holds all a view at this pose can reach."""
        cfg, vol = self.config, self.volume
        reach = max_depth_m + cfg.truncation_m + 3 * cfg.voxel_size_m
        cam = np.asarray(T_world_camera, dtype=np.float64)[:2, 3]
        lo, hi = cam - reach, cam + reach
        if np.all(lo >= vol.bounds[:2, 0]) and np.all(hi <= vol.bounds[:2, 1]):
            return
        v, step = cfg.voxel_size_m, cfg.grow_step_m
        before = [int(math.ceil((vol.bounds[a, 0] - lo[a] + step) / v - 1e-9)) if lo[a] < vol.bounds[a, 0]
                  else 0 for a in (0, 1)]
        after = [int(math.ceil((hi[a] - vol.bounds[a, 1] + step) / v - 1e-9)) if hi[a] > vol.bounds[a, 1]
                 else 0 for a in (0, 1)]
        vol.pad_xy((before[0], before[1]), (after[0], after[1]))
        self.grid.pad((before[0], before[1]), (after[0], after[1]))
        self._candidates.pad((before[0], before[1]), (after[0], after[1]))
        self.origin = (float(vol.origin[0]), float(vol.origin[1]))
        self._dirty = shift_box(self._dirty, before)
        if self._agent_cell is not None:
            self._agent_cell = (self._agent_cell[0] + before[0], self._agent_cell[1] + before[1])
        self._maps, self._doorways, self._frontiers = None, None, None

    # ------------------------------------------------------------------ frames and cells
    def to_cell(self, xy: tuple[float, float]) -> tuple[int, int]:
        v = self.config.voxel_size_m
        return int(math.floor((xy[0] - self.origin[0]) / v)), int(math.floor((xy[1] - self.origin[1]) / v))

    def to_world(self, ij: tuple[int, int]) -> tuple[float, float]:
        v = self.config.voxel_size_m
        return self.origin[0] + (ij[0] + 0.5) * v, self.origin[1] + (ij[1] + 0.5) * v

    def _inside(self, ij: tuple[int, int]) -> bool:
        return 0 <= ij[0] < self.grid.shape[0] and 0 <= ij[1] < self.grid.shape[1]

    # ------------------------------------------------------------------ mapping
    def integrate(self, depth: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray) -> None:
        """Fuse a depth frame ((H, W) z-depth metres; 0/NaN/inf/too far ignored). SceneError when
        the camera lies outside a fixed map's bounds (a growing map grows instead)."""
        if self.grow:
            cap = self.config.integrate_max_depth_m
            if cap is None:  # no cap: the view reaches as far as its farthest valid depth
                d = np.asarray(depth, dtype=np.float64)
                d = d[np.isfinite(d) & (d > 0)]
                cap = float(d.max()) if d.size else 0.0
            self._cover(T_world_camera, cap)
        box = self.volume.integrate(depth, K, T_world_camera)
        if box is not None:
            self._dirty = union_box(self._dirty, (int(box[0]), int(box[1]), int(box[2]), int(box[3])))

    def update(self, agent_xy: tuple[float, float]) -> Maps2D:
        """Recompute the 2D maps around the agent at ``agent_xy`` (cheap: incremental)."""
        cell = self.to_cell(agent_xy)
        if not self._inside(cell):
            b = self.volume.bounds
            raise SceneError(f"agent position ({agent_xy[0]:.3f}, {agent_xy[1]:.3f}) m is outside the "
                             f"mapping bounds x [{b[0, 0]:.2f}, {b[0, 1]:.2f}], "
                             f"y [{b[1, 0]:.2f}, {b[1, 1]:.2f}]")
        if self._agent_cell is None:
            self._dirty = union_box(self._dirty, self.grid.set_init_disc(cell))
        for walked in self._walks:
            r = self.config.walked_clearance_m / self.config.voxel_size_m
            box = self.grid.set_walked((walked - np.asarray(self.origin)) / self.config.voxel_size_m, r)
            self._dirty = union_box(self._dirty, box)
        self._walks.clear()
        if self._dirty is not None:
            self.grid.refresh(self._dirty)
            self._candidates.mark_changed(self._dirty)
            self._dirty = None
        self._agent_cell = cell
        if not self._trail or math.dist(self._trail[-1], agent_xy) >= self.config.visited_radius_m / 2:
            self._trail.append((float(agent_xy[0]), float(agent_xy[1])))
        reachable = self.grid.reachable(cell, self._snap_cells)
        self._maps = Maps2D(
            occupied=self.grid.occupied.copy(),
            free=self.grid.free.copy(),
            explored=self.volume.explored.copy(),
            reachable=reachable,
            safe=reachable & self.grid.clear,
            origin=self.origin,
            voxel_size_m=self.config.voxel_size_m,
        )
        self._doorways = None
        self._frontiers = None
        return self._maps

    def mark_walked(self, points_xy: np.ndarray) -> None:
        """The agent walked the polyline ``points_xy`` ((N, 2) world metres, straight segments,
        no collision on the way): the cells within ``walked_clearance_m`` of it become traversable
        (from the next ``update``)."""
        if self.config.walked_clearance_m > 0:
            self._walks.append(np.asarray(points_xy, dtype=np.float64).reshape(-1, 2))

    @property
    def maps(self) -> Maps2D:
        """The latest 2D maps (call ``update`` first)."""
        if self._maps is None:
            raise SceneError("Mapper.update(agent_xy) has not been called yet")
        return self._maps

    # ------------------------------------------------------------------ goals
    def mark_visited(self, xy: tuple[float, float], radius_m: float | None = None) -> None:
        """Doorways and frontiers within ``radius_m`` (default ``visited_radius_m``) of ``xy`` are
        done."""
        self._visited.append((float(xy[0]), float(xy[1])))
        self._visited_r.append(self.config.visited_radius_m if radius_m is None else float(radius_m))
        self._doorways = None
        self._frontiers = None

    def forget_visited(self) -> int:
        """Forget the places marked with the default radius (goals reached), keep those marked
        with another radius (goals given up on), and clear the ``mark_blocked`` marks (from the
        next ``update``); returns how many places and marks were forgotten. For a second look
        before exploration is declared finished: a reached goal's radius may have hidden an
        opening next to it, and a bump mark may have closed a doorway in the map."""
        d = self.config.visited_radius_m
        bumps = 0
        if self.grid.blocked.any() and self.grid.observed_box is not None:
            bumps = 1
            self.grid.blocked[:] = False
            self._dirty = union_box(self._dirty, self.grid.observed_box)
        keep = [k for k, r in enumerate(self._visited_r) if r != d]
        n = len(self._visited) - len(keep)
        self._visited = [self._visited[k] for k in keep]
        self._visited_r = [self._visited_r[k] for k in keep]
        self._doorways, self._frontiers = None, None
        return n + bumps

    def mark_blocked(self, xy: tuple[float, float], radius_m: float) -> None:
        """A move bumped into something at ``xy``: cells within ``radius_m`` stop being
        traversable (from the next ``update``), so paths go round what the map missed."""
        cell = self.to_cell(xy)
        if self._inside(cell):
            box = self.grid.set_blocked(cell, radius_m / self.config.voxel_size_m)
            self._dirty = union_box(self._dirty, box)

    def is_visited(self, xy: tuple[float, float]) -> bool:
        """Whether ``xy`` lies within the radius of a place passed to ``mark_visited``."""
        return any(math.dist(xy, p) < r for p, r in zip(self._visited, self._visited_r, strict=True))

    def visited_cells(self, cells: np.ndarray) -> np.ndarray:
        """(K,) bool: which cells ((K, 2) int) have their centre in a ``mark_visited`` radius."""
        cells = np.asarray(cells).reshape(-1, 2)
        out = np.zeros(len(cells), dtype=bool)
        if not self._visited or len(cells) == 0:
            return out
        v = self.config.voxel_size_m
        xy = np.asarray(self.origin) + (cells + 0.5) * v
        for p, r in zip(self._visited, self._visited_r, strict=True):
            out |= ((xy[:, 0] - p[0]) ** 2 + (xy[:, 1] - p[1]) ** 2) < r * r
        return out

    def _distance_to_places(self, xy: tuple[float, float]) -> float:
        places = self._visited + self._trail
        return min((math.dist(xy, p) for p in places), default=0.0)

    def observed_window(self) -> tuple[int, int, int, int] | None:
        """(i0, i1, j0, j1): the box of the cells observed so far, grown by one cell (or None)."""
        return self._window(1)

    def _window(self, margin: int) -> tuple[int, int, int, int] | None:
        box = self.grid.observed_box
        return None if box is None else grow_box(box, margin, self.grid.shape)

    def _snap_cell(self, cell: tuple[int, int]) -> tuple[int, int] | None:
        m, r = self.maps, self._snap_cells
        return nearest_true(m.safe, cell, r) or nearest_true(m.reachable, cell, r)

    def doorways(self) -> list[Frontier]:
        """Unvisited doorway clusters, best first (the priority queue of global exploration)."""
        if self._doorways is None:
            self._doorways = self._compute_doorways()
        return list(self._doorways)

    def _compute_doorways(self) -> list[Frontier]:
        cfg, m, masks = self.config, self.maps, self._candidates
        win = self._window(masks.delta + 1)
        if win is None:
            return []
        i0, i1, j0, j1 = win
        reach = m.reachable[i0:i1, j0:j1]
        masks.update(m.occupied, m.free, self.grid.observed_box)  # updated where the maps changed
        gaps = masks.gap_x[i0:i1, j0:j1], masks.gap_y[i0:i1, j0:j1]
        # Gaps bounded along x and along y are clustered apart (with the depth filter): a door in
        # a corridor's side wall and the corridor itself touch but are different openings.
        # Without it, all candidates are clustered together, as the reference code does.
        parts = []
        for cand in gaps if masks.depth is not None else [gaps[0] | gaps[1]]:
            cells = np.argwhere(cand & reach)
            parts.append((cells, grid_dbscan(cells, cfg.dbscan_eps_voxels, cfg.dbscan_min_samples)))
        cells, starts = sized_groups(parts, cfg.min_doorway_cluster_cells)  # biggest first
        if len(cells) == 0:
            return []
        cells += np.array([i0, j0])
        lintels, lo = self._lintels(cells, starts), starts[:-1]
        spans = (np.maximum.reduceat(cells, lo) - np.minimum.reduceat(cells, lo) + 1).max(axis=1)
        max_size = int(starts[1] - starts[0])
        out: list[Frontier] = []
        for k, centre in enumerate(self._cluster_centres(cells, starts)):
            if centre is None:
                continue
            xy = self.to_world(centre)
            # A cell can be a gap along both axes: keep one cluster per opening.
            duplicate = masks.depth is not None and any(
                math.dist(xy, f.center_xy) < cfg.doorway_max_depth_m / 2 for f in out)
            if duplicate or self.is_visited(xy) or not lintels[k]:
                continue
            # span and distance in metres, or in cells as the reference scores them
            metres = cfg.doorway_score_units == "m"
            span = float(spans[k]) * (cfg.voxel_size_m if metres else 1.0)
            dist = self._distance_to_places(xy) / (1.0 if metres else cfg.voxel_size_m)
            c = cells[lo[k]:starts[k + 1]]
            score = doorway_score(len(c), max_size, span, patch_fraction(m.explored, centre),
                                  dist, cfg.span_weight, cfg.unexplored_weight)
            out.append(Frontier(xy, "doorway", len(c), score, c))
        out.sort(key=lambda f: -f.score)
        return out

    def _lintels(self, cells: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """Per cluster: False when the lintel band above it is observed and holds less than
        ``lintel_min_solid`` of surface."""
        band = self.config.lintel_band_m
        if band is None:
            return np.ones(len(starts) - 1, dtype=bool)
        vol = self.volume
        k0, k1 = vol.height_to_index(band[0]), vol.height_to_index(band[1]) + 1
        fraction = solid_fractions(vol.weight, vol.tsdf, cells, starts, k0, k1)
        return (fraction < 0) | (fraction >= self.config.lintel_min_solid)

    def _cluster_centres(self, cells: np.ndarray, starts: np.ndarray) -> list[tuple[int, int] | None]:
        """Per cluster ``cells[starts[k]:starts[k + 1]]``: its cell nearest to its mean among its
        safe cells, else among its reachable cells, else the reachable cell nearest to that (None
        when none is near). A ring-shaped cluster's mean may lie far from all its cells; the centre
        never does."""
        out = []
        for k in cluster_centres(cells, starts, self.maps.safe, self.maps.reachable):
            i, j = cells[k if k >= 0 else -1 - k]
            out.append((int(i), int(j)) if k >= 0 else self._snap_cell((int(i), int(j))))
        return out

    def frontiers(self) -> list[Frontier]:
        """Unvisited frontier clusters (explored reachable cells next to unexplored), best first."""
        if self._frontiers is None:
            self._frontiers = self._compute_frontiers()
        return list(self._frontiers)

    def _compute_frontiers(self) -> list[Frontier]:
        cfg, m = self.config, self.maps
        win = self._window(1)
        if win is None:
            return []
        i0, i1, j0, j1 = win
        explored = m.explored[i0:i1, j0:j1]
        if cfg.frontier_unknown:  # explored but neither free nor occupied: not seen after all
            explored = explored & (m.free[i0:i1, j0:j1] | m.occupied[i0:i1, j0:j1])
        mask = frontier_cells(m.reachable[i0:i1, j0:j1], explored)
        clusters = [c + np.array([i0, j0]) for c in frontier_clusters(mask)]
        clusters = [part for c in clusters if len(c) >= cfg.min_frontier_cluster_cells
                    for part in split_cluster(c, self._agent_cell, cfg.frontier_max_cluster_cells)]
        if not clusters:
            return []
        agent = self.to_world(self._agent_cell)
        items = []
        for c, centre in zip(clusters, self._cluster_centres(*concatenated(clusters)), strict=True):
            if centre is None:
                continue
            xy = self.to_world(centre)
            if not self.is_visited(xy):
                items.append((c, xy, math.dist(xy, agent)))
        if not items:
            return []
        max_size = max(len(c) for c, _, _ in items)
        max_dist = max(d for _, _, d in items)
        out = [Frontier(xy, "frontier", len(c), frontier_score(len(c), max_size, d, max_dist,
                                                             cfg.frontier_distance_weight), c)
               for c, xy, d in items]
        out.sort(key=lambda f: -f.score)
        return out

    # ------------------------------------------------------------------ paths
    def snap_to_reachable(self, xy: tuple[float, float]) -> tuple[float, float] | None:
        """Centre of the safe (else reachable) cell nearest to ``xy`` within ``snap_radius_m``."""
        cell = self._snap_cell(self.to_cell(xy))
        return None if cell is None else self.to_world(cell)

    def plan(self, start_xy: tuple[float, float], goal_xy: tuple[float, float]) -> PlannedPath | None:
        """Shortest 8-connected path on the reachable cells (safe ones preferred) from the start to
        the safe (else reachable) cell nearest the goal; None when there is none. The first
        waypoint is ``start_xy`` itself."""
        cfg = self.config
        # The start stays on the agent's own cell when it is reachable (snapping it to a safe cell
        # could put a wall between the agent and the first waypoint).
        start = nearest_true(self.maps.reachable, self.to_cell(start_xy), self._snap_cells)
        goal = self._snap_cell(self.to_cell(goal_xy))
        if start is None or goal is None:
            return None
        margin = int(math.ceil(cfg.plan_window_margin_m / cfg.voxel_size_m))
        box = grow_box((min(start[0], goal[0]), max(start[0], goal[0]) + 1,
                        min(start[1], goal[1]), max(start[1], goal[1]) + 1), margin, self.grid.shape)
        cells = self._plan_in(box, start, goal)
        full = self._window(1)
        if len(cells) == 0 and full is not None and full != box:
            cells = self._plan_in(union_box(full, box), start, goal)
        if len(cells) == 0:
            return None
        pts = np.array([self.to_world((int(i), int(j))) for i, j in cells], dtype=np.float64)
        pts = np.vstack([np.asarray(start_xy, dtype=np.float64)[None], pts[1:]] if len(pts) > 1
                        else [np.asarray(start_xy, dtype=np.float64)[None], pts])
        length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        return PlannedPath(pts, length)

    def _plan_in(self, box, start, goal) -> np.ndarray:
        i0, i1, j0, j1 = box
        m = self.maps
        passable = m.reachable[i0:i1, j0:j1]
        safe = m.safe[i0:i1, j0:j1]
        cells = astar(passable, safe, self.config.unsafe_cost, (start[0] - i0, start[1] - j0),
                      (goal[0] - i0, goal[1] - j0))
        if len(cells) == 0:
            return cells
        return simplify(cells, passable, safe) + np.array([i0, j0])

    def step_toward(self, path: PlannedPath, max_step_m: float,
                    face_xy: tuple[float, float] | None = None) -> tuple[float, float, float]:
        """(x, y, yaw_rad): at most ``max_step_m`` along the straight first leg of ``path``; yaw is
        the direction of motion, or faces ``face_xy`` when given."""
        x, y, yaw = walk(path.waypoints_xy, float(max_step_m))
        if face_xy is not None and math.dist((x, y), face_xy) > 1e-6:
            yaw = math.atan2(face_xy[1] - y, face_xy[0] - x)
        return x, y, yaw

