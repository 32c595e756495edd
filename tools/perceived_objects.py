"""How well the learned backend's perceived object table matches a house's ground truth.

The learned backend answers from objects it fused itself (``perception/learned/scene.py``): a
question fails when an object is missing, invented, put in the wrong room or given the wrong colour
or state. This tool feeds ``--views`` views at random navigable poses of each house to one
``PerceivedScene`` and compares its confirmed objects (seen in ``min_object_views`` views) with
the simulator's: a perceived object matches the ground-truth object of its category whose centre
is nearest, when that lies within max(1 m, the object's footprint); per house and in total it
prints the precision of the perceived objects (matched / confirmed, and why the others did not
match: no object of that category in the house, or none near), and of the matched ones how often
the room type, colour and state agree.

Random views are not an agent's trajectory (which sees each object from several nearby poses),
so these figures rank changes to the fusion rules rather than predict SR.

Examples:
    python tools/perceived_objects.py --seeds 17000 17010          # houses 17000..17009
    python tools/perceived_objects.py --seeds 30000 30005 --views 60 --generator 2
"""

from __future__ import annotations

import argparse
import math
from collections import Counter

import numpy as np

from fasteqa.config import CameraConfig
from fasteqa.errors import SceneError
from fasteqa.perception.learned.backend import LearnedBackend
from fasteqa.sim.procedural import HouseConfig, ProceduralSimulator
from fasteqa.types import Pose


def check_house(backend: LearnedBackend, seed: int, n_views: int, generator: int) -> Counter | None:
    """The match counts of house ``seed`` (None when the seed makes no house)."""
    try:
        sim = ProceduralSimulator(
            seed, assets="furnished", camera=CameraConfig(), house=HouseConfig(generator_version=generator)
        )
    except SceneError:
        return None
    out: Counter = Counter()
    with sim:
        meta = sim.metadata
        backend.bind_scene(meta)
        scene = backend.scene
        rng = np.random.default_rng(seed)
        for _ in range(n_views):
            x, y = sim.sample_navigable_point(rng)
            scene.prediction(sim.reset(Pose(float(x), float(y), float(rng.uniform(-np.pi, np.pi)))))
        truth_rooms = {r.id: r.type for r in meta.rooms}
        confirmed = scene.confirmed_ids()
        for obj in scene.objects.values():
            if obj.id not in confirmed:
                continue
            out["confirmed"] += 1
            same = [g for g in meta.objects if g.category == obj.category]
            if not same:
                out["no such category"] += 1
                continue
            best = min(same, key=lambda g: math.dist(g.position[:2], obj.position[:2]))
            if math.dist(best.position[:2], obj.position[:2]) > max(1.0, max(best.size_m[:2])):
                out["none near"] += 1
                continue
            out["matched"] += 1
            perceived_room = scene.rooms[obj.room_id].type if obj.room_id in scene.rooms else None
            out["room ok"] += perceived_room == truth_rooms.get(best.room_id)
            for attr in ("color", "state"):
                if getattr(best, attr):
                    out[f"{attr} n"] += 1
                    out[f"{attr} ok"] += getattr(obj, attr) == getattr(best, attr)
    return out


def summary(c: Counter) -> str:
    def share(a: str, b: str) -> str:
        return f"{c[a] / c[b]:.3f}" if c[b] else "-"

    return (
        f"confirmed {c['confirmed']:4d}  precision {share('matched', 'confirmed')} "
        f"(no such category {c['no such category']}, none near {c['none near']})  "
        f"room {share('room ok', 'matched')}  colour {share('color ok', 'color n')}  "
        f"state {share('state ok', 'state n')}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=(17000, 17010), metavar=("FIRST", "END"),
                    help="houses FIRST..END-1 (default 17000 17010)")
    ap.add_argument("--views", type=int, default=40, help="random views per house (default 40)")
    ap.add_argument("--generator", type=int, default=1, help="house generator version (default 1)")
    ap.add_argument("--model", default="default", help="a model.onnx (default: the shipped one)")
    args = ap.parse_args(argv)
    from fasteqa.perception.learned.backend import LearnedConfig

    backend = LearnedBackend(LearnedConfig(model=args.model))
    total: Counter = Counter()
    for seed in range(*args.seeds):
        counts = check_house(backend, seed, args.views, args.generator)
        if counts is None:
            print(f"house {seed}: no valid house")
            continue
        total += counts
        print(f"house {seed}: {summary(counts)}", flush=True)
    print(f"all:        {summary(total)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
