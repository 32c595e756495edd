"""The ``hf`` backend: local Hugging Face models (extra ``hf``), loaded lazily by name or path.

Roles and how each score is made comparable with a probability:

- target_relevance (``clip_model``, CLIP or SigLIP). Raw CLIP cosines sit around 0.2-0.35 and
  mean nothing on their own, so they are never returned. SigLIP was trained with a sigmoid loss:
  ``sigmoid(logit_scale * cos + logit_bias)`` is the model's own calibrated probability that the
  text matches the image, and it is used as is. CLIP was trained with a softmax over texts, so the
  score is the softmax probability of the target against a fixed set of generic negative prompts
  (``negative_texts``) at the model's logit scale: ``sigmoid(s*cos_t - logsumexp(s*cos_neg))``.
  Each target competes only with the negatives, not with the other targets. Text embeddings are
  batched and memoised (targets repeat every step).
- room_heatmap (``heatmap_model``, default ``clip_model``): cosine between the room text and each
  patch embedding (``models.DualEncoder.patch_embeds``), bilinearly upsampled to (H, W) and
  mapped to [0, 1] by min-max over the image (``heatmap_normalize="minmax"``: a relative map, the
  room classifier already decided the room is in view) or by SigLIP's sigmoid (``"sigmoid"``).
- question_relevance, room_classifier and reasoner (``vlm_model``, an image-text-to-text VLM):
  p("yes") is the softmax of the next-token logits restricted to the Yes/No tokens. Rooms are
  scored by one batched yes/no question per vocabulary entry (``usage`` counts one call per
  yes/no question). The stop decision and the choice
  letter are read the same way after the generated reasoning ("... Stop:", "... Answer:"), so
  they are always valid; the chain of thought is kept as the reasoning text.
- captioner (``caption_model``, default ``vlm_model``: an image-text-to-text model): the greedy
  reply to the packaged ``caption`` prompt, whitespace collapsed.
- parser (``llm_model``, a causal LM): JSON reply, repaired, re-asked once, then the lexical
  parser (``ParsedQuestion.source == "fallback"``);
- chooser (``vlm_model``; ``llm_model`` for a choice without images): the label probabilities
  from the next-token logits after the reply's opening ``{"label": "`` (``chooser.HFChooser``).

Generated texts and p("yes") values go through the response cache when one is given.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fasteqa.config import check_choice, check_positive, check_range
from fasteqa.errors import ConfigError
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, RoomDetection, Usage
from fasteqa.perception.cache import ResponseCache
from fasteqa.perception.lexical.parser import ParserFallback
from fasteqa.perception.shared import prompts
from fasteqa.perception.shared.images import image_hash
from fasteqa.perception.shared.prompt_sets import PromptSet
from fasteqa.records import AnswerResult, MemoryItem, StopDecision
from fasteqa.types import CHOICE_LETTERS, EpisodeTask, Observation, ParsedQuestion

if TYPE_CHECKING:
    from fasteqa.perception.config import PerceptionConfig

YES_WORDS = ("Yes", "yes", "YES")
NO_WORDS = ("No", "no", "NO")


@dataclass(frozen=True)
class HFConfig:
    """Local Hugging Face models per role; a role whose model is None cannot be used."""

    clip_model: str | None = None
    """CLIP or SigLIP model (hub name or local path) for target relevance."""
    heatmap_model: str | None = None
    """CLIP or SigLIP model for the room heatmap; None = ``clip_model``."""
    vlm_model: str | None = None
    """Image-text-to-text VLM (LLaVA-, Qwen2-VL-style) for p("yes"), rooms and the reasoner."""
    llm_model: str | None = None
    """Causal LM for the question parser."""
    caption_model: str | None = None
    """Image-text-to-text model that captions views (captioner role); None = ``vlm_model``."""
    device: str = "auto"
    """``auto`` (cuda when available), ``cpu``, ``cuda``, ``cuda:N`` or ``mps``."""
    dtype: str = "auto"
    """``auto`` (bfloat16/float16 on cuda, float32 on cpu), ``float32``, ``float16``, ``bfloat16``."""
    target_score: str = "auto"
    """``auto`` (sigmoid for SigLIP, softmax for CLIP), ``sigmoid`` (SigLIP only) or ``softmax``."""
    target_template: str = "a photo of a {target}."
    """Text embedded for a target; ``{target}`` is replaced by the target text."""
    room_template: str = "a photo of a {room}."
    """Text embedded for a room in the heatmap; ``{room}`` is replaced by the room name."""
    negative_texts: tuple[str, ...] = (
        "a photo of a wall.",
        "a photo of a floor.",
        "a photo of a ceiling.",
        "a photo of an empty room.",
        "a blurry photo.",
    )
    """Generic texts the target competes with in the softmax score."""
    heatmap_normalize: str = "minmax"
    """``minmax`` over the image or ``sigmoid`` (SigLIP's calibrated per-patch probability)."""
    batch_size: int = 16
    """Texts per forward pass (targets, rooms)."""
    max_new_tokens: int = 256
    """Token limit of generated reasoning and parser replies."""
    stop_threshold: float = 0.5
    """Stop when p("yes") after "Stop:" reaches this."""
    room_threshold: float = 0.5
    """A room is reported visible when its p("yes") reaches this."""
    vlm_max_image_side_px: int | None = 448
    """Images are downscaled to this longer side before the VLM's processor (448 x 336 keeps
    LLaVA-1.5's 336 px input exact); None hands the full view to the processor."""
    plain_prompt_format: str = "USER: {images}{prompt}\nASSISTANT:"
    """Prompt layout for models without a chat template (``{images}``: one image token each)."""
    room_vocabulary: tuple[str, ...] = DEFAULT_ROOM_VOCABULARY
    """Room types the parser may name as relevant rooms R."""
    local_files_only: bool = False
    """Never contact the hub (models must be cached or local paths)."""
    trust_remote_code: bool = False
    """Allow model repositories that ship their own code."""

    def __post_init__(self) -> None:
        models = (self.clip_model, self.heatmap_model, self.vlm_model, self.llm_model, self.caption_model)
        if not any(models):
            raise ConfigError(
                "hf needs at least one of clip_model, heatmap_model, vlm_model, llm_model, caption_model"
            )
        if not (self.device in ("auto", "cpu", "cuda", "mps") or self.device.startswith("cuda:")):
            raise ConfigError(f"unknown hf.device {self.device!r}; valid: auto, cpu, cuda, cuda:N, mps")
        check_choice("hf.dtype", self.dtype, ("auto", "float32", "float16", "bfloat16"))
        check_choice("hf.target_score", self.target_score, ("auto", "sigmoid", "softmax"))
        check_choice("hf.heatmap_normalize", self.heatmap_normalize, ("minmax", "sigmoid"))
        for name, template, field in (
            ("target_template", self.target_template, "{target}"),
            ("room_template", self.room_template, "{room}"),
            ("plain_prompt_format", self.plain_prompt_format, "{prompt}"),
        ):
            if field not in template:
                raise ConfigError(f"hf.{name} must contain {field}, got {template!r}")
        if not self.negative_texts:
            raise ConfigError("hf.negative_texts must not be empty")
        check_positive("hf.batch_size", self.batch_size)
        if self.vlm_max_image_side_px is not None:
            check_positive("hf.vlm_max_image_side_px", self.vlm_max_image_side_px)
        check_positive("hf.max_new_tokens", self.max_new_tokens)
        check_range("hf.stop_threshold", self.stop_threshold, 0.0, 1.0)
        check_range("hf.room_threshold", self.room_threshold, 0.0, 1.0)
        if not self.room_vocabulary:
            raise ConfigError("hf.room_vocabulary must not be empty")


class HFBackend:
    """Target relevance, room heatmap, question relevance, room classifier, parser and reasoner
    from local transformers models (see the module docstring)."""

    def __init__(
        self,
        config: HFConfig,
        cache: ResponseCache | None = None,
        fallback_parser=None,
        prompt_set: str = "default",
    ):
        self.config = config
        self.prompts = PromptSet(prompt_set)
        self.cache = cache
        self.usage = Usage()
        self.fallbacks: Counter = Counter()  # "parser"
        self._fallback = ParserFallback(fallback_parser, config.room_vocabulary)
        self._models: dict[tuple[str, str], object] = {}
        self._p_yes_params = {"op": "p_yes", "dtype": config.dtype}
        self.trial = 0  # keys the cache for trials after the first (``set_trial``)

    @classmethod
    def from_config(
        cls,
        config: PerceptionConfig,
        *,
        settings: HFConfig,
        cache: ResponseCache | None = None,
        fallback_parser=None,
    ) -> HFBackend:
        """The registry's constructor convention (``settings`` is ``config.hf``; the prompts are
        ``config.prompt_set``'s)."""
        return cls(settings, cache=cache, fallback_parser=fallback_parser, prompt_set=config.prompt_set)

    def __getstate__(self) -> dict:
        # Pickled backends (process pools, Ray) reload their models lazily where they land.
        return dict(self.__dict__, _models={})

    def __repr__(self) -> str:
        c = self.config
        return f"HFBackend(clip={c.clip_model!r}, vlm={c.vlm_model!r}, llm={c.llm_model!r})"

    def for_role(self, role: str) -> object:
        """The chooser is ``chooser.HFChooser`` over this backend; every other role is served here."""
        if role != "chooser":
            return self
        if "_chooser" not in self.__dict__:
            from fasteqa.perception.hf.chooser import HFChooser

            self._chooser = HFChooser(self)
        return self._chooser

    # ------------------------------------------------------------------ lazy models

    def _model(self, kind: str, field: str):
        from fasteqa.perception.hf import models as hf_models

        fallback = {"heatmap_model": self.config.clip_model, "caption_model": self.config.vlm_model}
        name = getattr(self.config, field) or fallback.get(field)
        if not name:
            raise ConfigError(f"hf.{field} is not set; this role needs it")
        key = (kind, name)
        if key not in self._models:
            device, dtype = hf_models.resolve_device_dtype(self.config.device, self.config.dtype)
            kw = dict(
                local_files_only=self.config.local_files_only, trust_remote_code=self.config.trust_remote_code
            )
            if kind == "dual":
                self._models[key] = hf_models.DualEncoder(name, device, dtype, self.config.batch_size, **kw)
            else:
                fmt = self.config.plain_prompt_format
                side = self.config.vlm_max_image_side_px
                self._models[key] = hf_models.Generator(name, device, dtype, kind == "vlm", fmt, side, **kw)
        return self._models[key]

    def set_trial(self, trial: int) -> None:
        """The next requests belong to trial ``trial`` of their question (``TrialAware``: each
        trial keeps its own cache entries; generation is greedy, so there is no seed to vary)."""
        self.trial = int(trial)

    def _cached(self, role: str, gen, text: str, images: Sequence[np.ndarray], params: dict, compute):
        """compute() -> (value, prompt_tokens, completion_tokens), through the cache when set."""
        key = None
        if self.cache is not None:
            hashes = [image_hash(i) for i in images]
            key = self.cache.key(role, gen.name, text, hashes, params, trial=self.trial)
            hit = self.cache.get(key)
            if hit is not None:
                self.usage.add(role, cached=True)
                return hit["value"]
        value, n_prompt, n_new = compute()
        self.usage.add(role, n_prompt, n_new)
        if key is not None:
            self.cache.put(key, {"value": value}, role=role, model=gen.name)
        return value

    def _generate(self, role: str, gen, text: str, images: Sequence[np.ndarray]) -> str:
        n = self.config.max_new_tokens
        return self._cached(
            role, gen, text, images, {"op": "generate", "max_new_tokens": n, "dtype": self.config.dtype},
            lambda: gen.generate(text, images, n),
        )  # fmt: skip

    def _p_yes(
        self, role: str, gen, texts: Sequence[str], images: Sequence[Sequence[np.ndarray]]
    ) -> np.ndarray:
        """p("yes") per prompt; cache hits are looked up one by one, misses computed in batches."""
        groups = (gen.token_ids(YES_WORDS), gen.token_ids(NO_WORDS))
        keys: list[str | None] = [None] * len(texts)
        out: list[float | None] = [None] * len(texts)
        if self.cache is not None:
            for i, (text, ims) in enumerate(zip(texts, images, strict=True)):
                keys[i] = self.cache.key(
                    role, gen.name, text, [image_hash(x) for x in ims], self._p_yes_params, trial=self.trial
                )
                hit = self.cache.get(keys[i])
                if hit is not None:
                    out[i] = float(hit["value"])
                    self.usage.add(role, cached=True)
        missing = [i for i, v in enumerate(out) if v is None]
        for s in range(0, len(missing), self.config.batch_size):
            idx = missing[s : s + self.config.batch_size]
            probs, n_prompt = gen.next_token_probs([texts[i] for i in idx], [images[i] for i in idx], groups)
            for k, i in enumerate(idx):
                out[i] = float(probs[k, 0])
                self.usage.add(role, n_prompt // len(idx), 1)
                if keys[i] is not None:
                    self.cache.put(keys[i], {"value": out[i]}, role=role, model=gen.name)
        return np.clip(np.asarray(out, dtype=np.float64), 0.0, 1.0)

    # ------------------------------------------------------------------ CLIP / SigLIP roles

    def score(self, obs: Observation, targets: Sequence[str]) -> np.ndarray:
        """(len(targets),) float64 in [0, 1]: SigLIP sigmoid or CLIP softmax vs negatives."""
        enc = self._model("dual", "clip_model")
        if not targets:
            return np.zeros(0, dtype=np.float64)
        mode = self.config.target_score
        if mode == "auto":
            mode = "sigmoid" if enc.is_siglip else "softmax"
        if mode == "sigmoid" and not enc.is_siglip:
            raise ConfigError("hf.target_score='sigmoid' needs a SigLIP model (CLIP has no logit bias)")
        img = enc.image_embed(obs.rgb)
        texts = [self.config.target_template.replace("{target}", t) for t in targets]
        s = enc.logit_scale * (enc.text_embeds(texts) @ img)
        if mode == "sigmoid":
            z = s + enc.logit_bias
        else:
            neg = enc.logit_scale * (enc.text_embeds(self.config.negative_texts) @ img)
            m = neg.max()
            z = s - (m + np.log(np.exp(neg - m).sum()))
        self.usage.add("target_relevance")
        return 1.0 / (1.0 + np.exp(-z))

    def heatmap(self, obs: Observation, room: str) -> np.ndarray:
        """(H, W) float32 in [0, 1]: patch-text similarity to the room, upsampled."""
        from fasteqa.perception.hf.models import import_hf

        torch, _ = import_hf()
        enc = self._model("dual", "heatmap_model")
        text = enc.text_embeds([self.config.room_template.replace("{room}", room)])[0]
        sim = enc.patch_embeds(obs.rgb) @ text  # (g, g) cosines
        if self.config.heatmap_normalize == "sigmoid":
            if not enc.is_siglip:
                raise ConfigError("hf.heatmap_normalize='sigmoid' needs a SigLIP heatmap model")
            grid = 1.0 / (1.0 + np.exp(-(enc.logit_scale * sim + enc.logit_bias)))
        else:
            lo, hi = float(sim.min()), float(sim.max())
            grid = (sim - lo) / (hi - lo) if hi - lo > 1e-12 else np.zeros_like(sim)
        h, w = obs.rgb.shape[:2]
        t = torch.from_numpy(grid.astype(np.float32))[None, None]
        up = torch.nn.functional.interpolate(t, size=(h, w), mode="bilinear", align_corners=False)[0, 0]
        self.usage.add("room_heatmap")
        return np.clip(up.numpy(), 0.0, 1.0).astype(np.float32)

    # ------------------------------------------------------------------ VLM roles

    def p_yes(self, obs: Observation, question: str) -> float:
        """p("yes") from the next-token logits restricted to the Yes/No tokens."""
        gen = self._model("vlm", "vlm_model")
        text = gen.format(self.prompts.render("question_relevance", question=question), 1)
        return float(self._p_yes("question_relevance", gen, [text], [[obs.rgb]])[0])

    def classify(self, obs: Observation, vocabulary: Sequence[str]) -> list[RoomDetection]:
        """Rooms whose batched yes/no p("yes") reaches ``room_threshold``, most likely first."""
        gen = self._model("vlm", "vlm_model")
        texts = [gen.format(self.prompts.render("room_presence", room=r), 1) for r in vocabulary]
        p = self._p_yes("room_classifier", gen, texts, [[obs.rgb]] * len(texts))
        order = np.argsort(-p, kind="stable")
        return [
            RoomDetection(vocabulary[i], float(p[i])) for i in order if p[i] >= self.config.room_threshold
        ]

    def caption(self, obs: Observation) -> str:
        """A short description of the view: the caption model's reply to the caption prompt."""
        gen = self._model("vlm", "caption_model")
        text = gen.format(prompts.render("caption"), 1)
        return " ".join(self._generate("captioner", gen, text, [obs.rgb]).split())

    def should_stop(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        current: Observation | None = None,
    ) -> StopDecision:
        """Generated reasoning, then p("yes") of the token after "Stop:" as the decision."""
        gen = self._model("vlm", "vlm_model")
        images = [m.observation.rgb for m in memory] + ([current.rgb] if current is not None else [])
        fields = self.prompts.reasoner_fields(question, parsed, memory, current is not None)
        text = gen.format(self.prompts.render("stop", **fields), len(images))
        reasoning = self._generate("reasoner", gen, text, images).strip()
        p = float(self._p_yes("reasoner", gen, [f"{text} {reasoning}\nStop:"], [images])[0])
        return StopDecision(stop=p >= self.config.stop_threshold, reasoning=reasoning, confidence=p)

    def answer(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        chain_of_thought: bool = True,
    ) -> AnswerResult:
        """Multiple choice: the letter the reasoning states, else the most likely letter token
        after "Answer:". Open: the phrase of the "Answer:" line of the generated reply."""
        gen = self._model("vlm", "vlm_model")
        images = [m.observation.rgb for m in memory]
        fields = self.prompts.reasoner_fields(question, parsed, memory)
        text = gen.format(
            self.prompts.render("answer" if chain_of_thought else "answer_no_cot", **fields), len(images)
        )
        reasoning = ""
        if chain_of_thought or not question.choices:
            reasoning = self._generate("reasoner", gen, text, images).strip()
        if not question.choices:
            value = prompts.parse_answer(reasoning, question) or ""
            return AnswerResult(value, reasoning if chain_of_thought else "", raw=reasoning)
        value = prompts.parse_answer(reasoning, question) if reasoning else None
        if value is None:
            letters = list(CHOICE_LETTERS[: len(question.choices)])
            groups = [gen.token_ids([ch]) for ch in letters]
            prefix = f"{text} {reasoning}\nAnswer:" if reasoning else f"{text} Answer:"
            probs, n_prompt = gen.next_token_probs([prefix], [images], groups)
            self.usage.add("reasoner", n_prompt, 1)
            value = letters[int(np.argmax(probs[0]))]
        return AnswerResult(value, reasoning, raw=reasoning)

    # ------------------------------------------------------------------ parser (text LLM)

    def parse(self, question: str, choices: Sequence[str] | None = None) -> ParsedQuestion:
        """JSON from the causal LM; repaired, re-asked once, then the lexical parser."""
        gen = self._model("llm", "llm_model")
        vocab = self.config.room_vocabulary
        prompt = self.prompts.render("parse_question", **prompts.parser_fields(question, choices, vocab))
        text = gen.format(prompt)
        for attempt in range(2):
            reply = self._generate("parser", gen, text, [])
            if prompts.is_refusal(reply):
                break
            obj = prompts.extract_json_object(reply)
            if obj is not None:
                try:
                    return prompts.parsed_question_from_json(obj, vocab, source=gen.name)
                except ValueError:
                    pass
            if attempt == 0:
                text = gen.format(f"{prompt}\n\nYour reply:\n{reply}\n\n{self.prompts.render('json_retry')}")
        self.fallbacks["parser"] += 1
        self.usage.fallback("parser", "parser")
        return self._fallback.parse(question, choices)
