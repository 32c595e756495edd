"""Turn a benchmark question into the targets T and rooms R the agent explores for."""

from __future__ import annotations

import logging
from collections.abc import Sequence

from fasteqa.errors import ModelResponseError
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, QuestionParser
from fasteqa.types import EpisodeTask, ParsedQuestion, Target

log = logging.getLogger(__name__)


def parse_question(
    parser: QuestionParser, question: EpisodeTask, room_vocabulary: Sequence[str] = DEFAULT_ROOM_VOCABULARY
) -> ParsedQuestion:
    """Parse with the configured parser; fall back to the lexical parser (``ParserFallback``, over
    ``room_vocabulary``) when the model fails.

    The result always has at least one target: when nothing could be extracted, the question
    text itself is the target, so relevance scoring still has something to look for.
    """
    try:
        parsed = parser.parse(question.question, question.choices)
    except ModelResponseError as e:
        from fasteqa.perception.lexical.parser import ParserFallback

        log.warning("question parser failed (%s); using the lexical parser", e)
        parsed = ParserFallback(room_vocabulary=room_vocabulary).parse(question.question, question.choices)
    if not parsed.targets:
        parsed = ParsedQuestion(
            (Target(question.question),), parsed.rooms, parsed.question_type, parsed.source
        )
    return parsed
