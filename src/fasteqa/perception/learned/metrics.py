"""What the learned network's outputs mean per view, and how well they match the labels.

``decode`` turns the network's logits (numpy, any batch) into probabilities; ``ViewPrediction``
holds one view's; ``evaluate_predictions`` scores predictions against ``LabelledViews``:

- ``miou`` and ``iou``: per-class IoU of the object category per pixel (background included),
  averaged over the classes present in the labels or predicted;
- ``room_top1``: the dominant room type of each view (the type covering most labelled pixels; views
  with no room pixel skipped) against the network's: its dominant-room head (``room_from="head"``)
  or the type most of its room pixels say (``"pixels"``, what the room classifier reports);
  ``room_top1_head`` and ``room_top1_pixels`` give both;
- ``presence_precision`` / ``recall`` / ``f1``: categories in view. A category counts as present in
  the labels when it covers at least ``presence_min_fraction`` (1 %) of the view; predicted as the
  backend reports it (``present_categories``). A prediction of a category that covers more than 0
  but less than 1 % is neither right nor wrong (an object half out of view);
- ``color_accuracy``: objects covering at least 2 % with a colour label; the predicted colour is the
  colour head's mean probability over the object's pixels that were predicted as its category
  (no such pixel: wrong);
- ``state_accuracy``: likewise for objects with an on/off state (lamps, TVs), at least 1 %;
- ``surface_accuracy``: the wall paint or floor finish of the labelled wall and floor pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fasteqa.perception.learned.views import LabelledViews


def _softmax(x: np.ndarray, axis: int) -> np.ndarray:
    e = np.exp(x - x.max(axis=axis, keepdims=True))
    return e / e.sum(axis=axis, keepdims=True)


@dataclass(eq=False)
class ViewPrediction:
    """One view's probabilities at the network's output resolution (h', w').

    category (C, h', w'), room (R, h', w'), color (K, h', w'), state (3, h', w'), surface
    (S, h', w'); dominant_room (R-1,), presence (C-1,)."""

    category: np.ndarray
    room: np.ndarray
    color: np.ndarray
    state: np.ndarray
    surface: np.ndarray
    dominant_room: np.ndarray
    presence: np.ndarray

    def category_map(self) -> np.ndarray:
        return self.category.argmax(axis=0)

    def room_map(self) -> np.ndarray:
        return self.room.argmax(axis=0)

    def present_categories(self, threshold: float, min_fraction: float) -> list[int]:
        """Category labels (1-based) reported in view: the presence head at least ``threshold``
        and at least ``min_fraction`` of the pixels predicted as that category."""
        labels = self.category_map()
        counts = np.bincount(labels.ravel(), minlength=self.category.shape[0])
        share = counts / labels.size
        return [
            c
            for c in range(1, self.category.shape[0])
            if self.presence[c - 1] >= threshold and share[c] >= min_fraction
        ]


def decode(outputs: tuple[np.ndarray, ...]) -> list[ViewPrediction]:
    """Network logits (category, room, color, state, surface, dominant_room, presence) -> per-view
    probabilities."""
    cat, room, color, state, surface, dom, pres = outputs
    cat, room, color, state, surface = (_softmax(a, 1) for a in (cat, room, color, state, surface))
    dom = _softmax(dom, 1)
    pres = 1.0 / (1.0 + np.exp(-pres))
    return [
        ViewPrediction(cat[i], room[i], color[i], state[i], surface[i], dom[i], pres[i])
        for i in range(cat.shape[0])
    ]


def upsample(a: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Nearest upsampling of the last two axes to ``shape``."""
    h, w = a.shape[-2:]
    rows = np.minimum((np.arange(shape[0]) * h) // shape[0], h - 1)
    cols = np.minimum((np.arange(shape[1]) * w) // shape[1], w - 1)
    return a[..., rows[:, None], cols[None, :]]


def dominant_room_label(room: np.ndarray, n_rooms: int) -> int:
    """The room label (1-based) covering most pixels of a label image; 0 when none."""
    counts = np.bincount(room.ravel(), minlength=n_rooms)
    counts[0] = 0
    return int(counts.argmax()) if counts.max() > 0 else 0


def evaluate_predictions(
    views: LabelledViews,
    predictions: list[ViewPrediction],
    presence_threshold: float = 0.5,
    presence_min_pixels: float = 0.002,
    presence_min_fraction: float = 0.01,
    color_min_fraction: float = 0.02,
    state_min_fraction: float = 0.01,
    room_from: str = "head",
) -> dict:
    """The metrics of the module docstring, as one dict of fractions in [0, 1]."""
    n_cat = predictions[0].category.shape[0]
    n_room = predictions[0].room.shape[0]
    inter = np.zeros(n_cat)
    union = np.zeros(n_cat)
    room_hits = room_n = room_pixel_hits = 0
    tp = fp = fn = 0
    color_tally, state_tally = [0, 0], [0, 0]  # [right, counted]
    surface_hits = surface_n = 0
    for i, pred in enumerate(predictions):
        shape = views.category.shape[1:]
        gt = views.category[i].astype(np.int64)
        pc = upsample(pred.category_map(), shape)
        both = np.bincount(gt.ravel() * n_cat + pc.ravel(), minlength=n_cat * n_cat).reshape(n_cat, n_cat)
        inter += np.diag(both)
        union += both.sum(0) + both.sum(1) - np.diag(both)
        dom = dominant_room_label(views.room[i], n_room)
        if dom:
            room_n += 1
            room_hits += int(pred.dominant_room.argmax() + 1 == dom)
            room_pixel_hits += int(dominant_room_label(pred.room_map(), n_room) == dom)
        share = np.bincount(gt.ravel(), minlength=n_cat) / gt.size
        truth = {c for c in range(1, n_cat) if share[c] >= presence_min_fraction}
        partial = {c for c in range(1, n_cat) if 0 < share[c] < presence_min_fraction}
        said = set(pred.present_categories(presence_threshold, presence_min_pixels)) - partial
        tp += len(said & truth)
        fp += len(said - truth)
        fn += len(truth - said)
        surf = views.surface[i] > 0
        if surf.any():
            ps = upsample(pred.surface.argmax(axis=0), shape)
            surface_n += int(surf.sum())
            surface_hits += int((ps[surf] == views.surface[i][surf]).sum())
        inst = views.instance[i]
        ids, counts = np.unique(inst[inst > 0], return_counts=True)
        color_up = upsample(pred.color, shape)
        state_up = upsample(pred.state, shape)
        for oid, n in zip(ids.tolist(), counts.tolist(), strict=True):
            mask = inst == oid
            hit = mask & (pc == int(gt[mask][0]))  # the object's pixels predicted as its category
            for labels, probs, min_fraction, tally in (
                (views.color[i], color_up, color_min_fraction, color_tally),
                (views.state[i], state_up, state_min_fraction, state_tally),
            ):
                label = int(labels[mask][0])
                if label and n / inst.size >= min_fraction:
                    tally[1] += 1
                    tally[0] += int(hit.any() and probs[1:, hit].mean(axis=1).argmax() + 1 == label)
    seen = union > 0
    iou = np.where(seen, inter / np.maximum(union, 1), np.nan)
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    return {
        "views": len(predictions),
        "miou": float(np.nanmean(iou)),
        "iou": [None if np.isnan(v) else round(float(v), 4) for v in iou],
        "room_top1": (room_hits if room_from == "head" else room_pixel_hits) / room_n if room_n else 0.0,
        "room_top1_head": room_hits / room_n if room_n else 0.0,
        "room_top1_pixels": room_pixel_hits / room_n if room_n else 0.0,
        "presence_precision": precision,
        "presence_recall": recall,
        "presence_f1": 2 * precision * recall / (precision + recall) if precision + recall else 0.0,
        "color_accuracy": color_tally[0] / color_tally[1] if color_tally[1] else 0.0,
        "state_accuracy": state_tally[0] / state_tally[1] if state_tally[1] else 0.0,
        "surface_accuracy": surface_hits / surface_n if surface_n else 0.0,
        "color_objects": color_tally[1],
        "state_objects": state_tally[1],
    }
