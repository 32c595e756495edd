"""Compiled per-cluster measurements against their NumPy formulations, and the batch kernels and the
size-ordered grouping against one cluster at a time, on random clusters."""

from __future__ import annotations

import numpy as np
import pytest

from fasteqa.mapping.clusters import (
    cluster_centres,
    concatenated,
    nearest_to_mean,
    solid_fraction,
    solid_fractions,
)
from fasteqa.mapping.doorways import sized_groups


def group_labels(labels: np.ndarray) -> list[np.ndarray]:
    """Indices of each label 0..L-1 (noise -1 left out): the one-part-at-a-time grouping."""
    return [np.flatnonzero(labels == k) for k in range(int(labels.max(initial=-1)) + 1)
            if (labels == k).any()]


def nearest_to_mean_np(cells: np.ndarray, mask: np.ndarray | None) -> int:
    d2 = ((cells - cells.mean(axis=0)) ** 2).sum(axis=1)
    if mask is None:
        return int(np.argmin(d2))
    ok = mask[cells[:, 0], cells[:, 1]]
    return int(np.flatnonzero(ok)[np.argmin(d2[ok])]) if ok.any() else -1


def solid_fraction_np(weight, tsdf, cells, k0, k1) -> float:
    w = weight[cells[:, 0], cells[:, 1], k0:k1]
    t = tsdf[cells[:, 0], cells[:, 1], k0:k1]
    seen = (w > 0).any(axis=1)
    if not seen.any():
        return -1.0
    return float(((w > 0) & (t < 0)).any(axis=1)[seen].mean())


@pytest.mark.parametrize("seed", range(20))
def test_nearest_to_mean_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    shape = (60, 50)
    # Symmetric shapes (rings, lines) make ties; random sizes and densities cover the rest.
    n = int(rng.integers(1, 200))
    cells = np.unique(rng.integers(0, 40, size=(n, 2)), axis=0)
    if seed % 3 == 0:
        ring = [(i, j) for i in range(-4, 5) for j in range(-4, 5) if 9 <= i * i + j * j <= 16]
        cells = np.array(ring) + 10
    rng.shuffle(cells)
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    mask = rng.random(shape) < float(rng.choice([0.0, 0.05, 0.5, 1.0]))
    assert nearest_to_mean(cells, mask, True) == nearest_to_mean_np(cells, mask)
    assert nearest_to_mean(cells, mask, False) == nearest_to_mean_np(cells, None)


@pytest.mark.parametrize("seed", range(20))
def test_solid_fraction_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    observed = rng.random((30, 30, 12)) < float(rng.choice([0.0, 0.02, 0.3]))
    weight = observed.astype(np.float32)
    tsdf = rng.uniform(-1, 1, size=weight.shape).astype(np.float32)
    cells = np.unique(rng.integers(0, 30, size=(int(rng.integers(1, 80)), 2)), axis=0).astype(np.int64)
    k0 = int(rng.integers(0, 6))
    k1 = k0 + int(rng.integers(1, 6))
    assert solid_fraction(weight, tsdf, cells, k0, k1) == solid_fraction_np(weight, tsdf, cells, k0, k1)


def _random_clusters(rng: np.random.Generator, shape: tuple[int, int]) -> list[np.ndarray]:
    out = []
    for _ in range(int(rng.integers(1, 12))):
        n = int(rng.integers(1, 60))
        c = np.unique(rng.integers(0, min(shape), size=(n, 2)), axis=0)
        rng.shuffle(c)
        out.append(c.astype(np.int64))
    return out


@pytest.mark.parametrize("seed", range(20))
def test_batch_kernels_match_one_cluster_at_a_time(seed):
    rng = np.random.default_rng(seed)
    shape = (50, 50)
    clusters = _random_clusters(rng, shape)
    cells, starts = concatenated(clusters)
    safe = rng.random(shape) < float(rng.choice([0.0, 0.05, 0.5]))
    reachable = safe | (rng.random(shape) < float(rng.choice([0.0, 0.1, 0.9])))
    for k, (c, got) in enumerate(zip(clusters, cluster_centres(cells, starts, safe, reachable), strict=True)):
        want = nearest_to_mean(c, safe, True)
        if want < 0:
            want = nearest_to_mean(c, reachable, True)
        assert got == (starts[k] + want if want >= 0 else -1 - (starts[k] + nearest_to_mean(c, safe, False)))
    weight = (rng.random((50, 50, 8)) < 0.3).astype(np.float32)
    tsdf = rng.uniform(-1, 1, size=weight.shape).astype(np.float32)
    fractions = solid_fractions(weight, tsdf, cells, starts, 2, 6)
    assert list(fractions) == [solid_fraction(weight, tsdf, c, 2, 6) for c in clusters]


@pytest.mark.parametrize("seed", range(30))
def test_sized_groups_match_sorted_group_labels(seed):
    rng = np.random.default_rng(seed)
    parts, groups = [], []
    for _ in range(int(rng.integers(0, 3))):
        n = int(rng.integers(0, 80))
        cells = rng.integers(0, 100, size=(n, 2)).astype(np.int64)
        labels = rng.integers(-1, int(rng.integers(1, 15)), size=n).astype(np.int64)
        parts.append((cells, labels))
        groups += [cells[g] for g in group_labels(labels) if len(g) >= 4]
    cells, starts = sized_groups(parts, 4)
    want = sorted(groups, key=len, reverse=True)
    assert len(starts) == len(want) + 1 and starts[0] == 0
    for k, g in enumerate(want):
        assert np.array_equal(cells[starts[k]:starts[k + 1]], g)
    assert len(cells) == starts[-1]
