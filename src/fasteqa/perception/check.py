"""``check_perception``: what "conforming" means for a perception backend, checked by calling it.

For each role the backend serves, the role's methods (``base``) are called on small synthetic
observations and the results are checked: types, shapes and value ranges (probabilities and
heatmaps in [0, 1], rooms from the vocabulary, a parse with at least one target, a choice letter
for a multiple-choice answer, a rating in 1..5, a chosen option with one probability per option,
detections with a bool mask of the view's shape). The first violation raises
``PerceptionContractError`` naming the role and the method.

A scene-aware backend (``base.SceneAware``) is bound to a tiny synthetic scene whose object and
room ids are the ones the synthetic label images hold; pass ``observations`` and ``metadata``
(e.g. a simulator's) to check it on a real scene instead. Model backends are called for real, so
point them at a local or recorded server.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fasteqa.errors import FastEQAError
from fasteqa.perception.base import (
    DEFAULT_ROOM_VOCABULARY,
    JUDGE_KINDS,
    ROLES,
    Choice,
    ChoiceOption,
    Concurrent,
    Detection,
    KindedJudge,
    PromptedJudge,
    RoleLimited,
    RoomDetection,
    SceneAware,
    TextOnlyRoles,
    servable_roles,
    serving,
)
from fasteqa.perception.registry import BACKENDS
from fasteqa.records import AnswerResult, MemoryItem, StopDecision
from fasteqa.types import (
    CHOICE_LETTERS,
    QUESTION_TYPES,
    ObjectInfo,
    Observation,
    ParsedQuestion,
    Pose,
    Question,
    RoomInfo,
    SceneMetadata,
    Target,
)


class PerceptionContractError(FastEQAError):
    """A perception backend broke its role's contract; the message names the role and method."""


@dataclass(frozen=True)
class _Probe:
    """What the role checks feed the backend."""

    observations: tuple[Observation, ...]
    vocabulary: tuple[str, ...]
    question: Question
    open_question: Question
    parsed: ParsedQuestion


def check_perception(
    backend: object,
    roles: Sequence[str] | None = None,
    *,
    observations: Sequence[Observation] | None = None,
    metadata: SceneMetadata | None = None,
    vocabulary: Sequence[str] | None = None,
) -> tuple[str, ...]:
    """Check ``backend`` against the protocol of each role in ``roles`` (default: the roles of
    its ``registry.BACKENDS`` entry); returns the roles checked.

    The object checked for a role is ``base.serving(backend, role)`` (``for_role`` of a
    ``RoleRouter``, the factory's convention), else the backend. The optional hooks it declares
    (``base``: ``Concurrent.max_concurrency``, ``KindedJudge.judge_kind``,
    ``PromptedJudge.judge_prompt``, its settings' ``servable_roles`` and ``text_only_roles``) are
    checked too. ``vocabulary`` defaults to the backend's
    ``room_vocabulary`` or ``DEFAULT_ROOM_VOCABULARY``. Raises ``PerceptionContractError``."""
    roles = tuple(roles) if roles is not None else claimed_roles(backend)
    unknown = [r for r in roles if r not in ROLES]
    if unknown:
        raise PerceptionContractError(f"unknown roles {unknown}; valid: {', '.join(ROLES)}")
    if observations is None:
        observations, metadata = synthetic_observations(), metadata or synthetic_scene()
    if metadata is not None:
        # a text-only backend's captioner (``use_captioner``) reads the scene too
        for obj in (backend, getattr(backend, "captioner", None)):
            if isinstance(obj, SceneAware):
                obj.bind_scene(metadata)
    vocab = tuple(vocabulary or getattr(backend, "room_vocabulary", None) or DEFAULT_ROOM_VOCABULARY)
    probe = _probe(tuple(observations), vocab)
    for role in roles:
        obj = serving(backend, role)
        if obj is None:
            _fail(role, "for_role", "returned None: a RoleRouter returns the object that serves the role")
        _check_hooks(role, obj)
        _ROLE_CHECKS[role](obj, probe)
    _check_settings(backend, roles)
    return roles


