"""The lexical question parser: vocabulary look-up, no model.

A question is tokenised, then scanned left to right for the longest object or room phrase at each
position (``vocabulary.py``: synonyms and plural forms). Object mentions become targets; a room
mention right before an object ("living room TV") or linked after it by "in/of/at the" ("the bed
in the master bedroom") is the target's room qualifier. In a "which" question whose choices offer
objects ("Which lamp is on?" / "the lamp in the den", "Which of these is in the den?" / "lamp"),
the offered objects are targets too, qualified by their own room or the question's only room:
they are what the agent must look at. Rooms R are the room types mentioned, then the rooms of
the targets' qualifiers, or the rooms unqualified targets imply (toilet -> bathroom), restricted
to the room vocabulary; when that leaves none, the rooms where the targets are usually found
(``object_rooms.py``: lamp -> living room, bedroom, home office) are the guess. The question
type comes from a small set of ordered patterns. When the question names no known object, the
room mentioned becomes the target, then objects named in the choices, then the noun phrase after
the first determiner ("the banjo").
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from fasteqa.perception import vocabulary as V
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY
from fasteqa.perception.lexical.lexicon import (  # noqa: F401  (re-exported: the words live in lexicon.py)
    Lexicon,
    Mention,
    is_placeholder_choice,
    numbers_in,
    states_in,
    tokenize,
    yes_no,
)
from fasteqa.perception.object_rooms import likely_rooms
from fasteqa.types import ParsedQuestion, Target

if TYPE_CHECKING:
    from fasteqa.perception.config import PerceptionConfig


def _words(text: str) -> frozenset[str]:
    return frozenset(text.split())


# Tokens allowed between an object and the room that qualifies it ("the bed that is in the den").
_LINK = _words("in inside of at from within the a an my our your that which is are was were located")
_LINK_PREPOSITIONS = frozenset({"in", "inside", "of", "at", "from", "within"})
_DETERMINERS = _words("the a an my our your any some this these those")
_STOPWORDS = _words(
    "the a an my our your any some this these those is are was were be been do does did i you we it "
    "they there here that which what where who how many much to of in on at by for with from near "
    "next into onto under over above below behind and or but not no yes can could should would will "
    "have has had left leave put placed keep kept still currently right now usually again last "
    "anywhere somewhere house home room m s t ve re ll d"
)
_PLACE_WORDS = _words("in on at next near under by inside behind beside above below it")
_YES_NO_START = _words("is are was were do does did has have had can could will would should")
_COMPARISON = re.compile(
    r"\b(bigger|larger|smaller|taller|shorter|wider|narrower|longer|heavier|higher|lower)\b.*\bthan\b"
    r"|\bsame (colou?r|size|shape|material|height)\b|\bdifferent colou?rs?\b|\bcompared? (to|with)\b"
    r"|\bwhich (one )?is (bigger|larger|smaller|taller|shorter|wider)\b"
    r"|\b(biggest|largest|smallest|tallest|shortest|widest|longest)\b|\bmatch(es)? the colou?r\b"
)
_COUNT = re.compile(r"\bhow many\b|\bnumber of\b|\bcount\b|\bhow much\b")
_ATTRIBUTE = re.compile(
    r"\b(what|which) colou?rs?\b|\bcolou?r of\b|\bwhat (material|shape|pattern|brand|texture|size)\b"
    r"|\bmade of\b|\bmade out of\b"
)
_LOCATION = re.compile(r"^\W*where\b|\b(which|what) room\b|\bin which\b|\bwhere (is|are|did|can|do|was)\b")
_STATE_PHRASE = re.compile(
    r"\bon or off\b|\boff or on\b|\bopen or closed\b|\bclosed or open\b|\bturned (on|off)\b"
    r"|\bswitched (on|off)\b|\bplugged in\b|\b(left|still) (on|off|open)\s*\??$"
)
# "Which lamp is on?", "In the den, which of these ...": the choices offered are what to look at.
_WHICH_QUESTION = re.compile(r"^(in (the )?(\w+ ){1,3})?which\b")
_WHICH_STATE = re.compile(
    r"^which\b.*\b(is|are|was|were)( (switched|turned|left))? (on|off|open|closed)( if any)?$"
)
_EXISTENCE = re.compile(r"^\W*(is|are) there\b|\b(do|does) (i|we|you|the house) have\b|\bis there any\b")
_IDENTIFICATION = re.compile(r"^\W*(what|which|who)\b|\bwhat (is|are|did)\b|\bwhich\b")




class LexicalParser:
    """``QuestionParser`` from vocabulary look-up; deterministic and model-free."""

    def __init__(self, room_vocabulary: Sequence[str] = DEFAULT_ROOM_VOCABULARY, max_targets: int = 5):
        self.lexicon = Lexicon(room_vocabulary)
        self.max_targets = max_targets

    @classmethod
    def from_config(
        cls, config: PerceptionConfig, *, settings: Any = None, cache=None, fallback_parser=None
    ) -> LexicalParser:
        """The registry's constructor convention (the ``lexical`` backend has no settings)."""
        return cls(config.room_vocabulary)

    def for_role(self, role: str) -> object:
        """Parses itself; judges with the lexical judge over the same lexicon."""
        if role == "judge":
            from fasteqa.perception.lexical.judge import LexicalJudge

            return LexicalJudge(self.lexicon)
        return self

    def parse(self, question: str, choices: Sequence[str] | None = None) -> ParsedQuestion:
        tokens = tokenize(question)
        mentions = self.lexicon.mentions(tokens)
        targets = self._targets(tokens, mentions)
        options = [t for t in self._option_targets(tokens, mentions, choices) if t is not None]
        if options:  # "Which lamp is on?": the lamps offered are the things to look at
            offered = {t.name for t in options}
            targets = [t for t in targets if t.room is not None or t.name not in offered]
            targets = list(dict.fromkeys([*targets, *options]))
        if not targets:
            targets = [Target(m.phrase) for m in mentions if m.kind == "room"][:1]
        if not targets and choices:
            seen: list[str] = []
            for c in choices:
                if is_placeholder_choice(c):
                    continue
                obj = self.lexicon.object_mention(c)
                if obj and obj.singular not in seen and obj.canonical not in V.WEAK_OBJECTS:
                    seen.append(obj.singular)
            targets = [Target(o) for o in seen]
        if not targets:
            phrase = _noun_phrase(tokens)
            targets = [Target(phrase)] if phrase else []
        rooms = self._rooms(mentions, targets[: self.max_targets])
        qtype = classify_question(question, choices, len(targets))
        return ParsedQuestion(tuple(targets[: self.max_targets]), tuple(rooms), qtype, "lexical")

    def option_targets(self, question: str, choices: Sequence[str] | None) -> list[Target | None]:
        """One entry per choice: the object it offers, qualified by its room ("the lamp in the
        den") or else by the question's only room ("Which of these is in the den?" / "lamp"),
        when the question asks which of the offered objects answers it ("which ..." with at
        least two choices naming objects); None for the other choices (and for every choice of
        other questions)."""
        tokens = tokenize(question)
        return self._option_targets(tokens, self.lexicon.mentions(tokens), choices)

    def _option_targets(
        self, tokens: Sequence[str], mentions: list[Mention], choices: Sequence[str] | None
    ) -> list[Target | None]:
        if not choices:
            return []
        if not _WHICH_QUESTION.match(" ".join(tokens)):
            return [None] * len(choices)
        rooms = {m.phrase for m in mentions if m.kind == "room"}
        only_room = next(iter(rooms)) if len(rooms) == 1 else None
        out: list[Target | None] = []
        for c in choices:
            found = (
                []
                if is_placeholder_choice(c)
                else self._targets(tokenize(c), self.lexicon.mentions(tokenize(c)))
            )
            t = found[0] if found else None
            if t is not None and t.room is None and only_room is not None:
                t = Target(t.name, only_room)
            out.append(t)
        return out if sum(t is not None for t in out) >= 2 else [None] * len(choices)

    def _targets(self, tokens: Sequence[str], mentions: list[Mention]) -> list[Target]:
        out: list[Target] = []
        weak: list[Target] = []
        for k, m in enumerate(mentions):
            if m.kind != "object":
                continue
            room = None
            prev = mentions[k - 1] if k > 0 else None
            nxt = mentions[k + 1] if k + 1 < len(mentions) else None
            if prev is not None and prev.kind == "room" and prev.end == m.start:
                room = prev.phrase
            elif nxt is not None and nxt.kind == "room":
                between = tokens[m.end : nxt.start]
                if between and all(t in _LINK for t in between) and _LINK_PREPOSITIONS & set(between):
                    room = nxt.phrase
            t = Target(m.singular, room)
            bucket = weak if m.canonical in V.WEAK_OBJECTS else out
            if t not in bucket:
                bucket.append(t)
        targets = out or weak
        targets += [t for t in _anaphora(tokens, mentions, targets) if t not in targets]
        qualified = {t.name for t in targets if t.room}  # "which bed ...: the one in the den, ..."
        targets = [t for t in targets if t.room or t.name not in qualified]
        room_phrases = {m.phrase for m in mentions if m.kind == "room"}
        if len(room_phrases) == 1:  # "In the den, are the sofa and the armchair the same colour?"
            (only,) = room_phrases
            targets = [t if t.room else Target(t.name, only) for t in targets]
        return list(dict.fromkeys(targets))

    def _rooms(self, mentions: list[Mention], targets: list[Target]) -> list[str]:
        vocab = self.lexicon.room_vocabulary
        rooms: list[str] = []
        for m in mentions:
            if m.kind == "room" and m.canonical in vocab and m.canonical not in rooms:
                rooms.append(m.canonical)
        for t in targets:  # the room a target is qualified by, else the room its object implies
            if t.room:
                implied = self.lexicon.room_type(t.room)
            else:
                implied = V.IMPLIED_ROOMS.get(self.lexicon.canonical_object(t.name) or t.name)
            if implied and implied in vocab and implied not in rooms:
                rooms.append(implied)
        if not rooms:  # the question names no room: guess where its targets usually are
            for t in targets:
                for room in likely_rooms(t.name, self.lexicon.canonical_object(t.name)):
                    if room in vocab and room not in rooms:
                        rooms.append(room)
        return rooms


