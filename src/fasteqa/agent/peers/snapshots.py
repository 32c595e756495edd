"""3D-Mem's memory snapshots: co-visibility clustering of the object map over the frames.

A **frame** is a view with at least one detected object, and lists the objects it saw with their
confidences. A **snapshot** is a frame together with the cluster of objects it stands for. The
clustering splits the objects by bisecting 2-means on their floor-plane centres, the largest
cluster first, and keeps a cluster as soon as one frame saw all of its objects (the frame-cover
rule): of the frames that did, one already used as a snapshot first, then the one that saw the
most objects, then the largest confidence sum. A single object is always covered (the frame it
was detected in saw it), so the splitting ends, and every object lands in exactly one snapshot.
Two clusters that pick the same frame become one snapshot.

Per step only part of the map is clustered again (``recluster``): the objects added this step,
those near the agent and every object of a snapshot holding one of them; the other snapshots
stay as they were. Pure numpy, no model.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class Frame:
    """A view that saw objects: ``objects`` maps object id -> detection confidence."""

    id: int
    objects: Mapping[int, float]


@dataclass(eq=False)
class Snapshot:
    """A frame and the objects it stands for (a subset of what the frame saw)."""

    frame: int
    objects: set[int] = field(default_factory=set)


def two_means(xy: np.ndarray, iterations: int = 20) -> np.ndarray:
    """(N,) bool: one side of a deterministic 2-means split of the points ``xy`` ((N, 2), N >= 2).
    Seeds are the two points farthest apart along the principal axis; points that coincide are
    split in index order, so both sides are never empty."""
    xy = np.asarray(xy, dtype=np.float64)
    centred = xy - xy.mean(axis=0)
    if np.allclose(centred, 0.0):
        side = np.zeros(len(xy), dtype=bool)
        side[: len(xy) // 2] = True
        return side
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    t = centred @ axis
    centres = np.stack([xy[int(np.argmin(t))], xy[int(np.argmax(t))]])
    side = t < 0
    for _ in range(iterations):
        d = ((xy[:, None, :] - centres[None]) ** 2).sum(axis=2)
        new = d[:, 0] < d[:, 1]
        if new.all() or not new.any():
            break
        if np.array_equal(new, side):
            side = new
            break
        side = new
        centres = np.stack([xy[side].mean(axis=0), xy[~side].mean(axis=0)])
    if side.all() or not side.any():  # degenerate: cut along the principal axis at the median
        side = t < np.median(t)
        if side.all() or not side.any():
            side = np.arange(len(xy)) < len(xy) // 2
    return side


def cover_frame(
    cluster: Iterable[int], frames: Sequence[Frame], used: set[int] = frozenset()
) -> Frame | None:
    """The frame that saw every object of ``cluster``: one in ``used`` (already a snapshot) first,
    then the most objects seen, then the largest confidence sum, then the earliest; None when no
    frame saw them all."""
    wanted = set(cluster)
    best, best_key = None, None
    for f in frames:
        if not wanted.issubset(f.objects):
            continue
        key = (f.id in used, len(f.objects), float(sum(f.objects.values())), -f.id)
        if best_key is None or key > best_key:
            best, best_key = f, key
    return best


def cluster(
    objects: Sequence[int],
    centres_xy: Mapping[int, tuple[float, float]],
    frames: Sequence[Frame],
    used: set[int] = frozenset(),
) -> list[Snapshot]:
    """Snapshots covering ``objects`` (each in exactly one) by bisecting 2-means with the
    frame-cover rule (module docstring). Every object must have been seen in some frame."""
    by_frame: dict[int, Snapshot] = {}
    leaves = [sorted(set(objects))] if objects else []
    while leaves:
        leaves.sort(key=len)
        leaf = leaves.pop()  # the largest first
        frame = cover_frame(leaf, frames, used)
        if frame is not None:
            by_frame.setdefault(frame.id, Snapshot(frame.id)).objects.update(leaf)
            continue
        if len(leaf) == 1:
            raise ValueError(f"object {leaf[0]} was seen in no frame")
        side = two_means(np.array([centres_xy[o] for o in leaf]))
        leaves.append([o for o, s in zip(leaf, side, strict=True) if s])
        leaves.append([o for o, s in zip(leaf, side, strict=True) if not s])
    return sorted(by_frame.values(), key=lambda s: s.frame)


def recluster(
    snapshots: Sequence[Snapshot],
    changed: Iterable[int],
    centres_xy: Mapping[int, tuple[float, float]],
    frames: Sequence[Frame],
) -> list[Snapshot]:
    """The snapshots after clustering again the objects ``changed`` (new ones and those near the
    agent) together with every object of a snapshot holding one of them; snapshots holding none
    are kept. A new cluster that picks a kept snapshot's frame joins it."""
    changed = set(changed)
    kept = [Snapshot(s.frame, set(s.objects)) for s in snapshots if not (s.objects & changed)]
    redo = set(changed)
    for s in snapshots:
        if s.objects & changed:
            redo |= s.objects
    used = {s.frame for s in snapshots}
    by_frame = {s.frame: s for s in kept}
    for s in cluster(sorted(redo), centres_xy, frames, used):
        if s.frame in by_frame:
            by_frame[s.frame].objects |= s.objects
        else:
            by_frame[s.frame] = s
    return sorted(by_frame.values(), key=lambda s: s.frame)


def check_partition(snapshots: Sequence[Snapshot], objects: Iterable[int], frames: Sequence[Frame]) -> None:
    """Raise ValueError unless every object is in exactly one snapshot and each snapshot's frame
    saw all of its objects (3D-Mem's sanity check)."""
    seen: dict[int, int] = {}
    by_id = {f.id: f for f in frames}
    for s in snapshots:
        frame = by_id.get(s.frame)
        if frame is None or not s.objects.issubset(frame.objects):
            raise ValueError(f"snapshot of frame {s.frame} holds objects its frame did not see")
        for o in s.objects:
            if o in seen:
                raise ValueError(f"object {o} is in the snapshots of frames {seen[o]} and {s.frame}")
            seen[o] = s.frame
    missing = set(objects) - set(seen)
    if missing:
        raise ValueError(f"objects in no snapshot: {sorted(missing)}")
