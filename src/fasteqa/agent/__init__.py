"""The FAST-EQA agent: the loop, the bounded memory, exploration policies and baselines."""

from __future__ import annotations

from typing import TYPE_CHECKING

from fasteqa.agent.agent import Agent
from fasteqa.agent.config import AgentConfig, MemoryConfig
from fasteqa.agent.memory import BoundedMemory, MemoryScorer
from fasteqa.agent.observer import EpisodeObserver
from fasteqa.agent.registry import (
    POLICIES,
    PRESETS,
    build_policy,
    get_preset,
    register_policy,
    register_preset,
)

if TYPE_CHECKING:
    from fasteqa.config import FastEQAConfig
    from fasteqa.perception.base import Perception

__all__ = [
    "Agent",
    "AgentConfig",
    "BoundedMemory",
    "EpisodeObserver",
    "MemoryConfig",
    "MemoryScorer",
    "POLICIES",
    "PRESETS",
    "build_agent",
    "build_policy",
    "get_preset",
    "register_policy",
    "register_preset",
]


def build_agent(config: FastEQAConfig, perception: Perception) -> Agent:
    """An agent for ``config`` using ``perception`` for every model role."""
    return Agent(
        build_policy(config, perception),
        perception,
        config.agent,
        config.mapping,
        room_vocabulary=config.perception.room_vocabulary,
        seed=config.seed,
        camera_height_m=config.camera.height_m,
    )
