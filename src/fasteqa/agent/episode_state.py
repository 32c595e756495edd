"""The state of one running episode and the steps the agent loop is written in.

``Agent.run`` (agent.py) reads as the paper's loop; this module holds what each line does: sense
a view (map, rooms, relevance, memory), ask the stop decider, act, and record every step.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.looks import MAX_LOOK_ROUNDS, take_looks
from fasteqa.agent.memory import BoundedMemory, MemoryScorer
from fasteqa.agent.observer import EpisodeObserver
from fasteqa.agent.policy import Action, Policy, StepContext, sensed_roles
from fasteqa.agent.stopping import StopTrigger, guard_accepts, stop_trigger
from fasteqa.agent.walking import TracedMoves, follow
from fasteqa.mapping import Mapper
from fasteqa.perception.base import Perception
from fasteqa.perception.shared.concurrent import sense_view
from fasteqa.records import STAGES, ActionKind, EpisodeResult, StepRecord, StepType, counts_toward_budget
from fasteqa.sim.base import Simulator
from fasteqa.types import EpisodeTask, Observation, ParsedQuestion


@dataclass
class StageTimer:
    """Accumulates wall time per stage; ``lap()`` returns and resets the per-step totals. Stages
    nest: time spent in an inner stage (a perception model called while planning) counts for the
    inner stage only."""

    step: Counter = field(default_factory=Counter)
    _open: list = field(default_factory=list)  # [stage, start] of the stages entered, innermost last

    @contextmanager
    def __call__(self, stage: str):
        now = time.perf_counter()
        if self._open:
            outer = self._open[-1]
            self.step[outer[0]] += now - outer[1]
        self._open.append([stage, now])
        try:
            yield
        finally:
            now = time.perf_counter()
            inner = self._open.pop()
            self.step[inner[0]] += now - inner[1]
            if self._open:
                self._open[-1][1] = now

    def lap(self) -> dict[str, float]:
        out = {s: round(self.step[s], 6) for s in STAGES}
        self.step.clear()
        return out


class Episode:
    """Everything one episode accumulates: map, memory, step records, timings, model calls."""

    def __init__(
        self,
        sim: Simulator,
        task: EpisodeTask,
        parsed: ParsedQuestion,
        obs: Observation,
        perception: Perception,
        policy: Policy,
        config: AgentConfig,
        mapper: Mapper,
        budget: int,
        room_vocabulary: tuple[str, ...],
        timer: StageTimer,
        calls: Counter,
        observer: EpisodeObserver | None = None,
        budget_area_m2: float | None = None,
        parse_time_s: float = 0.0,
        stop: StopTrigger | None = None,
        memory_scorer: MemoryScorer | None = None,
    ):
        self.sim, self.task, self.parsed, self.obs = sim, task, parsed, obs
        self.perception, self.policy, self.config, self.mapper = perception, policy, config, mapper
        self.budget, self.room_vocabulary, self.observer = budget, room_vocabulary, observer
        self.timer, self.calls = timer, calls
        self.images: Counter = Counter()  # images shown to this step's model calls, per role
        self.budget_area_m2, self.parse_time_s = budget_area_m2, parse_time_s
        self.stop = stop if stop is not None else stop_trigger(config)
        self.memory = BoundedMemory(len(parsed.targets), config.memory, memory_scorer)
        self.records: list[StepRecord] = []
        self.steps = 0  # steps counted toward the budget (spin views too when they count)
        self.path_length_m = 0.0
        self.views = 0  # depth views integrated into the map (each step's own and extra ones)
        self.glimpses = 0  # extra views taken as images only (3D-Mem's frontier glimpses)
        self.stopped, self.stop_reason = False, "budget"
        self._pending: StepRecord | None = None
        self._memory_changed = False
        self._checked_memory: tuple | None = None  # the memory when the stop decider was last asked
        self._blocks: Counter = Counter()  # blocked moves per goal
        self._blocked_at: dict[tuple[float, float], tuple[float, float]] = {}  # where the last one stopped

    @property
    def frame(self) -> int:
        """Index of the next step record (spin views included)."""
        return len(self.records)

    # ------------------------------------------------------------------ sense

    def sense(self) -> StepContext:
        """Map the current view, classify its rooms, score relevance, offer it to the memory; take
        the extra views the policy asks for (``Policy.looks``)."""
        obs, p, t = self.obs, self.perception, self.timer
        with t("mapping"):
            self.mapper.integrate(obs.depth, obs.K, obs.T_world_camera)
            self.mapper.update((obs.pose.x, obs.pose.y))
        self.views += 1
        roles = sensed_roles(self.policy.senses)
        if not roles:  # the policy's own perception (3D-Mem, Fine-EQA): no per-view roles
            pose = self.sim.pose
            return self._sensed(StepContext(self.steps, obs, pose, self.mapper, self.parsed, [], t, (), None,
                                            self.stop, self.calls, self.images))
        with t("perception"):
            # text-only roles read the view's caption: made once here, kept by the memory
            obs, captioned = p.described(obs)
            if captioned:
                self.obs = obs
                self.calls["captioner"] += 1
                self.images["captioner"] += 1
            # independent requests: concurrent when their backends are model servers
            targets = [target.text for target in self.parsed.targets]
            rooms, clip, vqa = sense_view(p, obs, self.room_vocabulary, targets, self.task.question, roles)
        self.calls.update(roles)
        self.images.update(roles)  # one view each
        scores = () if clip is None else tuple(float(c) for c in clip)
        vqa = None if vqa is None else float(vqa)
        pose = self.sim.pose
        ctx = StepContext(self.steps, obs, pose, self.mapper, self.parsed, rooms, t, scores, vqa, self.stop,
                          self.calls, self.images)  # fmt: skip
        with t("planning"):
            self._memory_changed = self.memory.update(self.frame, obs, clip, vqa)
        return self._sensed(ctx)

    def _sensed(self, ctx: StepContext) -> StepContext:
        """Take the policy's extra views, let it observe, open the step's record."""
        seen: list[Observation] = []
        looked: list[Observation] = []  # every extra view of this step
        for _ in range(MAX_LOOK_ROUNDS):
            with self.timer("planning"):
                looks = tuple(self.policy.looks(ctx, seen))
            if not looks:
                break
            seen = take_looks(self.sim, self.mapper, looks, self.timer)
            looked += seen
            self.views += sum(look.integrate for look in looks)
            self.glimpses += sum(not look.integrate for look in looks)
        else:
            name, n = self.policy.name, MAX_LOOK_ROUNDS
            raise RuntimeError(f"policy {name} asked for extra views more than {n} times in one step")
        with self.timer("planning"):
            self.policy.observe(ctx)
        obs, rooms, clip = ctx.obs, ctx.rooms_seen, ctx.target_relevance
        vqa = ctx.question_relevance
        self._pending = StepRecord(
            step=self.frame,
            pose=obs.pose,
            action="",
            step_type="",
            rooms_seen=tuple(d.room for d in rooms),
            target_scores=tuple(round(float(c), 4) for c in clip),
            vqa_score=None if vqa is None else round(float(vqa), 4),
            visible_objects=visible_objects(obs, *looked),
        )
        return ctx

    # ------------------------------------------------------------------ decide

    def decide(self, ctx: StepContext) -> Action:
        with self.timer("planning"):
            return obstruction(self.obs, self.config) or self.policy.decide(ctx)

    def stop_requested(self, action: Action) -> bool:
        """Ask the stop decider when the stop trigger says so (``agent.stopping``: the policy
        wants it, the memory just gained a view that scores well, ...); True when it says the
        memory suffices (or, for an action with ``stop_confidence``, when its confidence reaches
        that)."""
        ask = self.stop.asks(action, self._relevant_in_view(), self._memory_changed, self.memory.best_score())
        if not ask or self.steps < self.config.min_steps_before_stop:
            return False
        memory_now = self.memory.summary()
        if self.config.stop_skip_unchanged and memory_now == self._checked_memory:
            return False  # asked already about these very views
        self._checked_memory = memory_now
        views = self.memory.views()
        with self.timer("reasoning"):
            decision = self.perception.reasoner.should_stop(self.task, self.parsed, views, self.obs)
        self.calls["stop"] += 1
        self.images["stop"] += len(views) + 1  # the kept views and the current one
        stop = decision.stop
        if action.stop_confidence is not None and decision.confidence is not None:
            stop = decision.confidence >= action.stop_confidence
        if stop and not guard_accepts(self.config, self.memory, self.steps, self.budget):
            stop = False  # a target without a view that scores well yet: explore on
        if stop:
            self.stopped, self.stop_reason = True, "decider"
            self.record(Action(ActionKind.STOP, action.step_type, note=decision.reasoning[:500]))
        return stop

    def _relevant_in_view(self) -> bool:
        """Whether the room classifier names a room of the question in the current view."""
        seen = self._pending.rooms_seen if self._pending is not None else ()
        return bool(set(seen) & set(self.parsed.rooms))

    # ------------------------------------------------------------------ act

    def spin(self) -> None:
        """The initial spin: ``spin_views`` views evenly spaced over 360°. With
        ``spin_counts_as_steps`` each view is an exploration step: it counts toward the budget
        (the spin ends early when the budget is spent) and the stop decider may end the episode
        after it; without, the views are free and no stop check is made."""
        views, counted = self.config.spin_views, self.config.spin_counts_as_steps
        for _ in range(views):
            if counted and self.steps >= self.budget:
                return
            rooms = [d.room for d in self.sense().rooms_seen]
            ask = self.stop.in_spin(rooms, self.parsed)
            spin = Action(ActionKind.TURN, StepType.SPIN, turn_rad=2 * math.pi / views, ask_stop=ask)
            if counted:
                spin = self.policy.spin_view(spin)  # e.g. Explore-EQA asks to stop at every step
            if counted and self.stop_requested(spin):
                return
            self.act(spin)

    def act(self, action: Action) -> None:
        """Execute a move (leg by leg, collision-checked by the simulator) or a turn; observe."""
        with self.timer("render"):
            if action.kind == ActionKind.MOVE:
                cfg = self.config
                walk = TracedMoves(self.sim)
                moved, blocked, bump = follow(walk, action.legs_xy, cfg.max_step_m, cfg.slide_on_collision)
                self.mapper.mark_walked(np.array(walk.points))  # its body was there: free space
                self.path_length_m += moved
                if bump is not None and cfg.bump_radius_m > 0:
                    self.mapper.mark_blocked(bump, cfg.bump_radius_m)  # paths go round it from now on
                goal = action.frontier_xy
                if goal is not None and math.dist((self.sim.pose.x, self.sim.pose.y), goal) < 1.0:
                    self.mapper.mark_visited(goal)  # reached: do not head there again
                elif goal is not None and action.drop_on_block_m is not None and (blocked or bump):
                    # A straight try that hit something (``bump`` set), even after sliding on: not
                    # worth repeating.
                    self.mapper.mark_visited(goal, action.drop_on_block_m)
                elif goal is not None and blocked:
                    key = (round(goal[0], 1), round(goal[1], 1))
                    here = (self.sim.pose.x, self.sim.pose.y)
                    again = key in self._blocked_at and math.dist(self._blocked_at[key], here) < 0.2
                    self._blocked_at[key] = here
                    self._blocks[key] += 1
                    # Blocked twice from the same spot: the same move would be blocked again.
                    if again or self._blocks[key] >= cfg.blocked_retries:
                        # Drop this goal only, not the openings and frontiers around it.
                        self.mapper.mark_visited(goal, cfg.blocked_goal_radius_m)
                self.obs = self.sim.observe()
            else:
                self.obs = self.sim.turn(action.turn_rad)
        self.record(action)

    def record(self, action: Action) -> None:
        """Close the step sensed last with what was done (counting it when it counts toward the
        budget); hand it to the observer."""
        counted = counts_toward_budget(action.kind, action.step_type, self.config.spin_counts_as_steps)
        self.steps += counted
        rec = replace(
            self._pending,
            action=action.kind,
            step_type=action.step_type,
            memory=self.memory.summary(),
            timings_s=self.timer.lap(),
            model_calls=dict(self.calls),
            model_images=dict(self.images),
            goal=action.goal_xy,
            note=action.note,
            counted=counted,
        )
        self.calls.clear()
        self.images.clear()
        self.records.append(rec)
        if self.observer is not None:
            m = self.mapper
            self.observer.on_step(rec, self.obs, m.maps, m.doorways(), m.frontiers())

    # ------------------------------------------------------------------ answer

    def end(self, action: Action) -> None:
        """Close the episode on the policy's word: "done" (nothing left to explore) or its own
        stop (3D-Mem: the chosen snapshot reached)."""
        if action.kind == ActionKind.STOP:
            self.stopped, self.stop_reason = True, "policy"
        else:
            self.stop_reason = "explored"
        self.record(action)

    def answer(self) -> EpisodeResult:
        """The policy's own answer when it holds one, else the reasoner's from the memory (chain of
        thought unless switched off; blind when the memory is empty); close the episode."""
        answer, source = self.policy.own_answer(), "policy"
        if answer is None:
            views = self.memory.views()
            with self.timer("reasoning"):
                answer = self.perception.reasoner.answer(
                    self.task, self.parsed, views, chain_of_thought=self.config.chain_of_thought
                )
            self.calls["answer"] += 1
            self.images["answer"] += len(views)
            source = "memory" if views else "blind"
        answer_time_s = sum(self.timer.lap().values())  # after the loop: in no step's timings
        if self.records:  # the answer's calls belong to the last step
            last = self.records[-1]
            calls, images = Counter(last.model_calls) + self.calls, Counter(last.model_images) + self.images
            self.records[-1] = replace(last, model_calls=dict(calls), model_images=dict(images))
        result = EpisodeResult(
            task=self.task,
            parsed=self.parsed,
            answer=answer,
            steps=tuple(self.records),
            memory=self.memory.items(),
            max_steps=self.budget,
            stopped=self.stopped,
            stop_reason=self.stop_reason,
            path_length_m=self.path_length_m,
            navigable_area_m2=self.sim.navigable_area_m2,
            budget_area_m2=self.budget_area_m2,
            parse_time_s=round(self.parse_time_s, 6),
            answer_time_s=round(answer_time_s, 6),
            views=self.views,
            glimpses=self.glimpses,
            answer_source=source,
        )
        if self.observer is not None:
            self.observer.on_end(result)
        return result


def obstruction(obs: Observation, cfg: AgentConfig) -> Action | None:
    """Turn away from a view that is blank or blocked right in front of the camera."""
    h, w = obs.depth.shape
    centre = obs.depth[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3]
    valid = centre[centre > 0]
    if valid.size < 0.1 * centre.size or median_below(valid, cfg.obstruction_depth_m):
        return Action(
            ActionKind.TURN, StepType.OBSTRUCTION, turn_rad=math.pi / 2, note="view blocked or blank"
        )
    return None


def median_below(values: np.ndarray, threshold: float) -> bool:
    """``float(np.median(values)) < threshold`` for a non-empty 1-D float array without NaN, by
    counting instead of partitioning: only when exactly half the values lie below the threshold
    do the two middle values decide, and then their mean is taken as ``np.median`` takes it."""
    n = values.size
    if n == 0:
        return False  # np.median is NaN
    is_below = values.astype(np.float64, copy=False) < threshold
    below, half = int(np.count_nonzero(is_below)), n // 2
    if n % 2 or below != half:
        return below > half
    lower, upper = values[is_below].max(), values[~is_below].min()
    return float(np.mean(np.array([lower, upper], dtype=values.dtype))) < threshold


def visible_objects(obs: Observation, *more: Observation, stride: int = 4) -> tuple[int, ...]:
    """Object ids covering at least a few pixels of a subsampled instance image (cheap), in any
    of the views given (a step's own and its extra views)."""
    seen: set[int] = set()
    for view in (obs, *more):
        if view.instance is None:
            continue
        counts = np.bincount(view.instance[::stride, ::stride].ravel().clip(0))
        counts[0] = 0
        seen.update(int(i) for i in np.nonzero(counts >= 3)[0])
    return tuple(sorted(seen))
