"""Question templates of the procedural benchmark: candidate questions ("drafts") from one house's
ground truth, filtered so that the answer cannot be guessed without looking.

Guessability is judged against ``Priors``: statistics over every house of the benchmark being
generated (how often a category is in a room type, its colours, states and counts). A question is
only asked when its answer varies across houses (e.g. a colour question needs a category whose
most common colour has < 60 % of the instances), and distractors are drawn from what is plausible
(other rooms where the object also occurs, categories that occur in that room type elsewhere).
Every referred object is unique where the question names it (in its room, or in the house).
Multiple-choice drafts have four real options, exactly one true; a house that cannot give a
template four such options gets no question from it. Existence and state templates live in
``templates_choice``, comparisons in ``templates_comparison``.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from fasteqa.bench.procedural.question_facts import (
    MAX_COLOR_SHARE,
    MAX_COUNT,
    MAX_PRIOR,
    Draft,
    HouseFacts,
    Priors,
    display,
    pick,
    plural,
    related,
    share,
    top_share,
)
from fasteqa.bench.procedural.templates_choice import existence_drafts, state_drafts
from fasteqa.bench.procedural.templates_comparison import comparison_drafts
from fasteqa.types import RoomInfo

# The most plausible other room offered must be at least this likely (relative to the answer's
# room) to hold such an object, judged from the priors alone.
LOCATION_PLAUSIBLE = 0.5


def location_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    named = {r.id for r in f.rooms}
    for cat, objs in f.in_house.items():
        room_ids = {o.room_id for o in objs}
        if len(room_ids) != 1 or not room_ids <= named or f.confusable_in_house(cat):
            continue  # every instance must be in the one room that answers the question
        truth_room = f.meta.room(objs[0].room_id)
        others = [r for r in f.rooms if r.id != truth_room.id]
        others.sort(key=lambda r: (-pri.p_room(r.type, cat), r.id))  # the most plausible first
        plausible = [r.name for r in others if pri.p_room(r.type, cat) > 0]
        best_other = pri.p_room(others[0].type, cat) if others else 0.0
        if (
            len(plausible) < 2
            or len(others) < 3
            or best_other < LOCATION_PLAUSIBLE * pri.p_room(truth_room.type, cat)
        ):
            continue  # the answer would follow from where such objects usually are
        rest = [r.name for r in others if r.name not in plausible]
        picks = list(rng.permutation(plausible[:4]))[:3]
        picks += list(rng.permutation(rest))[: 3 - len(picks)]
        d, verb = (display(cat), "is") if len(objs) == 1 else (plural(cat), "are")
        text = pick(
            rng,
            [
                f"Where {verb} the {d}?",
                f"In which room can I find the {d}?",
                f"Which room {verb} the {d} in?",
                f"Where can I find the {d}?",
            ],
        )
        ids = tuple(o.id for o in objs)
        out.append(
            Draft(
                "location",
                text,
                truth_room.name,
                tuple(str(p) for p in picks),
                "free",
                (cat,),
                (truth_room.name,),
                ids,
                visit_objects=ids[:1],
                avoid_rooms=(truth_room.id,),
                open_text=f"Which room {verb} the {d} in?",
                open_answer=truth_room.name,
                key=f"loc:{cat}",
            )
        )
    return out


def identification_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    for room in f.rooms:
        present = f.cats_in(room)
        out += _color_identification(f, pri, room, present, rng)
        # "What is next to the X?": the nearest object, clearly nearer than the second nearest
        for cat in sorted(present):
            anchors = f.in_room[room.id, cat]
            if len(anchors) != 1:
                continue
            a = anchors[0]
            near = list(
                (float(np.hypot(o.position[0] - a.position[0], o.position[1] - a.position[1])), o)
                for o in f.meta.objects
                if o.room_id == room.id and o.category not in (cat, "rug")
            )
            near.sort(key=lambda t: (t[0], t[1].id))
            if len(near) < 2 or near[0][0] > 1.5 or near[1][0] - near[0][0] < 0.5:
                continue
            nb = near[0][1]
            distract = [
                display(c) for c in sorted(present - {cat, nb.category, "rug"}) if not related(c, nb.category)
            ]
            if len(distract) < 3:
                continue
            picks = [str(x) for x in rng.permutation(distract)[:3]]
            text = pick(
                rng,
                [
                    f"What is next to the {display(cat)} in the {room.name}?",
                    f"What is beside the {display(cat)} in the {room.name}?",
                ],
            )
            out.append(
                Draft(
                    "identification",
                    text,
                    display(nb.category),
                    tuple(picks),
                    "free",
                    (display(cat),),
                    (room.name,),
                    (nb.id, a.id),
                    visit_objects=(a.id,),
                    avoid_rooms=(room.id,),
                    open_text=f"What is next to the {display(cat)} in the {room.name}?",
                    open_answer=display(nb.category),
                    key=f"nx:{a.id}",
                )
            )
    return out


def _color_identification(
    f: HouseFacts, pri: Priors, room: RoomInfo, present: set[str], rng: np.random.Generator
) -> list[Draft]:
    """ "Which object in the den is red?": the only object of that colour in the room; the other
    options are categories in the room none of whose instances has it, those most often of that
    colour elsewhere first."""
    out = []
    objs = [o for o in f.meta.objects if o.room_id == room.id]
    uncoloured = any(o.color is None for o in objs)  # a plant may look green or brown
    by_color = Counter(o.color for o in objs if o.color)
    for color, n in sorted(by_color.items()):
        if n != 1 or (uncoloured and color in ("green", "brown")):
            continue
        (o,) = [x for x in objs if x.color == color]
        others = [
            c
            for c in sorted(present - {o.category})
            if all(x.color and x.color != color for x in f.in_room[room.id, c]) and not related(c, o.category)
        ]
        others.sort(key=lambda c: (-share(pri.colors[c], color), c))
        truth_share = share(pri.colors[o.category], color)
        if len(others) < 3 or truth_share > share(pri.colors[others[0]], color) + 0.25:
            continue  # the answer would follow from what colour such objects usually have
        picked = [str(c) for c in rng.permutation(others[:5])[:3]]
        text = pick(
            rng,
            [
                f"Which object in the {room.name} is {color}?",
                f"What is the {color} object in the {room.name}?",
                f"Which of these in the {room.name} is {color}?",
            ],
        )
        out.append(
            Draft(
                "identification",
                text,
                display(o.category),
                tuple(display(c) for c in picked),
                "free",
                (o.category, *picked),
                (room.name,),
                (o.id,),
                visit_objects=(o.id,),
                avoid_rooms=(room.id,),
                open_text=f"What is the {color} object in the {room.name}?",
                open_answer=display(o.category),
                key=f"idc:{room.id}:{color}",
            )
        )
    return out


def _count_ok(counts: Counter, n: int) -> bool:
    return sum(counts.values()) >= 2 and share(counts, n) <= MAX_PRIOR and top_share(counts) <= MAX_PRIOR


def count_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    """Counts in one room, 0..MAX_COUNT: what a few views of the room can show. A category absent
    from the room is asked when rooms of that type hold it elsewhere (the answer is 0)."""
    out = []
    cats = sorted({c for (_, c) in pri.room_has})
    for room in f.rooms:
        for cat in cats:
            objs = f.in_room.get((room.id, cat), [])
            if pri.p_room(room.type, cat) == 0 or len(objs) > MAX_COUNT or f.confusable_in_room(room, cat):
                continue  # "how many chairs" next to armchairs has no one answer
            if not _count_ok(pri.count_shares(room.type, cat), len(objs)):
                continue
            text = pick(
                rng,
                [
                    f"How many {plural(cat)} are in the {room.name}?",
                    f"How many {plural(cat)} are there in the {room.name}?",
                    f"Count the {plural(cat)} in the {room.name}: how many are there?",
                ],
            )
            ids = tuple(o.id for o in objs)
            out.append(
                Draft(
                    "count",
                    text,
                    str(len(objs)),
                    (),
                    "numeric",
                    (cat,),
                    (room.name,),
                    ids,
                    visit_objects=ids,
                    visit_rooms=(room.id,),
                    avoid_rooms=(room.id,),
                    open_text=f"How many {plural(cat)} are in the {room.name}?",
                    open_answer=str(len(objs)),
                    key=f"ct:{room.id}:{cat}",
                )
            )
    return out


def attribute_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    for room in f.rooms:
        for cat in sorted(f.cats_in(room)):
            objs = f.in_room[room.id, cat]
            if len(objs) != 1 or not objs[0].color or top_share(pri.colors[cat]) > MAX_COLOR_SHARE:
                continue
            o = objs[0]
            pool = [c for c, _ in pri.colors[cat].most_common() if c != o.color]
            if len(pool) < 3:
                continue
            picks = [str(c) for c in rng.permutation(pool[:6])[:3]]
            d = display(cat)
            text = pick(
                rng,
                [
                    f"What color is the {d} in the {room.name}?",
                    f"What is the color of the {d} in the {room.name}?",
                    f"Which color does the {d} in the {room.name} have?",
                ],
            )
            out.append(
                Draft(
                    "attribute",
                    text,
                    o.color,
                    tuple(picks),
                    "free",
                    (cat,),
                    (room.name,),
                    (o.id,),
                    visit_objects=(o.id,),
                    avoid_rooms=(room.id,),
                    open_text=f"What color is the {d} in the {room.name}?",
                    open_answer=o.color,
                    key=f"co:{o.id}",
                )
            )
        if room.wall_color and top_share(pri.wall_colors) <= MAX_COLOR_SHARE:
            pool = [c for c, _ in pri.wall_colors.most_common() if c != room.wall_color]
            if len(pool) >= 3:
                picks = [str(c) for c in rng.permutation(pool)[:3]]
                out.append(
                    Draft(
                        "attribute",
                        f"What color are the walls of the {room.name}?",
                        room.wall_color,
                        tuple(picks),
                        "free",
                        ("wall",),
                        (room.name,),
                        (),
                        visit_rooms=(room.id,),
                        avoid_rooms=(room.id,),
                        key=f"wall:{room.id}",
                    )
                )
    return out


BUILDERS = {
    "location": location_drafts,
    "existence": existence_drafts,
    "state": state_drafts,
    "identification": identification_drafts,
    "count": count_drafts,
    "attribute": attribute_drafts,
    "comparison": comparison_drafts,
}
