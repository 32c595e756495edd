"""Scoring open answers with a judge (σ ∈ 1..5), with judgments cached on disk.

The judge is anything that implements ``fasteqa.perception.base.Judge``. A judge whose
``judge_kind`` attribute is ``"lexical"`` (``LexicalJudge``) is a rule, not a model: its score is
reported as "lexical match", only a model judge's as "LLM-Match". A model judge that supports
other prompts implements ``with_prompt(template: str) -> Judge``; a prompt is ``default`` (the
judge's own), ``openeqa`` (the packaged OpenEQA-style LLM-Match prompt) or a file, whose template
must contain the named placeholders ``{question}``, ``{answer}`` and ``{prediction}``
(``{extra_answers}`` is optional).

One ``Scorer`` per process scores rows and is the only writer of its cache: an append-only JSONL
file keyed by (question, answer, prediction) within a namespace (the judge's backend, settings and
prompt hash), so a killed scoring run loses nothing and another judge or prompt is judged afresh.
A reply that yields no rating is a per-row failure (σ = 1, counted), never a crash.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from fasteqa.errors import ConfigError, DataFormatError, ModelResponseError
from fasteqa.perception.base import JUDGE_KINDS, Judge, judge_kind_of, judge_prompt_of
from fasteqa.scrub import scrub as scrub_text

REQUIRED_PLACEHOLDERS = ("question", "answer", "prediction")
OPTIONAL_PLACEHOLDERS = ("extra_answers",)
PACKAGED_PROMPTS = {"default": "judge", "openeqa": "judge_openeqa"}
"""``--prompt`` names -> packaged templates (``fasteqa/prompts/<name>.txt``)."""


@runtime_checkable
class PromptableJudge(Protocol):
    def with_prompt(self, template: str) -> Judge:
        """A judge that uses ``template`` (named placeholders) as its prompt."""
        ...


@dataclass(frozen=True)
class JudgePrompt:
    """A judge prompt: its name (``default``, ``openeqa`` or the file name) and text (None when a
    judge does not say what its own prompt is)."""

    name: str
    text: str | None

    @property
    def sha256(self) -> str | None:
        return None if self.text is None else hashlib.sha256(self.text.encode("utf-8")).hexdigest()


def check_judge_prompt(text: str, where: str) -> None:
    """ConfigError naming the missing and unknown placeholders of a judge prompt template."""
    from fasteqa.perception.shared.prompts import placeholders

    names = placeholders(text)
    missing = [n for n in REQUIRED_PLACEHOLDERS if n not in names]
    unknown = sorted(names - set(REQUIRED_PLACEHOLDERS) - set(OPTIONAL_PLACEHOLDERS))
    if missing or unknown:
        raise ConfigError(
            f"judge prompt {where}: missing placeholder(s) {missing or 'none'}, unknown placeholder(s) "
            f"{unknown or 'none'}; valid: {', '.join(REQUIRED_PLACEHOLDERS + OPTIONAL_PLACEHOLDERS)}"
        )


def load_judge_prompt(spec: str | Path) -> JudgePrompt:
    """``default`` / ``openeqa`` (packaged) or a template file, its placeholders checked."""
    from fasteqa.perception.shared import prompts

    if str(spec) in PACKAGED_PROMPTS:
        return JudgePrompt(str(spec), prompts.load(PACKAGED_PROMPTS[str(spec)]))
    p = Path(spec)
    if not p.is_file():
        raise ConfigError(
            f"judge prompt {str(spec)!r} is neither {' nor '.join(PACKAGED_PROMPTS)} nor a file"
        )
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read judge prompt {p}: {e}") from e
    check_judge_prompt(text, str(p))
    return JudgePrompt(p.name, text)


def judge_kind(judge: Judge) -> str:
    """``lexical`` for a rule-based judge (``judge_kind = "lexical"``), else ``model``."""
    kind = judge_kind_of(judge)
    if kind not in JUDGE_KINDS:
        name = type(judge).__name__
        raise ConfigError(f"judge {name} has judge_kind {kind!r}; valid: {', '.join(JUDGE_KINDS)}")
    return kind


@dataclass(frozen=True)
class JudgeSetup:
    """A judge ready to score: the object, the backend name that built it, its kind and prompt."""

    judge: Judge
    backend: str
    kind: str
    prompt: JudgePrompt | None
    """None for a lexical judge (it reads no prompt)."""
    identity: str = ""
    """What else decides its ratings (the backend's settings), for the cache namespace."""

    @property
    def namespace(self) -> str:
        sha = self.prompt.sha256 if self.prompt else None
        blob = json.dumps([self.backend, self.kind, self.identity, sha], ensure_ascii=False)
        return f"{self.backend}:{hashlib.sha256(blob.encode('utf-8')).hexdigest()[:16]}"

    def provenance(self, source: str, error: str | None = None) -> dict[str, Any]:
        """A row's ``judge`` field: who scored it and how (source: judge, unanswered, failed)."""
        return {
            "backend": self.backend,
            "kind": self.kind,
            "prompt": self.prompt.name if self.prompt else None,
            "prompt_sha256": self.prompt.sha256 if self.prompt else None,
            "source": source,
            "error": error,
        }


def setup_judge(
    judge: Judge, backend: str, prompt: str | Path | None = None, identity: str = ""
) -> JudgeSetup:
    """The judge with ``prompt`` applied (None or ``default``: its own prompt). ConfigError for a
    prompt given to a lexical judge or to a model judge that takes no other prompt."""
    kind = judge_kind(judge)
    if kind == "lexical":
        if prompt not in (None, "default"):
            raise ConfigError(
                f"judge backend {backend!r} is a lexical judge and reads no prompt; got prompt "
                f"{str(prompt)!r} (prompts are for model judges, e.g. openai)"
            )
        return JudgeSetup(judge, backend, kind, None, identity)
    if prompt in (None, "default"):
        name, text = judge_prompt_of(judge)  # the prompt it uses by default
        return JudgeSetup(judge, backend, kind, JudgePrompt(name, text), identity)
    chosen = load_judge_prompt(prompt)
    if not isinstance(judge, PromptableJudge):
        raise ConfigError(f"judge {type(judge).__name__} does not accept a custom prompt")
    return JudgeSetup(judge.with_prompt(chosen.text or ""), backend, kind, chosen, identity)


class JudgeCache:
    """σ per (namespace, question, answer, prediction), persisted as append-only JSONL. One
    process writes it (the runner's parent, or ``fasteqa judge`` under the run lock)."""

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
        if self._scores.get(k) == score:
            return  # already stored: never a duplicate line
        self._scores[k] = score
        if self.path is None:
            return
        record = {"key": k, "score": score, "question": question, "answer": answer, "prediction": prediction}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a", encoding="utf-8") as f:
            f.write(scrub_text(json.dumps(record, ensure_ascii=False)) + "\n")
            f.flush()
            os.fsync(f.fileno())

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


def is_open(row: Mapping[str, Any]) -> bool:
    """An open question with a reference answer: the rows a judge scores."""
    return not row.get("choices") and row.get("answer") is not None


def answered(row: Mapping[str, Any]) -> bool:
    prediction = row.get("prediction")
    return not row.get("error") and prediction is not None and str(prediction).strip() != ""


class Scorer:
    """Sets ``llm_score`` (σ) and ``judge`` (provenance) on rows; the only writer of its cache."""

    def __init__(self, setup: JudgeSetup, cache_path: str | Path | None = None):
        self.setup = setup
        self.cache = JudgeCache(cache_path, setup.namespace)
        self.counts = {"judged": 0, "cached": 0, "unanswered": 0, "failed": 0}

    def score_row(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """A copy of ``row``, scored when it is open (multiple choice: ``judge`` None, else as is).
        Unanswered rows (no prediction, or an error) get σ = 1 without asking the judge."""
        r = dict(row)
        if not is_open(r):
            r["judge"] = None
            return r
        if not answered(r):
            self.counts["unanswered"] += 1
            r["llm_score"], r["judge"] = 1, self.setup.provenance("unanswered")
            return r
        question, answer, prediction = str(r["question"]), str(r["answer"]), str(r["prediction"])
        score = self.cache.get(question, answer, prediction)
        if score is not None:
            self.counts["cached"] += 1
        else:
            try:
                extra = tuple(r.get("extra_answers") or ())
                score = _checked_score(self.setup.judge.score(question, answer, prediction, extra))
            except ModelResponseError as e:
                self.counts["failed"] += 1
                r["llm_score"] = 1
                r["judge"] = self.setup.provenance("failed", scrub_text(" ".join(str(e).split()))[:500])
                return r
            self.counts["judged"] += 1
            self.cache.put(question, answer, prediction, score)
        r["llm_score"], r["judge"] = score, self.setup.provenance("judge")
        return r


def score_open_answers(
    rows: Sequence[Mapping[str, Any]],
    judge: Judge,
    cache_path: str | Path | None = None,
    prompt_path: str | Path | None = None,
    judge_name: str | None = None,
) -> list[dict[str, Any]]:
    """Copies of ``rows`` scored by ``judge`` (``Scorer.score_row``); ``prompt_path``: a prompt
    name or file for ``setup_judge``, ``judge_name``: the backend name recorded in each row."""
    scorer = Scorer(setup_judge(judge, judge_name or type(judge).__name__, prompt_path), cache_path)
    return [scorer.score_row(r) for r in rows]
