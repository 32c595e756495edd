"""Existence and state templates, each with four real options of which exactly one is true.

- "Which of these can be found in the kids bedroom?": one category in the room and three that are
  absent from it but occur in rooms of that type elsewhere (the most plausible absent ones).
- "Is there a bathtub in the house?": "Yes, in the bathroom" / "Yes, in the guest bathroom" /
  "Yes, in the laundry room" / "No, there isn't one", where every instance is in one room (or
  there is none) and the other rooms offered are ones where such objects occur in other houses.
- "Which lamp is on?" / "Which of these is switched off?": four switchable objects in different
  rooms (or three and "None of them"), exactly one in the asked state (or none of the three).
- Open state questions keep their single-object form: "Is the TV in the den on or off?".
"""

from __future__ import annotations

import itertools

import numpy as np

from fasteqa.bench.procedural.question_facts import (
    MAX_PRIOR,
    Draft,
    HouseFacts,
    Priors,
    display,
    pick,
    plural,
    the_in,
    top_share,
)
from fasteqa.types import ObjectInfo

NO_CHOICE = "No, there isn't one"
NONE_CHOICE = "None of them"
OPPOSITE_STATE = {"on": "off", "off": "on", "open": "closed", "closed": "open"}
MAX_STATE_SETS = 6  # option sets tried per house and asked state
PLAUSIBLE = 0.65  # distractors at least this likely (relative to the answer) from the priors alone


def room_existence_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    all_cats = sorted({c for (_, c) in pri.room_has})
    for room in f.rooms:
        present = f.cats_in(room)
        absent = [
            c
            for c in all_cats
            if c not in present and pri.p_room(room.type, c) > 0 and not f.confusable_in_room(room, c)
        ]
        absent.sort(key=lambda c: (-pri.p_room(room.type, c), c))
        for cat in sorted(present):
            p = pri.p_room(room.type, cat)
            if p > MAX_PRIOR or len(absent) < 3 or pri.p_room(room.type, absent[1]) < PLAUSIBLE * p:
                continue  # the answer would follow from what rooms of this type usually hold
            picked = [str(c) for c in rng.permutation(absent[:4])[:3]]  # the most plausible
            text = pick(
                rng,
                [
                    f"Which of these can be found in the {room.name}?",
                    f"Which of these is in the {room.name}?",
                    f"Which of the following is in the {room.name}?",
                ],
            )
            ids = tuple(o.id for o in f.in_room[room.id, cat])
            out.append(
                Draft(
                    "existence",
                    text,
                    display(cat),
                    tuple(display(c) for c in picked),
                    "free",
                    (cat, *picked),
                    (room.name,),
                    ids,
                    visit_objects=ids[:1],
                    visit_rooms=(room.id,),
                    avoid_rooms=(room.id,),
                    key=f"exr:{room.id}:{cat}",
                )
            )
    return out


def house_existence_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    out = []
    for cat in sorted(pri.house_has):
        if not 1 - MAX_PRIOR <= pri.p_house(cat) <= MAX_PRIOR:
            continue
        objs = f.in_house.get(cat, [])
        room_ids = {o.room_id for o in objs}
        named = {r.id for r in f.rooms}
        if len(room_ids) > 1 or not room_ids <= named or f.confusable_in_house(cat):
            continue  # "Yes, in the X" must name the one room that holds them all
        others = [r for r in f.rooms if r.id not in room_ids and pri.p_room(r.type, cat) > 0]
        others.sort(key=lambda r: (-pri.p_room(r.type, cat), r.id))  # the most plausible first
        n_rooms = 2 if objs else 3
        if len(others) < n_rooms:
            continue
        if objs and pri.p_room(others[0].type, cat) < 0.5 * pri.p_room(
            f.meta.room(objs[0].room_id).type, cat
        ):
            continue  # the answer would follow from where such objects usually are
        rooms = [r.name for r in others[:n_rooms]]
        rooms = [str(r) for r in rng.permutation(rooms)]
        choices = [f"Yes, in the {r}" for r in rooms]
        if objs:
            truth_room = f.room_name(objs[0].room_id)
            truth, distractors = f"Yes, in the {truth_room}", (*choices, NO_CHOICE)
        else:
            truth_room, truth, distractors = None, NO_CHOICE, tuple(choices)
        d = display(cat)
        text = pick(
            rng,
            [
                f"Is there a {d} in the house?",
                f"Is there a {d} anywhere in the house, and if so, where?",
                f"Does this house have a {d}? Where?",
            ],
        )
        ids = tuple(o.id for o in objs)
        out.append(
            Draft(
                "existence",
                text,
                truth,
                distractors,
                "free",
                (cat,),
                (truth_room,) if truth_room else tuple(rooms),
                ids,
                visit_objects=ids[:1],
                visit_rooms=() if objs else tuple(r.id for r in f.meta.rooms),
                avoid_rooms=tuple(sorted(room_ids)),
                key=f"exh:{cat}",
            )
        )
    return out


