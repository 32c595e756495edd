"""The procedural benchmark generator: acceptance figures, ground truth, blind baselines, paths."""

from __future__ import annotations

import json
import math
import re
from collections import Counter, defaultdict

import numpy as np
import pytest

from fasteqa.bench import load_benchmark
from fasteqa.bench.procedural.generator import generate_benchmark, house_seeds, write_jsonl
from fasteqa.bench.procedural.gt_paths import NavField
from fasteqa.bench.procedural.question_facts import MAX_COUNT, Priors, covers, display, the_in
from fasteqa.bench.procedural.templates_choice import NO_CHOICE, NONE_CHOICE
from fasteqa.bench.procedural.templates_comparison import MEASURES, same_choice
from fasteqa.errors import ConfigError
from fasteqa.perception.vocabulary import COLORS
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


@pytest.mark.slow
def test_acceptance_figures(bench50, tmp_path):
    rows, _ = bench50
    assert len(rows) >= 450
    cats = Counter(r["category"] for r in rows)
    assert sum(1 for n in cats.values() if n >= 0.08 * len(rows)) >= 6, cats
    assert all(cats[c] >= 0.08 * len(rows) for c in ("existence", "state", "count", "comparison")), cats
    mc = [r for r in rows if r["choices"]]
    letters = Counter(r["answer"] for r in mc)
    assert all(0.20 <= letters[x] / len(mc) <= 0.30 for x in "ABCD"), letters
    for cat in cats:  # within a category too: "pick the lowest count" must not beat chance
        in_cat = Counter(r["answer"] for r in mc if r["category"] == cat)
        assert all(0.18 <= in_cat[x] / sum(in_cat.values()) <= 0.32 for x in "ABCD"), (cat, in_cat)
    assert 0.08 <= (len(rows) - len(mc)) / len(rows) <= 0.25  # open-ended variants
    assert len({r["question_id"] for r in rows}) == len(rows)
    assert len({r["question"] for r in rows if r["category"] == "location"}) > 3  # several phrasings
    for tpl in ("exr", "exh", "st", "ct", "idc", "big", "same"):
        forms = {" ".join(r["question"].split()[:3]) for r in mc if r["template"] == tpl}
        assert len(forms) >= 2, (tpl, forms)
    path = write_jsonl(rows, tmp_path / "bench.jsonl")
    loaded = load_benchmark(str(path))
    assert [q.question_id for q in loaded] == [r["question_id"] for r in rows]
    assert all(q.init_pose is not None and q.gt_path_length_m is not None for q in loaded)


def test_four_real_options_and_room_counts(bench50):
    rows, _ = bench50
    for r in rows:
        if r["choices"]:
            assert len(r["choices"]) == 4 and len(set(r["choices"])) == 4, r
            assert not any("do not choose" in c.lower() for c in r["choices"]), r
            assert r["choices"] != ["Yes", "No"] and "Yes" not in r["choices"], r
        if r["category"] == "count":
            assert r["template"] == "ct" and "in the house" not in r["question"], r
            assert 0 <= int(_answer_text(r)) <= MAX_COUNT and len(r["rooms"]) == 1
    zero = [r for r in rows if r["template"] == "ct" and _answer_text(r) == "0"]
    assert 0 < len(zero) < 0.4 * sum(r["template"] == "ct" for r in rows)


def _option_object(meta, names, text):
    """The object a choice like "the lamp in the living room" names (unique by construction)."""
    m = re.fullmatch(r"the (.+) in the (.+)", text)
    assert m, text
    found = [o for o in meta.objects if display(o.category) == m.group(1) and names[o.room_id] == m.group(2)]
    assert len(found) == 1, text
    return found[0]


