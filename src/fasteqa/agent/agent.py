"""The FAST-EQA agent loop (paper §4): question -> exploration -> bounded memory -> stop -> answer."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.episode import Episode, StageTimer
from fasteqa.agent.observer import EpisodeObserver
from fasteqa.agent.policy import Action, Policy
from fasteqa.agent.question import parse_question
from fasteqa.mapping import Mapper, MappingConfig
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, Perception
from fasteqa.sim.base import Simulator
from fasteqa.types import EpisodeResult, Question


class Agent:
    """Runs one episode per ``run`` call. Collaborators come in through the constructor."""

    def __init__(
        self,
        policy: Policy,
        perception: Perception,
        config: AgentConfig,
        mapping: MappingConfig,
        room_vocabulary: tuple[str, ...] = DEFAULT_ROOM_VOCABULARY,
        seed: int = 0,
    ):
        self.policy = policy
        self.perception = perception
        self.config = config
        self.mapping = mapping
        self.room_vocabulary = room_vocabulary
        self.seed = seed

    def step_budget(self, navigable_area_m2: float) -> int:
        budget = max(1, int(math.sqrt(navigable_area_m2) * self.config.budget_factor))
        return min(budget, self.config.max_steps) if self.config.max_steps else budget

    def run(
        self, sim: Simulator, question: Question, observer: EpisodeObserver | None = None
    ) -> EpisodeResult:
        """One episode: parse the question, spin to seed the map, explore until the stop decider is
        satisfied, nothing is left or the budget is spent, then answer from the memory."""
        timer, calls = StageTimer(), Counter()
        self.policy.reset(question, self.seed)
        with timer("reasoning"):
            parsed = parse_question(self.perception.parser, question)  # targets T, rooms R
        calls["parser"] += 1
        self.perception.bind_scene(sim.metadata)
        with timer("render"):
            obs = sim.reset(question.init_pose)
        mapper = Mapper(np.asarray(sim.metadata.bounds, dtype=np.float64), self.mapping)
        ep = Episode(
            sim,
            question,
            parsed,
            obs,
            self.perception,
            self.policy,
            self.config,
            mapper,
            self.step_budget(sim.navigable_area_m2),
            self.room_vocabulary,
            timer,
            calls,
            observer,
        )
        if self.policy.explores:
            for _ in range(self.config.spin_views):  # a 360° spin seeds the map
                ep.sense()
                ep.act(Action("turn", "spin", turn_rad=2 * math.pi / self.config.spin_views))
            while ep.steps < ep.budget:
                ctx = ep.sense()  # map, rooms in view, relevance per target, memory
                action = ep.decide(ctx)  # local relevance step, else the doorway / frontier queue
                if ep.stop_requested(action):  # the stop decider says the memory suffices
                    break
                if action.kind == "done":  # nothing left to explore
                    ep.stop_reason = "explored"
                    ep.record(action)
                    break
                ep.act(action)
        return ep.answer()  # chain of thought over the M·k memory views
