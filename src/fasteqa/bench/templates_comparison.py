"""Multi-target comparison templates (MT-HM3D style): "Is the bed in the master bedroom bigger than
the bed in the guest bedroom?" and "Are the sofa and the armchair in the living room the same
color?". Both need the two objects to be seen; sizes must differ clearly (``MIN_SIZE_RATIO``)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from fasteqa.bench.question_facts import MIN_SIZE_RATIO, Draft, HouseFacts, Priors, display, pick
from fasteqa.types import ObjectInfo


def _volume(o: ObjectInfo) -> float:
    return float(o.size_m[0] * o.size_m[1] * o.size_m[2])


def comparison_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    singles = {
        (r.id, c): f.in_room[r.id, c][0]
        for r in f.rooms
        for c in f.cats_in(r)
        if len(f.in_room[r.id, c]) == 1
    }
    by_cat: dict[str, list[ObjectInfo]] = defaultdict(list)
    for (_, c), o in singles.items():
        by_cat[c].append(o)
    for cat, objs in sorted(by_cat.items()):
        for i in range(len(objs)):
            for j in range(i + 1, len(objs)):
                a, b = (objs[i], objs[j]) if rng.random() < 0.5 else (objs[j], objs[i])
                va, vb = _volume(a), _volume(b)
                if max(va, vb) < MIN_SIZE_RATIO * min(va, vb):
                    continue
                ra, rb = f.room_name(a.room_id), f.room_name(b.room_id)
                d = display(cat)
                text = pick(
                    rng,
                    [
                        f"Is the {d} in the {ra} bigger than the {d} in the {rb}?",
                        f"Is the {d} in the {ra} larger than the one in the {rb}?",
                    ],
                )
                yes = va > vb
                out.append(
                    Draft(
                        "comparison",
                        text,
                        "Yes" if yes else "No",
                        ("No" if yes else "Yes",),
                        "binary",
                        (cat, cat),
                        (ra, rb),
                        (a.id, b.id),
                        visit_objects=(a.id, b.id),
                        avoid_rooms=(a.room_id, b.room_id),
                        key=f"big:{min(a.id, b.id)}:{max(a.id, b.id)}",
                    )
                )
    for room in f.rooms:
        colored = sorted(
            (o for (rid, _), o in singles.items() if rid == room.id and o.color), key=lambda o: o.id
        )
        for i in range(len(colored)):
            for j in range(i + 1, len(colored)):
                a, b = colored[i], colored[j]
                same = a.color == b.color
                text = pick(
                    rng,
                    [
                        f"Are the {display(a.category)} and the {display(b.category)} in the {room.name} "
                        "the same color?",
                        f"In the {room.name}, do the {display(a.category)} and the {display(b.category)} "
                        "have the same color?",
                    ],
                )
                out.append(
                    Draft(
                        "comparison",
                        text,
                        "Yes" if same else "No",
                        ("No" if same else "Yes",),
                        "binary",
                        (a.category, b.category),
                        (room.name,),
                        (a.id, b.id),
                        visit_objects=(a.id, b.id),
                        avoid_rooms=(room.id,),
                        key=f"same:{a.id}:{b.id}",
                    )
                )
    return out
