"""The hf backend end to end with tiny random models built from configs (no downloads).

The models and tokenizers are saved to a temporary directory and loaded back through the
backend's own ``from_pretrained`` code path.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys

import numpy as np
import pytest
from PIL import Image

from fasteqa.errors import BackendNotInstalled, ConfigError
from fasteqa.perception.base import (
    QuestionParser,
    QuestionRelevance,
    Reasoner,
    RoomClassifier,
    RoomHeatmap,
    TargetRelevance,
)
from fasteqa.perception.cache import ResponseCache
from fasteqa.perception.hf.backend import HFBackend, HFConfig
from fasteqa.records import MemoryItem
from fasteqa.types import Observation, ParsedQuestion, Pose, Question, Target

torch = pytest.importorskip("torch")
transformers = pytest.importorskip("transformers")
pytest.importorskip("tokenizers")

WORDS = ["[PAD]", "[UNK]", "<s>", "</s>", "<image>", "Yes", "No", "yes", "no", "A", "B", "C", "D"]
WORDS += ["1", "2", "3", "4", "5", "Answer", "Stop", ":", ".", "?", "{", "}", '"', "a", "photo", "of"]
WORDS += ["the", "kitchen", "bedroom", "living", "room", "sofa", "chair", "is", "there", "USER", "ASSISTANT"]
SPECIAL = ["[PAD]", "[UNK]", "<s>", "</s>", "<image>"]
VOCAB = ("kitchen", "bedroom", "living room")
CHAT_TEMPLATE = (  # chat templates render with trim_blocks: newlines are written as expressions
    "{% for m in messages %}USER: {% for c in m['content'] %}{% if c['type'] == 'image' %}<image>{{ '\\n' }}"
    "{% else %}{{ c['text'] }}{% endif %}{% endfor %}{% endfor %}"
    "{% if add_generation_prompt %}{{ '\\n' }}ASSISTANT:{% endif %}"
)


def _tokenizer(single: str):
    from tokenizers import Tokenizer, models, pre_tokenizers, processors
    from transformers import PreTrainedTokenizerFast

    tok = Tokenizer(models.WordLevel({w: i for i, w in enumerate(WORDS)}, unk_token="[UNK]"))
    tok.add_special_tokens(SPECIAL)
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [pre_tokenizers.WhitespaceSplit(), pre_tokenizers.Punctuation()]
    )
    tok.post_processor = processors.TemplateProcessing(
        single=single, special_tokens=[("<s>", 2), ("</s>", 3)]
    )
    return PreTrainedTokenizerFast(
        tokenizer_object=tok, pad_token="[PAD]", unk_token="[UNK]", bos_token="<s>", eos_token="</s>"
    )


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """Paths of a tiny CLIP, SigLIP, LLaVA (tiny CLIP vision + tiny Llama) and Llama causal LM."""
    from transformers import (
        CLIPConfig,
        CLIPImageProcessor,
        CLIPModel,
        CLIPProcessor,
        CLIPVisionConfig,
        LlamaConfig,
        LlamaForCausalLM,
        LlavaConfig,
        LlavaForConditionalGeneration,
        LlavaProcessor,
        SiglipConfig,
        SiglipImageProcessor,
        SiglipModel,
        SiglipProcessor,
    )

    root = tmp_path_factory.mktemp("hf_models")
    torch.manual_seed(0)
    n = len(WORDS)
    text = dict(
        vocab_size=n, hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2
    )
    text.update(max_position_embeddings=64, pad_token_id=0, bos_token_id=2, eos_token_id=3)
    vision = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2)
    vision.update(image_size=32, patch_size=8)
    clip_images = dict(size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32})
    enc_tok = _tokenizer("$A </s>")  # CLIP pools the end-of-text token
    gen_tok = _tokenizer("<s> $A")  # Llama-style: BOS only
    paths = {k: str(root / k) for k in ("clip", "siglip", "llava", "llm")}

    CLIPModel(CLIPConfig(text_config=text, vision_config=vision, projection_dim=16)).save_pretrained(
        paths["clip"]
    )
    CLIPProcessor(CLIPImageProcessor(**clip_images), enc_tok).save_pretrained(paths["clip"])
    SiglipModel(SiglipConfig(text_config=text, vision_config=vision)).save_pretrained(paths["siglip"])
    SiglipProcessor(SiglipImageProcessor(size={"height": 32, "width": 32}), enc_tok).save_pretrained(
        paths["siglip"]
    )
    llama = dict(text, num_key_value_heads=2, max_position_embeddings=512)
    llava = LlavaConfig(
        vision_config=CLIPVisionConfig(**vision),
        text_config=LlamaConfig(**llama),
        image_token_index=WORDS.index("<image>"),
        image_seq_length=16,
    )
    LlavaForConditionalGeneration(llava).save_pretrained(paths["llava"])
    LlavaProcessor(
        CLIPImageProcessor(**clip_images),
        gen_tok,
        patch_size=8,
        vision_feature_select_strategy="default",
        num_additional_image_tokens=1,
    ).save_pretrained(paths["llava"])
    # The same VLM with a chat template that lays the turn out like the plain format.
    paths["llava_chat"] = str(root / "llava_chat")
    shutil.copytree(paths["llava"], paths["llava_chat"])
    LlavaProcessor.from_pretrained(paths["llava"], chat_template=CHAT_TEMPLATE).save_pretrained(
        paths["llava_chat"]
    )
    LlamaForCausalLM(LlamaConfig(**llama)).save_pretrained(paths["llm"])
    gen_tok.save_pretrained(paths["llm"])
    return paths


def make(models, cache=None, **kw) -> HFBackend:
    cfg = dict(
        clip_model=models["clip"],
        vlm_model=models["llava"],
        llm_model=models["llm"],
        device="cpu",
        max_new_tokens=8,
    )
    cfg.update(kw)
    return HFBackend(HFConfig(local_files_only=True, **cfg), cache=cache)


def obs(seed: int = 0, h: int = 48, w: int = 64) -> Observation:
    rgb = np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)
    return Observation(rgb, np.ones((h, w), np.float32), np.eye(4), np.eye(3), Pose(0, 0))


def _squashed(rgb):
    return Image.fromarray(rgb).resize((32, 32))


QUESTION = Question("q", "procedural:0", "Is there a sofa ?", choices=("yes", "no", "maybe", "unsure"))
PARSED = ParsedQuestion(
    targets=(Target("sofa", "living room"),), rooms=("living room",), question_type="existence"
)
MEMORY = [
    MemoryItem(0, step=i, observation=obs(i), score=0.5, clip_score=0.5, vqa_score=0.5) for i in range(2)
]


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="at least one"):
        HFConfig()
    with pytest.raises(ConfigError, match="hf.device 'gpu'"):
        HFConfig(clip_model="x", device="gpu")
    with pytest.raises(ConfigError, match="dtype"):
        HFConfig(clip_model="x", dtype="int8")
    with pytest.raises(ConfigError, match="target_template"):
        HFConfig(clip_model="x", target_template="a photo")
    with pytest.raises(ConfigError, match="stop_threshold"):
        HFConfig(clip_model="x", stop_threshold=2.0)
    with pytest.raises(ConfigError, match="vlm_max_image_side_px"):
        HFConfig(clip_model="x", vlm_max_image_side_px=0)


def test_missing_torch_is_backend_not_installed(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)
    b = HFBackend(HFConfig(clip_model="x"))
    with pytest.raises(BackendNotInstalled, match=r"fasteqa\[hf\]"):
        b.score(obs(), ["sofa"])


def test_role_without_model_is_a_config_error(models):
    b = HFBackend(HFConfig(clip_model=models["clip"], device="cpu"))
    with pytest.raises(ConfigError, match="vlm_model is not set"):
        b.p_yes(obs(), "q")


def test_protocols(models):
    b = make(models)
    for proto in (QuestionParser, RoomClassifier, TargetRelevance, QuestionRelevance, RoomHeatmap, Reasoner):
        assert isinstance(b, proto)


def test_clip_score_is_softmax_against_negatives(models):
    b = make(models)
    o = obs()
    targets = ["sofa", "chair in the kitchen", "bedroom"]
    s = b.score(o, targets)
    assert s.shape == (3,) and s.dtype == np.float64 and np.all((s >= 0) & (s <= 1))
    model = transformers.CLIPModel.from_pretrained(models["clip"]).eval()
    proc = transformers.CLIPProcessor.from_pretrained(models["clip"])
    negs = list(b.config.negative_texts)
    for t, got in zip(targets, s, strict=True):
        inputs = proc(
            text=[f"a photo of a {t}.", *negs], images=[_squashed(o.rgb)], return_tensors="pt", padding=True
        )
        with torch.no_grad():
            logits = model(**inputs).logits_per_image[0]
        assert got == pytest.approx(float(torch.softmax(logits, -1)[0]), abs=1e-5)
    assert b.score(o, []).shape == (0,)


def test_siglip_score_is_the_models_sigmoid(models):
    b = make(models, clip_model=models["siglip"])
    o = obs(1)
    s = b.score(o, ["sofa", "kitchen"])
    model = transformers.SiglipModel.from_pretrained(models["siglip"]).eval()
    proc = transformers.SiglipProcessor.from_pretrained(models["siglip"])
    inputs = proc(
        text=["a photo of a sofa.", "a photo of a kitchen."],
        images=[_squashed(o.rgb)],
        return_tensors="pt",
        padding="max_length",
        max_length=64,
    )
    with torch.no_grad():
        expected = torch.sigmoid(model(**inputs).logits_per_image[0]).numpy()
    np.testing.assert_allclose(s, expected, atol=1e-5)
    with pytest.raises(ConfigError, match="SigLIP"):
        make(models, target_score="sigmoid").score(o, ["sofa"])


@pytest.mark.parametrize("encoder", ["clip", "siglip"])
def test_heatmap_shape_and_range(models, encoder):
    b = make(models, clip_model=models[encoder])
    hm = b.heatmap(obs(2, h=48, w=64), "kitchen")
    assert hm.shape == (48, 64) and hm.dtype == np.float32
    assert hm.min() >= 0.0 and hm.max() <= 1.0
    assert hm.max() - hm.min() > 0.5  # min-max spread survives the upsampling
    if encoder == "siglip":
        hs = make(models, clip_model=models[encoder], heatmap_normalize="sigmoid").heatmap(obs(2), "kitchen")
        assert hs.shape == (48, 64) and 0.0 <= hs.min() <= hs.max() <= 1.0


def test_siglip_patch_path_equals_pooling_head_on_one_token(models):
    b = make(models, clip_model=models["siglip"])
    enc = b._model("dual", "clip_model")
    head = enc.model.vision_model.head
    x = torch.randn(1, 1, 32)
    from fasteqa.perception.hf.models import siglip_head_per_token

    with torch.no_grad():
        np.testing.assert_allclose(
            siglip_head_per_token(head, x)[0, 0].numpy(), head(x)[0].numpy(), atol=1e-5
        )


def _manual_next_token(models, text, images, ids):
    model = transformers.LlavaForConditionalGeneration.from_pretrained(models["llava"]).eval()
    proc = transformers.AutoProcessor.from_pretrained(models["llava"])
    inputs = proc(images=[Image.fromarray(i) for i in images], text=[text], return_tensors="pt")
    with torch.no_grad():
        logits = model(**inputs).logits[0, -1]
    return torch.softmax(logits[ids], -1).numpy()


def test_vlm_p_yes_matches_manual_softmax(models):
    b = make(models)
    o = obs(3)
    p = b.p_yes(o, "Is there a sofa ?")
    assert 0.0 <= p <= 1.0
    gen = b._model("vlm", "vlm_model")
    yes, no = gen.token_ids(["Yes", "yes", "YES"]), gen.token_ids(["No", "no", "NO"])
    assert yes == [WORDS.index("Yes"), WORDS.index("yes")] and no == [WORDS.index("No"), WORDS.index("no")]
    from fasteqa.perception.shared import prompts

    text = (
        "USER: <image>\n"
        + prompts.render("question_relevance", question="Is there a sofa ?")
        + "\nASSISTANT:"
    )
    probs = _manual_next_token(models, text, [o.rgb], yes + no)
    assert p == pytest.approx(float(probs[:2].sum()), abs=1e-5)
    assert b.usage.calls["question_relevance"] == 1 and b.usage.prompt_tokens["question_relevance"] > 16


def test_chat_template_path(models):
    plain, chat = make(models), make(models, vlm_model=models["llava_chat"])
    gen = chat._model("vlm", "vlm_model")
    assert gen.format("hi ?", 2) == "USER: <image>\n<image>\nhi ?\nASSISTANT:"
    assert chat.p_yes(obs(3), "Is there a sofa ?") == pytest.approx(
        plain.p_yes(obs(3), "Is there a sofa ?"), abs=1e-6
    )


def test_room_classifier_batched_equals_one_by_one(models):
    b = make(models, room_threshold=0.0, batch_size=8)
    dets = b.classify(obs(4), VOCAB)
    assert sorted(d.room for d in dets) == sorted(VOCAB)
    assert [d.confidence for d in dets] == sorted((d.confidence for d in dets), reverse=True)
    one = make(models, room_threshold=0.0, batch_size=1)
    single = {d.room: d.confidence for d in one.classify(obs(4), VOCAB)}
    for d in dets:
        assert d.confidence == pytest.approx(single[d.room], abs=1e-5)
    strict = make(models, room_threshold=1.0)
    assert strict.classify(obs(4), VOCAB) == []
    assert b.usage.calls["room_classifier"] == 3


def test_reasoner_stop_and_answer(models):
    b = make(models)
    d = b.should_stop(QUESTION, PARSED, MEMORY, current=obs(5))
    assert isinstance(d.reasoning, str) and 0.0 <= d.confidence <= 1.0
    assert d.stop == (d.confidence >= 0.5)
    assert make(models, stop_threshold=0.0).should_stop(QUESTION, PARSED, MEMORY).stop is True
    a = b.answer(QUESTION, PARSED, MEMORY)
    assert a.answer in "ABCD" and len(a.answer) == 1
    no_cot = b.answer(QUESTION, PARSED, MEMORY, chain_of_thought=False)
    assert no_cot.answer in "ABCD" and no_cot.reasoning == ""
    open_q = dataclasses.replace(QUESTION, choices=None)
    assert isinstance(b.answer(open_q, PARSED, MEMORY).answer, str)
    assert b.usage.calls["reasoner"] >= 5 and b.usage.completion_tokens["reasoner"] > 0


def test_answer_without_cot_is_the_most_likely_letter(models):
    b = make(models)
    a = b.answer(QUESTION, PARSED, MEMORY[:1], chain_of_thought=False)
    from fasteqa.perception.shared import prompts

    fields = prompts.reasoner_fields(QUESTION, PARSED, MEMORY[:1])
    text = "USER: <image>\n" + prompts.render("answer_no_cot", **fields) + "\nASSISTANT: Answer:"
    ids = [WORDS.index(ch) for ch in "ABCD"]
    probs = _manual_next_token(models, text, [MEMORY[0].observation.rgb], ids)
    assert a.answer == "ABCD"[int(np.argmax(probs))]


def test_parser_reasks_then_falls_back(models):
    b = make(models)
    parsed = b.parse("Is there a sofa in the living room ?")
    assert parsed.source == "fallback" and parsed.targets  # random weights never write valid JSON
    assert b.usage.calls["parser"] == 2 and b.fallbacks["parser"] == 1


def test_cache_serves_reruns(models, tmp_path):
    first = make(models, cache=ResponseCache(tmp_path / "c"))
    p1 = first.p_yes(obs(6), "Is there a sofa ?")
    d1 = first.should_stop(QUESTION, PARSED, MEMORY[:1])
    again = make(models, cache=ResponseCache(tmp_path / "c"))
    assert again.p_yes(obs(6), "Is there a sofa ?") == p1
    assert again.should_stop(QUESTION, PARSED, MEMORY[:1]) == d1
    snap = again.usage.snapshot()
    assert snap["question_relevance"]["cached"] == 1 and snap["question_relevance"]["prompt_tokens"] == 0
    assert snap["reasoner"]["cached"] == snap["reasoner"]["calls"] == 2


def test_captioner_generates_from_the_caption_prompt_and_is_cached(models, tmp_path):
    from fasteqa.perception.shared import prompts

    b = make(models, cache=ResponseCache(tmp_path / "c"), caption_model=models["llava"], vlm_model=None)
    text = b.caption(obs(6))
    gen = b._model("vlm", "caption_model")
    expected = gen.generate(gen.format(prompts.render("caption"), 1), [obs(6).rgb], 8)[0]
    assert text == " ".join(expected.split()) and text  # the model's own greedy reply
    assert b.caption(obs(6)) == text
    snap = b.usage.snapshot()["captioner"]
    assert snap["calls"] == 2 and snap["cached"] == 1
    with pytest.raises(ConfigError, match="hf.caption_model is not set"):
        make(models, vlm_model=None).caption(obs(6))


def test_dtype_option(models):
    from fasteqa.perception.hf.models import resolve_device_dtype

    assert resolve_device_dtype("cpu", "auto") == ("cpu", torch.float32)
    b = make(models, dtype="bfloat16")
    s = b.score(obs(), ["sofa"])
    assert b._model("dual", "clip_model").model.dtype == torch.bfloat16
    assert s.shape == (1,) and 0.0 <= s[0] <= 1.0


@pytest.mark.parametrize("encoder", ["clip", "siglip"])
def test_backend_passes_the_conformance_checker(models, encoder):
    from fasteqa.perception.check import check_perception

    b = make(models, clip_model=models[encoder])
    vocabulary = ("kitchen", "bedroom", "living room")  # fewer yes/no questions per view
    assert check_perception(b, vocabulary=vocabulary) == (
        "parser",
        "captioner",
        "room_classifier",
        "target_relevance",
        "question_relevance",
        "room_heatmap",
        "reasoner",
        "chooser",
    )


# ----------------------------------------------------------------------------- chooser


def test_chooser_reads_the_label_probabilities_after_the_reply_start(models, tmp_path):
    from fasteqa.perception.base import ChoiceOption, Chooser
    from fasteqa.perception.hf.chooser import REPLY_START
    from fasteqa.perception.shared import choices as C

    b = make(models, cache=ResponseCache(tmp_path / "c"))
    chooser = b.for_role("chooser")
    assert isinstance(chooser, Chooser) and b.for_role("reasoner") is b
    options = [ChoiceOption(ch, f"view {ch}", view=obs(k)) for k, ch in enumerate("ABC")]
    got = chooser.choose("Where is the sofa ?", options, [obs(9)])
    assert len(got.probabilities) == 3 and sum(got.probabilities) == pytest.approx(1.0)
    assert got.index == int(np.argmax(got.probabilities)) and got.ranking[0] == got.index
    assert sorted(got.ranking) == [0, 1, 2]
    # The same as the model's own next-token probabilities over the three letters.
    body = b.prompts.render(
        "choose", prompt="Where is the sofa ?", views=C.views_text(options, [obs(9)]),
        options=C.options_text(options, 1), labels="A, B, C", answer_field="",
    )  # fmt: skip
    text = "USER: " + "<image>\n" * 4 + body + "\nASSISTANT:" + REPLY_START
    rgbs = [obs(9).rgb] + [o.view.rgb for o in options]
    manual = _manual_next_token(models, text, rgbs, [WORDS.index(ch) for ch in "ABC"])
    assert got.probabilities == pytest.approx(tuple(manual / manual.sum()), rel=1e-4)
    again = make(models, cache=ResponseCache(tmp_path / "c")).for_role("chooser")
    assert again.choose("Where is the sofa ?", options, [obs(9)]) == got
    assert again.usage.snapshot()["chooser"]["cached"] == 1


def test_chooser_answers_and_a_text_choice_goes_to_the_llm(models):
    from fasteqa.perception.base import ChoiceOption

    b = make(models)
    chooser = b.for_role("chooser")
    options = [ChoiceOption("A", "sofa"), ChoiceOption("B", "stove")]
    got = chooser.choose("Which helps to find the sofa ?", options, want_answer=True)
    assert got.index in (0, 1) and isinstance(got.answer, str)
    assert ("llm", models["llm"]) in b._models and ("vlm", models["llava"]) not in b._models
    assert b.usage.snapshot()["chooser"]["calls"] == 2  # the scoring and the answer
