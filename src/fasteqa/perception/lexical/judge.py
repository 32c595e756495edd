"""A deterministic lexical judge of open answers (the ``Judge`` role without a model).

Both texts are normalised (lower case, punctuation and articles dropped, number words to digits,
colour, object and room synonyms to canonical names). The rating σ in 1..5, best over the answer
and the extra answers:
- 5: identical normalised texts, or every key item of the answer (number, colour, object, room,
  state, yes/no) appears in the prediction and none contradicts it;
- 1: a contradiction: yes vs no, different numbers, a different colour or state;
- otherwise 1 + round(4 · F1) over the content words (so partial overlap gives 2..4).
"""

from __future__ import annotations

from collections.abc import Sequence

from fasteqa.perception import vocabulary as V
from fasteqa.perception.lexical.lexicon import Lexicon, numbers_in, states_in, tokenize, yes_no

_FILLER = frozenset(
    [
        "the",
        "a",
        "an",
        "it",
        "is",
        "are",
        "its",
        "there",
        "of",
        "to",
        "and",
        "on",
        "in",
        "at",
        "this",
        "that",
        "they",
        "them",
        "some",
        "located",
        "placed",
        "i",
        "think",
        "answer",
    ]
)


def _states(tokens: list[str]) -> set[str]:
    """State words; "on/off/up/down" only as the last word (else they are prepositions)."""
    out = set()
    for i, t in enumerate(tokens):
        if t in ("on", "off", "up", "down") and i + 1 < len(tokens):
            continue
        out.update(states_in(t))
    return out


class LexicalJudge:
    """``Judge`` by normalised string, number and synonym matching; no model."""

    judge_kind = "lexical"  # its score is a "lexical match", not an LLM-Match

    def __init__(self, lexicon: Lexicon | None = None):
        self.lexicon = lexicon or Lexicon()

    def score(self, question: str, answer: str, prediction: str, extra_answers: Sequence[str] = ()) -> int:
        if not prediction or not prediction.strip():
            return 1
        return max(self._score(a, prediction) for a in (answer, *extra_answers) if a is not None)

    def _score(self, answer: str, prediction: str) -> int:
        a, p = self._facts(answer), self._facts(prediction)
        if a["words"] and a["words"] == p["words"]:
            return 5
        for key in ("yes_no", "numbers", "colors", "states"):
            if a[key] and p[key] and not (a[key] & p[key]):
                return 1
        keys = ("yes_no", "numbers", "colors", "states", "objects", "rooms")
        needed = [k for k in keys if a[k]]
        if needed and all(a[k] <= p[k] for k in needed):
            return 5
        overlap = len(a["words"] & p["words"])
        if overlap == 0:
            return 1
        precision, recall = overlap / len(p["words"]), overlap / len(a["words"])
        f1 = 2 * precision * recall / (precision + recall)
        return 1 + round(4 * f1)

    def _facts(self, text: str) -> dict[str, set]:
        tokens = tokenize(text)
        mentions = self.lexicon.mentions(tokens)
        words = set()
        for m in mentions:
            words.add(m.canonical)
        covered = {i for m in mentions for i in range(m.start, m.end)}
        colors = V.color_words()
        for i, t in enumerate(tokens):
            if i in covered or t in _FILLER:
                continue
            if t in V.NUMBER_WORDS and t != "no":
                t = str(V.NUMBER_WORDS[t])
            words.add(colors.get(t, t))
        polarity = yes_no(text)
        return {
            "words": words,
            "yes_no": set() if polarity is None else {polarity},
            "numbers": set(numbers_in(text)),
            "colors": set(self.lexicon.colors(text)),
            "states": _states(tokens) if polarity is None else set(),
            "objects": {m.canonical for m in mentions if m.kind == "object"},
            "rooms": {m.canonical for m in mentions if m.kind == "room"},
        }
