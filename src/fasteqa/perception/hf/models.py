"""Thin runners around Hugging Face models for the ``hf`` backend (torch and transformers are
imported lazily; see ``fasteqa.perception.hf.backend`` for the roles and the normalisation choices).

- ``DualEncoder``: CLIP or SigLIP: unit-norm image / text / patch embeddings and the model's
  logit scale (and bias, SigLIP). Images are squashed to the model's square input size, so the
  whole view is seen (the processors' centre crop would cut the sides of a wide 120° view).
- ``Generator``: an image-text-to-text VLM (LLaVA-style, Qwen2-VL-style through
  ``AutoModelForImageTextToText``) or a text-only causal LM: next-token probabilities over sets of
  token ids, and greedy generation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from fasteqa.errors import BackendNotInstalled, ConfigError
from fasteqa.perception.shared.images import resize_max_side, to_pil


def import_hf():
    """(torch, transformers), or BackendNotInstalled naming the ``hf`` extra."""
    try:
        import torch
        import transformers
    except ImportError as e:
        raise BackendNotInstalled("torch/transformers", extra="hf") from e
    return torch, transformers


def resolve_device_dtype(device: str, dtype: str):
    """(device string, torch dtype): "auto" = cuda when available (bfloat16 if supported, else
    float16), else cpu with float32."""
    torch, _ = import_hf()
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if dtype == "auto":
        if device.startswith("cuda"):
            return device, torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
        return device, torch.float32
    return device, getattr(torch, dtype)


def load_pretrained(cls, name: str, device: str, dtype, **kw):
    """``cls.from_pretrained(name)`` in eval mode on ``device``; ConfigError when it cannot load."""
    _, transformers = import_hf()
    major, minor = (int(x) for x in transformers.__version__.split(".")[:2])
    kw["dtype" if (major, minor) >= (4, 56) else "torch_dtype"] = dtype
    try:
        model = cls.from_pretrained(name, **kw)
    except (OSError, ValueError, KeyError) as e:
        raise ConfigError(f"cannot load Hugging Face model {name!r}: {e}") from e
    return model.to(device).eval()


def load_processor(cls, name: str, **kw):
    try:
        return cls.from_pretrained(name, **kw)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"cannot load the processor/tokenizer of {name!r}: {e}") from e


class DualEncoder:
    """CLIP / SigLIP image-text encoder with memoised text embeddings."""

    def __init__(self, name: str, device: str, dtype, batch_size: int, **load_kw):
        torch, tf = import_hf()
        self.name = name
        self.device = device
        self.dtype = dtype
        self.batch_size = batch_size
        self.model = load_pretrained(tf.AutoModel, name, device, dtype, **load_kw)
        self.processor = load_processor(tf.AutoProcessor, name, **load_kw)
        kind = self.model.config.model_type
        if kind not in ("clip", "siglip", "siglip2"):
            raise ConfigError(f"{name!r} is a {kind!r} model; target relevance needs CLIP or SigLIP")
        self.is_siglip = kind.startswith("siglip")
        vc = self.model.config.vision_config
        self.image_size = int(vc.image_size)
        self.grid = self.image_size // int(vc.patch_size)
        with torch.no_grad():
            self.logit_scale = float(self.model.logit_scale.exp().float())
            self.logit_bias = float(self.model.logit_bias.float()) if self.is_siglip else None
        self._text_memo: dict[str, np.ndarray] = {}

    def _pixels(self, rgb: np.ndarray):
        img = to_pil(rgb).resize((self.image_size, self.image_size))
        px = self.processor.image_processor(images=[img], return_tensors="pt")["pixel_values"]
        return px.to(self.device, self.dtype)

    def text_embeds(self, texts: Sequence[str]) -> np.ndarray:
        """(len(texts), D) float64, unit norm; batched by ``batch_size``, memoised per text."""
        torch, _ = import_hf()
        todo = [t for t in dict.fromkeys(texts) if t not in self._text_memo]
        for i in range(0, len(todo), self.batch_size):
            chunk = todo[i : i + self.batch_size]
            if self.is_siglip:  # SigLIP pools the last position: it was trained on max-length padding
                max_len = int(self.model.config.text_config.max_position_embeddings)
                kw = dict(padding="max_length", max_length=max_len, truncation=True)
            else:
                kw = dict(padding=True, truncation=True)
            enc = self.processor.tokenizer(chunk, return_tensors="pt", **kw).to(self.device)
            with torch.no_grad():
                out = self.model.text_model(
                    input_ids=enc["input_ids"], attention_mask=enc.get("attention_mask")
                )
                emb = out.pooler_output if self.is_siglip else self.model.text_projection(out.pooler_output)
            for t, e in zip(chunk, _unit(emb), strict=True):
                self._text_memo[t] = e
        return np.stack([self._text_memo[t] for t in texts])

    def image_embed(self, rgb: np.ndarray) -> np.ndarray:
        """(D,) float64 unit-norm embedding of the whole view."""
        torch, _ = import_hf()
        with torch.no_grad():
            out = self.model.vision_model(pixel_values=self._pixels(rgb))
            emb = out.pooler_output if self.is_siglip else self.model.visual_projection(out.pooler_output)
        return _unit(emb)[0]

    def patch_embeds(self, rgb: np.ndarray) -> np.ndarray:
        """(g, g, D) float64 unit-norm patch embeddings in the text-aligned space.

        CLIP: patch tokens through the final layer norm and the visual projection. SigLIP: patch
        tokens through the attention-pooling head as if each were the only token (attention over
        one key returns its value), i.e. value and output projections and the head's MLP; this is
        exactly the path the pooled embedding takes, so patches and texts share one space."""
        torch, _ = import_hf()
        vm = self.model.vision_model
        with torch.no_grad():
            hs = vm(pixel_values=self._pixels(rgb)).last_hidden_state  # (1, n(+1), C)
            if self.is_siglip:
                head = getattr(vm, "head", None)
                if head is not None:
                    hs = siglip_head_per_token(head, hs)
            else:
                hs = self.model.visual_projection(vm.post_layernorm(hs[:, 1:, :]))
        emb = _unit(hs[0])
        if emb.shape[0] != self.grid * self.grid:
            raise ConfigError(f"{self.name!r}: {emb.shape[0]} patch tokens, expected {self.grid}x{self.grid}")
        return emb.reshape(self.grid, self.grid, -1)


def siglip_head_per_token(head, hs):
    """SigLIP's attention-pooling head applied to every token on its own: (B, N, C) -> (B, N, C).

    With a single key the attention returns that key's value projection, so this equals
    ``head(x)`` for a one-token input and maps patch tokens into the pooled embedding's space."""
    torch, _ = import_hf()
    d = hs.shape[-1]
    att = head.attention
    v = torch.nn.functional.linear(hs, att.in_proj_weight[2 * d :], att.in_proj_bias[2 * d :])
    out = att.out_proj(v)
    return out + head.mlp(head.layernorm(out))


