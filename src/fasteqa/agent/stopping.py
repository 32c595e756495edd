"""When the agent asks the stop decider: the stop trigger, an object the agent is given.

``AgentConfig.stop_query`` names one (``stop_trigger(config)``): "memory" (ours: whenever the
policy asks, in-room spins included, and whenever the memory gains a view whose best score reaches
``stop_check_min_score``) or "local" (the reference: only when the policy asks and a room of the
question is in view; in the initial spin only when the one room in view is relevant; and on the
step right after an in-room look-around). A trigger of one's own subclasses ``StopTrigger`` and
is passed to ``Agent(stop=...)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from fasteqa.errors import ConfigError
from fasteqa.registry import missing_members

if TYPE_CHECKING:
    from fasteqa.agent.config import AgentConfig
    from fasteqa.agent.memory import BoundedMemory
    from fasteqa.types import ParsedQuestion


class StopRequest(Protocol):
    """What a trigger reads of the action about to be taken (``exploration.Action`` is one; this
    module stays below the exploration module, which holds the triggers in ``StepContext``)."""

    ask_stop: bool


class StopTrigger:
    """Decides, step by step, whether the stop decider is asked (the base: only when the action
    asks, ``Action.ask_stop``)."""

    name = "action"
    asks_after_look_around: bool = False
    """Whether the step right after an in-room look-around asks to stop too (the policy reads
    it from ``StepContext.stop``)."""

    def in_spin(self, rooms_in_view: Sequence[str], parsed: ParsedQuestion) -> bool:
        """Whether a view of the initial spin asks to stop (before the policy's ``spin_view``)."""
        return False

    def asks(
        self, action: StopRequest, relevant_in_view: bool, memory_changed: bool, best_score: float
    ) -> bool:
        """Whether to ask before taking ``action``: ``relevant_in_view`` (the room classifier names
        a room of the question in the current view), ``memory_changed`` (this view entered the
        memory) and the memory's ``best_score``."""
        return action.ask_stop


class MemoryStop(StopTrigger):
    """Ours: whenever the action asks, and whenever the memory gains a view and its best score
    reaches ``min_score``."""

    name = "memory"

    def __init__(self, min_score: float = 0.5):
        self.min_score = min_score

    def asks(
        self, action: StopRequest, relevant_in_view: bool, memory_changed: bool, best_score: float
    ) -> bool:
        return action.ask_stop or (memory_changed and best_score >= self.min_score)


class LocalStop(StopTrigger):
    """The reference: asked by the policy in a relevant room (during or right after the in-room
    look-around), only while the current view shows a room of the question; in the initial spin
    only when exactly one room, a relevant one, is in view."""

    name = "local"
    asks_after_look_around = True

    def in_spin(self, rooms_in_view: Sequence[str], parsed: ParsedQuestion) -> bool:
        return len(rooms_in_view) == 1 and rooms_in_view[0] in parsed.rooms

    def asks(
        self, action: StopRequest, relevant_in_view: bool, memory_changed: bool, best_score: float
    ) -> bool:
        return action.ask_stop and relevant_in_view


def stop_trigger(config: AgentConfig) -> StopTrigger:
    """The trigger ``config.stop_query`` names (``STOP_QUERIES``)."""
    if config.stop_query == "memory":
        return MemoryStop(config.stop_check_min_score)
    if config.stop_query == "local":
        return LocalStop()
    raise ConfigError(f"agent.stop_query: no stop trigger named {config.stop_query!r}; valid: memory, local")


def guard_accepts(config: AgentConfig, memory: BoundedMemory, steps: int, budget: int) -> bool:
    """The early-stop guard (``AgentConfig.stop_guard_min_score``): whether a "stop" is accepted,
    i.e. every target has a kept view scoring at least the threshold, or at least
    ``stop_guard_budget_fraction`` of the ``budget`` is spent (``steps``); always when off."""
    threshold = config.stop_guard_min_score
    if threshold is None or steps >= config.stop_guard_budget_fraction * budget:
        return True
    return all(
        any(item.score >= threshold for item in memory.items(m)) for m in range(memory.n_targets)
    )


TRIGGER_HOOKS = ("in_spin", "asks")


def check_stop_trigger(trigger: object) -> None:
    """Raise ``ConfigError`` naming what ``trigger`` lacks of ``StopTrigger``."""
    missing = missing_members(
        trigger, [*((h, None) for h in TRIGGER_HOOKS), ("asks_after_look_around", bool)]
    )
    if missing:
        raise ConfigError(
            f"stop trigger {type(trigger).__name__} lacks {', '.join(missing)}: subclass "
            "fasteqa.agent.stopping.StopTrigger"
        )
