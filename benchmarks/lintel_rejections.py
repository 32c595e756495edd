"""The lintel test's rejections at real doors (issue 25, item 6e).

``Mapper._lintels`` drops a doorway cluster whose lintel band (``mapping.lintel_band_m``, the
heights where a door has wall above it) is observed and holds less than
``mapping.lintel_min_solid`` of solid surface: free space above, as between two pieces of
furniture. This runs FAST-EQA episodes (semantic backend) on procedural houses and records every
per-step check of a cluster whose band is observed, with the band's solid fraction; a cluster
centred within ``--near`` metres of one of the house's doors (``metadata.doorways``, kind "door")
is at a real door, where a rejection is false; elsewhere (furniture gaps, corridor pieces) a
rejection is what the test is for. It prints, for each threshold, the share of the checks
rejected at doors and elsewhere:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/lintel_rejections.py --houses 12 --seed 8000
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from fasteqa.agent import build_agent  # noqa: E402
from fasteqa.config import FastEQAConfig  # noqa: E402
from fasteqa.mapping import mapper as mapper_module  # noqa: E402
from fasteqa.mapping.clusters import solid_fractions  # noqa: E402
from fasteqa.perception.factory import build_perception  # noqa: E402
from fasteqa.sim.procedural import ProceduralSimulator  # noqa: E402
from fasteqa.types import EpisodeTask  # noqa: E402

THRESHOLDS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25)
QUESTIONS = ("Is there a unicorn in the attic?", "Where is the sofa?")


def record_checks(checks: list[tuple[tuple[float, float], float]]):
    """Wrap ``Mapper._lintels`` so that every cluster it checks adds (centre xy, solid fraction)."""
    original = mapper_module.Mapper._lintels

    def spy(self, cells, starts):
        band = self.config.lintel_band_m
        if band is not None and len(starts) > 1:
            vol = self.volume
            k0, k1 = vol.height_to_index(band[0]), vol.height_to_index(band[1]) + 1
            fractions = solid_fractions(vol.weight, vol.tsdf, cells, starts, k0, k1)
            for k, f in enumerate(fractions):
                centre = cells[starts[k]:starts[k + 1]].mean(axis=0)
                checks.append((self.to_world((int(round(centre[0])), int(round(centre[1])))), float(f)))
        return original(self, cells, starts)

    mapper_module.Mapper._lintels = spy
    return original


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--houses", type=int, default=12, help="number of houses")
    ap.add_argument("--seed", type=int, default=8000, help="first house seed")
    ap.add_argument("--assets", default="primitive", choices=["primitive", "furnished"])
    ap.add_argument("--near", type=float, default=0.6, help="metres from a door centre that count as at it")
    ap.add_argument("--max-steps", type=int, default=40, help="steps per episode")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    args = ap.parse_args()

    overrides = {"agent.max_steps": args.max_steps}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = float(value) if value.replace(".", "", 1).isdigit() else value
    config = FastEQAConfig().with_overrides(overrides)
    agent = build_agent(config, build_perception(config.perception))
    at_door: list[float] = []
    elsewhere: list[float] = []
    for seed in range(args.seed, args.seed + args.houses):
        with ProceduralSimulator(seed, assets=args.assets, camera=config.camera) as sim:
            doors = [d.center for d in sim.metadata.doorways if d.kind == "door"]
            for i, text in enumerate(QUESTIONS):
                checks: list[tuple[tuple[float, float], float]] = []
                original = record_checks(checks)
                try:
                    agent.perception.bind_scene(sim.metadata)
                    start = sim.default_start_pose()
                    agent.run(sim, EpisodeTask(f"lintel-{seed}-{i}", sim.scene_id, text, None, start))
                finally:
                    mapper_module.Mapper._lintels = original
                for xy, fraction in checks:
                    if fraction < 0:  # band not observed: given the benefit of the doubt
                        continue
                    near = min((math.dist(xy, d) for d in doors), default=math.inf) <= args.near
                    (at_door if near else elsewhere).append(fraction)
    door, other = np.array(at_door), np.array(elsewhere)
    print(f"{len(door)} observed checks of clusters at doors, {len(other)} elsewhere "
          f"({args.houses} houses from seed {args.seed}, {len(QUESTIONS)} episodes each, {args.assets})")
    print(f"{'threshold':>10}{'doors rejected':>16}{'elsewhere rejected':>20}")
    for t in THRESHOLDS:
        print(f"{t:>10.2f}{100 * (door < t).mean():>15.1f}%{100 * (other < t).mean():>19.1f}%")
    if len(door):
        print("solid fraction at doors: " + ", ".join(
            f"p{q} {np.percentile(door, q):.2f}" for q in (1, 5, 10, 25, 50)))


if __name__ == "__main__":
    main()
