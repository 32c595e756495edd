"""The words of the lexical parser, the judge and the semantic reasoner: tokens, the object and
room phrase tables of one room vocabulary (``Lexicon``), and what a text says about numbers, states
and yes / no.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from fasteqa.errors import ConfigError
from fasteqa.perception import vocabulary as V
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY

_TOKEN = re.compile(r"[a-z0-9]+")


def tokenize(text: str) -> list[str]:
    """Lower-case alphanumeric tokens; possessive 's dropped, hyphens split ("walk-in")."""
    t = text.lower().replace("\u2019", "'").replace("'s ", " ").replace("'s?", "?")
    return _TOKEN.findall(t)


@dataclass(frozen=True)
class Mention:
    """A vocabulary phrase found at tokens[start:end]: kind "object" or "room"."""

    kind: str
    canonical: str  # category, or room type
    phrase: str  # the words as written ("master bedroom", "couches")
    start: int
    end: int
    singular: str = ""  # objects: the phrase in the singular ("couch")


class Lexicon:
    """Phrase tables of objects and rooms for one room vocabulary."""

    def __init__(self, room_vocabulary: Sequence[str] = DEFAULT_ROOM_VOCABULARY):
        if not room_vocabulary:
            raise ConfigError("room_vocabulary must not be empty")
        self.room_vocabulary = tuple(" ".join(tokenize(r)) for r in room_vocabulary)
        self._objects = {tuple(p.split()): c for p, c in V.object_phrases().items()}
        self._rooms = {tuple(p.split()): c for p, c in V.room_phrases().items()}
        for r in self.room_vocabulary:  # custom vocabulary entries ("music room") match literally
            self._rooms.setdefault(tuple(r.split()), r)
            self._rooms.setdefault(tuple([*r.split()[:-1], V.plural(r.split()[-1])]), r)
        self._max_len = max(len(k) for k in (*self._objects, *self._rooms))
        self._colors = V.color_words()

    # --------------------------------------------------------------------------- look-ups
    def mentions(self, tokens: Sequence[str]) -> list[Mention]:
        """Non-overlapping object and room phrases, longest match first at each position."""
        out: list[Mention] = []
        i = 0
        while i < len(tokens):
            m = self._match_at(tokens, i)
            if m is None:
                i += 1
                continue
            out.append(m)
            i = m.end
        return out

    def _match_at(self, tokens: Sequence[str], i: int) -> Mention | None:
        # Room names with modifiers: "master bedroom", "small guest bathroom".
        j = i
        while j < len(tokens) and tokens[j] in V.ROOM_MODIFIERS:
            j += 1
        for n in range(min(self._max_len, len(tokens) - i), 0, -1):
            key = tuple(tokens[i : i + n])
            if key in self._objects:
                canonical, singular = self._objects[key]
                if key == ("light",) and i + 1 < len(tokens) and tokens[i + 1] in self._colors:
                    return None  # "light brown" is a colour
                if j > i:
                    room = self._room_at(tokens, j)
                    if room is not None and room[1] >= i + n:
                        return Mention("room", room[0], " ".join(tokens[i : room[1]]), i, room[1])
                return Mention("object", canonical, " ".join(key), i, i + n, singular)
            if key in self._rooms:
                return Mention("room", self._rooms[key], " ".join(key), i, i + n)
        if j > i:
            room = self._room_at(tokens, j)
            if room is not None:
                return Mention("room", room[0], " ".join(tokens[i : room[1]]), i, room[1])
        return None

    def _room_at(self, tokens: Sequence[str], j: int) -> tuple[str, int] | None:
        for n in range(min(self._max_len, len(tokens) - j), 0, -1):
            key = tuple(tokens[j : j + n])
            if key in self._objects and n > 1:
                return None
            if key in self._rooms:
                return self._rooms[key], j + n
        return None

    def object_mention(self, text: str) -> Mention | None:
        """The first object phrase in ``text``, or None."""
        for m in self.mentions(tokenize(text.replace("_", " "))):
            if m.kind == "object":
                return m
        return None

    def canonical_object(self, text: str) -> str | None:
        """The category first named in ``text`` ("couches" -> "sofa", "bed in the den" -> "bed")."""
        m = self.object_mention(text)
        return None if m is None else m.canonical

    def room_type(self, phrase: str) -> str | None:
        """Canonical room type of a room phrase ("master bedroom" -> "bedroom"), or None."""
        for m in self.mentions(tokenize(phrase.replace("_", " "))):
            if m.kind == "room":
                return m.canonical
        return None

    def colors(self, text: str) -> list[str]:
        """Canonical colours named in ``text``, in order."""
        return [self._colors[t] for t in tokenize(text) if t in self._colors]

    def category_matches(self, target: str, category: str) -> bool:
        """Whether an object labelled ``category`` is an instance of the target category.

        Equal canonical names match; a broad target matches its narrower categories ("table"
        matches "dining table"); a narrow target matches an object labelled with its broader
        category ("dining chair" matches "chair", since the label cannot say more)."""
        t = self.canonical_object(target) or " ".join(tokenize(target))
        c = self.canonical_object(category) or " ".join(tokenize(category))
        return t == c or V.OBJECT_PARENTS.get(c) == t or V.OBJECT_PARENTS.get(t) == c


def states_in(text: str) -> list[str]:
    """Canonical state words in ``text`` ("switched off" -> off, "opened" -> open)."""
    out = []
    for t in tokenize(text):
        s = V.STATE_SYNONYMS.get(t, t)
        if s in V.STATES and not (t == "switched" or t == "plugged"):
            out.append(s)
        elif t == "unplugged":
            out.append("off")
    return out


def numbers_in(text: str) -> list[int]:
    """Integers written as digits or words ("two", "none" -> 0) in ``text``."""
    out = []
    for t in tokenize(text):
        if t.isdigit():
            out.append(int(t))
        elif t in V.NUMBER_WORDS and t != "no":
            out.append(V.NUMBER_WORDS[t])
    return out


# What makes a text a yes or a no. Answer choices and open answers: their first word.
_YES_WORDS = ("yes", "yeah", "yep", "true", "correct")
_NO_WORDS = ("no", "nope", "false", "not", "none", "nothing")
# Model replies ("Yes.", "**No**", "Stop: yes"): the word yes or no itself, after punctuation.
_REPLY_YES_NO = re.compile(r"^\W*(yes|no)\b", re.IGNORECASE)


def yes_no(text: str, reply: bool = False) -> bool | None:
    """True for a yes-like answer, False for a no-like one, None otherwise.

    ``reply=False`` (answer choices, open answers): the first word is yes-like (yes, yeah, yep,
    true, correct) or no-like (no, nope, false, not, none, nothing). ``reply=True`` (a model's
    reply): the text starts with the word "yes" or "no" after punctuation, any case."""
    if reply:
        m = _REPLY_YES_NO.match(text.strip())
        return None if m is None else m.group(1).lower() == "yes"
    tokens = tokenize(text)
    if not tokens:
        return None
    if tokens[0] in _YES_WORDS:
        return True
    if tokens[0] in _NO_WORDS:
        return False
    return None


def is_placeholder_choice(choice: str) -> bool:
    """HM-EQA pads yes/no questions with "(Do not choose this option)"."""
    return "do not choose" in choice.lower()
