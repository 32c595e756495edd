"""Incremental doorway candidate masks against the whole-map computation, on random map edits."""

from __future__ import annotations

import numpy as np
import pytest

from fasteqa.mapping.candidate_masks import CandidateMasks, candidate_margin
from fasteqa.mapping.doorways import oriented_candidates

UNKNOWN, FREE, OCCUPIED = 0, 1, 2
# (Δ, max depth, min width) in cells: the defaults at 0.1 m (6, 13, 4), depth shorter and longer
# than the loose width, no depth filter.
PARAMS = [(6, 13, 4), (2, 3, 1), (3, None, 1), (4, 20, 2), (2, 9, 2)]


def _edit(state: np.ndarray, rng: np.random.Generator) -> tuple[int, int, int, int]:
    """Change the cells of a random box in place: noise, a fill, a wall with a gap, a strip of free
    between two ragged walls (a corridor of varying width) or one cell, often a wall cell (the end
    of a run); returns the box."""
    n, m = state.shape
    mode = rng.choice(["noise", "fill", "wall", "strip", "strip", "cell", "cell", "cell"])
    if mode == "cell":
        walls = np.argwhere(state == OCCUPIED)
        if len(walls) and rng.random() < 0.7:
            i, j = (int(v) for v in walls[rng.integers(len(walls))])
        else:
            i, j = int(rng.integers(n)), int(rng.integers(m))
        state[i, j] = rng.choice([UNKNOWN, FREE, OCCUPIED])
        return i, i + 1, j, j + 1
    h, w = int(rng.integers(1, n // 2 + 1)), int(rng.integers(1, m // 2 + 1))
    i0, j0 = int(rng.integers(0, n - h + 1)), int(rng.integers(0, m - w + 1))
    box = state[i0:i0 + h, j0:j0 + w]
    if mode == "noise":
        box[:] = rng.choice(3, size=box.shape, p=rng.dirichlet([1.0, 3.0, 1.0]))
    elif mode == "fill":
        box[:] = rng.choice([UNKNOWN, FREE, FREE, OCCUPIED])
    else:
        box[:] = FREE
        line = box if rng.random() < 0.5 else box.T  # walls across rows or across columns
        k = int(rng.integers(line.shape[0]))
        if mode == "wall":
            line[k] = OCCUPIED
            g0 = int(rng.integers(line.shape[1]))
            line[k, g0:g0 + int(rng.integers(1, 20))] = FREE  # the gap
        else:
            gap = int(rng.integers(1, 24))
            for c in range(line.shape[1]):
                a = min(line.shape[0] - 1, max(0, k + int(rng.integers(-3, 4))))
                line[a, c] = OCCUPIED
                line[min(line.shape[0] - 1, a + gap + int(rng.integers(-1, 2))), c] = OCCUPIED
    return i0, i0 + h, j0, j0 + w


def _mismatches(seed: int, params, shrink: int = 0, steps: int = 80) -> int:
    """Apply random edits, updating the incremental masks after each; count the steps where they
    differ from the whole-map masks. ``shrink``: make the growth margin that much smaller."""
    rng = np.random.default_rng(seed)
    delta, depth, min_width = params
    state = np.zeros((int(rng.integers(20, 60)), int(rng.integers(20, 60))), dtype=np.int8)
    masks = CandidateMasks(state.shape, delta, depth, min_width)
    masks.margin -= shrink
    bad = 0
    for step in range(steps):
        if step % 25 == 24:  # the map grows: pad the state and the masks alike
            before = (int(rng.integers(0, 5)), int(rng.integers(0, 5)))
            after = (int(rng.integers(0, 5)), int(rng.integers(0, 5)))
            state = np.pad(state, ((before[0], after[0]), (before[1], after[1])))
            masks.pad(before, after)
        box = _edit(state, rng)
        # Sometimes the box given is larger than the edit (refresh boxes are): same result.
        if rng.random() < 0.3:
            box = (max(0, box[0] - 3), box[1] + 3, max(0, box[2] - 3), box[3] + 3)
        masks.mark_changed(box)
        if rng.random() < 0.3:  # several edits before the next update (a pad among them)
            continue
        seen = np.argwhere(state != UNKNOWN)  # the observed box: no free or occupied cell beyond
        observed = None
        if len(seen) and rng.random() < 0.7:
            (i0, j0), (i1, j1) = seen.min(axis=0), seen.max(axis=0) + 1
            observed = (int(i0), int(i1), int(j0), int(j1))
        masks.update(state == OCCUPIED, state == FREE, observed)
        gx, gy = oriented_candidates(state == OCCUPIED, state == FREE, delta, depth, min_width)
        bad += int(not (np.array_equal(gx, masks.gap_x) and np.array_equal(gy, masks.gap_y)))
    return bad


@pytest.mark.parametrize("params", PARAMS)
def test_incremental_masks_equal_whole_map(params):
    for seed in range(8):
        assert _mismatches(seed, params) == 0, (seed, params)


@pytest.mark.parametrize("params", [(2, 3, 1), (3, None, 1), (2, 9, 2)])
def test_a_smaller_margin_misses_changes(params):
    """One cell less of margin and the random edits find cells it fails to update."""
    assert sum(_mismatches(seed, params, shrink=1) for seed in range(16)) > 0


def _tight_case(params) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Maps before and after a one-cell change whose effect reaches ``candidate_margin`` cells."""
    state = np.zeros((40, 50), dtype=np.int8)
    if params == (6, 13, 4):  # the loose width (15) decides: reach 15 along x
        state[10:25, 20] = FREE  # a run of 15 (loose), its row neighbours gaps of 12 (x 13..24)
        state[9, 20] = state[25, 20:34] = OCCUPIED
        state[13:25, 21:34] = FREE
        state[12, 21:34] = OCCUPIED
        state[10:25, 19] = state[10:25, 34] = OCCUPIED
        cell = (9, 20)  # unbounding the run of 15 makes the loose rows 13 long: gaps to x = 24
    else:  # (4, 20, 2): the depth (20) decides: reach 20 along y
        state[10:12, 5:26] = FREE  # a corridor 2 wide and 21 long: too deep for a gap
        state[9, 4:27] = state[12, 4:27] = state[10:12, 4] = state[10:12, 26] = OCCUPIED
        cell = (10, 5)  # shortening it to 20 makes it a gap, up to y = 25
    after = state.copy()
    after[cell] = UNKNOWN if params == (6, 13, 4) else OCCUPIED
    return state, after, cell


@pytest.mark.parametrize("params", [(6, 13, 4), (4, 20, 2)])
def test_a_change_reaches_margin_cells(params):
    before, after, cell = _tight_case(params)
    for shrink, ok in ((0, True), (1, False)):
        masks = CandidateMasks(before.shape, *params)
        masks.margin -= shrink
        masks.mark_changed((0, 40, 0, 50))
        masks.update(before == OCCUPIED, before == FREE)
        masks.mark_changed((cell[0], cell[0] + 1, cell[1], cell[1] + 1))
        masks.update(after == OCCUPIED, after == FREE)
        gx, gy = oriented_candidates(after == OCCUPIED, after == FREE, *params)
        old_x, _ = oriented_candidates(before == OCCUPIED, before == FREE, *params)
        reach = np.abs(np.argwhere(gx != old_x) - np.array(cell)).max()
        assert reach == candidate_margin(params[0], params[1])
        assert (np.array_equal(gx, masks.gap_x) and np.array_equal(gy, masks.gap_y)) == ok


def test_margin():
    # loose width 2Δ + max(2, Δ // 2) against the depth; 2Δ without the depth filter
    assert candidate_margin(6, 13) == 15
    assert candidate_margin(4, 20) == 20
    assert candidate_margin(3, None) == 6


def test_nothing_changed_recomputes_nothing():
    masks = CandidateMasks((30, 30), 2, 3, 1)
    occ = np.zeros((30, 30), dtype=bool)
    occ[10, :] = occ[13, :] = True
    free = np.zeros((30, 30), dtype=bool)
    free[11:13, 5:7] = True  # a gap two cells wide and two deep
    masks.mark_changed((0, 30, 0, 30))
    masks.update(occ, free)
    assert masks.last_box is not None and masks.gap_x[11:13, 5:7].all()
    masks.mark_changed((0, 30, 0, 30))
    masks.update(occ, free)
    assert masks.last_box is None
    masks.update(occ, free)
    assert masks.last_box is None and masks.gap_x[11:13, 5:7].all()
