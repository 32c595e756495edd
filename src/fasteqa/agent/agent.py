"""The FAST-EQA agent loop (paper §4): question -> exploration -> bounded memory -> stop -> answer."""

from __future__ import annotations

from collections import Counter

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.episode_state import Episode, StageTimer
from fasteqa.agent.memory import MemoryScorer
from fasteqa.agent.observer import EpisodeObserver
from fasteqa.agent.policy import Policy
from fasteqa.agent.question import parse_question
from fasteqa.agent.registry import check_policy
from fasteqa.agent.stopping import StopTrigger, check_stop_trigger, stop_trigger
from fasteqa.mapping import Mapper, MappingConfig
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, Perception
from fasteqa.records import ActionKind, EpisodeResult
from fasteqa.sim.base import Simulator
from fasteqa.types import EpisodeTask


class Agent:
    """Runs one episode per ``run`` call. Collaborators come in through the constructor: the
    policy, perception, the stop trigger (when the stop decider is asked; default: the one
    ``config.stop_query`` names, ``agent.stopping``) and the memory scorer (how a view's target
    and question relevance mix into its memory score; default: ``MemoryScorer(config.memory.lam)``).
    """

    def __init__(
        self,
        policy: Policy,
        perception: Perception,
        config: AgentConfig,
        mapping: MappingConfig,
        room_vocabulary: tuple[str, ...] = DEFAULT_ROOM_VOCABULARY,
        seed: int = 0,
        camera_height_m: float = 1.5,
        stop: StopTrigger | None = None,
        memory_scorer: MemoryScorer | None = None,
    ):
        check_policy(policy)
        self.policy = policy
        self.perception = perception
        self.config = config
        self.mapping = mapping
        self.room_vocabulary = room_vocabulary
        self.seed = seed
        self.camera_height_m = camera_height_m
        """The camera's height above the floor: where the agent's own map puts the floor."""
        self.stop = stop if stop is not None else stop_trigger(config)
        check_stop_trigger(self.stop)
        self.memory_scorer = memory_scorer if memory_scorer is not None else MemoryScorer(config.memory.lam)

    def budget_area_m2(self, sim: Simulator) -> float:
        """The area (m²) the step budget of an episode in ``sim`` is computed from."""
        return self.config.budget_area_m2(sim.navigable_area_m2, sim.navigable_bbox_area_m2)

    def step_budget(self, sim: Simulator) -> int:
        """The step budget of an episode in ``sim`` (``AgentConfig.step_budget``)."""
        return self.config.step_budget(self.budget_area_m2(sim))

    def run(
        self, sim: Simulator, task: EpisodeTask, observer: EpisodeObserver | None = None
    ) -> EpisodeResult:
        """One episode: parse the question, spin to seed the map, explore until the stop decider is
        satisfied, nothing is left or the budget is spent, then answer from the memory.

        The perception is already bound to ``sim``'s scene (``Perception.bind_scene``): the
        runner's worker binds it, since it alone hands the simulator's metadata to perception."""
        if not isinstance(task, EpisodeTask):
            raise TypeError(
                f"Agent.run takes an EpisodeTask (e.g. question.task()), got {type(task).__name__}: "
                "the agent never sees a benchmark question's answer or evidence"
            )
        timer, calls = StageTimer(), Counter()
        self.policy.reset(task, self.seed)
        with timer("reasoning"):
            parsed = parse_question(self.perception.parser, task, self.room_vocabulary)  # targets T, rooms R
        calls["parser"] += 1
        parse_time_s = sum(timer.lap().values())  # before the loop: in no step's timings
        with timer("render"):
            obs = sim.reset(task.init_pose)
        # The agent's own map, sized from what it sees: it starts around the agent and grows.
        floor_z = float(obs.T_world_camera[2, 3]) - self.camera_height_m
        mapper = Mapper.around((obs.pose.x, obs.pose.y), floor_z, self.mapping)
        ep = Episode(
            sim,
            task,
            parsed,
            obs,
            self.perception,
            self.policy,
            self.config,
            mapper,
            self.step_budget(sim),
            self.room_vocabulary,
            timer,
            calls,
            observer,
            budget_area_m2=self.budget_area_m2(sim),
            parse_time_s=parse_time_s,
            stop=self.stop,
            memory_scorer=self.memory_scorer,
        )
        if self.policy.explores:
            ep.spin()  # a 360° spin seeds the map (counted and stop-checked by default)
            while not ep.stopped and ep.steps < ep.budget:
                ctx = ep.sense()  # map, rooms in view, relevance per target, memory
                action = ep.decide(ctx)  # local relevance step, else the doorway / frontier queue
                if ep.stop_requested(action):  # the stop decider says the memory suffices
                    break
                if action.kind in (ActionKind.DONE, ActionKind.STOP):  # nothing left / the policy stops
                    ep.end(action)
                    break
                ep.act(action)
        return ep.answer()  # chain of thought over the M·k memory views
