"""The lexical backend: vocabulary look-up, no model.

``parser`` (``LexicalParser``, the question parser every backend falls back to), ``judge``
(``LexicalJudge``, a rule-based LLM-Match stand-in) and ``lexicon`` (``Lexicon``, ``tokenize`` and
the word look-ups they share).
"""

from fasteqa.perception.lexical.judge import LexicalJudge
from fasteqa.perception.lexical.lexicon import Lexicon, tokenize
from fasteqa.perception.lexical.parser import LexicalParser

__all__ = ["LexicalJudge", "LexicalParser", "Lexicon", "tokenize"]
