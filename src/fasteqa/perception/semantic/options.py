"""The semantic reasoner on questions whose choices offer objects to look at.

"Which of these is in the den?", "Which object in the den is red?", "Which lamp is on?",
"Which is the biggest: the bed in A, the bed in B or the bed in C?", "Which of these in the den
has the same colour as the sofa?": each offered object is a target (``LexicalParser.option_targets``)
and its choice is scored by what the memory shows of it. Choices that offer no object ("None of
them", "They are about the same size") win when every offered object was seen and none fits.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from fasteqa.perception.lexical.lexicon import Lexicon, states_in, tokenize
from fasteqa.perception.semantic.scene import Evidence, Sighting, Verdict, norm
from fasteqa.types import ObjectInfo, ParsedQuestion, Target

_SUPERLATIVE = re.compile(r"\b(biggest|largest|smallest|tallest|shortest|widest|longest)\b")
_COLOR_MATCH = re.compile(r"\b(same|different) colou?rs?\b|\bmatch(es)? the colou?r\b")
_SAME_SIZE = re.compile(r"\b(same|similar) (size|height)\b")
_NONE = re.compile(r"\b(none|neither|nothing)\b")
# Sizes within this ratio read as "about the same"; generated questions keep clear margins
# (at most 1.15 for "same", at least 1.3 ahead for a winner).
SAME_SIZE_RATIO = 1.25


def answer_options(
    lex: Lexicon,
    ev: Evidence,
    parsed: ParsedQuestion,
    text: str,
    real: Sequence[tuple[int, str]],
    options: dict[int, Target],
) -> Verdict:
    """Scores for the choices of an options question; ``options`` maps choice index -> offered
    object (the other ``real`` choices offer none)."""
    words = norm(text)
    rest = [(i, c) for i, c in real if i not in options]
    seen = {i: ev.of(t) for i, t in options.items()}
    if _SUPERLATIVE.search(words):
        return _superlative(words, seen, rest)
    if _COLOR_MATCH.search(words):
        anchors = [t for t in parsed.targets if t not in options.values()]
        return _color_match(words, ev, anchors[0], seen) if anchors else Verdict()
    if parsed.question_type == "state" and states_in(text):
        return _state(states_in(text)[-1], seen, rest)
    return _present(lex, lex.colors(text), seen)


def _best(seen: list[Sighting]) -> ObjectInfo | None:
    return seen[0].info if seen else None


def _category_phrase(sightings: list[Sighting]) -> str:
    s = sightings[0]
    return f"the {s.category} in the {s.room.name}" if s.room else s.category


def _present(lex: Lexicon, colors: list[str], seen: dict[int, list[Sighting]]) -> Verdict:
    """ "Which of these is in the den?" (the one seen there), "Which object in the den is red?"
    (the one seen there in that colour)."""
    scores, hits = {}, []
    for i, sightings in seen.items():
        if colors:
            sightings = [s for s in sightings if s.info.color and set(lex.colors(s.info.color)) & set(colors)]
        scores[i] = 1.0 + max(s.best_fraction for s in sightings) if sightings else 0.0
        hits += sightings[:1]
    if not hits:
        return Verdict()
    phrase = hits[0].category if len(hits) == 1 else " and ".join(dict.fromkeys(s.category for s in hits))
    return Verdict(scores, phrase, True, [f"Seen: {phrase}."])


def _state(asked: str, seen: dict[int, list[Sighting]], rest: Sequence[tuple[int, str]]) -> Verdict:
    """ "Which lamp is on?": the offered object seen in the asked state; "None of them" once every
    offered object was seen in another state."""
    scores: dict[int, float] = {}
    notes = []
    for i, sightings in seen.items():
        with_state = [s for s in sightings if s.info.state]
        if with_state:
            state = with_state[0].info.state.lower()
            scores[i] = 1.0 if state == asked else 0.0
            notes.append(f"{_category_phrase(with_state)} is {state}.")
    all_seen = len(scores) == len(seen)
    if all_seen and not any(scores.values()):
        scores.update({i: 1.0 for i, c in rest if _NONE.search(norm(c))})
    if not scores:
        return Verdict()
    return Verdict(scores, None, any(v > 0 for v in scores.values()), notes)


def _measure(words: str):
    """(size of an object, larger wins?) for the superlative the question asks about."""
    if re.search(r"\b(tallest|shortest)\b", words):
        return (lambda o: o.size_m[2]), "tallest" in words
    if re.search(r"\b(longest|widest)\b", words):
        return (lambda o: max(o.size_m[0], o.size_m[1])), True
    return (lambda o: o.size_m[0] * o.size_m[1] * o.size_m[2]), "smallest" not in words


def _superlative(words: str, seen: dict[int, list[Sighting]], rest: Sequence[tuple[int, str]]) -> Verdict:
    measure, larger = _measure(words)
    values = {i: float(measure(s[0].info)) for i, s in seen.items() if s}
    if not values:
        return Verdict()
    all_seen = len(values) == len(seen)
    same = [i for i, c in rest if _SAME_SIZE.search(norm(c))]
    if all_seen and same and max(values.values()) <= SAME_SIZE_RATIO * min(values.values()):
        return Verdict({same[0]: 1.0}, "about the same", True, ["All of them are about the same size."])
    best = max(values, key=lambda i: values[i] if larger else -values[i])
    phrase = _category_phrase(seen[best])
    return Verdict({best: 1.0}, phrase, all_seen, [f"Compared {len(values)} of {len(seen)}: {phrase}."])


def _color_match(words: str, ev: Evidence, anchor: Target, seen: dict[int, list[Sighting]]) -> Verdict:
    """ "Which of these has the same colour as the sofa?" (or "a different colour")."""
    anchor_info = _best(ev.of(anchor))
    if anchor_info is None or not anchor_info.color:
        return Verdict()
    want_same = "different" not in words
    exact = " ".join(tokenize(anchor_info.color))
    scores = {}
    for i, sightings in seen.items():
        info = _best(sightings)
        if info is not None and info.color:
            scores[i] = 1.0 if (" ".join(tokenize(info.color)) == exact) == want_same else 0.0
    if not scores:
        return Verdict()
    winners = [seen[i] for i, v in scores.items() if v > 0]
    phrase = _category_phrase(winners[0]) if winners else None
    note = f"The {anchor.text} is {exact}" + (f"; so is {phrase}." if phrase and want_same else ".")
    return Verdict(scores, phrase, bool(winners), [note])
