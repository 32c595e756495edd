"""Coverage of the reachable floor when an episode ends "explored" (tests and benchmarks)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fasteqa.agent import build_agent
from fasteqa.agent.registry import get_preset
from fasteqa.perception.factory import build_perception
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import EpisodeTask

# Nothing in any house answers this, so the agent explores until the map says it is done or the
# budget is spent.
QUESTION = "Is there a unicorn in the attic?"


@dataclass(frozen=True)
class CoverageResult:
    seed: int
    stop_reason: str
    steps: int
    coverage: float
    """Fraction of the house's navigable floor (the simulator's nav grid) the map marks explored."""


class _LastMaps:
    maps = None

    def on_step(self, rec, obs, maps, doorways, frontiers) -> None:
        self.maps = maps

    def on_end(self, result) -> None:
        pass


def floor_coverage(sim: ProceduralSimulator, maps) -> float:
    """Fraction of the navigable floor cells of ``sim`` whose centre lies in an explored cell."""
    g = sim.house.nav_grid
    ii, jj = np.nonzero(g.navigable)
    xs = g.origin[0] + (ii + 0.5) * g.resolution_m
    ys = g.origin[1] + (jj + 0.5) * g.resolution_m
    ci = np.floor((xs - maps.origin[0]) / maps.voxel_size_m).astype(np.int64)
    cj = np.floor((ys - maps.origin[1]) / maps.voxel_size_m).astype(np.int64)
    ok = (ci >= 0) & (cj >= 0) & (ci < maps.explored.shape[0]) & (cj < maps.explored.shape[1])
    seen = np.zeros(len(xs), dtype=bool)
    seen[ok] = maps.explored[ci[ok], cj[ok]]
    return float(seen.mean()) if len(seen) else 1.0


def run_coverage(seeds, max_steps: int = 80, policy: str = "fast-eqa") -> list[CoverageResult]:
    """One episode per house seed: where it stopped and how much of the floor its map explored."""
    config = get_preset(policy).with_overrides(
        {"camera.width": 160, "camera.height": 120, "agent.max_steps": max_steps,
         "agent.budget_factor": 100.0}
    )
    agent = build_agent(config, build_perception(config.perception))
    out = []
    for seed in seeds:
        with ProceduralSimulator(seed, assets="primitive", camera=config.camera) as sim:
            task = EpisodeTask(f"coverage-{seed}", sim.scene_id, QUESTION, None, sim.default_start_pose())
            last = _LastMaps()
            agent.perception.bind_scene(sim.metadata)
            result = agent.run(sim, task, last)
            cov = floor_coverage(sim, last.maps)
            out.append(CoverageResult(seed, result.stop_reason, len(result.steps), cov))
    return out
