"""Save a labelled PNG contact sheet of views from a few procedural houses.

One row per house: views from a corner of its largest rooms, looking at the room's centre (the
agent's camera: 640x480, hfov 120 degrees, 1.5 m high, tilted -30 degrees), optionally followed by
the depth and instance images of the first view.

Examples:
    python tools/contact_sheet.py                               # seeds 0 1 2 -> contact_sheet.png
    python tools/contact_sheet.py --seeds 3 4 --views 5 --assets primitive --out prim.png
    python tools/contact_sheet.py --labels --out sheet_with_labels.png
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import Pose

TILE = (320, 240)


def view_poses(sim: ProceduralSimulator, n_views: int) -> list[tuple[Pose, str]]:
    """Up to n_views poses: per room (largest first) an inset corner looking at the room centre."""
    rooms = sorted(sim.metadata.rooms, key=lambda r: -r.area_m2)
    out: list[tuple[Pose, str]] = []
    for room in rooms:
        cx, cy = room.center
        pts = np.asarray(room.polygon, dtype=np.float64)
        for px, py in list(pts) + [(cx, cy)]:
            d = math.hypot(cx - px, cy - py)
            inset = min(0.7, 0.4 * d) / max(d, 1e-9)
            x, y = px + (cx - px) * inset, py + (cy - py) * inset
            if d > 1e-6 and sim.is_navigable(x, y):
                out.append((Pose(x, y, math.atan2(cy - y, cx - x)), room.name))
                break
        if len(out) >= n_views:
            break
    return out


def colorize_depth(depth: np.ndarray, max_m: float) -> np.ndarray:
    d = np.clip(depth / max_m, 0.0, 1.0)
    rgb = np.stack([d, 1.0 - np.abs(d - 0.5) * 2.0, 1.0 - d], -1)
    rgb[depth <= 0] = 0.0
    return (rgb * 255).astype(np.uint8)


def colorize_ids(ids: np.ndarray) -> np.ndarray:
    h = (ids.astype(np.uint64) * np.uint64(2654435761)) % np.uint64(2**24)
    rgb = np.stack([(h >> np.uint64(s)) & np.uint64(255) for s in (16, 8, 0)], -1).astype(np.uint8)
    rgb[ids == 0] = 40
    return rgb


def tile(img: np.ndarray, label: str) -> Image.Image:
    im = Image.fromarray(img).resize(TILE, Image.Resampling.BILINEAR)
    draw = ImageDraw.Draw(im)
    w = int(draw.textlength(label)) + 8
    draw.rectangle((0, 0, w, 14), fill=(0, 0, 0))
    draw.text((4, 1), label, fill=(255, 255, 255))
    return im


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="Examples:" + __doc__.split("Examples:")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="house seeds (default 0 1 2)")
    ap.add_argument("--views", type=int, default=4, help="views per house (default 4)")
    ap.add_argument("--assets", choices=("furnished", "primitive"), default="furnished")
    ap.add_argument("--labels", action="store_true", help="add depth and instance images of the first view")
    ap.add_argument("--out", type=Path, default=Path("contact_sheet.png"), help="PNG to write")
    args = ap.parse_args(argv)
    if args.views < 1:
        print(f"error: --views must be >= 1, got {args.views}", file=sys.stderr)
        return 2
    rows = []
    for seed in args.seeds:
        t0 = time.perf_counter()
        with ProceduralSimulator(seed, assets=args.assets) as sim:
            tiles = []
            for k, (pose, room) in enumerate(view_poses(sim, args.views)):
                obs = sim.reset(pose)
                tiles.append(tile(obs.rgb, f"seed {seed} | {room} | {args.assets}"))
                if k == 0 and args.labels:
                    tiles.append(tile(colorize_depth(obs.depth, sim.camera.max_depth_m), "depth (0-10 m)"))
                    tiles.append(tile(colorize_ids(obs.instance), "instance ids"))
            rows.append(tiles)
        print(f"seed {seed}: {len(tiles)} tiles in {time.perf_counter() - t0:.1f} s", flush=True)
    cols = max(len(r) for r in rows)
    sheet = Image.new("RGB", (cols * TILE[0], len(rows) * TILE[1]), (20, 20, 20))
    for i, r in enumerate(rows):
        for j, t in enumerate(r):
            sheet.paste(t, (j * TILE[0], i * TILE[1]))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out)
    print(f"wrote {args.out} ({sheet.size[0]}x{sheet.size[1]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
