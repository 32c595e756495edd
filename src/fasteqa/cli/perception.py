"""``fasteqa perception train`` and ``fasteqa perception evaluate``: the network behind the
``learned`` backend (``fasteqa.perception.learned``), trained on rendered procedural views."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

EXAMPLES = {
    "perception train": """examples:
  fasteqa perception train --out runs/perception            # the default recipe (the shipped model)
  fasteqa perception train --recipe tiny --out runs/tiny    # under a minute, for a first look
  fasteqa perception train --houses 40 --seed 50000 --out runs/p40 --threads 1
Rerunning the same command resumes from the last finished epoch (rendered views are kept).""",
    "perception evaluate": """examples:
  fasteqa perception evaluate --houses 20 --seed 30000              # the shipped model
  fasteqa perception evaluate runs/perception --houses 20 --seed 30000 --json
  fasteqa perception evaluate model.onnx --houses 5 --seed 30000 --sheet sheet.html""",
}


def add_perception_commands(
    subs: Any, sub: Callable[..., argparse.ArgumentParser], parser_class: type
) -> None:
    group = sub(subs, "perception", "the learned perception network: train, evaluate")
    psubs = group.add_subparsers(dest="perception_command", metavar="SUBCOMMAND", parser_class=parser_class)
    psubs.required = True
    p = sub(psubs, "train", "train the learned network on rendered procedural views", "perception train")
    p.epilog = EXAMPLES["perception train"]
    p.add_argument("--recipe", default="default", help="training recipe: default (the shipped model) or tiny")
    p.add_argument("--houses", type=int, help="training houses (default: the recipe's)")
    p.add_argument("--seed", type=int, help="seed of the first training house (default: the recipe's)")
    p.add_argument("--epochs", type=int, help="epochs (default: the recipe's)")
    p.add_argument(
        "--threads", type=int, help="torch threads (default: the recipe's, 2); use 1 on a busy machine"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (model.onnx, model.json)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p = sub(psubs, "evaluate", "score a learned model on held-out houses", "perception evaluate")
    p.epilog = EXAMPLES["perception evaluate"]
    p.add_argument("model", nargs="?", default="default",
                   help="model: default (shipped), a training output directory or an .onnx file")  # fmt: skip
    p.add_argument("--houses", type=int, default=20, help="held-out houses (default: 20)")
    p.add_argument("--seed", type=int, default=30000, help="first held-out house seed (default: 30000)")
    p.add_argument("--views", type=int, default=40, help="views per house (default: 40)")
    p.add_argument("--workers", type=int, default=2, help="rendering processes (default: 2)")
    p.add_argument("--threads", type=int, default=1, help="onnxruntime threads (default: 1)")
    p.add_argument(
        "--sheet", metavar="FILE.html", help="write a contact sheet of predictions beside the truth"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _logger(quiet: bool) -> Callable[[str], None]:
    def log(text: str) -> None:
        if not quiet:
            sys.stderr.write(text + "\n")
            sys.stderr.flush()

    return log


def _status(quiet: bool) -> Callable[[str], None] | None:
    if quiet:
        return None
    last = [0.0]
    tty = sys.stderr.isatty()

    def status(text: str) -> None:
        now = time.monotonic()
        if now - last[0] < (0.5 if tty else 30.0):
            return
        last[0] = now
        sys.stderr.write(("\r" + text + "   ") if tty else text + "\n")
        sys.stderr.flush()

    return status


def cmd_perception(args: argparse.Namespace) -> int:
    import dataclasses

    from fasteqa.errors import ConfigError
    from fasteqa.perception.learned.recipe import get_recipe

    log = _logger(args.quiet)
    if args.perception_command == "train":
        from fasteqa.runner.perception_views import train_perception

        recipe = get_recipe(args.recipe).with_houses(args.houses, args.seed)
        for key in ("epochs", "threads"):
            value = getattr(args, key)
            if value is not None:
                if value < 1:
                    raise ConfigError(f"--{key} must be at least 1, got {value}")
                recipe = dataclasses.replace(recipe, **{key: value})
        t0 = time.monotonic()
        card = train_perception(recipe, args.out, log, _status(args.quiet))
        v = card["validation"]
        print(
            f"model {Path(args.out) / card['file']} ({card['parameters']:,} parameters, "
            f"{(time.monotonic() - t0) / 60:.1f} min): validation room_top1 {v['room_top1']:.3f} "
            f"presence_f1 {v['presence_f1']:.3f} color_accuracy {v['color_accuracy']:.3f} "
            f"state_accuracy {v['state_accuracy']:.3f} miou {v['miou']:.3f}"
        )
        return 0
    from fasteqa.runner.perception_views import evaluate_perception

    if args.houses < 1 or args.views < 1:
        raise ConfigError("--houses and --views must be at least 1")
    seeds = list(range(args.seed, args.seed + args.houses))
    m = evaluate_perception(args.model, seeds, args.views, 1, max(1, args.workers), log,
                            sheet=args.sheet, threads=max(1, args.threads))  # fmt: skip
    if args.json:
        print(json.dumps(m))
        return 0
    print(
        f"{m['model']} on {m['views']} views of {m['houses']} held-out houses (seeds {seeds[0]}-{seeds[-1]}):"
    )
    for key in ("room_top1", "presence_precision", "presence_recall", "presence_f1", "color_accuracy",
                "state_accuracy", "miou"):  # fmt: skip
        print(f"  {key:<19} {m[key]:.3f}")
    print(f"  {'ms_per_view':<19} {m['ms_per_view']:.2f}  ({m['threads']} thread(s))")
    named = [(c, v) for c, v in zip(m["classes"], m["iou"], strict=True) if v is not None]
    print("  IoU: " + ", ".join(f"{c} {v:.2f}" for c, v in named))
    if args.sheet:
        print(f"  contact sheet: {args.sheet}")
    return 0
