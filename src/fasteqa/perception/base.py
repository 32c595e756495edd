"""One small protocol per perception / reasoning role.

Every role takes ``Observation`` objects (RGB plus, where the simulator provides them, label
images) so that model backends and the built-in ``semantic`` backend are interchangeable. A
backend may serve several roles; ``Perception`` bundles one implementation per role, chosen per
role in the config. Backends never import the simulator.

Scores are probabilities in [0, 1]: model-specific raw values (CLIP cosines, logits) are
normalised inside the backend so that the memory score λ·clip + (1-λ)·p_yes mixes like with like.

Backends are registered in ``registry.BACKENDS`` (which also documents how they are constructed)
and ``check.check_perception`` checks one against these protocols. The on-demand roles' types
(``on_demand``: chooser, detector) and the usage counters (``shared.usage``) are re-exported here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol, runtime_checkable

import numpy as np

from fasteqa.perception.on_demand import Choice as Choice  # re-exported beside the other roles
from fasteqa.perception.on_demand import ChoiceOption as ChoiceOption
from fasteqa.perception.on_demand import Chooser, Detector
from fasteqa.perception.on_demand import Detection as Detection
from fasteqa.perception.shared.usage import Usage as Usage
from fasteqa.records import AnswerResult, MemoryItem, StopDecision
from fasteqa.types import ROOM_TYPES, EpisodeTask, Observation, ParsedQuestion, SceneMetadata

ROLES = (
    "parser",
    "captioner",
    "room_classifier",
    "target_relevance",
    "question_relevance",
    "room_heatmap",
    "reasoner",
    "judge",
    "chooser",
    "detector",
)

ON_DEMAND_ROLES = ("chooser", "detector")
"""Roles that only some policies call (the peer methods: prompt points, snapshot choices, object
maps). A config that does not name a backend for one (None) serves it with the backend of the role
it follows (``FOLLOWS``) where that backend can; ``--perception NAME`` leaves them following. A
run lists one among its oracle roles only when it calls it (``PerceptionConfig.oracle_roles_for``)."""

SENSING_ROLES = ("captioner", "room_classifier", "target_relevance", "question_relevance", "room_heatmap")
"""The roles the agent calls on the views it senses: a policy that senses no view (blind) calls
none of them, so a run of it lists none among its oracle roles (``FastEQAConfig.oracle_roles``)."""

VIEW_ROLES = ("room_classifier", "target_relevance", "question_relevance")
"""The sensing roles the loop runs on every view, in calling order (``Policy.senses`` names some)."""

FOLLOWS = {"chooser": "reasoner", "detector": "room_classifier"}
"""The role whose backend serves an on-demand role left unassigned: the chooser is the reasoner's
model (it picks among images and text and may answer), the detector the per-view perception's."""

# The default room vocabulary R is drawn from (FAST-EQA reasons about these room types).
DEFAULT_ROOM_VOCABULARY = ROOM_TYPES


@dataclass(frozen=True)
class RoomDetection:
    """A room type visible in a view, with a confidence in [0, 1]."""

    room: str
    confidence: float = 1.0


@runtime_checkable
class QuestionParser(Protocol):
    def parse(self, question: str, choices: Sequence[str] | None = None) -> ParsedQuestion:
        """Targets T (with room qualifiers), relevant room types R and the question type."""
        ...


@runtime_checkable
class Captioner(Protocol):
    def caption(self, obs: Observation) -> str:
        """A short text description of the view: the room(s) in it and the things it shows.
        Roles served by a text-only model (``vision: false``) read it instead of the pixels."""
        ...


@runtime_checkable
class CaptionReader(Protocol):
    """A backend that may serve roles from captions (a text-only endpoint): ``build_perception``
    gives it the captioner, for views that reach it without a caption."""

    def use_captioner(self, captioner: Captioner) -> None: ...


@runtime_checkable
class RoomClassifier(Protocol):
    def classify(self, obs: Observation, vocabulary: Sequence[str]) -> list[RoomDetection]:
        """Room types from ``vocabulary`` visible in ``obs``, most confident first (may be empty)."""
        ...


@runtime_checkable
class TargetRelevance(Protocol):
    def score(self, obs: Observation, targets: Sequence[str]) -> np.ndarray:
        """(len(targets),) float64 in [0, 1]: how relevant the view is to each target text."""
        ...


@runtime_checkable
class QuestionRelevance(Protocol):
    def p_yes(self, obs: Observation, question: str) -> float:
        """Probability in [0, 1] that the view suffices to answer ``question``."""
        ...


@runtime_checkable
class RoomHeatmap(Protocol):
    def heatmap(self, obs: Observation, room: str) -> np.ndarray:
        """(H, W) float32 in [0, 1]: where in the image the room ``room`` is."""
        ...


