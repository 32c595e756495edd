"""2D maps, doorways and frontiers of the Mapper on synthetic geometry with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mapping_helpers import explore
from sklearn.cluster import DBSCAN
from synthetic_scenes import corridor_house, grid_house

from fasteqa.errors import SceneError
from fasteqa.mapping import Mapper, MappingConfig
from fasteqa.mapping.doorways import doorway_candidates, grid_dbscan
from fasteqa.mapping.frontiers import frontier_cells


def cell_of(maps, x, y):
    return int((x - maps.origin[0]) // maps.voxel_size_m), int((y - maps.origin[1]) // maps.voxel_size_m)


def test_box_room_maps(K):
    scene = grid_house(1, 1, room_size_m=4.0, furniture=False)
    mapper = Mapper(scene.bounds)
    maps = explore(mapper, scene, [(2.0, 2.0)], K)
    assert maps.occupied.shape == maps.free.shape == maps.reachable.shape == (mapper.grid.shape)
    # Walls occupied, the room's inside free, reachable and (away from the walls) safe.
    for x, y in [(0.0, 2.0), (4.0, 2.0), (2.0, 0.0), (2.0, 4.0)]:
        assert maps.occupied[cell_of(maps, x, y)]
    for x, y in [(1.0, 1.0), (3.0, 3.0), (1.0, 3.0), (2.0, 2.0)]:
        c = cell_of(maps, x, y)
        assert maps.reachable[c] and maps.safe[c] and not maps.occupied[c]
    assert not (maps.reachable & maps.occupied).any()
    assert not (maps.safe & ~maps.reachable).any()
    # Outside the room nothing is free, and the agent's footprint is reachable thanks to the disc.
    assert not maps.free[cell_of(maps, 4.05, 2.0)]
    assert maps.reachable[cell_of(maps, 2.0, 2.0)]
    # Free area ~ the room (16 m^2 minus walls), within 20 %.
    area = maps.reachable.sum() * maps.voxel_size_m ** 2
    assert 11.0 < area < 16.5
    # The closed room has no doorway.
    assert mapper.doorways() == []


def test_unobserved_space_is_not_free(K):
    scene = grid_house(1, 1, room_size_m=4.0, furniture=False)
    mapper = Mapper(scene.bounds)
    maps = mapper.update((2.0, 2.0))  # nothing integrated yet
    assert not maps.free.any() and not maps.occupied.any()
    disc = maps.reachable.sum() * maps.voxel_size_m ** 2
    assert disc == pytest.approx(math.pi * 0.5 ** 2, rel=0.25)  # only the initial clearance disc
    assert mapper.plan((2.0, 2.0), (3.5, 3.5)) is None


def test_two_rooms_one_door_gives_one_doorway_at_the_door(K):
    scene = grid_house(2, 1, room_size_m=4.0, furniture=False, seed=5)
    (door_x, door_y), = scene.doorways
    mapper = Mapper(scene.bounds)
    explore(mapper, scene, [(2.0, 2.0), (2.8, door_y)], K)
    doors = mapper.doorways()
    assert len(doors) == 1
    d = doors[0]
    assert d.kind == "doorway" and d.size_cells >= mapper.config.min_doorway_cluster_cells
    assert math.dist(d.center_xy, (door_x, door_y)) < 0.5
    assert mapper.maps.reachable[mapper.to_cell(d.center_xy)]
    # Reaching it marks it visited: the queue is empty afterwards.
    mapper.mark_visited(d.center_xy)
    assert mapper.doorways() == []


def test_corridor_is_a_narrow_opening(K):
    scene = corridor_house(length_m=6.0, width_m=0.9)
    mapper = Mapper(scene.bounds)
    maps = explore(mapper, scene, [(1.5, 0.45), (3.0, 0.45)], K)
    cand = doorway_candidates(maps.occupied, maps.free, 5)
    free_inside = maps.free[cell_of(maps, 0.5, 0.45)[0]:cell_of(maps, 4.0, 0.45)[0], :]
    along = cand[cell_of(maps, 0.5, 0.45)[0]:cell_of(maps, 4.0, 0.45)[0], :]
    assert along.sum() >= 0.9 * free_inside.sum() > 0
    # The same corridor 2 m wide is not narrow.
    wide = corridor_house(length_m=6.0, width_m=2.0)
    mapper2 = Mapper(wide.bounds)
    maps2 = explore(mapper2, wide, [(1.5, 1.0), (3.0, 1.0)], K)
    assert doorway_candidates(maps2.occupied, maps2.free, 5).sum() < 0.05 * maps2.free.sum()


def test_candidate_rule_by_hand():
    occ = np.zeros((30, 30), bool)
    occ[10, :] = True  # a wall along y at i = 10 ...
    occ[10, 12:20] = False  # ... with an 8-cell gap
    occ[14, 0:5] = True  # a short stub far from everything
    free = ~occ
    cand = doorway_candidates(occ, free, 5)
    # Along y the gap cells (i = 10, j = 12..19) are bounded by wall within 2Δ = 10 cells.
    assert cand[10, 12:20].all()
    assert cand.sum() == 8 + 3 * 5  # + the free cells between the wall and the stub (i = 11..13)
    wide = occ.copy()
    wide[10, 12:24] = False  # a 12-cell gap is wider than 2Δ
    assert not doorway_candidates(wide, ~wide, 5)[10, 12:24].any()


def test_grid_dbscan_equals_sklearn():
    rng = np.random.default_rng(1)
    for eps, min_samples in [(5.0, 3), (1.5, 1), (2.0, 4)]:
        cells = np.unique(rng.integers(0, 60, size=(400, 2)), axis=0)
        ours = grid_dbscan(cells, eps, min_samples)
        theirs = DBSCAN(eps=eps, min_samples=min_samples).fit(cells).labels_
        assert np.array_equal(ours < 0, theirs < 0)
        core = DBSCAN(eps=eps, min_samples=min_samples).fit(cells).core_sample_indices_
        # Same partition of the core points (label ids may differ).
        pairs = set(zip(ours[core].tolist(), theirs[core].tolist(), strict=True))
        assert len(pairs) == len(set(ours[core].tolist())) == len(set(theirs[core].tolist()))
    assert grid_dbscan(np.zeros((0, 2)), 5, 3).shape == (0,)


def _dbscan_in_index_order(cells: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    """DBSCAN written out: clusters seeded in index order, each expanded in full before the
    next, so a border point goes to the first cluster that reaches it."""
    d2 = ((cells[:, None, :] - cells[None, :, :]) ** 2).sum(axis=-1)
    near = d2 <= eps * eps + 1e-9
    core = near.sum(axis=1) >= min_samples
    labels = -np.ones(len(cells), dtype=np.int64)
    n = 0
    for p in range(len(cells)):
        if labels[p] >= 0 or not core[p]:
            continue
        labels[p], stack = n, [p]
        while stack:
            for k in np.flatnonzero(near[stack.pop()]):
                if labels[k] < 0:
                    labels[k] = n
                    if core[k]:
                        stack.append(k)
        n += 1
    return labels


@pytest.mark.parametrize("seed", range(12))
def test_grid_dbscan_labels_equal_dbscan_in_index_order(seed):
    """Not only the partition: the label numbers and the border points' clusters, which decide
    the order of equal-sized doorway clusters."""
    rng = np.random.default_rng(seed)
    eps, min_samples = [(5.0, 3), (1.5, 1), (2.0, 4), (3.0, 6)][seed % 4]
    side, n = int(rng.integers(10, 70)), int(rng.integers(1, 300))
    cells = np.unique(rng.integers(0, side, size=(n, 2)), axis=0)
    rng.shuffle(cells)  # any order, not only row-major
    want = _dbscan_in_index_order(cells, eps, min_samples)
    assert np.array_equal(grid_dbscan(cells, eps, min_samples), want)


def test_jagged_wall_cells_are_not_doorways():
    cfg = MappingConfig()
    mapper_like = np.zeros((40, 40), bool)
    mapper_like[20, :] = True
    mapper_like[21, :] = True
    mapper_like[20, [5, 17, 30]] = False  # one-cell pockets in a double wall
    cand = doorway_candidates(mapper_like, ~mapper_like, 5)
    labels = grid_dbscan(np.argwhere(cand), cfg.dbscan_eps_voxels, cfg.dbscan_min_samples)
    sizes = np.bincount(labels[labels >= 0]) if (labels >= 0).any() else np.zeros(0)
    assert (sizes < cfg.min_doorway_cluster_cells).all()


def test_frontiers_on_a_half_explored_room(K):
    scene = grid_house(1, 1, room_size_m=6.0, furniture=False)
    # The reference code's explored rule (lower 40 % of rows, middle 50 % of columns), so that one
    # look-around leaves the room half explored.
    mapper = Mapper(scene.bounds, MappingConfig(explored_rows_fraction=0.4, explored_cols_fraction=0.5))
    maps = explore(mapper, scene, [(1.5, 3.0)], K)
    fronts = mapper.frontiers()
    assert fronts, "a half-explored room has frontiers"
    for f in fronts:
        assert f.kind == "frontier" and f.size_cells >= mapper.config.min_frontier_cluster_cells
        assert maps.reachable[mapper.to_cell(f.center_xy)]
        assert maps.explored[f.cells[:, 0], f.cells[:, 1]].all()
    # Frontier cells border unexplored space on the room's unexplored (+x) side.
    assert max(f.center_xy[0] for f in fronts) > 2.0
    assert fronts == sorted(fronts, key=lambda f: -f.score)
    # After exploring the whole room, only few frontier cells remain (the room is closed).
    explore(mapper, scene, [(3.0, 3.0), (4.5, 1.5), (4.5, 4.5), (1.5, 1.5), (1.5, 4.5), (4.5, 3.0)], K)
    assert sum(f.size_cells for f in mapper.frontiers()) < sum(f.size_cells for f in fronts)


def test_frontier_cells_by_hand():
    explored = np.zeros((10, 10), bool)
    explored[:5, :] = True
    reachable = np.ones((10, 10), bool)
    f = frontier_cells(reachable, explored)
    assert f[4, :].all() and f.sum() == 10


def test_agent_outside_bounds(K):
    scene = corridor_house()
    with pytest.raises(SceneError, match="outside the mapping bounds"):
        Mapper(scene.bounds).update((100.0, 0.0))
    with pytest.raises(SceneError, match="update"):
        _ = Mapper(scene.bounds).maps


@pytest.mark.parametrize("delta_m", [0.5, 0.6])
def test_growing_map_equals_a_fixed_map_on_the_same_lattice(delta_m):
    """``Mapper.around`` knows nothing of the scene: it starts around the agent and grows as views
    reach further. On the same world lattice its maps equal those of a fixed map of the house."""
    from mapping_helpers import K_SMALL, spin

    scene = grid_house(3, 2, seed=4)
    points = [(2.5, 2.5), (7.5, 2.5), (12.5, 7.5)]
    config = MappingConfig(doorway_delta_m=delta_m)
    fixed = Mapper(np.array([[-8.0, 23.0], [-8.0, 18.0], [0.0, 3.0]]), config)
    grown = Mapper.around(points[0], 0.0, config)
    shapes = []
    for x, y in points:
        for depth, T in spin(scene, x, y, K_SMALL, 8):
            fixed.integrate(depth, K_SMALL, T)
            grown.integrate(depth, K_SMALL, T)
        fixed.update((x, y))
        grown.update((x, y))
        shapes.append(grown.maps.occupied.shape)
    assert shapes[0] != shapes[-1]  # it grew on the way
    a, b = fixed.maps, grown.maps
    oi = round((b.origin[0] - a.origin[0]) / 0.1)
    oj = round((b.origin[1] - a.origin[1]) / 0.1)
    ni, nj = b.occupied.shape
    assert oi >= 0 and oj >= 0
    for name in ("occupied", "free", "explored", "reachable", "safe"):
        part = getattr(a, name)[oi : oi + ni, oj : oj + nj]
        assert np.array_equal(part, getattr(b, name)), name
        assert getattr(a, name).sum() == part.sum(), name  # nothing outside the grown map
    # The same doorways, best first; centres equal up to the float rounding of the two origins.
    fixed_doors, grown_doors = fixed.doorways(), grown.doorways()
    assert len(fixed_doors) == len(grown_doors) > 0
    for f, g in zip(fixed_doors, grown_doors, strict=True):
        assert f.center_xy == pytest.approx(g.center_xy, abs=1e-9) and len(f.cells) == len(g.cells)
        assert f.score == pytest.approx(g.score, abs=1e-9)


def test_doorway_run_kernels_match_the_numpy_reference():
    from fasteqa.mapping import doorways as dw

    rng = np.random.default_rng(3)
    for _ in range(20):
        shape = tuple(int(v) for v in rng.integers(1, 40, size=2))
        free = rng.random(shape) < 0.6
        occupied = ~free & (rng.random(shape) < 0.7)
        for axis in (0, 1):
            np.testing.assert_array_equal(dw._bounded_width(free, occupied, axis),
                                          dw._bounded_width_np(free, occupied, axis))
            for n in (1, 3, 7):
                np.testing.assert_array_equal(dw._short_runs(free, n, axis), dw._short_runs_np(free, n, axis))
