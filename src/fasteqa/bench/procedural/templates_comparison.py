"""Multi-target comparison templates (MT-HM3D style), each with four real options:

- "Which is the biggest: the bed in the master bedroom, the bed in the guest bedroom, the bed in
  the kids bedroom or the bed in the bedroom?": objects of one category, each the only one of its
  kind in its room; the winner clearly ahead of the runner-up (``MIN_SIZE_RATIO`` in volume,
  ``MIN_HEIGHT_RATIO`` in height). With three objects the fourth option is "They are about the
  same size" (or height), true when the largest is at most ``SAME_SIZE_RATIO`` times the smallest.
- "Which of these in the living room has the same color as the sofa?": four objects of the room,
  exactly one of the anchor's colour (or, "a different color", exactly one not of it).
Every object named must be seen to answer, so these need several targets explored.
"""

from __future__ import annotations

import itertools
from collections import defaultdict

import numpy as np

from fasteqa.bench.procedural.question_facts import (
    MIN_HEIGHT_RATIO,
    MIN_SIZE_RATIO,
    SAME_SIZE_RATIO,
    Draft,
    HouseFacts,
    Priors,
    display,
    pick,
    related,
    the_in,
)
from fasteqa.types import ObjectInfo

SAME_SIZE_CHOICE = "They are about the same size"
SAME_HEIGHT_CHOICE = "They are about the same height"
MAX_SIZE_SETS = 4  # option sets tried per category and measure


def _volume(o: ObjectInfo) -> float:
    return float(o.size_m[0] * o.size_m[1] * o.size_m[2])


def _height(o: ObjectInfo) -> float:
    return float(o.size_m[2])


# superlative -> (measure, largest first?, ratio the winner must lead by)
MEASURES = {
    "biggest": (_volume, True, MIN_SIZE_RATIO),
    "largest": (_volume, True, MIN_SIZE_RATIO),
    "smallest": (_volume, False, MIN_SIZE_RATIO),
    "tallest": (_height, True, MIN_HEIGHT_RATIO),
}


def _singles(f: HouseFacts) -> dict[tuple[int, str], ObjectInfo]:
    """(room id, category) -> the object, where it is the only one of its kind in a named room."""
    return {
        (r.id, c): f.in_room[r.id, c][0]
        for r in f.rooms
        for c in f.cats_in(r)
        if len(f.in_room[r.id, c]) == 1
    }


def same_choice(word: str) -> str:
    """The fourth option of a three-object superlative question."""
    return SAME_HEIGHT_CHOICE if MEASURES[word][0] is _height else SAME_SIZE_CHOICE


def _size_truth(objs: tuple[ObjectInfo, ...], word: str) -> ObjectInfo | str | None:
    """The clear winner, ``same_choice(word)`` (three objects of about one size), or None (unclear)."""
    measure, largest, ratio = MEASURES[word]
    values = sorted((measure(o), o.id, o) for o in objs)
    if len(objs) == 3 and values[-1][0] <= SAME_SIZE_RATIO * values[0][0]:
        return same_choice(word)
    first, second = (values[-1], values[-2]) if largest else (values[1], values[0])
    if first[0] >= ratio * second[0]:
        return first[2] if largest else second[2]
    return None


def size_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    by_cat: dict[str, list[ObjectInfo]] = defaultdict(list)
    for (_, c), o in sorted(_singles(f).items()):
        by_cat[c].append(o)
    for cat, objs in sorted(by_cat.items()):
        for size, word in itertools.product((4, 3), MEASURES):
            combos = list(itertools.combinations(objs, size))
            for k in rng.permutation(len(combos))[:MAX_SIZE_SETS]:
                combo = tuple(combos[int(k)][int(i)] for i in rng.permutation(size))
                truth = _size_truth(combo, word)
                if truth is None:
                    continue
                options = [the_in(cat, f.room_name(o.room_id)) for o in combo]
                if isinstance(truth, str):
                    truth_text, distractors = truth, options
                else:
                    truth_text = the_in(cat, f.room_name(truth.room_id))
                    distractors = [c for c in options if c != truth_text] + [same_choice(word)] * (size == 3)
                listed = ", ".join(options[:-1]) + " or " + options[-1]
                ones = ", ".join(f"the one in the {f.room_name(o.room_id)}" for o in combo[:-1])
                text = pick(
                    rng,
                    [
                        f"Which is the {word}: {listed}?",
                        f"Which {display(cat)} is the {word}: {ones} or the one in the "
                        f"{f.room_name(combo[-1].room_id)}?",
                    ],
                )
                ids = tuple(o.id for o in combo)
                out.append(
                    Draft(
                        "comparison",
                        text,
                        truth_text,
                        tuple(distractors),
                        "free",
                        tuple(cat for _ in combo),
                        tuple(f.room_name(o.room_id) for o in combo),
                        ids,
                        visit_objects=ids,
                        avoid_rooms=tuple(sorted({o.room_id for o in combo})),
                        key=f"big:{word}:{':'.join(str(i) for i in sorted(ids))}",
                    )
                )
    return out


def color_match_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    singles = _singles(f)
    for room in f.rooms:
        colored = sorted(
            (o for (rid, _), o in singles.items() if rid == room.id and o.color), key=lambda o: o.id
        )
        for anchor in colored:
            others = [o for o in colored if o.id != anchor.id]
            others = [o for o in others if not related(o.category, anchor.category)]
            same = [o for o in others if o.color == anchor.color]
            different = [o for o in others if o.color != anchor.color]
            for relation, hits, rest in (("same", same, different), ("different", different, same)):
                if not hits or len(rest) < 3:
                    continue
                truth = hits[int(rng.integers(len(hits)))]
                rest = [o for o in rest if not related(o.category, truth.category)]
                if len(rest) < 3:
                    continue
                picked = [rest[int(i)] for i in rng.permutation(len(rest))[:3]]
                a = display(anchor.category)
                if relation == "same":
                    forms = [
                        f"Which of these in the {room.name} has the same color as the {a}?",
                        f"Which object in the {room.name} is the same color as the {a}?",
                        f"In the {room.name}, which of these matches the color of the {a}?",
                    ]
                else:
                    forms = [
                        f"Which of these in the {room.name} has a different color from the {a}?",
                        f"In the {room.name}, which of these is a different color than the {a}?",
                    ]
                ids = (truth.id, anchor.id, *(o.id for o in picked))
                out.append(
                    Draft(
                        "comparison",
                        pick(rng, forms),
                        display(truth.category),
                        tuple(display(o.category) for o in picked),
                        "free",
                        (anchor.category, truth.category, *(o.category for o in picked)),
                        (room.name,),
                        ids,
                        visit_objects=ids,
                        avoid_rooms=(room.id,),
                        key=f"same:{relation}:{anchor.id}:{truth.id}",
                    )
                )
    return out


def comparison_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    return size_drafts(f, pri, rng) + color_match_drafts(f, pri, rng)
