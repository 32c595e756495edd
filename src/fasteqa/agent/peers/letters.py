"""The letter adapter: a peer method's free-text answer mapped to a multiple-choice letter.

3D-Mem answers open-ended in the text that follows "Snapshot i". On a multiple-choice benchmark
the letter is read, in this order: a leading letter ("B", "B)", "(B) red", "B. red"; not the
article of "A red chair"), an "Answer: B" line, the one option whose words the answer contains
(an option inside a longer one that is named too does not count), the one option sharing the
most words with it. None when none of these decides.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from fasteqa.types import choice_letter

_LEADING = re.compile(r"^\s*(?:\(([A-Za-z])\)|\[([A-Za-z])\]|([A-Z])(?:[\)\.:,]|\s*$))")
_ANSWER_LINE = re.compile(r"\banswer\s*(?:is)?\s*[:=]?\s*\(?([A-Z])(?:[\)\.:,]|\s|$)", re.IGNORECASE)
_WORD = re.compile(r"[a-z0-9]+")


def _words(text: str) -> set[str]:
    return set(_WORD.findall(text.lower())) - {"a", "an", "the", "is", "it", "of", "in", "on"}


def _named(words: str, option: str) -> bool:
    """Whether the option's words appear, in order and whole, in ``words`` (lower-case, one
    space between words)."""
    phrase = _phrase(option)
    return bool(phrase) and f" {phrase} " in f" {words} "


def _phrase(text: str) -> str:
    return " ".join(_WORD.findall(text.lower()))


def letter_of(answer: str, choices: Sequence[str]) -> str | None:
    """The letter of ``choices`` that ``answer`` names (module docstring), or None."""
    letters = [choice_letter(i) for i in range(len(choices))]
    text = answer.strip()
    if not text or not choices:
        return None
    m = _LEADING.match(text)
    found = next((g for g in m.groups() if g), None) if m else None
    if found is None:
        m = _ANSWER_LINE.search(text)
        found = m.group(1) if m else None
    if found is not None and found.upper() in letters:
        return found.upper()
    low = _phrase(text)
    contained = [i for i, c in enumerate(choices) if _named(low, c)]
    # an option inside a longer one that is also named ("chair" in "green chair") does not count
    contained = [i for i in contained if not any(j != i and _named(_phrase(choices[j]), choices[i])
                                                 for j in contained)]
    if len(contained) == 1:
        return letters[contained[0]]
    said = _words(text)
    overlap = [len(said & _words(c)) for c in choices]
    best = max(overlap)
    if best > 0 and overlap.count(best) == 1:
        return letters[overlap.index(best)]
    return None