@runtime_checkable
class Reasoner(Protocol):
    def should_stop(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        current: Observation | None = None,
    ) -> StopDecision:
        """Whether the memory (and the current view) suffice to answer; with the reasoning text.
        Count and existence questions keep exploring until several different views were checked."""
        ...

    def answer(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        chain_of_thought: bool = True,
    ) -> AnswerResult:
        """The final answer from the memory images: a letter for multiple choice, else a phrase."""
        ...


@runtime_checkable
class Judge(Protocol):
    """Rates an open answer against the reference. Built in the runner's own process only. It may
    also be a ``KindedJudge`` (``judge_kind = "lexical"`` for a rule-based judge), a
    ``PromptedJudge`` (``judge_prompt -> (name, text)``, the prompt it uses by default) and a
    ``bench.judge.PromptableJudge`` (``with_prompt(template)``: it takes other prompts)."""

    def score(self, question: str, answer: str, prediction: str, extra_answers: Sequence[str] = ()) -> int:
        """LLM-Match rating σ in 1..5 (1 = different, 5 = matches the answer)."""
        ...


@runtime_checkable
class SceneAware(Protocol):
    """Backends that read simulator ground truth (the semantic backend) are told the scene."""

    def bind_scene(self, metadata: SceneMetadata) -> None: ...


@runtime_checkable
class TrialAware(Protocol):
    """Backends whose replies may vary between trials of one question: told the trial before each
    episode. Trial 0 behaves as a backend that was never told; trial t > 0 offsets the seed of any
    sampling by t and keeps its own response-cache entries (``ResponseCache.key(trial=t)``)."""

    def set_trial(self, trial: int) -> None: ...


# ----------------------------------------------------------------------------- optional hooks
# What a backend, its settings or its judge may declare beyond its roles. The accessors below are
# the one place each is read; ``check.check_perception`` checks what a backend declares.


@runtime_checkable
class RoleRouter(Protocol):
    """A backend that serves its roles through separate objects (the semantic, lexical and openai
    backends): ``for_role(role)`` is the one that serves ``role``."""

    def for_role(self, role: str) -> object: ...


def serving(backend: object, role: str) -> object:
    """The object that serves ``role`` for ``backend``: ``backend.for_role(role)`` for a
    ``RoleRouter``, else the backend itself."""
    return backend.for_role(role) if isinstance(backend, RoleRouter) else backend


@runtime_checkable
class Concurrent(Protocol):
    """A role object that allows ``max_concurrency`` (an int >= 1) requests in flight at once (a
    model server); anything else is called sequentially."""

    max_concurrency: int


def concurrency_of(obj: object) -> int:
    """How many requests ``obj`` allows in flight at once (1 = call it sequentially)."""
    n = obj.max_concurrency if isinstance(obj, Concurrent) else 1
    return n if isinstance(n, int) and not isinstance(n, bool) and n > 1 else 1


@runtime_checkable
class RoleLimited(Protocol):
    """Backend settings under which a backend serves only some of its registered roles (an
    endpoint map that leaves some out)."""

    def servable_roles(self, roles: Sequence[str]) -> tuple[str, ...]: ...


def servable_roles(settings: object, roles: Sequence[str]) -> tuple[str, ...]:
    """The ``roles`` a backend with ``settings`` can serve (all of them unless ``RoleLimited``)."""
    return tuple(settings.servable_roles(roles)) if isinstance(settings, RoleLimited) else tuple(roles)


@runtime_checkable
class TextOnlyRoles(Protocol):
    """Backend settings that serve some roles from captions (a ``vision: false`` endpoint): the
    perception config then requires a captioner."""

    def text_only_roles(self, roles: Sequence[str]) -> tuple[str, ...]: ...


def text_only_roles(settings: object, roles: Sequence[str]) -> tuple[str, ...]:
    """The ``roles`` served from captions under ``settings`` (none unless ``TextOnlyRoles``)."""
    return tuple(settings.text_only_roles(roles)) if isinstance(settings, TextOnlyRoles) else ()


@runtime_checkable
class JointViewSensing(Protocol):
    """A room classifier that may answer the view's target and question relevance in the same
    request (the ``openai`` backend's ``joint_view``: one structured request per view on a
    text-only endpoint)."""

    def senses_jointly(self, target_relevance: object, question_relevance: object) -> bool: ...

    def sense_view(
        self, obs: Observation, vocabulary: Sequence[str], targets: Sequence[str], question: str
    ) -> tuple[list[RoomDetection], list[float], float]: ...


def joint_sensing(perception: Perception) -> JointViewSensing | None:
    """The room classifier of ``perception`` when it serves the view's three per-step roles in
    one request (``JointViewSensing``), else None."""
    rc = perception.room_classifier
    if isinstance(rc, JointViewSensing) and rc.senses_jointly(
        perception.target_relevance, perception.question_relevance
    ):
        return rc
    return None


JUDGE_KINDS = ("lexical", "model")
"""What a judge can be (``KindedJudge.judge_kind``)."""


