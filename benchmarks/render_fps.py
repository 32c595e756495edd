"""Frames per second of the procedural house renderer (RGB + depth + label images, read back).

For each house seed, a path of camera poses (navigable points, random headings, the agent's camera)
is rendered at each resolution and asset tier; the first frame (GL set-up) is not timed. Prints
one line per (tier, resolution): median fps over houses, frame time percentiles, CPU time per frame
(all threads; on a shared machine fps falls with the load average, CPU time much less) and the
triangles drawn after culling.

Examples:
    python benchmarks/render_fps.py                          # seeds 0-3, 40 frames, 640x480 + 320x240
    python benchmarks/render_fps.py --seeds 5 6 --frames 100 --tiers furnished
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time

import numpy as np

from fasteqa.config import CameraConfig
from fasteqa.sim.procedural.navigation import Navigator
from fasteqa.sim.procedural.renderer import HouseRenderer
from fasteqa.sim.procedural.simulator import build_house, camera_pose
from fasteqa.types import Pose

RESOLUTIONS = ((640, 480), (320, 240))


def path_poses(house, n: int, seed: int) -> list[Pose]:
    """n poses: random navigable points, each followed by turns in place (as an agent spins)."""
    nav = Navigator(house.nav_grid)
    rng = np.random.default_rng(seed)
    poses = []
    while len(poses) < n:
        x, y = nav.sample_navigable_point(rng)
        yaw = rng.uniform(-math.pi, math.pi)
        for k in range(4):
            poses.append(Pose(float(x), float(y), yaw + k * math.pi / 2))
    return poses[:n]


def bench(house, poses, camera: CameraConfig, tier: str) -> dict:
    r = HouseRenderer(house, camera, tier)
    try:
        r.render(camera_pose(poses[0], camera))  # GL set-up, not timed
        times, cpu, tris = [], [], []
        for p in poses:
            T = camera_pose(p, camera)
            t0, c0 = time.perf_counter(), time.process_time()
            r.render(T)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            tris.append(sum(c for _, c in r.draw_ranges(T)) // 3)
    finally:
        r.close()
    t = np.asarray(times)
    return {
        "fps": float(len(t) / t.sum()),
        "p50_ms": float(np.median(t) * 1e3),
        "p90_ms": float(np.percentile(t, 90) * 1e3),
        "cpu_ms": float(np.sum(cpu) / len(t) * 1e3),
        "tris_total": r.geometry.n_triangles,
        "tris_drawn_mean": float(np.mean(tris)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="Examples:" + __doc__.split("Examples:")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--frames", type=int, default=40, help="frames per house and configuration")
    ap.add_argument(
        "--tiers", nargs="+", default=["furnished", "primitive"], choices=["furnished", "primitive"]
    )
    ap.add_argument("--json", action="store_true", help="print one JSON object per line instead")
    args = ap.parse_args(argv)
    houses = {tier: {s: build_house(s, assets=tier) for s in args.seeds} for tier in args.tiers}
    for tier in args.tiers:
        for w, h in RESOLUTIONS:
            camera = dataclasses.replace(CameraConfig(), width=w, height=h)
            rows = []
            for s in args.seeds:
                house = houses[tier][s]
                rows.append(bench(house, path_poses(house, args.frames, s), camera, tier))
            fps = [r["fps"] for r in rows]
            out = {
                "tier": tier,
                "resolution": f"{w}x{h}",
                "houses": len(rows),
                "frames": args.frames,
                "fps_median": float(np.median(fps)),
                "fps_min": float(np.min(fps)),
                "p50_ms": float(np.median([r["p50_ms"] for r in rows])),
                "p90_ms": float(np.median([r["p90_ms"] for r in rows])),
                "cpu_ms_per_frame": float(np.median([r["cpu_ms"] for r in rows])),
                "load_avg_1min": os.getloadavg()[0],
                "tris_total_mean": float(np.mean([r["tris_total"] for r in rows])),
                "tris_drawn_mean": float(np.mean([r["tris_drawn_mean"] for r in rows])),
            }
            if args.json:
                print(json.dumps(out), flush=True)
            else:
                print(
                    f"{tier:9s} {w}x{h}: {out['fps_median']:6.1f} fps median over {len(rows)} houses "
                    f"(min {out['fps_min']:.1f}; frame p50 {out['p50_ms']:.1f} ms, "
                    f"p90 {out['p90_ms']:.1f} ms, "
                    f"CPU {out['cpu_ms_per_frame']:.1f} ms/frame; load {out['load_avg_1min']:.1f}; "
                    f"{out['tris_drawn_mean']:.0f} of {out['tris_total_mean']:.0f} triangles drawn)",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
