"""Scoring open answers with a judge (LLM-Match σ ∈ 1..5), with judgments cached on disk.

The judge is anything that implements ``fasteqa.perception.base.Judge``. A user prompt file is
passed through to the backend: a judge that supports custom prompts implements
``with_prompt(template: str) -> Judge`` and the template must contain the named placeholders
``{question}``, ``{answer}`` and ``{prediction}`` (``{extra_answers}`` is optional). The cache is
an append-only JSONL file keyed by (question, answer, prediction) within a namespace (the judge's
name and the prompt's hash), so a killed scoring run loses nothing and a new prompt is re-judged.
"""

from __future__ import annotations

import hashlib
import json
import string
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from fasteqa.errors import ConfigError, DataFormatError, ModelResponseError
from fasteqa.perception.base import Judge
from fasteqa.scrub import scrub as scrub_text

REQUIRED_PLACEHOLDERS = ("question", "answer", "prediction")
OPTIONAL_PLACEHOLDERS = ("extra_answers",)


@runtime_checkable
class PromptableJudge(Protocol):
    def with_prompt(self, template: str) -> Judge:
        """A judge that uses ``template`` (named placeholders) as its prompt."""
        ...


def load_judge_prompt(path: str | Path) -> str:
    """Read a user prompt template and check its placeholders; ConfigError naming what is wrong."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"judge prompt file {p} not found")
    text = p.read_text(encoding="utf-8")
    try:
        names = {name for _, name, _, _ in string.Formatter().parse(text) if name is not None}
    except ValueError as e:
        raise ConfigError(f"judge prompt {p} is not a valid template: {e}") from e
    missing = [n for n in REQUIRED_PLACEHOLDERS if n not in names]
    unknown = sorted(names - set(REQUIRED_PLACEHOLDERS) - set(OPTIONAL_PLACEHOLDERS))
    if missing or unknown:
        raise ConfigError(
            f"judge prompt {p}: missing placeholder(s) {missing or 'none'}, unknown placeholder(s) "
            f"{unknown or 'none'}; valid: {', '.join(REQUIRED_PLACEHOLDERS + OPTIONAL_PLACEHOLDERS)}"
        )
    return text


class JudgeCache:
    """σ per (namespace, question, answer, prediction), persisted as append-only JSONL."""

    def __init__(self, path: str | Path | None, namespace: str = ""):
        self.path = Path(path) if path is not None else None
        self.namespace = namespace
        self._scores: dict[str, int] = {}
        if self.path is not None and self.path.is_file():
            lines = self.path.read_text(encoding="utf-8").splitlines()
            for line_no, text in enumerate(lines, start=1):
                if not text.strip():
                    continue
                try:
                    rec = json.loads(text)
                    self._scores[rec["key"]] = int(rec["score"])
                except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
                    if line_no == len(lines):  # a kill cut the last line short: drop it
                        self._drop_last_line()
                        continue
                    raise DataFormatError(f"malformed judge cache line: {e}", str(self.path), line_no) from e

    def _drop_last_line(self) -> None:
        assert self.path is not None
        data = self.path.read_bytes().rstrip(b"\n")
        cut = data.rfind(b"\n") + 1
        with self.path.open("r+b") as f:
            f.truncate(cut)

    def key(self, question: str, answer: str, prediction: str) -> str:
        blob = json.dumps([self.namespace, question, answer, prediction], ensure_ascii=False)
        return hashlib.sha256(blob.encode("utf-8")).hexdigest()

    def get(self, question: str, answer: str, prediction: str) -> int | None:
        return self._scores.get(self.key(question, answer, prediction))

    def put(self, question: str, answer: str, prediction: str, score: int) -> None:
        k = self.key(question, answer, prediction)
        self._scores[k] = score
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a", encoding="utf-8") as f:
                f.write(
                    scrub_text(json.dumps(
                        {
                            "key": k,
                            "score": score,
                            "question": question,
                            "answer": answer,
                            "prediction": prediction,
                        },
                        ensure_ascii=False,
                    ))
                    + "\n"
                )
                f.flush()

    def __len__(self) -> int:
        return len(self._scores)


def _checked_score(value: Any) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or value != int(value)
        or not 1 <= value <= 5
    ):
        raise ModelResponseError(f"judge returned {value!r}, expected an integer 1..5")
    return int(value)


def score_open_answers(
    rows: Sequence[Mapping[str, Any]],
    judge: Judge,
    cache_path: str | Path | None = None,
    prompt_path: str | Path | None = None,
    judge_name: str | None = None,
) -> list[dict[str, Any]]:
    """Copies of ``rows`` with ``llm_score`` (σ) set on every open row (``choices`` null).

    Unanswered rows (no prediction, or an error) get σ = 1 without asking the judge; rows that
    already carry an ``llm_score`` keep it; multiple-choice rows are returned unchanged.
    """
    template = None
    if prompt_path is not None:
        template = load_judge_prompt(prompt_path)
        if not isinstance(judge, PromptableJudge):
            raise ConfigError(f"judge {type(judge).__name__} does not accept a custom prompt")
        judge = judge.with_prompt(template)
    namespace = judge_name or type(judge).__name__
    if template is not None:
        namespace += ":" + hashlib.sha256(template.encode("utf-8")).hexdigest()[:16]
    cache = JudgeCache(cache_path, namespace)
    out: list[dict[str, Any]] = []
    for row in rows:
        r = dict(row)
        out.append(r)
        if r.get("choices") or r.get("llm_score") is not None:
            continue
        prediction = r.get("prediction")
        if r.get("error") or prediction is None or not str(prediction).strip():
            r["llm_score"] = 1
            continue
        question, answer, prediction = str(r["question"]), str(r["answer"]), str(prediction)
        score = cache.get(question, answer, prediction)
        if score is None:
            score = _checked_score(
                judge.score(question, answer, prediction, tuple(r.get("extra_answers") or ()))
            )
            cache.put(question, answer, prediction, score)
        r["llm_score"] = score
    return out
