"""3D-Mem as a peer policy (Yang et al., CVPR 2025, "3D-Mem: 3D Scene Memory for Embodied
Exploration and Reasoning"), rebuilt on the shared map, planner and perception roles.

**One step** of this method: three views (the heading and ±60°; seven spanning ±120° on the first
step), all fused into the map; the ``detector`` on each, its masks back-projected into the object
map (``objects``); the memory snapshots re-clustered (``snapshots``); 3D-Mem's frontiers updated,
with one glimpse image (not fused) toward each new one (``mem_frontiers``); then two ``chooser``
calls: the class prefilter (text only: the ten most helpful seen classes, the chooser's ranking)
and the Snapshot-or-Frontier choice (the ego view, the kept snapshots with their classes, the
frontier glimpses; with a free-text answer). A frontier is re-chosen every step and walked toward
for at most ``agent.max_step_m`` (1 m); a chosen snapshot is kept with no further calls, walked
to, and the episode stops on reaching it, with the answer given when it was chosen. The side
views and glimpses are turns in place that cost no step (the rows count them: ``views``,
``glimpses``). Per step: 2 chooser calls (none while walking to a chosen snapshot) and the
detector on 3 views (7 on the first step).

**Answers.** Multiple choice goes through the letter adapter (``letters.letter_of``) on the
chooser's text; when it names no option, or the text mentions a snapshot (the prompt forbids that
in an answer: it is a reason, as the oracle chooser gives), the reasoner answers from the images
the choice was made on (ego view, snapshots, glimpses; one ``answer`` call, said in the
reasoning). An episode that never chose a snapshot is answered blind by the loop (the reasoner
with no view; the row's ``answer_source`` is "blind"), never dropped.

**Differs from the original:** oracle or learned instances instead of YOLO-World + SAM + CLIP (no
periodic denoise / merge pass); our TSDF map and A* paths instead of the binary 3 m TSDF and the
navmesh; glimpses by turning in place; the options list frontiers before snapshots (the original
prompt lists snapshots first: an oracle chooser takes the first option on a tie, that is when no
option shows the targets, and exploring is then the right call); the agent faces its motion
direction on arrival; a frontier whose walk makes no progress is dropped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.exploration import Action, StepContext, move_along
from fasteqa.agent.looks import Look
from fasteqa.agent.peers import mem_frontiers as mf
from fasteqa.agent.peers.letters import letter_of
from fasteqa.agent.peers.objects import ObjectMap
from fasteqa.agent.peers.snapshots import Frame, Snapshot, recluster
from fasteqa.agent.peers.three_d_mem_config import ThreeDMemConfig
from fasteqa.agent.policy import BasePolicy
from fasteqa.perception.base import Choice, ChoiceOption, Chooser, Detector, Reasoner
from fasteqa.perception.shared.prompt_sets import PromptSet
from fasteqa.records import ActionKind, AnswerResult, MemoryItem, StepType
from fasteqa.types import EpisodeTask, Observation, format_choices

if TYPE_CHECKING:
    from fasteqa.config import FastEQAConfig
    from fasteqa.perception.base import Perception

SNAPSHOT_STEP = "snapshot"
"""The step type of a walk toward the chosen snapshot."""


class ThreeDMemPolicy(BasePolicy):
    """3D-Mem: snapshot memory, Snapshot-or-Frontier choice (module docstring)."""

    name = "3d-mem"
    explores = True
    senses = False  # its own perception: the detector and the chooser

    def __init__(self, config: ThreeDMemConfig, agent: AgentConfig, chooser: Chooser, detector: Detector,
                 reasoner: Reasoner, prompts: PromptSet):  # fmt: skip
        self.config, self.agent = config, agent
        self.chooser, self.detector, self.reasoner, self.prompts = chooser, detector, reasoner, prompts
        self.reset(EpisodeTask("", "", ""), 0)

    def reset(self, task: EpisodeTask, seed: int) -> None:
        c = self.config
        self.task = task
        self.objects = ObjectMap(c.object_max_distance_m, c.merge_distance_m, c.min_mask_pixels)
        self.frames: list[Frame] = []
        self.frame_views: dict[int, Observation] = {}
        self.snapshots: list[Snapshot] = []
        self.explored = mf.ExploredNear(c.explored_radius_m)
        self.frontiers: list[mf.MemFrontier] = []
        self._new: list[mf.MemFrontier] = []
        self._next_frontier = 1
        self._banned: list[tuple[float, float]] = []  # goals of frontiers given up on
        self._phase = "views"
        self._first = True
        self._target: tuple[Snapshot, tuple[float, float]] | None = None  # chosen snapshot, its goal
        self._answer: AnswerResult | None = None
        self._last: tuple[str, tuple[float, float], tuple[float, float]] | None = None  # kind, goal, from

    # ------------------------------------------------------------------ views

    def looks(self, ctx: StepContext, seen: Sequence[Observation]) -> Sequence[Look]:
        """The side views first; with them, one glimpse per new frontier."""
        if not seen:
            self._phase = "views"
            return self._side_looks()
        if self._phase == "views":
            self._phase = "glimpses"
            self._update(ctx, [*seen, ctx.obs])  # the step's own view last, as the original
            here = (ctx.pose.x, ctx.pose.y)
            return [Look(_bearing(here, f.goal_xy) - ctx.pose.yaw_rad, integrate=False) for f in self._new]
        for f, view in zip(self._new, seen, strict=True):
            f.glimpse = view.downsampled(self.config.image_downsample)
        self._new = []
        return ()

    def _side_looks(self) -> list[Look]:
        c = self.config
        if self._first:
            self._first = False
            span = math.radians(c.first_step_span_deg)
            yaws = np.linspace(-span, span, c.first_step_views) if c.first_step_views > 1 else []
            return [Look(float(y)) for y in yaws if abs(y) > 1e-9]
        side = math.radians(c.side_view_deg)
        return [Look(-side), Look(side)]

    def _update(self, ctx: StepContext, views: Sequence[Observation]) -> None:
        """Object map, frames and snapshots from the step's views; 3D-Mem's frontiers."""
        c, maps = self.config, ctx.mapper.maps
        shape, origin, voxel = maps.reachable.shape, maps.origin, maps.voxel_size_m
        added: set[int] = set()
        for view in views:
            self.explored.add(view, origin, voxel, shape)
            with ctx.timed("perception"):
                detections = self.detector.detect(view)
            ctx.calls["detector"] += 1
            ctx.images["detector"] += 1
            objects, new = self.objects.add_view(view, detections)
            added |= new
            if objects:
                frame = Frame(len(self.frames), objects)
                self.frames.append(frame)
                self.frame_views[frame.id] = view.downsampled(c.image_downsample)
        here = (ctx.pose.x, ctx.pose.y)
        changed = added | self.objects.near(here, c.recluster_radius_m)
        if changed:
            self.snapshots = recluster(self.snapshots, changed, self.objects.centres_xy(), self.frames)
        self._update_frontiers(ctx.mapper, here, origin, voxel, shape)

    def _update_frontiers(self, mapper, here, origin, voxel, shape) -> None:
        c = self.config
        explored = self.explored.explored(origin, voxel, shape)
        agent = mapper.to_cell(here)
        regions = []
        for cells in mf.frontier_regions(mapper.maps.reachable, explored, c.min_frontier_cells):
            for part in mf.split_by_bearing(cells, agent, c.frontier_max_span_deg):
                goal = mapper.to_world(mf.goal_cell(part, agent))
                if not any(math.dist(goal, b) < 0.5 for b in self._banned):
                    regions.append((mf.lattice_keys(part, origin, voxel), goal))
        now, self._new = mf.track(self.frontiers, regions, c.frontier_keep_iou, self._next_frontier)
        self.frontiers = now
        self._next_frontier += len(self._new)

    # ------------------------------------------------------------------ decisions

    def decide(self, ctx: StepContext) -> Action:
        here = (ctx.pose.x, ctx.pose.y)
        if self._last is not None and self._last[0] == "frontier" and math.dist(self._last[2], here) < 0.1:
            self._ban(self._last[1])  # the walk toward it made no progress
        action = self._choose(ctx) if self._target is None else self._to_snapshot(ctx)
        kind = "snapshot" if action.step_type == SNAPSHOT_STEP else "frontier"
        moved = action.kind == ActionKind.MOVE
        self._last = (kind, action.goal_xy, here) if moved and action.goal_xy is not None else None
        return action

    def own_answer(self) -> AnswerResult | None:
        return self._answer

    def _ban(self, goal: tuple[float, float] | None) -> None:
        if goal is not None:
            self._banned.append(goal)
            self.frontiers = [f for f in self.frontiers if math.dist(f.goal_xy, goal) >= 0.5]

    def prefilter(self, ctx: StepContext) -> list[tuple[Snapshot, list[str]]]:
        """The snapshots that show a class the prefilter keeps, each with its kept classes (one
        text-only chooser call; none while no object is known)."""
        objects = {o for s in self.snapshots for o in s.objects}
        classes = self.objects.labels(objects)
        if not classes:
            return []
        prompt = self.prompts.render("three_d_mem_prefilter", question=self._question(),
                                     top_k=self.config.top_k_classes)  # fmt: skip
        options = [ChoiceOption(label=name, text=name) for name in classes]
        with ctx.timed("perception"):
            choice = self.chooser.choose(prompt, options, targets=_targets(ctx))
        ctx.calls["chooser"] += 1
        kept = {classes[i] for i in kept_indices(choice, self.config.top_k_classes)}
        out = []
        for s in self.snapshots:
            names = sorted(kept & set(self.objects.labels(s.objects)))
            if names:
                out.append((s, names))
        return out

    def _choose(self, ctx: StepContext) -> Action:
        """The Snapshot-or-Frontier choice (one chooser call after the prefilter's)."""
        snapshots = self.prefilter(ctx)
        frontiers = [f for f in self.frontiers if f.glimpse is not None]
        options = [ChoiceOption(f"Frontier {i}", "a region not yet explored", f.glimpse,
                                position=(*f.goal_xy, 0.0)) for i, f in enumerate(frontiers)]  # fmt: skip
        options += [ChoiceOption(f"Snapshot {i}", "objects: " + ", ".join(names), self.frame_views[s.frame])
                    for i, (s, names) in enumerate(snapshots)]  # fmt: skip
        if not options:
            return Action(ActionKind.DONE, StepType.EXPLORED, note="no snapshot or frontier to choose")
        rule = "The question is multiple choice: when you choose a Snapshot, answer with the letter of the " \
            f"correct option ({format_choices(self.task.choices)})." if self.task.choices else ""  # fmt: skip
        prompt = self.prompts.render("three_d_mem_choose", question=self.task.question, answer_rule=rule)
        with ctx.timed("perception"):
            choice = self.chooser.choose(prompt, options, views=[ctx.obs], targets=_targets(ctx),
                                         want_answer=bool(snapshots))  # fmt: skip
        ctx.calls["chooser"] += 1
        ctx.images["chooser"] += 1 + sum(o.view is not None for o in options)  # the ego view and the options'
        order = list(choice.ranking) or ([choice.index] if choice.index is not None else [])
        if choice.index is not None:
            order = [choice.index, *(i for i in order if i != choice.index)]
        note = "" if choice.index is not None else "choice unread; "
        if choice.index is not None and choice.index >= len(frontiers):
            snapshot = snapshots[choice.index - len(frontiers)][0]
            self._target = (snapshot, self._snapshot_goal(ctx, snapshot))
            shown = [ctx.obs, *(o.view for o in options if o.view is not None)]
            self._answer = self._answer_of(ctx, choice, snapshot, options[choice.index].label, shown)
            return self._to_snapshot(ctx)
        for i in order if choice.index is not None else range(len(frontiers)):
            if i >= len(frontiers):
                continue
            f = frontiers[i]
            path = ctx.mapper.plan((ctx.pose.x, ctx.pose.y), f.goal_xy)
            if path is None or path.length_m < 0.3:
                self._ban(f.goal_xy)
                continue
            note += f"Frontier {i} at ({f.goal_xy[0]:.1f}, {f.goal_xy[1]:.1f})"
            return move_along(path, self.agent.max_step_m, StepType.FRONTIER, note=note)
        note += "no frontier to walk to"
        return Action(ActionKind.TURN, StepType.LOOK_AROUND, turn_rad=math.pi / 2, note=note)

    def _snapshot_goal(self, ctx: StepContext, snapshot: Snapshot) -> tuple[float, float]:
        """A floor point ``snapshot_goal_m`` from the snapshot's objects, toward where it was seen."""
        centre = np.mean([self.objects.objects[o].xy for o in snapshot.objects], axis=0)
        seen_from = self.frame_views[snapshot.frame].T_world_camera[:2, 3]
        d = seen_from - centre
        n = float(np.hypot(*d))
        goal = seen_from if n <= self.config.snapshot_goal_m else centre + d / n * self.config.snapshot_goal_m
        xy = (float(goal[0]), float(goal[1]))
        return ctx.mapper.snap_to_reachable(xy) or xy

    def _to_snapshot(self, ctx: StepContext) -> Action:
        """Walk toward the chosen snapshot; stop on reaching it (or where no step gets nearer)."""
        _, goal = self._target
        here = (ctx.pose.x, ctx.pose.y)
        last = self._last
        stuck = last is not None and last[0] == "snapshot" and math.dist(last[2], here) < 0.05
        if math.dist(here, goal) <= self.config.arrive_m or stuck:
            return Action(ActionKind.STOP, SNAPSHOT_STEP, note="reached the chosen snapshot" if not stuck
                          else "no step gets nearer the chosen snapshot")  # fmt: skip
        path = ctx.mapper.plan(here, goal)
        if path is None:  # no path in the map: straight toward it, as the original
            f = min(1.0, self.agent.max_step_m / max(math.dist(here, goal), 1e-9))
            end = (here[0] + f * (goal[0] - here[0]), here[1] + f * (goal[1] - here[1]))
            return Action(ActionKind.MOVE, SNAPSHOT_STEP, end, legs_xy=np.array([end]), note="straight on")
        return move_along(path, self.agent.max_step_m, SNAPSHOT_STEP, note="to the chosen snapshot")

    def _answer_of(self, ctx: StepContext, choice: Choice, snapshot: Snapshot, label: str,
                   shown: Sequence[Observation]) -> AnswerResult:  # fmt: skip
        """The answer given with the snapshot (a letter through the adapter for multiple choice);
        when the text gives none, the reasoner's from the images the choice was made on (the ego
        view, the snapshots and glimpses shown, the chosen one first), as the original writes its
        answer seeing them all. A text that mentions a snapshot breaks the prompt's rule: it is
        the chooser's reason, not an answer."""
        text = choice.answer.strip()
        if "snapshot" in text.lower():
            pass
        elif self.task.choices:
            letter = letter_of(text, self.task.choices)
            if letter is not None:
                return AnswerResult(letter, reasoning=f"{label}: {text}", raw=text)
        elif text:
            return AnswerResult(text, reasoning=f"{label}: {text}", raw=text)
        chosen = self.frame_views[snapshot.frame]
        views = [chosen, *(v for v in shown if v is not chosen)]
        items = [MemoryItem(0, k, v, 1.0, 1.0, 1.0) for k, v in enumerate(views)]
        with ctx.timed("reasoning"):
            r = self.reasoner.answer(self.task, ctx.parsed, items, self.agent.chain_of_thought)
        ctx.calls["answer"] += 1
        ctx.images["answer"] += len(items)
        why = f"{label} chosen; its text gave no answer ({text[:200]!r}): read from the {len(views)} images. "
        return AnswerResult(r.answer, reasoning=why + r.reasoning, raw=r.raw)

    def _question(self) -> str:
        return self.task.question + (f" ({format_choices(self.task.choices)})" if self.task.choices else "")


def kept_indices(choice: Choice, k: int) -> list[int]:
    """A subset choice: the top ``k`` of the ranking (the index alone without one); options the
    chooser gives probability 0 are left out unless it gives every option the same."""
    order = list(choice.ranking) or ([choice.index] if choice.index is not None else [])
    p = choice.probabilities
    if p and len(set(p)) > 1:
        order = [i for i in order if p[i] > 0]
    return order[:k]


def _targets(ctx: StepContext) -> list[str]:
    return [t.text for t in ctx.parsed.targets]


def _bearing(here: tuple[float, float], to: tuple[float, float]) -> float:
    return math.atan2(to[1] - here[1], to[0] - here[0])


def build_three_d_mem(config: FastEQAConfig, perception: Perception) -> ThreeDMemPolicy:
    """Registered as ``3d-mem``: the detector and chooser roles (the reasoner only to read an
    answer the chooser's text does not give), the shared map and planner."""
    return ThreeDMemPolicy(
        config.agent.three_d_mem,
        config.agent,
        perception.require("chooser"),
        perception.require("detector"),
        perception.reasoner,
        PromptSet(config.perception.prompt_set),
    )
