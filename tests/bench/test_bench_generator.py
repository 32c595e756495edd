"""The procedural benchmark generator: acceptance figures, ground truth, blind baselines, paths."""

from __future__ import annotations

import math
from collections import Counter, defaultdict

import numpy as np
import pytest

from fasteqa.bench import load_benchmark
from fasteqa.bench.generator import generate_benchmark, write_jsonl
from fasteqa.bench.gt_paths import NavField
from fasteqa.bench.question_facts import FILLER, display
from fasteqa.errors import ConfigError
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import NavGrid, ObjectInfo, RoomInfo, SceneMetadata


@pytest.fixture(scope="module")
def bench50():
    """50 houses with the default ProceduralSimulator(seed, assets="primitive"), plus their metadata."""
    metas = {}

    def factory(seed):
        sim = ProceduralSimulator(seed, assets="primitive")
        metas[seed] = sim.metadata
        return sim

    rows = generate_benchmark(range(50), per_house=10, rng_seed=0, sim_factory=factory)
    return rows, metas


def _answer_text(row):
    return row["choices"]["ABCD".index(row["answer"])] if row["choices"] else row["answer"]


def test_acceptance_figures(bench50, tmp_path):
    rows, _ = bench50
    assert len(rows) >= 450
    cats = Counter(r["category"] for r in rows)
    assert sum(1 for n in cats.values() if n >= 0.08 * len(rows)) >= 6, cats
    mc = [r for r in rows if r["choices"]]
    letters = Counter(r["answer"] for r in mc)
    assert all(0.20 <= letters[x] / len(mc) <= 0.30 for x in "ABCD"), letters
    assert 0.08 <= (len(rows) - len(mc)) / len(rows) <= 0.25  # open-ended variants
    assert len({r["question_id"] for r in rows}) == len(rows)
    assert len({r["question"] for r in rows if r["category"] == "location"}) > 3  # several phrasings
    path = write_jsonl(rows, tmp_path / "bench.jsonl")
    loaded = load_benchmark(str(path))
    assert [q.question_id for q in loaded] == [r["question_id"] for r in rows]
    assert all(q.init_pose is not None and q.gt_path_length_m is not None for q in loaded)


def test_ground_truth_matches_the_house(bench50):
    rows, metas = bench50
    n_far = 0
    for r in rows:
        meta = metas[int(r["scene_id"].split(":")[1])]
        objs = {o.id: o for o in meta.objects}
        names = {ro.id: ro.name for ro in meta.rooms}
        ans = _answer_text(r)
        ev = [objs[i] for i in r["evidence"]]
        tpl = r["template"]
        if r["choices"]:
            assert len(r["choices"]) == 4 and ans != FILLER and len(set(r["choices"]) - {FILLER}) >= 2
        if tpl == "loc":
            assert {names[o.room_id] for o in ev} == {ans}
            assert all(o.category == r["targets"][0] for o in ev)
            assert sum(o.category == r["targets"][0] for o in meta.objects) == len(ev)  # all of them
        elif tpl == "ct":
            (room,) = [ro for ro in meta.rooms if ro.name == r["rooms"][0]]
            assert int(ans) == sum(
                o.category == r["targets"][0] and o.room_id == room.id for o in meta.objects
            )
        elif tpl == "cth":
            assert int(ans) == sum(o.category == r["targets"][0] for o in meta.objects) == len(ev)
        elif tpl == "co":
            assert ev[0].color == ans and ans not in [c for c in r["choices"] or [] if c != ans]
        elif tpl in ("ex", "exh"):
            assert (ans == "Yes") == bool(ev)
        elif tpl == "st":
            assert ev[0].state.lower() == ans.lower()
        elif tpl == "same":
            assert (ev[0].color == ev[1].color) == (ans == "Yes")
        elif tpl == "id":
            assert all(display(o.category) == ans for o in ev)
            others = [c for c in r["choices"] if c != ans]
            (room,) = [ro for ro in meta.rooms if ro.name == r["rooms"][0]]
            assert not any(display(o.category) in others and o.room_id == room.id for o in meta.objects)
        elif tpl == "nx":
            assert display(ev[0].category) == ans
        # the start is navigable, outside the evidence rooms, and the path is at least the beeline
        p = r["init_pose"]
        start_room = meta.room_at(p["x"], p["y"])
        assert start_room is None or start_room.id not in {o.room_id for o in ev}
        if ev:
            beeline = min(math.hypot(o.position[0] - p["x"], o.position[1] - p["y"]) for o in ev)
            assert r["gt_path_length_m"] >= beeline - 1.5 - max(max(o.size_m[:2]) for o in ev)
        n_far += r["gt_path_length_m"] >= 4.0
    assert n_far >= 0.9 * len(rows)


