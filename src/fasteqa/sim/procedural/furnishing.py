"""Furnishing a house: every room gets the recipe of its type (``recipes``), placed by a
``placement.RoomFurnisher``, with sizes, colours, states and models from the ``catalog``.

Determinism: every random number is drawn in the same order whatever the asset tier, so the
metadata of a seed is identical for "furnished" and "primitive"; only ``model`` differs.
"""

from __future__ import annotations

import numpy as np

from fasteqa.sim.procedural.catalog import ASSET_TIERS, model_chooser
from fasteqa.sim.procedural.config import HouseConfig
from fasteqa.sim.procedural.placement import RoomFurnisher
from fasteqa.sim.procedural.recipes import furnish_room
from fasteqa.sim.procedural.scene import House
from fasteqa.types import ObjectInfo

__all__ = ["ASSET_TIERS", "RoomFurnisher", "furnish", "model_chooser"]


def furnish(house: House, rng: np.random.Generator, config: HouseConfig | None = None,
            assets: str = "furnished") -> tuple[ObjectInfo, ...]:
    """Furniture for every room of ``house``, ids 1.. in placement order."""
    config = config or HouseConfig()
    choose_model = model_chooser(assets)
    has_kitchen = any(r.type == "kitchen" for r in house.rooms)
    objects: list[ObjectInfo] = []
    for room in house.rooms:
        f = RoomFurnisher(house, room, rng, config, choose_model, first_id=len(objects) + 1)
        furnish_room(f, kitchenette=(room.type == "living room" and not has_kitchen))
        objects.extend(f.objects)
    return tuple(objects)
