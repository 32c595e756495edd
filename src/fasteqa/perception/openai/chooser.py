"""The chooser role of the ``openai`` backend: one of K labelled options from images and text.

One request per choice, accounted under the role ``chooser``:

- with vision, the ``choose`` prompt and the images (the shared views, then each option's own
  view: ``shared.choices``); on a text-only endpoint (``vision`` false) the ``choose_text`` prompt
  with the images' captions (``Observation.caption``, else the captioner) and no image;
- structured outputs: a JSON schema whose ``label`` is an enum of the option labels (and an
  ``answer`` string with ``want_answer``); the 400 fallbacks to ``json_object`` and to plain text
  are the client's (``ChatClient``);
- logprobs are asked for; the probabilities come from the alternatives of the label token when
  the server returns them (the ranking then orders every option), else there are none and the
  ranking holds the choice only;
- a reply whose label cannot be read gives ``Choice(None)`` with the reply as its answer (counted
  as the fallback ``unread_choice``); a refusal raises ``ModelResponseError``.

``max_images_per_request`` drops no image of a choice (each option's image is what it is chosen
by): a caller keeps its options within the server's limit (3D-Mem: one ego view, the kept
snapshots and the frontiers).
"""

from __future__ import annotations

from collections.abc import Sequence

from fasteqa.perception.base import Captioner, Choice, ChoiceOption
from fasteqa.perception.shared import choices as C
from fasteqa.perception.shared import prompts
from fasteqa.types import Observation

ROLE = "chooser"


class OpenAIChooser(C.BackendChooser):
    """The chooser of an ``OpenAIBackend`` (its client, cache, usage and captions)."""

    @property
    def max_concurrency(self) -> int:
        return self.backend.max_concurrency

    def use_captioner(self, captioner: Captioner) -> None:
        self.backend.use_captioner(captioner)

    def choose(
        self,
        prompt: str,
        options: Sequence[ChoiceOption],
        views: Sequence[Observation] = (),
        targets: Sequence[str] = (),
        want_answer: bool = False,
    ) -> Choice:
        """The option the model names; see the module docstring."""
        labels = C.labels_of(options)
        if not labels:
            return Choice(None)
        b = self.backend
        images = C.images_of(options, views)
        fields = dict(
            prompt=prompt.strip(),
            options=C.options_text(options, len(views)),
            labels=", ".join(labels),
            answer_field=C.ANSWER_FIELD if want_answer else "",
        )
        if b.config.vision:
            text = b.prompts.render("choose", views=C.views_text(options, views), **fields)
            pixels = [obs.rgb for obs in images]
        else:
            captions = [b._captions.caption_of(obs) for obs in images]
            text = b.prompts.render("choose_text", views=C.views_text(options, views, captions), **fields)
            pixels = []
        schema = C.choice_schema(labels, want_answer)
        max_tokens = None if want_answer else 24
        reply = b._ask(
            ROLE, text, pixels, json_mode=True, schema=schema, logprobs=True, max_tokens=max_tokens
        )
        if b._refused(reply):
            b._raise_refusal(ROLE, reply)
        obj = prompts.extract_json_object(reply.text)
        label = C.read_label(obj, reply.text, labels)
        answer = ""
        if want_answer:
            said = obj.get("answer") if obj is not None else None
            answer = said.strip() if isinstance(said, str) else reply.text.strip()
        if label is None:
            b.note_fallback(ROLE, "unread_choice")
            return Choice(None, reply.text.strip())
        return C.make_choice(labels, label, C.label_probabilities(reply.top_logprobs, labels), answer)
