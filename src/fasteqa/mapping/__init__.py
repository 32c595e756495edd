"""Mapping and exploration core: TSDF fusion, 2D maps, doorway frontiers, frontiers and paths.

Arrays in, arrays out: this package imports only numpy, scipy and numba (never the
simulator or perception). ``Mapper`` is the facade the agent uses.
"""

import os

# numba's OpenMP workers otherwise spin after every parallel kernel and steal the CPU from the
# numpy / scipy work that follows (on 2 busy cores: 16 ms instead of 3.6 ms per 640x480 frame).
# A default only: it takes effect if OpenMP is not loaded yet, and a user's setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from fasteqa.mapping.config import MappingConfig  # noqa: E402
from fasteqa.mapping.mapper import Frontier, Mapper, Maps2D, PlannedPath  # noqa: E402
from fasteqa.mapping.tsdf import TSDFVolume  # noqa: E402

__all__ = ["Frontier", "Mapper", "MappingConfig", "Maps2D", "PlannedPath", "TSDFVolume"]