def _check_row(r, meta):
    """Recompute the answer of one row from the house ground truth."""
    objs = {o.id: o for o in meta.objects}
    names = {ro.id: ro.name for ro in meta.rooms}
    ans, tpl = _answer_text(r), r["template"]
    ev = [objs[i] for i in r["evidence"]]
    others = [c for c in r["choices"] or [] if c != ans]
    room = next((ro for ro in meta.rooms if r["rooms"] and ro.name == r["rooms"][0]), None)
    in_room = [o for o in meta.objects if room is not None and o.room_id == room.id]
    if tpl == "loc":
        assert {names[o.room_id] for o in ev} == {ans}
        assert not any(covers(r["targets"][0], o.category) for o in meta.objects)
        assert all(o.category == r["targets"][0] for o in ev)
        assert sum(o.category == r["targets"][0] for o in meta.objects) == len(ev)  # all of them
    elif tpl == "ct":
        assert int(ans) == sum(o.category == r["targets"][0] for o in in_room) == len(ev)
        assert not any(covers(r["targets"][0], o.category) for o in in_room)  # no armchairs for "chairs"
    elif tpl == "co":
        assert ev[0].color == ans and ans not in others
    elif tpl == "wall":
        assert room.wall_color == ans and ans not in others
    elif tpl == "exr":
        assert ev and all(display(o.category) == ans and o.room_id == room.id for o in ev)
        assert not any(display(o.category) in others for o in in_room)
        assert not any(covers(c, display(o.category)) for c in others for o in in_room)  # "shelf"
    elif tpl == "exh":
        cat = r["targets"][0]
        assert not any(covers(cat, o.category) for o in meta.objects)
        holders = {names[o.room_id] for o in meta.objects if o.category == cat}
        if ans == NO_CHOICE:
            assert not holders and not ev
        else:
            assert {f"Yes, in the {h}" for h in holders} == {ans} and ev
        assert all(c == NO_CHOICE or c[len("Yes, in the ") :] not in holders for c in others)
    elif tpl == "st":
        state = "on" if re.search(r"\bon\b", r["question"]) else "off"
        options = [c for c in r["choices"] if c.startswith("the ")]
        hits = [c for c in options if _option_object(meta, names, c).state == state]
        assert hits == ([] if ans == NONE_CHOICE else [ans]), r
        assert {_option_object(meta, names, c).id for c in options} <= set(r["evidence"])
    elif tpl == "sto":
        assert ev[0].state == ans
    elif tpl == "idc":
        color = next(c for c in r["question"].rstrip("?").split() if c in COLORS)
        assert [o for o in in_room if o.color == color] == ev[:1] and display(ev[0].category) == ans
        assert not any(display(o.category) in others and o.color == color for o in in_room)
    elif tpl == "nx":
        assert display(ev[0].category) == ans
    elif tpl == "big":
        word = next(w for w in MEASURES if w in r["question"])
        measure, largest, _ = MEASURES[word]
        options = [_option_object(meta, names, c) for c in r["choices"] if c.startswith("the ")]
        values = [measure(o) for o in options]
        if ans == same_choice(word):
            assert len(options) == 3 and max(values) <= 1.15 * min(values)
        else:
            best = options[values.index(max(values) if largest else min(values))]
            assert ans == the_in(best.category, names[best.room_id])
    elif tpl == "same":
        truth, anchor = ev[0], ev[1]
        assert display(truth.category) == ans and truth.room_id == anchor.room_id == room.id
        same = "same color" in r["question"] or "matches" in r["question"]
        assert (truth.color == anchor.color) == same
        for o in ev[2:]:
            assert display(o.category) in others and (o.color == anchor.color) != same
    else:
        raise AssertionError(f"unchecked template {tpl}")


def test_ground_truth_matches_the_house(bench50):
    rows, metas = bench50
    n_far = 0
    for r in rows:
        meta = metas[int(r["scene_id"].split(":")[1])]
        _check_row(r, meta)
        ev = [o for o in meta.objects if o.id in set(r["evidence"])]
        # the start is navigable, outside the evidence rooms, and the path is at least the beeline
        p = r["init_pose"]
        start_room = meta.room_at(p["x"], p["y"])
        assert start_room is None or start_room.id not in {o.room_id for o in ev}
        if ev:
            beeline = min(math.hypot(o.position[0] - p["x"], o.position[1] - p["y"]) for o in ev)
            assert r["gt_path_length_m"] >= beeline - 1.5 - max(max(o.size_m[:2]) for o in ev)
        n_far += r["gt_path_length_m"] >= 4.0
    assert n_far >= 0.9 * len(rows)