def _anaphora(tokens: Sequence[str], mentions: list[Mention], targets: list[Target]) -> list[Target]:
    """ "the one in the guest bedroom" repeats the previous target with another room."""
    out: list[Target] = []
    for k, tok in enumerate(tokens):
        if tok not in ("one", "ones") or k == 0 or tokens[k - 1] not in ("the", "that") or not targets:
            continue
        room = next((m for m in mentions if m.kind == "room" and m.start > k), None)
        between = tokens[k + 1 : room.start] if room else []
        if room and between and all(t in _LINK for t in between) and _LINK_PREPOSITIONS & set(between):
            out.append(Target(targets[0].name, room.phrase))
    return out


def _noun_phrase(tokens: Sequence[str]) -> str | None:
    """The content words after the first determiner ("the banjo that I keep" -> "banjo")."""
    for i, t in enumerate(tokens):
        if t in _DETERMINERS:
            words = []
            for w in tokens[i + 1 :]:
                if w in _STOPWORDS:
                    break
                words.append(w)
            if words:
                return " ".join(words[-3:])
    run: list[str] = []  # no determiner ("where is ths steamer"): the last run of content words
    for w in tokens:
        run = [] if w in _STOPWORDS else [*run, w]
    return " ".join(run[-2:]) or None


def classify_question(question: str, choices: Sequence[str] | None = None, n_targets: int = 1) -> str:
    """One of types.QUESTION_TYPES from ordered patterns (comparison, count, attribute, location,
    state, existence, identification); yes/no questions default to existence."""
    text = " ".join(tokenize(question))
    tokens = text.split()
    if not tokens:
        return "other"
    if _COMPARISON.search(text):
        return "comparison"
    if _COUNT.search(text):
        return "count"
    if _ATTRIBUTE.search(text):
        return "attribute"
    if _LOCATION.search(text):
        return "location"
    yes_no_question = tokens[0] in _YES_NO_START
    if _EXISTENCE.search(text) and tokens[0] not in ("what", "which", "who"):
        return "existence"
    ends_in_state = tokens[-1] in V.STATES or tokens[-1] in V.STATE_SYNONYMS
    if (yes_no_question and ends_in_state) or _STATE_PHRASE.search(text) or _WHICH_STATE.search(text):
        return "state"
    if yes_no_question:
        return "existence"
    if _IDENTIFICATION.search(text):
        return "identification"
    real = [c for c in choices or () if not is_placeholder_choice(c)]
    if real and all(yes_no(c) is not None for c in real):
        return "existence"
    if real and all(tokenize(c)[:1] and tokenize(c)[0] in _PLACE_WORDS for c in real):
        return "location"  # "I can't find my magazine." with choices "On the sofa", "In the hall"
    return "other"


class ParserFallback:
    """What a model parser answers when it cannot read its model's reply: the lexical parse
    (``parser``, else a lexical parser over ``room_vocabulary``, made when first needed), marked
    ``source="fallback"``."""

    def __init__(self, parser: Any = None, room_vocabulary: Sequence[str] = DEFAULT_ROOM_VOCABULARY):
        self.parser = parser
        self.room_vocabulary = tuple(room_vocabulary)

    def parse(self, question: str, choices: Sequence[str] | None = None) -> ParsedQuestion:
        if self.parser is None:
            self.parser = LexicalParser(self.room_vocabulary)
        return replace(self.parser.parse(question, choices), source="fallback")
