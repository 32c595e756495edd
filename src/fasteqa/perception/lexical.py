"""The lexical question parser: vocabulary look-up, no model.

A question is tokenised, then scanned left to right for the longest object or room phrase at each
position (``vocabulary.py``: synonyms and plural forms). Object mentions become targets; a room
mention right before an object ("living room TV") or linked after it by "in/of/at the" ("the bed
in the master bedroom") is the target's room qualifier. In a "which" question whose choices offer
objects ("Which lamp is on?" / "the lamp in the den", "Which of these is in the den?" / "lamp"),
the offered objects are targets too, qualified by their own room or the question's only room:
they are what the agent must look at. Rooms R are the room types mentioned, then the rooms of
the targets' qualifiers, or the rooms unqualified targets imply (toilet -> bathroom), restricted
to the room vocabulary. The question type comes from a small set of ordered patterns. When the
question names no known object, the room mentioned becomes the target, then objects named in the
choices, then the noun phrase after the first determiner ("the banjo").
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from fasteqa.errors import ConfigError
from fasteqa.perception import vocabulary as V
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY
from fasteqa.types import ParsedQuestion, Target

if TYPE_CHECKING:
    from fasteqa.perception.config import PerceptionConfig

_TOKEN = re.compile(r"[a-z0-9]+")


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
            from fasteqa.perception.lexical_judge import LexicalJudge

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
