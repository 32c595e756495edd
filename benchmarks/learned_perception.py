"""Learned perception cost per view, against baselines measured in the same run.

Renders ``--views`` agent views (640x480, furnished) of procedural houses, then times, per view:

- the network alone through onnxruntime at the model's input size, with 1 and with 2 threads
  (target: at most 15 ms per view on 2 cores);
- the same network in torch (the training build), when torch is installed: the ratio shows what
  onnxruntime buys;
- the whole ``learned`` backend for one view (network, segments, back-projection, fusion, the
  captioner and the relevance scores), against the ``semantic`` backend (the oracle's label
  look-ups) on the same views.

Medians over the views, after one untimed warm-up each.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/learned_perception.py --views 60
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from fasteqa.perception.learned.backend import LearnedBackend, LearnedConfig  # noqa: E402
from fasteqa.perception.learned.inference import LearnedModel  # noqa: E402
from fasteqa.perception.learned.labels import network_input  # noqa: E402
from fasteqa.perception.semantic.backend import SemanticBackend  # noqa: E402
from fasteqa.sim.procedural import ProceduralSimulator  # noqa: E402
from fasteqa.types import Pose  # noqa: E402


def _median_ms(fn, items) -> float:
    fn(items[0])
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        times.append(1000.0 * (time.perf_counter() - t0))
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, default=60, help="views to time (default: 60)")
    ap.add_argument("--seed", type=int, default=31000, help="first house seed (default: 31000)")
    ap.add_argument("--model", default="default", help="learned model (default: the shipped one)")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    observations, metadata = [], []
    seed = args.seed
    while len(observations) < args.views:
        with ProceduralSimulator(seed) as sim:
            for _ in range(min(20, args.views - len(observations))):
                x, y = sim.sample_navigable_point(rng)
                observations.append(sim.reset(Pose(float(x), float(y), float(rng.uniform(-np.pi, np.pi)))))
                metadata.append(sim.metadata)
        seed += 1
    print(f"{len(observations)} views of {seed - args.seed} houses at 640x480")

    rows = []
    for threads in (1, 2):
        model = LearnedModel(args.model, threads=threads)
        inputs = [network_input(o.rgb, o.depth, model.size)[None] for o in observations]
        rows.append((f"network, onnxruntime, {threads} thread(s)", _median_ms(model.run, inputs)))
    try:
        import torch

        from fasteqa.perception.learned.recipe import Recipe
        from fasteqa.perception.learned.train import build_network

        recipe = Recipe(**{k: v for k, v in model.card["recipe"].items()
                           if k in ("width", "use_depth")})  # fmt: skip
        net = build_network(recipe).eval()
        torch.set_num_threads(2)
        with torch.no_grad():
            rows.append(("network, torch, 2 threads", _median_ms(lambda x: net(torch.from_numpy(x)), inputs)))
    except ModuleNotFoundError:
        print("torch not installed: no torch baseline")
    print(f"input size {model.size[0]}x{model.size[1]}, {model.card['parameters']:,} parameters")

    def one_view(backend, i: int) -> None:
        """What the agent asks of a new view: its caption, target relevance, rooms in view."""
        backend.bind_scene(metadata[i])  # a fresh scene: the view is perceived anew
        o = observations[i]
        backend.caption(o)
        backend.score(o, ["bed", "lamp"])
        backend.classify(o, backend.room_vocabulary)

    index = list(range(len(observations)))
    learned = LearnedBackend(LearnedConfig(model=args.model))  # the default: 1 thread
    semantic = SemanticBackend()
    rows.append(("learned backend, one view (1 thread)", _median_ms(lambda i: one_view(learned, i), index)))
    rows.append(("semantic backend, one view (oracle)", _median_ms(lambda i: one_view(semantic, i), index)))
    base = rows[0][1]
    width = max(len(name) for name, _ in rows)
    for name, ms in rows:
        print(f"  {name:<{width}}  {ms:7.2f} ms/view  ({ms / base:5.2f}x the 1-thread network)")


if __name__ == "__main__":
    main()
