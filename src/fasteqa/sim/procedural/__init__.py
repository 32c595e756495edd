"""The embedded procedural house simulator (no downloads, no GPU).

``ProceduralSimulator(seed, assets="furnished" | "primitive")`` is the entry point; the pieces are
``layout.generate_house`` (floor plan), ``furnishing.furnish`` (furniture), ``navigation``
(occupancy grid, geodesics, motion) and the moderngl ``renderer``.
"""

from fasteqa.sim.procedural.config import HouseConfig
from fasteqa.sim.procedural.simulator import ProceduralSimulator, build_house

__all__ = ["HouseConfig", "ProceduralSimulator", "build_house"]