def _unit(t) -> np.ndarray:
    a = t.float().cpu().numpy().astype(np.float64)
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)


class Generator:
    """A VLM (``vision=True``) or a text LLM: prompt formatting, next-token probabilities, greedy
    generation. Prompts without a chat template use ``plain_format`` (``{images}`` = one image
    token per image, ``{prompt}``)."""

    def __init__(
        self, name: str, device: str, dtype, vision: bool, plain_format: str, max_side_px=None, **load_kw
    ):
        _, tf = import_hf()
        self.max_side_px = max_side_px
        self.name = name
        self.device = device
        self.dtype = dtype
        self.vision = vision
        self.plain_format = plain_format
        if vision:
            self.model = load_pretrained(tf.AutoModelForImageTextToText, name, device, dtype, **load_kw)
            self.processor = load_processor(tf.AutoProcessor, name, **load_kw)
            self.tokenizer = self.processor.tokenizer
        else:
            self.model = load_pretrained(tf.AutoModelForCausalLM, name, device, dtype, **load_kw)
            self.tokenizer = self.processor = load_processor(tf.AutoTokenizer, name, **load_kw)
        self.tokenizer.padding_side = "left"  # the last position is the next token in a batch
        if self.tokenizer.pad_token is None:
            self.tokenizer.pad_token = self.tokenizer.eos_token

    def format(self, prompt: str, n_images: int = 0) -> str:
        """The model's input text for one user turn with ``n_images`` images first."""
        if getattr(self.processor, "chat_template", None):
            content = [{"type": "image"}] * n_images + [{"type": "text", "text": prompt}]
            if not self.vision:
                content = prompt
            return self.processor.apply_chat_template(
                [{"role": "user", "content": content}], add_generation_prompt=True, tokenize=False
            )
        token = getattr(self.processor, "image_token", "<image>")
        return self.plain_format.replace("{images}", f"{token}\n" * n_images).replace("{prompt}", prompt)

    def token_ids(self, words: Sequence[str]) -> list[int]:
        """Ids of the single tokens spelling any of ``words`` (with and without a leading space)."""
        ids: set[int] = set()
        unk = self.tokenizer.unk_token_id
        for w in words:
            for variant in (w, " " + w, "\u2581" + w, "\u0120" + w):
                enc = self.tokenizer.encode(variant, add_special_tokens=False)
                if len(enc) == 1 and enc[0] != unk:
                    ids.add(enc[0])
                tid = self.tokenizer.convert_tokens_to_ids(variant)
                if isinstance(tid, int) and tid != unk and tid >= 0:
                    ids.add(tid)
        return sorted(ids)

    def _inputs(self, texts: Sequence[str], images: Sequence[Sequence[np.ndarray]]):
        # Downscaled first: the processors resize anyway, and slowly on large images.
        side = self.max_side_px
        flat = [to_pil(resize_max_side(im, side) if side else im) for ims in images for im in ims]
        if self.vision and flat:
            enc = self.processor(images=flat, text=list(texts), return_tensors="pt", padding=True)
        else:
            enc = self.tokenizer(list(texts), return_tensors="pt", padding=True)
        enc = enc.to(self.device)
        if "pixel_values" in enc:
            enc["pixel_values"] = enc["pixel_values"].to(self.dtype)
        return enc

    def next_token_probs(
        self, texts: Sequence[str], images: Sequence[Sequence[np.ndarray]], groups: Sequence[Sequence[int]]
    ) -> tuple[np.ndarray, int]:
        """(len(texts), len(groups)) probabilities: the softmax of the next-token logits restricted
        to the union of the groups' token ids, summed per group; and the prompt tokens used."""
        torch, _ = import_hf()
        enc = self._inputs(texts, images)
        with torch.no_grad():
            logits = self.model(**enc).logits[:, -1, :].float()
        union = sorted({i for g in groups for i in g})
        if not union:
            raise ConfigError(f"{self.name!r}: none of the answer words is a single token")
        probs = torch.softmax(logits[:, union], dim=-1).cpu().numpy().astype(np.float64)
        pos = {tid: k for k, tid in enumerate(union)}
        out = np.stack([probs[:, [pos[i] for i in g]].sum(axis=1) for g in groups], axis=1)
        return out, int(enc["attention_mask"].sum())

    def generate(self, text: str, images: Sequence[np.ndarray], max_new_tokens: int) -> tuple[str, int, int]:
        """Greedy continuation of ``text``: (new text, prompt tokens, generated tokens)."""
        torch, _ = import_hf()
        enc = self._inputs([text], [list(images)])
        with torch.no_grad():
            out = self.model.generate(
                **enc,
                max_new_tokens=max_new_tokens,
                do_sample=False,
                pad_token_id=self.tokenizer.pad_token_id,
            )
        new = out[0, enc["input_ids"].shape[1] :]
        return (
            self.tokenizer.decode(new, skip_special_tokens=True),
            int(enc["input_ids"].shape[1]),
            int(len(new)),
        )