def test_blind_baselines_near_chance(bench50):
    rows, _ = bench50
    test = [r for r in rows if r["choices"]]
    # a fixed-letter guess and a uniform random guess
    for letter in "ABCD":
        acc = np.mean([r["answer"] == letter for r in test])
        assert abs(acc - 0.25) <= 0.05
    # the strongest prior we can build: the most frequent answer per template on other houses
    train = generate_benchmark(range(100, 130), per_house=10, rng_seed=1)
    prior = defaultdict(Counter)
    for r in train:
        if r["choices"]:
            prior[r["template"]][_answer_text(r)] += 1
    hits, chance = 0, 0.0
    for r in test:
        real = [c for c in r["choices"] if c != FILLER]
        guess = max(real, key=lambda c: (prior[r["template"]][c], c))
        hits += guess == _answer_text(r)
        chance += 1 / len(real)
    assert abs(hits / len(test) - chance / len(test)) <= 0.10, (hits / len(test), chance / len(test))


def test_deterministic_and_validated():
    a = generate_benchmark([3, 4], per_house=6, rng_seed=7)
    b = generate_benchmark([3, 4], per_house=6, rng_seed=7)
    assert a == b and len(a) == 12
    assert generate_benchmark([3, 4], per_house=6, rng_seed=8) != a
    closed = []

    class Tracked(ProceduralSimulator):
        def close(self):
            closed.append(self.scene_id)
            super().close()

    generate_benchmark([3], per_house=2, rng_seed=0, sim_factory=lambda s: Tracked(s, assets="primitive"))
    assert closed == ["procedural:3"]
    with pytest.raises(ConfigError, match="per_house must be an integer >= 1, got 0"):
        generate_benchmark([1], per_house=0, rng_seed=0, sim_factory=None)
    with pytest.raises(ConfigError, match="open_fraction must be in"):
        generate_benchmark([1], per_house=2, rng_seed=0, open_fraction=2.0, sim_factory=None)


def test_nav_field_geodesic_around_a_wall():
    # 6 x 4 m free room at 0.05 m with a wall from x = 3 m, y = 0..3 m: going around it from
    # (1, 1) to (5, 1) is 2 * hypot(2, 2.2) ≈ 5.95 m (taut string over the wall's end at y = 3.2)
    res = 0.05
    free = np.ones((120, 80), dtype=bool)
    free[58:62, :60] = False
    grid = NavGrid(free, (0.0, 0.0), res)
    room = RoomInfo(0, "living room", "living room", ((0, 0), (6, 0), (6, 4), (0, 4)))
    target = ObjectInfo(1, "sofa", 0, (5.0, 1.0, 0.4), (0.1, 0.1, 0.8))
    meta = SceneMetadata("test", np.array([[0, 6], [0, 4], [0, 2.7]]), (room,), (target,), nav_grid=grid)
    nav = NavField(meta)
    targets = nav.targets([1], [])
    length = nav.tour_length((1.0, 1.0), targets)
    exact = 2 * math.hypot(2.0, 2.0 + 0.1) - 1.5  # the view region starts 1.5 m before the object
    assert exact * 0.97 <= length <= exact * 1.10
    assert 1.2 <= nav.tour_length((5.0, 3.9), targets) <= 1.6  # straight down to the region: 1.35 m
    assert math.isinf(nav.tour_length((50.0, 50.0), targets))
    # a tour over two targets is at least each single leg
    other = nav.targets([], [0])
    assert nav.tour_length((1.0, 1.0), targets + other) >= length
