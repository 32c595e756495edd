"""Agent overhead per step: everything except rendering and model inference.

Runs FAST-EQA episodes (semantic backend) on procedural houses at 640x480, 0.1 m voxels, and
prints per-step median, p90 and max of each stage over full episodes. "Overhead" is mapping (TSDF
integration + 2D maps) plus planning (doorways, frontiers, paths, memory bookkeeping, policy);
render and perception (model inference, here the semantic backend, the room heatmap included)
are reported beside it but not counted. One untimed episode first loads the compiled kernels.
Targets: planning p90 <= 5 ms and max <= 15 ms; overhead median <= 20 ms.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/agent_overhead.py --houses 10 --seed 4000
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from fasteqa.agent import build_agent  # noqa: E402
from fasteqa.bench import load_benchmark  # noqa: E402
from fasteqa.bench.procedural.generator import generate_benchmark, write_jsonl  # noqa: E402
from fasteqa.config import FastEQAConfig  # noqa: E402
from fasteqa.perception.factory import build_perception  # noqa: E402
from fasteqa.sim.procedural import ProceduralSimulator  # noqa: E402
from fasteqa.types import EpisodeTask  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--houses", type=int, default=10, help="number of houses")
    ap.add_argument("--seed", type=int, default=4000, help="first house seed")
    ap.add_argument("--per-house", type=int, default=3, help="questions per house")
    ap.add_argument("--assets", default="primitive", choices=["primitive", "furnished"])
    ap.add_argument("--voxel", type=float, default=0.1, help="TSDF voxel size in metres")
    args = ap.parse_args()

    config = FastEQAConfig().with_overrides({"mapping.voxel_size_m": args.voxel})
    agent = build_agent(config, build_perception(config.perception))
    seeds = list(range(args.seed, args.seed + args.houses))
    with ProceduralSimulator(args.seed + 10_000, assets=args.assets, camera=config.camera) as sim:
        sim.reset()
        agent.perception.bind_scene(sim.metadata)
        agent.run(sim, EpisodeTask("warm-up", sim.scene_id, "Is the TV on?", None, sim.default_start_pose()))
    with tempfile.TemporaryDirectory() as tmp:
        write_jsonl(generate_benchmark(seeds, per_house=args.per_house, rng_seed=0), Path(tmp) / "q.jsonl")
        questions = load_benchmark(str(Path(tmp) / "q.jsonl"))
    per_stage: dict[str, list[float]] = {}
    overhead: list[float] = []
    t0 = time.perf_counter()
    for seed in seeds:
        with ProceduralSimulator(seed, assets=args.assets, camera=config.camera) as sim:
            sim.reset()
            sim.observe()  # create the GL context outside the timed steps
            for q in (q for q in questions if q.scene_id == sim.scene_id):
                agent.perception.bind_scene(sim.metadata)
                result = agent.run(sim, q.task())
                for rec in result.steps:
                    for stage, s in rec.timings_s.items():
                        per_stage.setdefault(stage, []).append(s * 1000)
                    overhead.append((rec.timings_s["mapping"] + rec.timings_s["planning"]) * 1000)
    wall = time.perf_counter() - t0
    print(f"{len(overhead)} steps in {len(questions)} episodes over {len(seeds)} houses, {wall:.1f} s wall")
    print(f"{'stage':<12}{'median ms':>10}{'p90 ms':>10}{'max ms':>10}")
    for stage, values in [*per_stage.items(), ("overhead", overhead)]:
        values = sorted(values)
        note = {"planning": "   (target p90 <= 5, max <= 15)", "overhead": "   (mapping + planning)"}
        print(f"{stage:<12}{statistics.median(values):>10.2f}{values[int(0.9 * (len(values) - 1))]:>10.2f}"
              f"{values[-1]:>10.2f}{note.get(stage, '')}")


if __name__ == "__main__":
    main()