@runtime_checkable
class KindedJudge(Protocol):
    """A judge that says what it is: ``judge_kind = "lexical"`` for a rule (its score is a
    "lexical match", not an LLM-Match); a judge that does not say is a model judge."""

    judge_kind: str


def judge_kind_of(judge: object) -> str:
    """``judge.judge_kind`` for a ``KindedJudge``, else ``"model"``."""
    return judge.judge_kind if isinstance(judge, KindedJudge) else "model"


@runtime_checkable
class PromptedJudge(Protocol):
    """A model judge that names the prompt it uses by default, ``(name, text)``, recorded in the
    rows it scores."""

    @property
    def judge_prompt(self) -> tuple[str, str]: ...


def judge_prompt_of(judge: object) -> tuple[str, str | None]:
    """(name, text) of ``judge``'s own prompt (``PromptedJudge``), else ``("default", None)``."""
    if isinstance(judge, PromptedJudge):
        own = judge.judge_prompt
        if isinstance(own, tuple):
            return own
    return "default", None


@dataclass
class Perception:
    """One implementation per role; the agent and the runner use only this bundle."""

    parser: QuestionParser
    room_classifier: RoomClassifier
    target_relevance: TargetRelevance
    question_relevance: QuestionRelevance
    room_heatmap: RoomHeatmap
    reasoner: Reasoner
    judge: Judge | None = None
    captioner: Captioner | None = None
    """None unless some role works from captions (``PerceptionConfig.caption_roles``)."""
    chooser: Chooser | None = None
    """None when no backend serves it (``PerceptionConfig.backend_of``); see ``require``."""
    detector: Detector | None = None
    """None when no backend serves it (``PerceptionConfig.backend_of``); see ``require``."""
    servers: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """role -> the registered backends that could serve it, for the roles no backend serves here
    (filled by ``factory.build_perception``; ``require`` names them)."""

    def require(self, role: str) -> object:
        """The object serving ``role``; ``ConfigError`` naming the setting when none does (a
        policy that needs the chooser or the detector asks for it when it is built)."""
        obj = getattr(self, role, None) if role in ROLES else None
        if obj is None:
            from fasteqa.errors import ConfigError

            names = self.servers.get(role)
            raise ConfigError(
                f"this policy needs the {role} role, which no backend serves here: set "
                f"perception.{role} to "
                + (f"one of {', '.join(names)}" if names else "a backend that serves it")
            )
        return obj

    def members(self) -> list[object]:
        seen: list[object] = []
        for role in ROLES:
            obj = getattr(self, role)
            if obj is not None and all(obj is not s for s in seen):
                seen.append(obj)
        return seen

    def described(self, obs: Observation) -> tuple[Observation, bool]:
        """``obs`` with its caption when there is a captioner (some role reads captions) and it
        has none yet, and whether a caption was made. The agent calls it once per sensed view;
        the memory keeps the captioned copy."""
        if obs.caption is not None or self.captioner is None:
            return obs, False
        return replace(obs, caption=self.captioner.caption(obs)), True

    def bind_scene(self, metadata: SceneMetadata) -> None:
        """Tell every scene-aware backend which scene the episode runs in."""
        for obj in self.members():
            if isinstance(obj, SceneAware):
                obj.bind_scene(metadata)

    def set_trial(self, trial: int) -> None:
        """Tell every trial-aware backend which trial (0, 1, ...) the next episode is."""
        if isinstance(trial, bool) or not isinstance(trial, int) or trial < 0:
            raise ValueError(f"trial must be an integer >= 0, got {trial!r}")
        for obj in self.members():
            if isinstance(obj, TrialAware):
                obj.set_trial(trial)

    def usage(self) -> dict[str, dict[str, int]]:
        """Model calls and tokens per role, summed over the backends."""
        total: dict[str, dict[str, int]] = {}
        for u in self._usages():
            for role, counts in u.snapshot().items():
                acc = total.setdefault(role, dict.fromkeys(counts, 0))
                for k, v in counts.items():
                    acc[k] = acc.get(k, 0) + v
        return total

    def provenance(self) -> dict[str, dict[str, int]]:
        """Per role, the served model ids and fallbacks counted so far (``Usage.provenance``)."""
        total: dict[str, dict[str, int]] = {}
        for u in self._usages():
            for role, counts in u.provenance().items():
                acc = total.setdefault(role, {})
                for k, v in counts.items():
                    acc[k] = acc.get(k, 0) + v
        return total

    def _usages(self) -> list[Usage]:
        """The distinct ``Usage`` counters of the members (a role object that wraps its backend,
        such as a chooser, shares the backend's counter: it is summed once)."""
        out: list[Usage] = []
        for obj in self.members():
            u = getattr(obj, "usage", None)
            if isinstance(u, Usage) and all(u is not v for v in out):
                out.append(u)
        return out
