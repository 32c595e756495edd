"""MappingConfig validation."""

from __future__ import annotations

import pytest

from fasteqa.errors import ConfigError
from fasteqa.mapping import MappingConfig


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"voxel_size_m": -0.1}, "voxel_size_m must be > 0, got -0.1"),
        ({"truncation_voxels": 0}, "truncation_voxels"),
        ({"explored_rows_fraction": 1.5}, "explored_rows_fraction"),
        ({"free_height_m": 0.1}, "floor_clearance_m < free_height_m"),
        ({"doorway_delta_m": 0.05}, "doorway_delta_m"),
        ({"dbscan_min_samples": 0}, "dbscan_min_samples"),
        ({"min_doorway_cluster_cells": 2.5}, "min_doorway_cluster_cells"),
        ({"map_height_m": 0.0}, "map_height_m"),
        ({"unsafe_cost": 0.5}, "unsafe_cost"),
        ({"lintel_band_m": (2.5, 1.9)}, "lintel_band_m"),
        ({"lintel_band_m": "high"}, "lintel_band_m"),
    ],
)
def test_bad_values_are_rejected(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        MappingConfig(**kwargs)


def test_defaults_follow_the_reference_code_where_they_do_not_deviate():
    cfg = MappingConfig()
    assert (cfg.voxel_size_m, cfg.free_height_m) == (0.1, 0.4)
    assert (cfg.dbscan_eps_voxels, cfg.dbscan_min_samples) == (5.0, 3)
    # ours: 3 voxels (the reference's 5 is in agent/reference.py DEVIATIONS)
    assert cfg.truncation_voxels == 3 and cfg.truncation_m == pytest.approx(0.3)


def test_lintel_band_from_json_is_a_tuple():
    assert MappingConfig(lintel_band_m=[1.8, 2.4]).lintel_band_m == (1.8, 2.4)
    assert MappingConfig(lintel_band_m=None).lintel_band_m is None


def test_the_lintel_threshold_is_a_config_field(monkeypatch):
    import numpy as np

    from fasteqa.mapping import Mapper
    from fasteqa.mapping import mapper as mapper_module

    # Four clusters: band unobserved, empty, 15 % solid, 30 % solid.
    monkeypatch.setattr(mapper_module, "solid_fractions", lambda *args: np.array([-1.0, 0.0, 0.15, 0.3]))
    cells, starts = np.zeros((4, 2), np.int64), np.arange(5, dtype=np.int64)
    kept = {}
    for threshold in (0.1, 0.2):
        m = Mapper.around((0.0, 0.0), 0.0, MappingConfig(lintel_min_solid=threshold))
        kept[threshold] = m._lintels(cells, starts).tolist()
    assert kept == {0.1: [True, False, True, True], 0.2: [True, False, False, True]}
    with pytest.raises(ConfigError, match=r"mapping.lintel_min_solid must be in \[0.0, 1.0\]"):
        MappingConfig(lintel_min_solid=1.5)
