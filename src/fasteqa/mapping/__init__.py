"""Mapping and exploration core: TSDF fusion, 2D maps, doorway frontiers, frontiers and paths.

Arrays in, arrays out: this package imports only numpy, scipy, numba and scikit-learn (never the
simulator or perception). ``Mapper`` is the facade the agent uses.
"""

from fasteqa.mapping.config import MappingConfig
from fasteqa.mapping.mapper import Frontier, Mapper, Maps2D, Path
from fasteqa.mapping.tsdf import TSDFVolume

__all__ = ["Frontier", "Mapper", "MappingConfig", "Maps2D", "Path", "TSDFVolume"]