def _check_hooks(role: str, obj: object) -> None:
    """The optional hooks a role object declares (``base``: ``Concurrent``, ``KindedJudge``,
    ``PromptedJudge``) have the declared types and values."""
    if isinstance(obj, Concurrent):
        n = obj.max_concurrency
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            _fail(role, "max_concurrency", f"must be an int >= 1, got {n!r}")
    if role != "judge":
        return
    if isinstance(obj, KindedJudge) and obj.judge_kind not in JUDGE_KINDS:
        _fail(role, "judge_kind", f"must be one of {', '.join(JUDGE_KINDS)}, got {obj.judge_kind!r}")
    if isinstance(obj, PromptedJudge):
        own = obj.judge_prompt
        if not (isinstance(own, tuple) and len(own) == 2 and all(isinstance(v, str) for v in own)):
            _fail(role, "judge_prompt", f"must be (name, text), two strings, got {own!r}")


def _check_settings(backend: object, roles: Sequence[str]) -> None:
    """A backend's settings (``backend.config``) that limit its roles (``RoleLimited``) or serve
    some from captions (``TextOnlyRoles``) answer with a subset of the roles asked about."""
    settings = getattr(backend, "config", None)
    for proto, hook in ((RoleLimited, "servable_roles"), (TextOnlyRoles, "text_only_roles")):
        if isinstance(settings, proto):
            got = getattr(settings, hook)(tuple(ROLES))
            if not isinstance(got, (tuple, list)) or not set(got) <= set(ROLES):
                _fail(", ".join(roles), hook, f"must return a subset of the roles asked about, got {got!r}")


def claimed_roles(backend: object) -> tuple[str, ...]:
    """The roles of the registered backend whose class ``backend`` is (or derives from)."""
    by_target = {spec.target: spec for spec in BACKENDS}
    for cls in type(backend).__mro__:
        spec = by_target.get(f"{cls.__module__}:{cls.__qualname__}")
        if spec is not None:  # less the roles its settings cannot serve (servable_roles)
            return servable_roles(getattr(backend, "config", None), spec.roles)
    raise PerceptionContractError(
        f"{type(backend).__name__} is not a registered perception backend; pass the roles to check"
    )


# ----------------------------------------------------------------------------- synthetic inputs

_H, _W = 24, 32
# Instance id -> index into synthetic_scene().categories (0 = no object: floor).
_SEMANTIC_OF_INSTANCE = np.array([2, 4, 3, 5], np.int32)


def synthetic_scene() -> SceneMetadata:
    """Two rooms (ids 1, 2) and three objects (ids 1-3) matching ``synthetic_observations``."""
    rooms = (
        RoomInfo(1, "living room", "living room", ((0, 0), (4, 0), (4, 4), (0, 4)), "brown", "white"),
        RoomInfo(2, "kitchen", "kitchen", ((4, 0), (8, 0), (8, 4), (4, 4)), "gray", "white"),
    )
    objects = (
        ObjectInfo(1, "sofa", 1, (2.0, 2.0, 0.4), (2.0, 0.9, 0.8), color="red"),
        ObjectInfo(2, "lamp", 1, (3.5, 3.5, 0.8), (0.3, 0.3, 0.5), color="yellow", state="on"),
        ObjectInfo(3, "stove", 2, (6.0, 1.0, 0.45), (0.6, 0.6, 0.9), color="gray"),
    )
    categories = ("background", "wall", "floor", "lamp", "sofa", "stove")
    bounds = np.array([[0.0, 8.0], [0.0, 4.0], [0.0, 2.5]])
    return SceneMetadata("check:0", bounds, rooms, objects, categories=categories)


