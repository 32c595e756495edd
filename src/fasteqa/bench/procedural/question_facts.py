"""What the procedural question templates know: one house's ground truth (``HouseFacts``), what a
blind agent could know from every house of the benchmark (``Priors``), and the candidate question
format (``Draft``)."""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fasteqa.types import ObjectInfo, RoomInfo, SceneMetadata

MAX_PRIOR = 0.85  # an answer more likely than this from the priors alone is not asked
MAX_COLOR_SHARE = 0.6
MIN_SIZE_RATIO = 1.5  # "the biggest": its volume is at least this many times the runner-up's
MIN_HEIGHT_RATIO = 1.3  # "the tallest": its height is at least this many times the runner-up's
SAME_SIZE_RATIO = 1.15  # "about the same size": the largest is at most this many times the smallest
MAX_COUNT = 6  # room counts a few views of the room can show: 0..MAX_COUNT


def covers(name: str, category: str) -> bool:
    """Whether ``name`` also names the narrower ``category`` ("chair" an armchair, "shelf" a
    bookshelf, "cabinet" a kitchen cabinet): a question asking for ``name`` where such objects
    are has no single answer."""
    return category != name and category.endswith(name)


def related(a: str, b: str) -> bool:
    """Whether either category's name covers the other (never two options of one question)."""
    return covers(a, b) or covers(b, a)


def display(category: str) -> str:
    return "TV" if category == "tv" else category


def the_in(category: str, room_name: str) -> str:
    """How a choice names one object: "the TV in the master bedroom"."""
    return f"the {display(category)} in the {room_name}"


def plural(category: str) -> str:
    word = display(category)
    if word.endswith("shelf"):
        return word[: -len("shelf")] + "shelves"
    if word.endswith(("s", "sh", "ch")):
        return word + "es"
    return word + "s"


@dataclass(frozen=True)
class Draft:
    """A candidate question before its answer letter is fixed.

    layout: "free" (truth and >= 3 real distractors in any order), "numeric" (four consecutive
    numbers in ascending order) or "open" (asked only open: ``open_text`` / ``open_answer``).
    Every multiple-choice question has four real options, exactly one of them true.
    visit_objects / visit_rooms: what the ground-truth path must reach (object ids / room ids);
    avoid_rooms: rooms the initial pose must not be in.
    """

    category: str
    text: str
    truth: str
    distractors: tuple[str, ...]
    layout: str
    targets: tuple[str, ...]
    rooms: tuple[str, ...]
    evidence: tuple[int, ...]
    visit_objects: tuple[int, ...] = ()
    visit_rooms: tuple[int, ...] = ()
    avoid_rooms: tuple[int, ...] = ()
    open_text: str | None = None
    open_answer: str | None = None
    key: str = ""


@dataclass
class Priors:
    """What a blind agent could know from every house of the benchmark."""

    rooms_of_type: Counter = field(default_factory=Counter)
    room_has: Counter = field(default_factory=Counter)  # (room type, category) -> rooms with it
    room_counts: dict = field(default_factory=lambda: defaultdict(Counter))  # (type, cat) -> n
    houses: int = 0
    house_has: Counter = field(default_factory=Counter)
    house_counts: dict = field(default_factory=lambda: defaultdict(Counter))
    colors: dict = field(default_factory=lambda: defaultdict(Counter))
    states: dict = field(default_factory=lambda: defaultdict(Counter))
    wall_colors: Counter = field(default_factory=Counter)

    def add(self, meta: SceneMetadata) -> None:
        self.houses += 1
        for room in meta.rooms:
            self.rooms_of_type[room.type] += 1
            self.wall_colors[room.wall_color] += room.wall_color is not None
            cats = Counter(o.category for o in meta.objects if o.room_id == room.id)
            for cat, n in cats.items():
                self.room_has[room.type, cat] += 1
                self.room_counts[room.type, cat][n] += 1
        house = Counter(o.category for o in meta.objects)
        for cat, n in house.items():
            self.house_has[cat] += 1
            self.house_counts[cat][n] += 1
        for o in meta.objects:
            if o.color:
                self.colors[o.category][o.color] += 1
            if o.state:
                self.states[o.category][o.state] += 1

    def p_room(self, room_type: str, category: str) -> float:
        n = self.rooms_of_type[room_type]
        return self.room_has[room_type, category] / n if n else 0.0

    def count_shares(self, room_type: str, category: str) -> Counter:
        """How many instances rooms of this type hold, zeros included: {n: rooms}."""
        out = Counter(self.room_counts[room_type, category])
        out[0] = self.rooms_of_type[room_type] - self.room_has[room_type, category]
        return +out

    def p_house(self, category: str) -> float:
        return self.house_has[category] / self.houses if self.houses else 0.0


def share(counter: Counter, value) -> float:
    total = sum(counter.values())
    return counter[value] / total if total else 1.0


def top_share(counter: Counter) -> float:
    total = sum(counter.values())
    return max(counter.values()) / total if total else 1.0


class HouseFacts:
    """Lookups over one house's metadata."""

    def __init__(self, meta: SceneMetadata):
        self.meta = meta
        names = Counter(r.name for r in meta.rooms)
        self.rooms = [r for r in meta.rooms if names[r.name] == 1]  # rooms a question can name
        self.in_room: dict[tuple[int, str], list[ObjectInfo]] = defaultdict(list)
        self.in_house: dict[str, list[ObjectInfo]] = defaultdict(list)
        for o in meta.objects:
            self.in_room[o.room_id, o.category].append(o)
            self.in_house[o.category].append(o)

    def room_name(self, room_id: int) -> str:
        return self.meta.room(room_id).name

    def cats_in(self, room: RoomInfo) -> set[str]:
        return {c for (rid, c), objs in self.in_room.items() if rid == room.id and objs}

    def confusable_in_room(self, room: RoomInfo, category: str) -> bool:
        """Whether the room holds a narrower kind that the name ``category`` also covers
        (armchairs for "chair", bookshelves for "shelf")."""
        return any(covers(category, c) for c in self.cats_in(room))

    def confusable_in_house(self, category: str) -> bool:
        return any(covers(category, c) for c, objs in self.in_house.items() if objs)


def pick(rng: np.random.Generator, options: Sequence[str]) -> str:
    return options[int(rng.integers(len(options)))]
