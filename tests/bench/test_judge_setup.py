"""Judge prompts (packaged and user files), judge kinds and how the summary names their scores."""

from __future__ import annotations

from pathlib import Path

import pytest

from fasteqa.bench.judge import Scorer, load_judge_prompt, setup_judge
from fasteqa.bench.metrics import judge_summary, open_metric_label, summarize
from fasteqa.errors import ConfigError
from fasteqa.perception.lexical.judge import LexicalJudge
from fasteqa.perception.shared import prompts


class TemplateJudge:
    """A model judge double: fills its template and reads the reply it is scripted to give."""

    def __init__(self, template: str = "Q {question} A {answer} P {prediction}", reply: str = "Score: 4"):
        self.template, self.reply, self.prompts = template, reply, []

    @property
    def judge_prompt(self):
        return "default", self.template

    def with_prompt(self, template):
        return TemplateJudge(template, self.reply)

    def score(self, question, answer, prediction, extra_answers=()):
        fields = {"question": question, "answer": answer, "prediction": prediction}
        fields["extra_answers"] = "; ".join(extra_answers)
        self.prompts.append(prompts.render_text(self.template, **fields))
        sigma = prompts.parse_score(self.reply)
        if sigma is None:
            from fasteqa.errors import ModelResponseError

            raise ModelResponseError(f"no 1..5 score in reply {self.reply!r}")
        return sigma


ROW = {
    "question_id": "q",
    "question": "What is on the bed?",
    "answer": "a pillow",
    "prediction": "pillow",
    "choices": None,
    "extra_answers": ["cushion"],
}


def test_openeqa_prompt_renders_and_its_replies_parse():
    text = load_judge_prompt("openeqa").text
    assert prompts.placeholders(text) == {"question", "answer", "extra_answers", "prediction"}
    filled = prompts.render_text(
        text, question="What is on the bed?", answer="a pillow", extra_answers="cushion", prediction="pillow"
    )
    assert "Question: What is on the bed?" in filled and "Correct answer: a pillow" in filled
    assert "Other acceptable answers: cushion" in filled and "Robot's answer: pillow" in filled
    assert "1 to 5" in filled and "{" not in filled
    for reply, sigma in [("4", 4), (" 5\n", 5), ("Score: 3", 3), ("Mark: 2", 2), ("**Rating:** 1", 1)]:
        assert prompts.parse_score(reply) == sigma, reply
    for garbage in ("great answer", "6", "Score: 0", ""):
        assert prompts.parse_score(garbage) is None, garbage


def test_prompt_choice_is_recorded_and_applied(tmp_path: Path):
    judge = TemplateJudge()
    own = setup_judge(judge, "fake")
    assert own.prompt.name == "default" and own.judge is judge and own.kind == "model"
    openeqa = setup_judge(judge, "fake", "openeqa")
    assert openeqa.prompt.name == "openeqa" and openeqa.judge.template == prompts.load("judge_openeqa")
    assert openeqa.namespace != own.namespace  # another prompt is judged afresh
    row = Scorer(openeqa).score_row(ROW)
    assert row["llm_score"] == 4 and row["judge"]["prompt_sha256"] == openeqa.prompt.sha256
    assert "Robot's answer: pillow" in openeqa.judge.prompts[0] and "cushion" in openeqa.judge.prompts[0]
    mine = tmp_path / "mine.txt"
    mine.write_text('Judge {prediction} vs {answer} for {question}; JSON {"score": 1} is literal text.')
    chosen = setup_judge(judge, "fake", mine)
    assert chosen.prompt.name == "mine.txt" and chosen.judge.template == mine.read_text()
    with pytest.raises(ConfigError, match=r"judge prompt 'nope' is neither default nor openeqa nor a file"):
        setup_judge(judge, "fake", "nope")
    mine.write_text("{question} {answer} {candidate}")
    with pytest.raises(ConfigError, match=r"missing .*\['prediction'\], unknown .*\['candidate'\]"):
        setup_judge(judge, "fake", mine)


def test_lexical_judge_takes_no_prompt_and_garbage_is_counted():
    lexical = setup_judge(LexicalJudge(), "semantic")
    assert lexical.kind == "lexical" and lexical.prompt is None
    assert setup_judge(LexicalJudge(), "semantic", "default").prompt is None
    message = "'semantic' is a lexical judge and reads no prompt; got.*openeqa"
    with pytest.raises(ConfigError, match=message):
        setup_judge(LexicalJudge(), "semantic", "openeqa")
    scorer = Scorer(setup_judge(TemplateJudge(reply="looks right to me"), "fake"))
    row = scorer.score_row(ROW)
    assert row["llm_score"] == 1 and row["judge"]["source"] == "failed" and scorer.counts["failed"] == 1
    assert "looks right to me" in row["judge"]["error"]


def _rows(kinds):
    return [
        dict(ROW, question_id=f"q{i}", llm_score=5, judge={"backend": "b", "kind": k, "prompt": None,
                                                           "prompt_sha256": None, "source": "judge"})
        if k else dict(ROW, question_id=f"q{i}", llm_score=5)
        for i, k in enumerate(kinds)
    ]  # fmt: skip


def test_the_summary_names_the_open_metric_by_its_judge():
    assert summarize(_rows(["lexical", "lexical"]), "open-eqa")["judge"]["label"] == "lexical match"
    assert summarize(_rows(["model"]), "open-eqa")["judge"]["label"] == "LLM-Match"
    assert summarize(_rows(["model", "lexical"]), "open-eqa")["judge"]["kind"] == "mixed"
    old = judge_summary(_rows(["model", None]), "openeqa")  # a row scored before provenance existed
    assert old["kind"] == "mixed" and old["label"] == "mixed-judge match"
    assert judge_summary(_rows([None]), "openeqa")["label"] == "match (judge not recorded)"
    assert open_metric_label("lexical", "express") == "lexical score"
    assert open_metric_label("model", "express") == "LLM score"
    assert judge_summary([dict(ROW, choices=["a", "b"])], "choice") is None

    from fasteqa.cli.options import summary_line

    line = summary_line(summarize(_rows(["lexical"]), "open-eqa"))
    assert "lexical match 100.0" in line and "LLM-Match" not in line
    assert "LLM-Match 100.0" in summary_line(summarize(_rows(["model"]), "open-eqa"))
