"""The chooser role of the ``hf`` backend: label log-probabilities over the option labels.

The ``choose`` prompt (``shared.choices``: the shared views, then each option's own view, as
images) is put to ``vlm_model``, or, for a choice with no image, to ``llm_model`` when one is set.
The reply is begun for the model as the JSON the prompt asks for, ``{"label": "``, and the option
probabilities are the softmax of the next-token logits restricted to the label tokens (a label
should be one token: a letter), summed per label. The choice is the most probable label (ties: the
first option); the ranking orders every option. With ``want_answer`` the answer is the greedy
continuation after the chosen label's ``", "answer": "`` up to the closing quote. Both go through
the response cache when one is set and are counted under ``chooser``.
"""

from __future__ import annotations

from collections.abc import Sequence

from fasteqa.perception.base import Choice, ChoiceOption
from fasteqa.perception.shared import choices as C
from fasteqa.types import Observation

ROLE = "chooser"
REPLY_START = ' {"label": "'
"""What the model's reply is begun with: the label comes next."""


class HFChooser(C.BackendChooser):
    """The chooser of an ``HFBackend`` (its models, cache and usage)."""

    def choose(
        self,
        prompt: str,
        options: Sequence[ChoiceOption],
        views: Sequence[Observation] = (),
        targets: Sequence[str] = (),
        want_answer: bool = False,
    ) -> Choice:
        """The most probable label; see the module docstring."""
        labels = C.labels_of(options)
        if not labels:
            return Choice(None)
        b = self.backend
        images = [obs.rgb for obs in C.images_of(options, views)]
        text_only = not images and b.config.llm_model is not None
        gen = b._model("llm", "llm_model") if text_only else b._model("vlm", "vlm_model")
        body = b.prompts.render(
            "choose",
            prompt=prompt.strip(),
            views=C.views_text(options, views),
            options=C.options_text(options, len(views)),
            labels=", ".join(labels),
            answer_field=C.ANSWER_FIELD if want_answer else "",
        )
        text = gen.format(body, len(images)) + REPLY_START
        groups = [gen.token_ids([lab]) for lab in labels]

        def compute():
            probs, n_prompt = gen.next_token_probs([text], [images], groups)
            return [float(p) for p in probs[0]], n_prompt, 1

        params = {"op": "choose", "labels": labels, "dtype": b.config.dtype}
        probs = b._cached(ROLE, gen, text, images, params, compute)
        total = sum(probs)
        probs = [p / total for p in probs] if total > 0 else [1.0 / len(labels)] * len(labels)
        best = max(range(len(labels)), key=lambda i: (probs[i], -i))
        answer = ""
        if want_answer:
            follow = f'{text}{labels[best]}", "answer": "'
            answer = b._generate(ROLE, gen, follow, images).split('"')[0].strip()
        return C.make_choice(labels, labels[best], probs, answer)
