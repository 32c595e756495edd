"""Path planning: never through non-reachable cells, bounded steps, the facade's helpers."""

from __future__ import annotations

import math

import numpy as np
from mapping_helpers import explore
from synthetic_scenes import grid_house

from fasteqa.mapping import Mapper, MappingConfig
from fasteqa.mapping.paths import astar, line_clear, simplify, walk


def segment_cells(mapper: Mapper, a, b) -> list[tuple[int, int]]:
    n = int(math.dist(a, b) / (mapper.config.voxel_size_m / 8)) + 2
    ts = np.linspace(0, 1, n)
    return [mapper.to_cell((a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t)) for t in ts]


def test_path_through_the_door_never_crosses_obstacles(K):
    scene = grid_house(2, 1, room_size_m=4.0, furniture=False, seed=5)
    (door_x, door_y), = scene.doorways
    mapper = Mapper(scene.bounds)
    maps = explore(mapper, scene, [(2.0, 2.0), (3.0, door_y), (5.0, door_y), (6.0, 2.0)], K)
    path = mapper.plan((2.0, 2.0), (6.0, 2.0))
    assert path is not None
    wp = path.waypoints_xy
    assert wp.shape[1] == 2 and np.allclose(wp[0], (2.0, 2.0)) and math.dist(wp[-1], (6.0, 2.0)) < 0.2
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        for c in segment_cells(mapper, a, b):
            assert maps.reachable[c] and not maps.occupied[c]
    assert path.length_m >= math.dist(wp[0], wp[-1]) - 1e-9
    assert abs(path.length_m - np.sum(np.hypot(*np.diff(wp, axis=0).T))) < 1e-9
    # It crosses the wall x = door_x inside the door gap.
    crossings = [a + (b - a) * (door_x - a[0]) / (b[0] - a[0]) for a, b in zip(wp[:-1], wp[1:], strict=True)
                 if (a[0] - door_x) * (b[0] - door_x) <= 0 and a[0] != b[0]]
    assert len(crossings) == 1 and abs(crossings[0][1] - door_y) < 0.45
    # Steps are straight, at most max_step_m long, and stay on reachable cells.
    pos = (2.0, 2.0)
    for step_max in (3.0, 1.0, 0.25):
        x, y, yaw = mapper.step_toward(path, max_step_m=step_max)
        assert math.dist(pos, (x, y)) <= step_max + 1e-9
        assert all(maps.reachable[c] for c in segment_cells(mapper, pos, (x, y)))
        assert abs(math.atan2(y - pos[1], x - pos[0]) - yaw) < 1e-9
    x, y, _ = mapper.step_toward(path, 3.0)
    assert math.dist(pos, (x, y)) <= 3.0 + 1e-9
    x, y, yaw = mapper.step_toward(path, 3.0, face_xy=(2.0, 5.0))
    assert abs(yaw - math.atan2(5.0 - y, 2.0 - x)) < 1e-9


def test_walking_the_plan_reaches_the_goal(K):
    scene = grid_house(2, 1, room_size_m=4.0, furniture=False, seed=5)
    (_, door_y), = scene.doorways
    mapper = Mapper(scene.bounds)
    explore(mapper, scene, [(2.0, 2.0), (3.0, door_y), (5.0, door_y), (6.0, 2.0)], K)
    pos = (2.0, 2.0)
    for _ in range(10):
        path = mapper.plan(pos, (6.0, 2.0))
        assert path is not None
        if path.length_m < 0.2:
            break
        x, y, _ = mapper.step_toward(path, max_step_m=1.5)
        pos = (x, y)
    # The walk ended (a plan under 0.2 m long), and plans end on the goal's cell centre: at most
    # half a cell's diagonal from the goal itself.
    assert path.length_m < 0.2
    assert math.dist(pos, (6.0, 2.0)) < 0.2 + 0.05 * math.sqrt(2)


def test_astar_on_a_hand_made_grid():
    passable = np.ones((20, 20), bool)
    passable[10, :18] = False  # a wall with an opening at j = 18..19
    safe = passable.copy()
    cells = astar(passable, safe, 10.0, (2, 2), (17, 2))
    assert len(cells) and tuple(cells[0]) == (2, 2) and tuple(cells[-1]) == (17, 2)
    assert passable[cells[:, 0], cells[:, 1]].all()
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() <= 1
    assert (cells[:, 1] >= 18).any()  # went through the opening
    wp = simplify(cells, passable, safe)
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        assert line_clear(passable, a, b)
    # No way through: empty.
    blocked = passable.copy()
    blocked[10, :] = False
    assert len(astar(blocked, blocked, 10.0, (2, 2), (17, 2))) == 0
    # No corner cutting between two diagonal obstacles.
    diag = np.ones((3, 3), bool)
    diag[0, 1] = diag[1, 0] = False
    diag[1, 2] = diag[2, 1] = False
    assert len(astar(diag, diag, 1.0, (0, 0), (1, 1))) == 0


def test_unsafe_cells_are_avoided_when_possible():
    passable = np.ones((30, 30), bool)
    safe = passable.copy()
    safe[:, 10:20] = False
    safe[0:3, :] = True  # a safe detour along the top rows
    cells = astar(passable, safe, 10.0, (15, 5), (15, 25))
    unsafe_steps = (~safe[cells[:, 0], cells[:, 1]]).sum()
    straight = astar(passable, passable, 10.0, (15, 5), (15, 25))
    assert unsafe_steps == 0 and len(cells) > len(straight)


def test_walk_and_snapping(K):
    x, y, yaw = walk(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]), 3.0)
    assert (x, y, yaw) == (3.0, 0.0, 0.0)
    assert walk(np.array([[1.0, 2.0]]), 3.0) == (1.0, 2.0, 0.0)
    scene = grid_house(1, 1, room_size_m=4.0, furniture=False)
    mapper = Mapper(scene.bounds, MappingConfig(snap_radius_m=0.5))
    explore(mapper, scene, [(2.0, 2.0)], K)
    snapped = mapper.snap_to_reachable((4.3, 2.0))  # outside the wall, within 0.5 m of the room
    assert snapped is not None and snapped[0] < 4.0 and mapper.maps.reachable[mapper.to_cell(snapped)]
    assert mapper.snap_to_reachable((9.0, 9.0)) is None
    assert mapper.to_cell(mapper.to_world((7, 9))) == (7, 9)
