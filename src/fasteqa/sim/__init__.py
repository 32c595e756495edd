"""Simulators: the procedural house simulator (default) and the habitat-sim backend.

``make_simulator(scene_id, **kwargs)`` builds the simulator a scene id names:

- ``"procedural:SEED"``: ``ProceduralSimulator(SEED, assets=..., camera=..., house=...)``.
- ``"habitat:SCENE"``: ``fasteqa.sim.habitat.HabitatSimulator`` (imported only then), with
  ``hm3d_root=`` or the environment variable ``FASTEQA_HM3D_ROOT``; ``house`` and ``assets`` are
  ignored for it.
"""

from __future__ import annotations

import os
import re
from typing import Any

from fasteqa.errors import SceneError

SCENE_KINDS = ("procedural:SEED", "habitat:SCENE")
HM3D_ROOT_ENV = "FASTEQA_HM3D_ROOT"
_SEED = re.compile(r"^\d+$")


def make_simulator(scene_id: str, **kwargs: Any):
    """The simulator of ``scene_id`` (see the module docstring); SceneError for unknown specs."""
    if not isinstance(scene_id, str):
        raise SceneError(f"scene id must be a string, got {scene_id!r}")
    kind, _, rest = scene_id.partition(":")
    if kind == "procedural":
        if not _SEED.match(rest.strip()):
            raise SceneError(
                f"bad procedural scene id {scene_id!r}: expected procedural:SEED with an integer SEED"
            )
        from fasteqa.sim.procedural import ProceduralSimulator

        allowed = {"assets", "camera", "house"}
        unknown = set(kwargs) - allowed
        if unknown:
            valid = ", ".join(sorted(allowed))
            raise SceneError(f"unknown options {sorted(unknown)} for {scene_id}; valid: {valid}")
        return ProceduralSimulator(int(rest.strip()), **kwargs)
    if kind == "habitat" and rest.strip():
        from fasteqa.sim.habitat import HabitatSimulator

        opts = {k: v for k, v in kwargs.items() if k not in ("house", "assets")}
        root = opts.pop("hm3d_root", None) or os.environ.get(HM3D_ROOT_ENV)
        if not root:
            raise SceneError(f"{scene_id} needs the HM3D folder: pass hm3d_root= or set {HM3D_ROOT_ENV}")
        return HabitatSimulator(scene_id, root, **opts)
    raise SceneError(f"unknown scene {scene_id!r}; expected one of: {', '.join(SCENE_KINDS)}")


__all__ = ["HM3D_ROOT_ENV", "SCENE_KINDS", "make_simulator"]