@pytest.mark.slow
def test_blind_baselines_near_chance(bench50):
    rows, metas = bench50
    test = [r for r in rows if r["choices"]]
    # a fixed-letter guess and a uniform random guess
    for letter in "ABCD":
        acc = np.mean([r["answer"] == letter for r in test])
        assert abs(acc - 0.25) <= 0.05
    # the strongest prior we can build: the most frequent answer per template on other houses
    priors = Priors()

    def factory(seed):
        sim = ProceduralSimulator(seed, assets="primitive")
        priors.add(sim.metadata)
        return sim

    train = generate_benchmark(range(100, 130), per_house=10, rng_seed=1, sim_factory=factory)
    prior = defaultdict(Counter)
    for r in train:
        if r["choices"]:
            prior[r["template"]][_answer_text(r)] += 1
    hits = sum(max(r["choices"], key=lambda c: (prior[r["template"]][c], c)) == _answer_text(r) for r in test)
    assert abs(hits / len(test) - 0.25) <= 0.10, hits / len(test)
    # and a guesser that knows which rooms hold which objects in other houses
    room_hits = [_room_prior_guess(r, metas, priors) for r in test if r["template"] in ("loc", "exr", "exh")]
    assert len(room_hits) >= 60 and np.mean(room_hits) <= 0.25 + 0.12, np.mean(room_hits)


def _room_prior_guess(row, metas, priors):
    """Whether the option that is most likely from the room priors alone is the answer."""
    meta = metas[int(row["scene_id"].split(":")[1])]
    kind = {r.name: r.type for r in meta.rooms}
    category = {display(c): c for c in {o.category for o in meta.objects} | {c for _, c in priors.room_has}}
    cat = row["targets"][0]
    if row["template"] == "loc":
        score = {c: priors.p_room(kind[c], cat) for c in row["choices"]}
    elif row["template"] == "exr":
        score = {c: priors.p_room(kind[row["rooms"][0]], category[c]) for c in row["choices"]}
    else:
        score = {
            c: 1 - priors.p_house(cat)
            if c == NO_CHOICE
            else priors.p_room(kind[c[len("Yes, in the ") :]], cat)
            for c in row["choices"]
        }
    return max(row["choices"], key=lambda c: (score[c], c)) == _answer_text(row)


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


def test_house_seeds_skip_the_small_houses():
    from fasteqa.sim.procedural.simulator import build_house

    seeds = house_seeds(6000, 6, min_rooms=8)
    assert len(seeds) == 6 and seeds == sorted(seeds) and seeds[0] >= 6000
    assert all(len(build_house(s, None, "primitive").rooms) >= 8 for s in seeds)
    skipped = [s for s in range(seeds[0], seeds[-1]) if s not in seeds]
    assert skipped and all(len(build_house(s, None, "primitive").rooms) < 8 for s in skipped)
    assert house_seeds(6000, 3) == [6000, 6001, 6002]  # no minimum: consecutive seeds
    with pytest.raises(ConfigError, match="have >= 13 rooms"):
        house_seeds(6000, 2, min_rooms=13, scan_limit=30)


def test_bench_generate_min_rooms_names_the_houses(tmp_path, capsys):
    from fasteqa.cli import main

    out = tmp_path / "big.jsonl"
    assert main(["bench", "generate", "--houses", "2", "--seed", "6000", "--min-rooms", "9",
                 "--per-house", "1", "--out", str(out), "--quiet"]) == 0
    scenes = {json.loads(line)["scene_id"] for line in out.read_text().splitlines()}
    assert scenes == {f"procedural:{s}" for s in house_seeds(6000, 2, min_rooms=9)}
    assert "with >= 9 rooms" in capsys.readouterr().out
