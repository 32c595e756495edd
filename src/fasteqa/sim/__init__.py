"""Simulators: the procedural house simulator (default) and the habitat-sim backend.

``make_simulator(scene_id, **kwargs)`` builds the simulator a scene id names; the scene id's prefix
picks the member of ``fasteqa.sim.registry.SIMULATORS``:

- ``"procedural:SEED"``: ``ProceduralSimulator(SEED, assets=..., camera=..., house=...)``.
- ``"habitat:SCENE"``: ``fasteqa.sim.habitat.HabitatSimulator`` (imported only then), with
  ``hm3d_root=`` or the environment variable ``FASTEQA_HM3D_ROOT``; ``house`` and ``assets`` are
  ignored for it.
"""

from __future__ import annotations

import os
from typing import Any

from fasteqa.errors import SceneError
from fasteqa.registry import load_target
from fasteqa.sim.registry import HM3D_ROOT_ENV, SIMULATORS, SimulatorSpec, register_simulator


def scene_kinds() -> tuple[str, ...]:
    """How the registered simulators' scene ids are written ("procedural:SEED", ...)."""
    return tuple(s.scene_syntax for s in SIMULATORS)


def make_simulator(scene_id: str, **kwargs: Any):
    """The simulator of ``scene_id`` (see the module docstring); SceneError for unknown specs."""
    if not isinstance(scene_id, str):
        raise SceneError(f"scene id must be a string, got {scene_id!r}")
    kind, sep, rest = scene_id.partition(":")
    if not sep or kind not in SIMULATORS:
        raise SceneError(f"unknown scene {scene_id!r}; expected one of: {', '.join(scene_kinds())}")
    spec = SIMULATORS.get(kind)
    if not rest.strip():
        raise SceneError(f"unknown scene {scene_id!r}: expected {spec.scene_syntax}")
    options = _options(spec, scene_id, kwargs)
    return load_target(spec.target)(scene_id, **options)


def _options(spec: SimulatorSpec, scene_id: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of ``spec``'s builder: known options, the data folder when it needs
    one; SceneError for unknown options or a missing data folder."""
    opts = {k: v for k, v in kwargs.items() if k not in spec.ignored_options}
    root_option = spec.data_root.option if spec.data_root else None
    unknown = set(opts) - set(spec.options) - {root_option}
    if unknown:
        valid = ", ".join(sorted({*spec.options, *([root_option] if root_option else [])}))
        raise SceneError(f"unknown options {sorted(unknown)} for {scene_id}; valid: {valid}")
    if spec.data_root is not None:
        root = opts.pop(spec.data_root.option, None) or os.environ.get(spec.data_root.env)
        if not root:
            raise SceneError(
                f"{scene_id} needs the {spec.data_root.label}: pass {spec.data_root.option}= "
                f"or set {spec.data_root.env}"
            )
        opts[spec.data_root.option] = root
    return opts


def __getattr__(name: str) -> Any:
    if name == "SCENE_KINDS":  # derived from the registry, so it includes plugin simulators
        return scene_kinds()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "HM3D_ROOT_ENV",
    "SCENE_KINDS",
    "SIMULATORS",
    "SimulatorSpec",
    "make_simulator",
    "register_simulator",
    "scene_kinds",
]