def synthetic_observations(n: int = 3, height: int = _H, width: int = _W) -> tuple[Observation, ...]:
    """``n`` RGB-D views with label images: the left half in room 1 with the sofa and the lamp,
    the right half in room 2 with the stove; random colours; 90 degree field of view."""
    rng = np.random.default_rng(0)
    f = (width / 2) / math.tan(math.radians(90.0) / 2)
    K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
    out = []
    for i in range(n):
        room = np.full((height, width), 2, np.int32)
        room[:, : width // 2] = 1
        instance = np.zeros((height, width), np.int32)
        instance[height // 2 :, 2 : width // 2 - 2] = 1
        instance[1 : height // 3, width // 4 : width // 4 + 3] = 2
        instance[height // 2 :, width // 2 + 3 : width - 3] = 3
        T_world_camera = np.eye(4)  # camera-to-world, OpenCV axes: looking along world +x
        T_world_camera[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
        T_world_camera[:3, 3] = [1.0 + i, 2.0, 1.2]
        out.append(
            Observation(
                rgb=rng.integers(0, 256, (height, width, 3), dtype=np.uint8),
                depth=np.full((height, width), 2.0, np.float32),
                T_world_camera=T_world_camera,
                K=K,
                pose=Pose(1.0 + i, 2.0, 0.0),
                instance=instance,
                semantic=_SEMANTIC_OF_INSTANCE[instance],
                room=room,
            )
        )
    return tuple(out)


def _probe(observations: tuple[Observation, ...], vocabulary: tuple[str, ...]) -> _Probe:
    if not observations:
        raise PerceptionContractError("check_perception needs at least one observation")
    question = Question(
        "check-mc", "check:0", "Where is the sofa?", choices=("living room", "kitchen", "bedroom", "garage")
    )
    open_question = Question("check-open", "check:0", "What color is the sofa?")
    room = "living room" if "living room" in vocabulary else vocabulary[0]
    parsed = ParsedQuestion((Target("sofa"),), (room,), "location")
    return _Probe(observations, vocabulary, question, open_question, parsed)


# ----------------------------------------------------------------------------- role checks


def _fail(role: str, method: str, what: str) -> None:
    raise PerceptionContractError(f"{role}: {method} {what}")


def _probability(role: str, method: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        _fail(role, method, f"must return a float probability, got {type(value).__name__} {value!r}")
    if not (math.isfinite(float(value)) and 0.0 <= float(value) <= 1.0):
        _fail(role, method, f"must return a probability in [0, 1], got {value!r}")


def _unit_array(role: str, method: str, value: object, shape: tuple[int, ...]) -> None:
    if not isinstance(value, np.ndarray):
        _fail(role, method, f"must return a numpy array, got {type(value).__name__}")
    if value.shape != shape:
        _fail(role, method, f"must return shape {shape}, got {value.shape}")
    if not np.issubdtype(value.dtype, np.floating):
        _fail(role, method, f"must return floats, got dtype {value.dtype}")
    if value.size and not (np.isfinite(value).all() and value.min() >= 0.0 and value.max() <= 1.0):
        _fail(role, method, f"values must lie in [0, 1], got [{value.min()}, {value.max()}]")


def _check_parser(obj: object, probe: _Probe) -> None:
    cases = (
        ("Where is the red sofa in the living room?", None),
        (probe.question.question, probe.question.choices),
    )
    vocab = {v.lower() for v in probe.vocabulary}
    for text, choices in cases:
        parsed = obj.parse(text, choices)
        if not isinstance(parsed, ParsedQuestion):
            _fail("parser", "parse", f"must return a ParsedQuestion, got {type(parsed).__name__}")
        if not parsed.targets or not all(isinstance(t, Target) and t.name for t in parsed.targets):
            _fail("parser", "parse", f"must name at least one Target for {text!r}: {parsed.targets!r}")
        rooms = list(parsed.rooms) + [t.room for t in parsed.targets if t.room is not None]
        outside = [r for r in rooms if not isinstance(r, str) or r.lower() not in vocab]
        if outside:
            _fail("parser", "parse", f"named rooms outside the room vocabulary: {outside!r}")
        if parsed.question_type not in QUESTION_TYPES:
            _fail("parser", "parse", f"gave an unknown question_type {parsed.question_type!r}")


def _check_captioner(obj: object, probe: _Probe) -> None:
    for obs in probe.observations:
        text = obj.caption(obs)
        if not isinstance(text, str) or not text.strip():
            _fail("captioner", "caption", f"must return a non-empty str, got {text!r}")


def _check_room_classifier(obj: object, probe: _Probe) -> None:
    for obs in probe.observations:
        found = obj.classify(obs, list(probe.vocabulary))
        if not isinstance(found, list) or not all(isinstance(d, RoomDetection) for d in found):
            _fail("room_classifier", "classify", f"must return a list of RoomDetection, got {found!r}")
        for d in found:
            if d.room not in probe.vocabulary:
                _fail("room_classifier", "classify", f"named {d.room!r}, which is not in the vocabulary")
            _probability("room_classifier", "classify confidence", d.confidence)
        confidences = [d.confidence for d in found]
        if confidences != sorted(confidences, reverse=True):
            _fail("room_classifier", "classify", f"must list the most confident room first, got {found!r}")


def _check_target_relevance(obj: object, probe: _Probe) -> None:
    for targets in (["sofa", "lamp in the living room", "stove"], []):
        for obs in probe.observations:
            _unit_array("target_relevance", "score", obj.score(obs, targets), (len(targets),))


def _check_question_relevance(obj: object, probe: _Probe) -> None:
    for obs in probe.observations:
        _probability("question_relevance", "p_yes", obj.p_yes(obs, probe.question.question))


def _check_room_heatmap(obj: object, probe: _Probe) -> None:
    for obs in probe.observations:
        heat = obj.heatmap(obs, probe.parsed.rooms[0])
        _unit_array("room_heatmap", "heatmap", heat, obs.shape)
        if heat.dtype != np.float32:
            _fail("room_heatmap", "heatmap", f"must return float32, got {heat.dtype}")


def _memory(probe: _Probe) -> list[MemoryItem]:
    return [
        MemoryItem(0, step=i, observation=obs, score=0.5, clip_score=0.5, vqa_score=0.5)
        for i, obs in enumerate(probe.observations)
    ]


def _check_reasoner(obj: object, probe: _Probe) -> None:
    memory = _memory(probe)
    for current in (None, probe.observations[-1]):
        decision = obj.should_stop(probe.question, probe.parsed, memory, current)
        if not isinstance(decision, StopDecision) or not isinstance(decision.stop, (bool, np.bool_)):
            _fail("reasoner", "should_stop", f"must return a StopDecision with a bool stop, got {decision!r}")
        if not isinstance(decision.reasoning, str):
            _fail("reasoner", "should_stop", "reasoning must be a str")
        if decision.confidence is not None:
            _probability("reasoner", "should_stop confidence", decision.confidence)
    letters = CHOICE_LETTERS[: len(probe.question.choices or ())]
    for question, cot in ((probe.question, True), (probe.question, False), (probe.open_question, True)):
        result = obj.answer(question, probe.parsed, memory, cot)
        if not isinstance(result, AnswerResult) or not isinstance(result.answer, str):
            _fail("reasoner", "answer", f"must return an AnswerResult with a str answer, got {result!r}")
        # "" is the documented answer of a model backend whose reply could not be read.
        if question.choices and result.answer not in (*letters, ""):
            _fail("reasoner", "answer", f"must answer one of {', '.join(letters)}, got {result.answer!r}")
        if not isinstance(result.reasoning, str) or not isinstance(result.raw, str):
            _fail("reasoner", "answer", "reasoning and raw must be str")


def _check_judge(obj: object, probe: _Probe) -> None:
    for answer, prediction in (("red", "red"), ("red", "blue"), ("two chairs", "")):
        sigma = obj.score(probe.open_question.question, answer, prediction, ())
        if isinstance(sigma, bool) or not isinstance(sigma, (int, np.integer)) or not 1 <= sigma <= 5:
            _fail("judge", "score", f"must return an int rating in 1..5, got {sigma!r}")


def _check_chooser(obj: object, probe: _Probe) -> None:
    views = probe.observations
    h, w = views[0].shape
    by_view = [ChoiceOption(CHOICE_LETTERS[i], f"view {i + 1}", view=v) for i, v in enumerate(views)]
    points = [ChoiceOption(ch, pixel=(int(w * f), h - 2)) for ch, f in (("A", 0.2), ("B", 0.5), ("C", 0.8))]
    by_text = [ChoiceOption(ch, t) for ch, t in (("A", "sofa"), ("B", "stove"), ("C", "lamp"))]
    cases = (
        ("Which view shows the sofa?", by_view, (), True),
        ("Which point would you explore to find the sofa?", points, views[:1], False),
        ("Which of these objects helps to find the sofa?", by_text, (), False),
    )
    for prompt, options, shared, want in cases:
        got = obj.choose(prompt, options, shared, ("sofa",), want)
        k = len(options)
        if not isinstance(got, Choice):
            _fail("chooser", "choose", f"must return a Choice, got {type(got).__name__}")
        if got.index is not None and (isinstance(got.index, bool) or got.index not in range(k)):
            _fail("chooser", "choose", f"index must be None or in 0..{k - 1}, got {got.index!r}")
        if not isinstance(got.answer, str):
            _fail("chooser", "choose", f"answer must be a str, got {got.answer!r}")
        if got.probabilities:
            if len(got.probabilities) != k:
                _fail("chooser", "choose", f"must give one probability per option: {got.probabilities!r}")
            for p in got.probabilities:
                _probability("chooser", "choose probabilities", p)
            if abs(sum(got.probabilities) - 1.0) > 1e-3:
                _fail("chooser", "choose", f"probabilities must sum to 1, got {got.probabilities!r}")
        ranking = list(got.ranking)
        if len(set(ranking)) != len(ranking) or not set(ranking) <= set(range(k)):
            _fail("chooser", "choose", f"ranking must list distinct option indices, got {got.ranking!r}")
        if ranking and got.index is not None and ranking[0] != got.index:
            _fail("chooser", "choose", f"ranking must start with the chosen option, got {got!r}")


def _check_detector(obj: object, probe: _Probe) -> None:
    for obs in probe.observations:
        for classes in (None, ["sofa"]):
            found = obj.detect(obs, classes)
            if not isinstance(found, list) or not all(isinstance(d, Detection) for d in found):
                _fail("detector", "detect", f"must return a list of Detection, got {found!r}")
            for d in found:
                if not isinstance(d.label, str) or not d.label:
                    _fail("detector", "detect", f"label must be a non-empty str, got {d.label!r}")
                mask = d.mask
                if not isinstance(mask, np.ndarray) or mask.shape != obs.shape or mask.dtype != np.bool_:
                    _fail("detector", "detect", f"mask must be a bool array of shape {obs.shape}")
                _probability("detector", "detect score", d.score)
                bad_id = isinstance(d.instance, bool) or not isinstance(d.instance, (int, type(None)))
                if bad_id:
                    _fail("detector", "detect", f"instance must be None or an int, got {d.instance!r}")


_ROLE_CHECKS: dict[str, Callable[[object, _Probe], None]] = {
    "parser": _check_parser,
    "captioner": _check_captioner,
    "room_classifier": _check_room_classifier,
    "target_relevance": _check_target_relevance,
    "question_relevance": _check_question_relevance,
    "room_heatmap": _check_room_heatmap,
    "reasoner": _check_reasoner,
    "judge": _check_judge,
    "chooser": _check_chooser,
    "detector": _check_detector,
}
