"""A recorded trajectory in a procedural house: the maps agree with the house's ground truth."""

from __future__ import annotations

import math

import numpy as np

from fasteqa.mapping import Mapper
from fasteqa.sim import procedural


def test_recorded_trajectory_in_a_procedural_house():
    from fasteqa.types import Pose

    # The simulator is part of the core (moderngl on EGL, llvmpipe on a CPU): if it cannot render
    # here, that is a failure to see, not a reason to skip the map check.
    sim = procedural.ProceduralSimulator(2, assets="primitive")
    sim.reset()
    md = sim.metadata
    grid = md.nav_grid
    door = next(d for d in md.doorways if d.kind == "door")
    nav = np.array([grid.to_world(int(i), int(j)) for i, j in np.argwhere(grid.navigable)])
    # Spin on both sides of a door, 1 m from it, at the nearest navigable points.
    points = []
    for room_id in door.rooms:
        c = np.asarray(md.room(room_id).center) - np.asarray(door.center)
        p = np.asarray(door.center) + c / np.hypot(*c)
        points.append(tuple(nav[np.argmin(np.hypot(*(nav - p).T))]))
    mapper = Mapper(md.bounds)
    for x, y in points:
        obs = sim.reset(Pose(x, y, 0.0))
        for k in range(8):
            if k:
                obs = sim.turn(math.pi / 4)
            small = obs.downsampled(4)
            mapper.integrate(small.depth, small.K, small.T_world_camera)
        mapper.update((x, y))
    maps = mapper.update(points[0])
    sim.close()
    # The door is found, and the reachable area is navigable in the simulator.
    assert min(math.dist(f.center_xy, door.center) for f in mapper.doorways()) < 1.0
    reach = np.argwhere(maps.safe)
    xy = [mapper.to_world((int(i), int(j))) for i, j in reach[:: max(1, len(reach) // 300)]]
    ok = np.mean([grid.navigable[grid.to_cell(x, y)] for x, y in xy])
    assert ok > 0.95
    # The two sides connect through the door.
    path = mapper.plan(points[0], points[1])
    assert path is not None and path.length_m >= math.dist(points[0], points[1]) - 0.2
