"""Training the learned perception network from labelled views (torch; the ``train`` extra).

``train(recipe, train_views, val_views, out_dir)`` trains ``network.PerceptionNet`` with AdamW and a
one-cycle schedule (linear warm-up, cosine decay), one checkpoint per epoch (``checkpoint.pt``: a
killed run resumes from the last finished epoch with the same recipe), and writes at the end

- ``model.onnx``: the exported network (what the backend runs, through onnxruntime);
- ``model.json``: the model card (classes, input size, recipe, house seeds, validation metrics
  measured on the exported model, sha256 of ``model.onnx``, parameters, wall time, thresholds).

Losses: per-pixel cross-entropy for the category (class-balanced, see ``Recipe.class_weight_power``),
room type, colour (object pixels only), state (lamp and TV pixels only) and surface (wall and
floor pixels only), cross-entropy for the
dominant room and binary cross-entropy for presence. Deterministic for a recipe: seeded torch and
numpy generators, a fixed thread count, deterministic algorithms.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from fasteqa.errors import BackendNotInstalled, ConfigError
from fasteqa.perception.learned.labels import (
    COLOR_CLASSES,
    OBJECT_CLASSES,
    ROOM_CLASSES,
    STATE_CLASSES,
    SURFACE_CLASSES,
)
from fasteqa.perception.learned.metrics import decode, dominant_room_label, evaluate_predictions
from fasteqa.perception.learned.recipe import Recipe
from fasteqa.perception.learned.views import LabelledViews

CARD_VERSION = 1


def _torch():
    try:
        import torch
    except ModuleNotFoundError as e:
        raise BackendNotInstalled("torch (to train the learned perception network)", "train") from e
    return torch


def build_network(recipe: Recipe):
    from fasteqa.perception.learned.network import PerceptionNet

    return PerceptionNet(
        len(OBJECT_CLASSES) + 1, len(ROOM_CLASSES) + 1, len(COLOR_CLASSES) + 1, len(STATE_CLASSES) + 1,
        len(SURFACE_CLASSES) + 1,
        width=recipe.width, in_channels=4 if recipe.use_depth else 3,
    )  # fmt: skip


def _inputs(views: LabelledViews, index: np.ndarray, use_depth: bool, flip: np.ndarray | None = None):
    x = views.inputs(index)
    if not use_depth:
        x = x[:, :3]
    if flip is not None and flip.any():
        x[flip] = x[flip][..., ::-1]
    return x


def _targets(views: LabelledViews, index: np.ndarray, recipe: Recipe, flip: np.ndarray | None = None):
    """Per-pixel labels at the output resolution (the centre pixel of each 2x2 cell) and the
    per-view labels."""
    out = {}
    for key in ("category", "room", "color", "state", "surface"):
        a = getattr(views, key)[index][:, 1::2, 1::2].astype(np.int64)
        if flip is not None and flip.any():
            a[flip] = a[flip][..., ::-1]
        out[key] = a
    full_cat = views.category[index]
    n_cat = len(OBJECT_CLASSES) + 1
    share = np.stack([np.bincount(c.ravel(), minlength=n_cat) / c.size for c in full_cat])
    out["presence"] = (share[:, 1:] >= recipe.presence_label_fraction).astype(np.float32)
    dom = np.array([dominant_room_label(r, len(ROOM_CLASSES) + 1) for r in views.room[index]])
    out["dominant_room"] = np.where(dom > 0, dom - 1, -100)
    return out


def class_weights(views: LabelledViews, power: float) -> np.ndarray:
    counts = np.bincount(views.category[:, 1::2, 1::2].ravel(), minlength=len(OBJECT_CLASSES) + 1)
    freq = np.maximum(counts, 1) / counts.sum()
    w = (freq / np.median(freq[counts > 0])) ** -power
    return np.clip(w, 0.2, 5.0).astype(np.float32)


def _lr_at(step: int, total: int, recipe: Recipe) -> float:
    warm = max(1, int(recipe.warmup_fraction * total))
    if step < warm:
        return recipe.lr * (step + 1) / warm
    t = (step - warm) / max(1, total - warm)
    return recipe.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * t)))


def predict_torch(net, views: LabelledViews, use_depth: bool, batch: int = 64):
    torch = _torch()
    net.eval()
    preds = []
    with torch.no_grad():
        for s in range(0, len(views), batch):
            index = np.arange(s, min(len(views), s + batch))
            outs = net(torch.from_numpy(_inputs(views, index, use_depth)))
            preds.extend(decode(tuple(o.numpy() for o in outs)))
    return preds


def train(
    recipe: Recipe,
    train_views: LabelledViews,
    val_views: LabelledViews,
    out_dir: str | Path,
    log: Callable[[str], None] = print,
    status: Callable[[str], None] | None = None,
) -> dict:
    """Train, export and write the model card; returns the card. See the module docstring."""
    torch = _torch()
    from torch.nn import functional as F

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(recipe.threads)
    torch.manual_seed(recipe.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    net = build_network(recipe)
    opt = torch.optim.AdamW(net.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    weights = dict(recipe.loss_weights)
    cw = torch.from_numpy(class_weights(train_views, recipe.class_weight_power))
    steps_per_epoch = math.ceil(len(train_views) / recipe.batch_size)
    total = steps_per_epoch * recipe.epochs
    history: list[dict] = []
    start_epoch, wall = 0, 0.0
    ckpt = out / "checkpoint.pt"
    if ckpt.exists():
        state = torch.load(ckpt, weights_only=False)
        if _identity(state["recipe"]) != _identity(recipe.to_json()):
            raise ConfigError(
                f"{ckpt} was written by another recipe; use another --out or delete the checkpoint"
            )
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        start_epoch, history, wall = state["epoch"], state["history"], state["wall_s"]
        log(f"resuming from epoch {start_epoch} of {recipe.epochs} ({ckpt})")
    for epoch in range(start_epoch, recipe.epochs):
        t0 = time.monotonic()
        net.train()
        rng = np.random.default_rng([recipe.seed, epoch])
        torch.manual_seed(recipe.seed * 1000 + epoch)
        order = rng.permutation(len(train_views))
        running = 0.0
        for b in range(steps_per_epoch):
            index = np.sort(order[b * recipe.batch_size : (b + 1) * recipe.batch_size])
            flip = rng.random(len(index)) < 0.5 if recipe.flip else None
            x = torch.from_numpy(np.ascontiguousarray(_inputs(train_views, index, recipe.use_depth, flip)))
            y = {
                k: torch.from_numpy(np.ascontiguousarray(v))
                for k, v in _targets(train_views, index, recipe, flip).items()
            }
            for g in opt.param_groups:
                g["lr"] = _lr_at(epoch * steps_per_epoch + b, total, recipe)
            cat, room, color, st, surface, dom, pres = net(x)
            losses = {
                "category": F.cross_entropy(cat, y["category"], weight=cw),
                "room": F.cross_entropy(room, y["room"]),
                "color": _masked_ce(F, color, y["color"]),
                "state": _masked_ce(F, st, y["state"]),
                "surface": _masked_ce(F, surface, y["surface"]),
                "dominant_room": _masked_ce(F, dom, y["dominant_room"], ignore=-100),
                "presence": F.binary_cross_entropy_with_logits(pres, y["presence"]),
            }
            loss = sum(weights[k] * v for k, v in losses.items())
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            running = loss.item() if b == 0 else 0.95 * running + 0.05 * loss.item()
            if status is not None:
                status(f"epoch {epoch + 1}/{recipe.epochs} step {b + 1}/{steps_per_epoch} loss {running:.3f}")
        metrics = evaluate_predictions(val_views, predict_torch(net, val_views, recipe.use_depth))
        wall += time.monotonic() - t0
        history.append(
            {"epoch": epoch + 1, "loss": round(running, 4), **_headline(metrics), "wall_s": round(wall, 1)}
        )
        log(
            f"epoch {epoch + 1}/{recipe.epochs}: loss {running:.3f}  "
            f"val room_top1 {metrics['room_top1']:.3f} "
            f"presence_f1 {metrics['presence_f1']:.3f} color {metrics['color_accuracy']:.3f} "
            f"state {metrics['state_accuracy']:.3f} miou {metrics['miou']:.3f}  ({wall / 60:.1f} min)"
        )
        tmp = ckpt.with_suffix(".tmp")
        torch.save(
            {"recipe": recipe.to_json(), "model": net.state_dict(), "optimizer": opt.state_dict(),
             "epoch": epoch + 1, "history": history, "wall_s": wall}, tmp,
        )  # fmt: skip
        tmp.replace(ckpt)
    return export(net, recipe, val_views, out, history, wall, len(train_views))


def _identity(recipe_json: dict) -> dict:
    """What must match to resume: the recipe less how it is executed (threads, render workers;
    the thread count can change the last bits of float sums, not the recipe)."""
    return {k: v for k, v in recipe_json.items() if k not in ("threads", "render_workers")}


def _masked_ce(F, logits, target, ignore: int = 0):
    """Cross-entropy over the targets that are not ``ignore``; 0 (with a gradient) when none is."""
    if not bool((target != ignore).any()):
        return logits.sum() * 0.0
    return F.cross_entropy(logits, target, ignore_index=ignore)


def _headline(metrics: dict) -> dict:
    keys = ("room_top1", "presence_f1", "color_accuracy", "state_accuracy", "surface_accuracy", "miou")
    return {k: round(float(metrics[k]), 4) for k in keys}


def presence_rule(val_views: LabelledViews, predictions) -> dict:
    """The presence threshold and minimum predicted share with the best F1 on the validation
    houses (the backend reports a category when both hold), and whether the dominant room is
    read from its head or from the pixels (the better on the validation houses)."""
    n_cat = predictions[0].category.shape[0]
    per_view = []
    for i, pred in enumerate(predictions):
        share = np.bincount(val_views.category[i].ravel(), minlength=n_cat) / val_views.category[i].size
        labels = pred.category_map()
        said_share = np.bincount(labels.ravel(), minlength=n_cat) / labels.size
        per_view.append((share[1:], said_share[1:], pred.presence))
    best = None
    for threshold in (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5):
        for min_pixels in (0.0, 0.001, 0.002, 0.005, 0.01):
            tp = fp = fn = 0
            for share, said_share, presence in per_view:
                truth = share >= 0.01
                partial = (share > 0) & ~truth
                said = (presence >= threshold) & (said_share >= min_pixels) & ~partial
                tp += int((said & truth).sum())
                fp += int((said & ~truth).sum())
                fn += int((truth & ~said).sum())
            f1 = 2 * tp / (2 * tp + fp + fn) if tp else 0.0
            if best is None or f1 > best[0] + 1e-9:
                best = (f1, threshold, min_pixels)
    m = evaluate_predictions(val_views, predictions, best[1], best[2])
    room_from = "head" if m["room_top1_head"] >= m["room_top1_pixels"] else "pixels"
    return {
        "presence": best[1], "presence_min_pixels": best[2], "room_from": room_from,
        "chosen_on": "validation presence_f1 and room_top1",
    }  # fmt: skip


def export(
    net, recipe: Recipe, val_views: LabelledViews, out: Path, history: list, wall: float, n_train: int
) -> dict:
    """Export ``model.onnx``, measure it on the validation views and write ``model.json``."""
    torch = _torch()
    from fasteqa.perception.learned.inference import LearnedModel
    from fasteqa.perception.learned.network import OUTPUTS

    net.eval()
    w, h = recipe.input_size
    dummy = torch.zeros(1, 4 if recipe.use_depth else 3, h, w)
    onnx_path = out / "model.onnx"
    with warnings.catch_warnings():  # the TorchScript exporter is deprecated but needs no onnxscript
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            net, (dummy,), str(onnx_path), input_names=["view"], output_names=list(OUTPUTS),
            dynamic_axes={"view": {0: "batch"}, **{o: {0: "batch"} for o in OUTPUTS}},
            opset_version=17, dynamo=False,
        )  # fmt: skip
    card = {
        "format": CARD_VERSION,
        "name": recipe.name,
        "file": onnx_path.name,
        "sha256": hashlib.sha256(onnx_path.read_bytes()).hexdigest(),
        "parameters": int(sum(p.numel() for p in net.parameters())),
        "input": {
            "size": list(recipe.input_size),
            "channels": ["r", "g", "b", "depth"][: 4 if recipe.use_depth else 3],
        },
        "classes": {
            "category": ["background", *OBJECT_CLASSES], "room": ["none", *ROOM_CLASSES],
            "color": ["none", *COLOR_CLASSES], "state": ["none", *STATE_CLASSES],
            "surface": ["none", *SURFACE_CLASSES],
        },
        "thresholds": {"presence": 0.5, "presence_min_pixels": 0.002},
        "recipe": recipe.to_json(),
        "houses": {
            "train": [recipe.train_seed, recipe.train_seed + recipe.train_houses - 1],
            "validation": [recipe.val_seed, recipe.val_seed + recipe.val_houses - 1],
            "train_views": n_train,
            "validation_views": len(val_views),
        },
        "history": history,
        "wall_s": round(wall, 1),
        "torch": torch.__version__,
    }  # fmt: skip
    model = LearnedModel(onnx_path, card, threads=recipe.threads)
    predictions = model.predict_views(val_views)
    card["thresholds"] = presence_rule(val_views, predictions)
    model.presence_rule = {
        "presence_threshold": card["thresholds"]["presence"],
        "presence_min_pixels": card["thresholds"]["presence_min_pixels"],
        "room_from": card["thresholds"]["room_from"],
    }
    metrics = evaluate_predictions(val_views, predictions, **model.presence_rule)
    card["validation"] = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in metrics.items()}
    (out / "model.json").write_text(json.dumps(card, indent=1) + "\n")
    return card
