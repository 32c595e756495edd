"""The FAST-EQA agent: the loop, the bounded memory, exploration policies and baselines."""

from __future__ import annotations

from typing import TYPE_CHECKING

from fasteqa.agent.agent import Agent
from fasteqa.agent.config import AgentConfig, MemoryConfig
from fasteqa.agent.memory import BoundedMemory, MemoryScorer
from fasteqa.agent.observer import EpisodeObserver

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
    "build_agent",
    "build_policy",
]


def build_policy(config: FastEQAConfig, perception: Perception):
    """The exploration policy named by ``config.policy``, with its strategies injected."""
    from fasteqa.agent import policy as P

    a = config.agent
    if config.policy == "blind":
        return P.BlindPolicy()
    if config.policy == "random":
        return P.RandomPolicy(a)
    if config.policy == "fbe":
        return P.FastEQAPolicy(P.PlainFrontiers(), None, a, name="fbe")
    strategy = P.DoorwayFrontiers() if a.doorway_frontiers else P.PlainFrontiers()
    local = P.LocalRelevance(perception.room_heatmap, a) if a.local_relevance else None
    return P.FastEQAPolicy(strategy, local, a)


def build_agent(config: FastEQAConfig, perception: Perception) -> Agent:
    """An agent for ``config`` using ``perception`` for every model role."""
    return Agent(build_policy(config, perception), perception, config.agent, config.mapping, seed=config.seed)