def existence_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    return room_existence_drafts(f, pri, rng) + house_existence_drafts(f, pri, rng)


def _switchables(f: HouseFacts, pri: Priors) -> list[ObjectInfo]:
    """Objects with a state whose category is the only one of its kind in a named room and whose
    states vary across houses."""
    out = []
    for room in f.rooms:
        for cat in sorted(f.cats_in(room)):
            objs = f.in_room[room.id, cat]
            states = pri.states.get(cat)
            varied = bool(states) and len(states) >= 2 and top_share(states) <= MAX_PRIOR
            if len(objs) == 1 and objs[0].state and varied:
                out.append(objs[0])
    return out


def _state_question(rng: np.random.Generator, cats: set[str], state: str, with_none: bool) -> str:
    if len(cats) == 1:
        (cat,) = cats
        d = display(cat)
        forms = [f"Which {d} is {state}?", f"Which of the {plural(cat)} is {state}?"]
    else:
        verb = {"on": "switched on", "off": "switched off"}.get(state, state)
        forms = [
            f"Which of these is {verb}?",
            f"Which of these is {state}?",
            f"Which of these was left {state}?",
        ]
    text = pick(rng, forms)
    return text[:-1] + ", if any?" if with_none else text


def state_drafts(f: HouseFacts, pri: Priors, rng: np.random.Generator) -> list[Draft]:
    devices = _switchables(f, pri)
    out = [_open_state(f, o, rng) for o in devices]
    states = sorted({o.state for o in devices})
    for state in states:
        for size in (4, 3):  # four objects, or three and "None of them"
            combos = list(itertools.combinations(devices, size))
            for k in rng.permutation(len(combos))[:MAX_STATE_SETS]:
                combo = combos[int(k)]
                hits = [o for o in combo if o.state == state]
                if len(hits) != 1 and not (size == 3 and not hits):
                    continue
                options = [the_in(o.category, f.room_name(o.room_id)) for o in combo]
                truth = the_in(hits[0].category, f.room_name(hits[0].room_id)) if hits else NONE_CHOICE
                distractors = [c for c in options if c != truth] + [NONE_CHOICE] * (bool(hits) and size == 3)
                ids = tuple(o.id for o in combo)
                out.append(
                    Draft(
                        "state",
                        _state_question(rng, {o.category for o in combo}, state, size == 3),
                        truth,
                        tuple(distractors),
                        "free",
                        tuple(o.category for o in combo),
                        tuple(f.room_name(o.room_id) for o in combo),
                        ids,
                        visit_objects=ids,
                        avoid_rooms=tuple(sorted({o.room_id for o in combo})),
                        key=f"st:{state}:{':'.join(str(i) for i in sorted(ids))}",
                    )
                )
    return out


def _open_state(f: HouseFacts, o: ObjectInfo, rng: np.random.Generator) -> Draft:
    other = OPPOSITE_STATE.get(o.state, "off")
    a, b = (o.state, other) if rng.random() < 0.5 else (other, o.state)
    room = f.room_name(o.room_id)
    d = display(o.category)
    text = pick(
        rng,
        [
            f"Is the {d} in the {room} {a} or {b}?",
            f"Is the {d} in the {room} currently {a} or {b}?",
            f"Was the {d} in the {room} left {a} or {b}?",
        ],
    )
    return Draft(
        "state",
        text,
        o.state,
        (),
        "open",
        (o.category,),
        (room,),
        (o.id,),
        visit_objects=(o.id,),
        avoid_rooms=(o.room_id,),
        open_text=text,
        open_answer=o.state,
        key=f"sto:{o.id}",
    )