# Which HFConfig model field each role loads.
ROLE_MODEL_FIELDS = {
    "parser": ("llm_model",),
    "captioner": ("caption_model", "vlm_model"),
    "room_classifier": ("vlm_model",),
    "target_relevance": ("clip_model",),
    "question_relevance": ("vlm_model",),
    "room_heatmap": ("heatmap_model", "clip_model"),
    "reasoner": ("vlm_model",),
    "chooser": ("vlm_model", "llm_model"),
}


def models_for_roles(config: Any, roles: Sequence[str]) -> list[str]:
    """The distinct models a worker loads for ``roles`` on the hf backend (``config``: an
    ``HFConfig``; the heatmap role loads its own model, else ``clip_model``)."""
    out: list[str] = []
    for role in roles:
        for name in ROLE_MODEL_FIELDS.get(role, ()):
            model = getattr(config, name, None)
            if model:
                if model not in out:
                    out.append(model)
                break
    return out


def wants_gpu(config: Any) -> bool:
    """Whether hf models run on CUDA: ``cuda``/``cuda:N``, or ``auto`` where CUDA is available
    (torch is imported only to ask that)."""
    if config.device.startswith("cuda"):
        return True
    if config.device != "auto":
        return False
    try:
        import torch
    except ImportError:
        return False
    return bool(torch.cuda.is_available())
