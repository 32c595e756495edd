"""What an agent episode produces: its step records, kept memory views, stop decisions and
answer, and the vocabulary the step log is written in (action kinds, step types, time stages)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum

from fasteqa.types import EpisodeTask, Observation, ParsedQuestion, Pose

# The stages an agent step's wall time is split into (step logs, rows, summaries, reports).
STAGES = ("render", "mapping", "planning", "perception", "reasoning")


class ActionKind(str, Enum):
    """What an agent step does: move along a path, turn in place, stop (the stop decider is
    satisfied) or done (nothing left to explore)."""

    MOVE = "move"
    TURN = "turn"
    STOP = "stop"
    DONE = "done"

    def __str__(self) -> str:
        return self.value


class StepType(str, Enum):
    """Why an agent step was taken (the step log's ``step_type``)."""

    SPIN = "spin"
    """A view of the initial 360° spin."""
    GLOBAL = "global"
    """Global relevance exploration: toward a doorway (narrow opening)."""
    FRONTIER = "frontier"
    """Toward a frontier, unseen space or floor detached from the map."""
    LOCAL = "local"
    """Local relevance exploration: toward a relevant room seen from outside."""
    LOCAL_SPIN = "local-spin"
    """Looking around inside a relevant room (the stop decider is asked first)."""
    LOOK_AROUND = "look-around"
    """Nothing left in the map: looking all round before giving up."""
    OBSTRUCTION = "obstruction"
    """Turning away from a blank or blocked view."""
    EXPLORED = "explored"
    """Nothing reachable is left to explore."""
    RANDOM = "random"
    """A random waypoint (the random baseline)."""
    BLIND = "blind"
    """No exploration at all (the blind baseline)."""

    def __str__(self) -> str:
        return self.value


def counts_toward_budget(action: str, step_type: str, spin_counts: bool = True) -> bool:
    """The step-counting rule: every step that moves or turns counts toward the budget, views of
    the initial spin only when ``spin_counts`` (``agent.spin_counts_as_steps``, the reference's
    accounting); the final stop / done record never does."""
    if action in (ActionKind.STOP, ActionKind.DONE):
        return False
    return spin_counts or step_type != StepType.SPIN


@dataclass(frozen=True, eq=False)
class MemoryItem:
    """One kept observation for target ``target_index``: rel = λ·clip + (1-λ)·p_yes."""

    target_index: int
    step: int
    observation: Observation  # reduced size (Observation.downsampled)
    score: float
    clip_score: float
    vqa_score: float


@dataclass(frozen=True)
class StopDecision:
    stop: bool
    reasoning: str = ""
    confidence: float | None = None


@dataclass(frozen=True)
class AnswerResult:
    """The final answer: ``answer`` is a letter for multiple choice, a phrase otherwise."""

    answer: str
    reasoning: str = ""
    raw: str = ""


@dataclass(frozen=True)
class StepRecord:
    """What happened at one agent step (for reports and metrics)."""

    step: int
    pose: Pose
    action: str
    """An ``ActionKind`` value."""
    step_type: str
    """A ``StepType`` value (policies may add their own)."""
    rooms_seen: tuple[str, ...] = ()
    target_scores: tuple[float, ...] = ()
    vqa_score: float | None = None
    memory: tuple[tuple[int, int, float], ...] = ()  # (target_index, step, score)
    timings_s: Mapping[str, float] = field(default_factory=dict)
    model_calls: Mapping[str, int] = field(default_factory=dict)
    model_images: Mapping[str, int] = field(default_factory=dict)
    """Images shown to this step's model calls, per role (a memory view or a drawn view is one)."""
    visible_objects: tuple[int, ...] = ()
    goal: tuple[float, float] | None = None
    note: str = ""
    counted: bool | None = None
    """Whether the step counted toward the budget, as the agent counted it (None: by the default
    rule of ``counts_toward_budget``)."""

    @property
    def counts_toward_budget(self) -> bool:
        """Whether this step counted toward the step budget."""
        if self.counted is not None:
            return self.counted
        return counts_toward_budget(self.action, self.step_type)


@dataclass(frozen=True, eq=False)
class EpisodeResult:
    """The outcome of one episode (one row of results.jsonl, minus the metrics the runner adds)."""

    task: EpisodeTask
    parsed: ParsedQuestion
    answer: AnswerResult
    steps: tuple[StepRecord, ...]
    memory: tuple[MemoryItem, ...]
    max_steps: int
    stopped: bool
    stop_reason: str
    path_length_m: float
    navigable_area_m2: float | None = None
    budget_area_m2: float | None = None
    """The area the step budget was computed from (``agent.budget_area``: the navigable space's
    bounding box or the navigable area itself), m²."""
    parse_time_s: float = 0.0
    """Seconds spent parsing the question (before the loop; not in any step's timings)."""
    answer_time_s: float = 0.0
    """Seconds spent on the final answer (after the loop; not in any step's timings)."""
    views: int = 0
    """Depth views integrated into the map: every sensed view (spin views included) and the
    policy's extra views (3D-Mem: three per step). With ``steps`` and ``path_length_m`` it makes
    the accounting of methods whose step means different things comparable."""
    glimpses: int = 0
    """Extra views taken as images only, never integrated (3D-Mem's frontier glimpses)."""
    answer_source: str = "memory"
    """Who answered: "memory" (the reasoner, from the memory views), "blind" (the reasoner with
    no view at all: the blind baseline, or a policy that ended with nothing to answer from) or
    "policy" (the policy's own answer, ``Policy.own_answer``)."""
