"""What the 2D maps make of the far side of a thin wall, and of the path the agent walked."""

from __future__ import annotations

import numpy as np
import pytest
from mapping_helpers import K_SMALL, explore
from synthetic_scenes import grid_house

from fasteqa.mapping import Mapper, MappingConfig


def _behind_wall_occupied(config: MappingConfig) -> int:
    """Occupied cells in the second room of a 2x1 house, 0.6-1.0 m behind the 0.1 m wall the
    agent looked at from the first room (it never entered the second)."""
    scene = grid_house(2, 1, room_size_m=4.0, wall_thickness_m=0.1, furniture=False, seed=3)
    mapper = Mapper(scene.bounds, config)
    maps = explore(mapper, scene, [(2.0, 2.0), (3.0, 1.0), (3.0, 3.0)], K_SMALL)
    (door_x, door_y), = scene.doorways
    i0, _ = mapper.to_cell((4.65, 0.0))
    i1, _ = mapper.to_cell((5.05, 0.0))
    _, j0 = mapper.to_cell((0.0, 0.4))
    _, j1 = mapper.to_cell((0.0, 3.6))
    band = maps.occupied[i0:i1, j0:j1].copy()
    _, jd = mapper.to_cell((0.0, door_y))
    band[:, max(0, jd - j0 - 8) : jd - j0 + 8] = False  # the door's jambs are real obstacles
    return int(band.sum())


def test_the_default_truncation_leaves_the_floor_behind_a_thin_wall_unoccupied():
    assert _behind_wall_occupied(MappingConfig()) == 0
    # The reference code's 5 voxels (0.5 m; more behind a wall seen at a slant, as the distance is
    # projective) reach into the next room: its floor there is occupied in the map until it is
    # seen from inside (the reason for our 3, whose band ends within 0.55 m of the wall).
    assert _behind_wall_occupied(MappingConfig(truncation_voxels=5)) > 20


def _open_floor_mapper(config: MappingConfig) -> Mapper:
    bounds = np.array([[0.0, 10.0], [0.0, 10.0], [0.0, 2.0]])
    mapper = Mapper(bounds, config)
    mapper.update((2.0, 5.0))  # nothing observed: only the disc around the start is traversable
    return mapper


def test_the_walked_path_becomes_traversable_and_bumps_still_win():
    mapper = _open_floor_mapper(MappingConfig())
    assert not mapper.maps.reachable[mapper.to_cell((6.0, 5.0))]
    mapper.mark_walked(np.array([(2.0, 5.0), (4.0, 5.0), (6.0, 5.0)]))
    maps = mapper.update((6.0, 5.0))
    for x in np.arange(2.0, 6.01, 0.1):  # the whole polyline, no gap between its points
        assert maps.reachable[mapper.to_cell((float(x), 5.0))], x
    assert not maps.reachable[mapper.to_cell((4.0, 5.5))]  # only within walked_clearance_m
    assert mapper.plan((2.0, 5.0), (6.0, 5.0)) is not None
    mapper.mark_blocked((4.0, 5.0), 0.3)  # a bump on the way cuts it again
    maps = mapper.update((6.0, 5.0))
    assert not maps.reachable[mapper.to_cell((2.0, 5.0))]


@pytest.mark.parametrize("clearance", [0.0, 0.15])
def test_walked_clearance_zero_turns_it_off(clearance):
    mapper = _open_floor_mapper(MappingConfig(walked_clearance_m=clearance))
    mapper.mark_walked(np.array([(2.0, 5.0), (6.0, 5.0)]))
    maps = mapper.update((2.0, 5.0))
    assert bool(maps.reachable[mapper.to_cell((5.0, 5.0))]) == (clearance > 0)
