"""The FAST-EQA agent loop (paper §4): question -> exploration -> bounded memory -> stop -> answer."""

from __future__ import annotations

import math
import time
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.memory import BoundedMemory
from fasteqa.agent.observer import EpisodeObserver
from fasteqa.agent.policy import Action, Policy, StepContext
from fasteqa.agent.question import parse_question
from fasteqa.mapping import Mapper, MappingConfig
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, Perception
from fasteqa.sim.base import Simulator
from fasteqa.types import EpisodeResult, Observation, ParsedQuestion, Question, StepRecord

STAGES = ("render", "mapping", "planning", "perception", "reasoning")


@dataclass
class StageTimer:
    """Accumulates wall time per stage; ``lap()`` returns and resets the per-step totals."""

    totals: Counter = field(default_factory=Counter)
    step: Counter = field(default_factory=Counter)

    @contextmanager
    def __call__(self, stage: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            self.step[stage] += dt
            self.totals[stage] += dt

    def lap(self) -> dict[str, float]:
        out = {s: round(self.step[s], 6) for s in STAGES}
        self.step.clear()
        return out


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
        cfg, p = self.config, self.perception
        timer, calls = StageTimer(), Counter()
        self.policy.reset(question, self.seed)
        with timer("reasoning"):
            parsed = parse_question(p.parser, question)
            calls["parser"] += 1
        p.bind_scene(sim.metadata)
        with timer("render"):
            obs = sim.reset(question.init_pose)
        mapper = Mapper(np.asarray(sim.metadata.bounds, dtype=np.float64), self.mapping)
        memory = BoundedMemory(len(parsed.targets), cfg.memory)
        budget = self.step_budget(sim.navigable_area_m2)
        records: list[StepRecord] = []
        evidence = set(question.evidence)
        first_evidence: int | None = None
        path_length, frame, steps = 0.0, 0, 0
        stopped, stop_reason = False, "budget"

        def sense(obs: Observation) -> tuple[StepRecord, StepContext, bool]:
            """Map, classify rooms, score relevance and offer the view to the memory."""
            nonlocal first_evidence
            with timer("mapping"):
                mapper.integrate(obs.depth, obs.K, obs.T_world_camera)
                mapper.update((obs.pose.x, obs.pose.y))
            with timer("perception"):
                rooms = p.room_classifier.classify(obs, self.room_vocabulary)
                clip = p.target_relevance.score(obs, [t.text for t in parsed.targets])
                vqa = p.question_relevance.p_yes(obs, question.question)
            calls.update(room_classifier=1, target_relevance=1, question_relevance=1)
            ctx = StepContext(steps, obs, sim.pose, mapper, parsed, rooms)
            with timer("planning"):
                changed = memory.update(frame, obs, clip, vqa)
                self.policy.observe(ctx)
            visible = visible_objects(obs)
            if first_evidence is None and evidence & set(visible):
                first_evidence = steps
            record = StepRecord(
                step=frame,
                pose=obs.pose,
                action="",
                step_type="",
                rooms_seen=tuple(d.room for d in rooms),
                target_scores=tuple(round(float(c), 4) for c in clip),
                vqa_score=round(float(vqa), 4),
                visible_objects=visible,
            )
            return record, ctx, changed

        def finish_step(record: StepRecord, obs: Observation, action: Action, **extra) -> None:
            nonlocal frame
            usage = Counter(calls)
            calls.clear()
            rec = replace(
                record,
                action=action.kind,
                step_type=action.step_type,
                memory=memory.summary(),
                timings_s=timer.lap(),
                model_calls=dict(usage),
                goal=action.goal_xy,
                note=action.note,
                **extra,
            )
            records.append(rec)
            if observer is not None:
                observer.on_step(rec, obs, mapper.maps, mapper.doorways(), mapper.frontiers())
            frame += 1

        if self.policy.explores:  # seed the map with a 360° spin
            for _ in range(cfg.spin_views):
                record, _, _ = sense(obs)
                spin = Action("turn", "spin", turn_rad=2 * math.pi / cfg.spin_views)
                with timer("render"):
                    obs = sim.turn(spin.turn_rad)
                finish_step(record, obs, spin)

        while self.policy.explores and steps < budget:
            record, ctx, changed = sense(obs)
            with timer("planning"):
                action = obstruction(obs, cfg) or self.policy.decide(ctx)
            ask = action.ask_stop or (changed and memory.best_score() >= cfg.stop_check_min_score)
            if ask and steps >= cfg.min_steps_before_stop:
                with timer("reasoning"):
                    decision = p.reasoner.should_stop(question, parsed, memory.views(), obs)
                calls["stop"] += 1
                if decision.stop:
                    stopped, stop_reason = True, "decider"
                    finish_step(record, obs, Action("stop", action.step_type, note=decision.reasoning[:500]))
                    break
            if action.kind == "done":
                stop_reason = "explored"
                finish_step(record, obs, action)
                break
            with timer("render"):
                if action.kind == "move":
                    moved, blocked = follow(sim, action.legs_xy, cfg.max_step_m)
                    path_length += moved
                    goal = action.frontier_xy
                    if goal is not None and (blocked or math.dist((sim.pose.x, sim.pose.y), goal) < 1.0):
                        mapper.mark_visited(goal)  # reached, or blocked: do not head there again
                    obs = sim.observe()
                else:
                    obs = sim.turn(action.turn_rad)
            steps += 1
            finish_step(record, obs, action)

        with timer("reasoning"):
            answer = p.reasoner.answer(
                question, parsed, memory.views(), chain_of_thought=cfg.chain_of_thought
            )
        calls["answer"] += 1
        if records:
            last = records[-1]
            records[-1] = replace(
                last,
                model_calls=dict(Counter(last.model_calls) + calls),
                timings_s={k: last.timings_s.get(k, 0.0) + v for k, v in timer.lap().items()},
            )
        result = EpisodeResult(
            question=question,
            parsed=parsed,
            answer=answer,
            steps=tuple(records),
            memory=memory.items(),
            max_steps=budget,
            stopped=stopped,
            stop_reason=stop_reason,
            path_length_m=path_length,
            first_evidence_step=first_evidence,
            navigable_area_m2=sim.navigable_area_m2,
        )
        if observer is not None:
            observer.on_end(result)
        return result


def follow(sim: Simulator, legs_xy: np.ndarray, max_step_m: float) -> tuple[float, bool]:
    """Walk the legs of a planned move in straight lines; stop at the first collision.
    Returns the distance walked and whether the move was blocked with little progress."""
    moved = 0.0
    for x, y in legs_xy:
        res = sim.move_to(float(x), float(y), max_step_m=max(max_step_m - moved, 0.0))
        moved += res.distance_m
        if res.collided:
            return moved, moved < 0.1
    return moved, False


def obstruction(obs: Observation, cfg: AgentConfig) -> Action | None:
    """Turn away from a view that is blank or blocked right in front of the camera."""
    h, w = obs.depth.shape
    centre = obs.depth[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3]
    valid = centre[centre > 0]
    if valid.size < 0.1 * centre.size or float(np.median(valid)) < cfg.obstruction_depth_m:
        return Action("turn", "obstruction", turn_rad=math.pi / 2, note="view blocked or blank")
    return None


def visible_objects(obs: Observation, stride: int = 4) -> tuple[int, ...]:
    """Object ids covering at least a few pixels of a subsampled instance image (cheap)."""
    if obs.instance is None:
        return ()
    counts = np.bincount(obs.instance[::stride, ::stride].ravel().clip(0))
    counts[0] = 0
    return tuple(int(i) for i in np.nonzero(counts >= 3)[0])


def summarize_parsed(parsed: ParsedQuestion) -> dict:
    """JSON form of a parsed question (targets as text, rooms, type)."""
    return {
        "targets": [t.text for t in parsed.targets],
        "rooms": list(parsed.rooms),
        "type": parsed.question_type,
    }
