"""Configuration of the agent loop and its bounded memory."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from fasteqa.agent.peers.explore_eqa_config import ExploreEQAConfig
from fasteqa.agent.peers.fine_eqa_config import FineEQAConfig
from fasteqa.agent.peers.three_d_mem_config import ThreeDMemConfig
from fasteqa.config import ConfigError, check_bool, check_choice, check_positive, check_range

BUDGET_AREAS = ("bbox", "navigable")
"""The values of ``AgentConfig.budget_area``."""
FRONTIER_FALLBACKS = ("scored", "weighted")
"""The values of ``AgentConfig.frontier_fallback``."""
HEATMAP_DEPTHS = ("median", "centroid")
"""The values of ``AgentConfig.heatmap_depth``."""
STOP_QUERIES = ("memory", "local")
"""The values of ``AgentConfig.stop_query``."""


@dataclass(frozen=True)
class MemoryConfig:
    """Bounded memory: per target the k views with the highest λ·rel_CLIP + (1-λ)·p_VLM(yes)."""

    k: int = 3
    """Views kept per target (paper: 3)."""
    lam: float = 0.7
    """λ, the weight of target relevance (CLIP role) against question relevance (VLM p(yes))."""
    downsample: int = 1
    """Kept views are stored at 1/downsample of the camera resolution (1: the observation's own
    resolution, what the stop and answer prompts of a model reasoner then see, as in the paper)."""
    dedup: bool = True
    """Near-identical views (``dedup_distance_m``, ``dedup_yaw_deg``) count once: only the better
    one is kept, so the k views per target show k different places (ours). The reference code
    keeps every view and re-sorts them all (False; the same top k when no two are alike)."""
    dedup_distance_m: float = 0.5
    """Two views closer than this and ..."""
    dedup_yaw_deg: float = 25.0
    """... facing within this angle are near-identical: only the better one is kept."""

    def __post_init__(self) -> None:
        if isinstance(self.k, bool) or not isinstance(self.k, int) or self.k < 1:
            raise ConfigError(f"agent.memory.k must be an integer >= 1, got {self.k!r}")
        check_range("agent.memory.lam", self.lam, 0.0, 1.0)
        check_bool("agent.memory.dedup", self.dedup)
        if not isinstance(self.downsample, int) or self.downsample < 1:
            raise ConfigError(f"agent.memory.downsample must be an integer >= 1, got {self.downsample!r}")
        check_range("agent.memory.dedup_distance_m", self.dedup_distance_m, 0.0, 100.0)
        check_range("agent.memory.dedup_yaw_deg", self.dedup_yaw_deg, 0.0, 180.0)


@dataclass(frozen=True)
class AgentConfig:
    """The exploration loop (paper §4) and its reference-code defaults."""

    memory: MemoryConfig = field(default_factory=MemoryConfig)
    """The bounded per-target memory."""
    budget_factor: float = 3.0
    """Step budget = int(sqrt(area in m²) * budget_factor), the area chosen by ``budget_area``."""
    budget_area: str = "bbox"
    """Which area sets the step budget: "bbox" (the bounding box of the storey's navigable space,
    as the reference code's navmesh bounds) or "navigable" (the navigable floor area itself)."""
    max_steps: int | None = None
    """Hard cap on the step budget (None: only the formula)."""
    max_step_m: float = 3.0
    """Longest translation of one step, metres."""
    spin_views: int = 3
    """Views of the initial 360° spin that seeds the map, evenly spaced (the reference: 3, 120°
    apart; 0 disables it)."""
    spin_counts_as_steps: bool = True
    """The spin views count toward the step budget and the stop decider is asked after each, as
    on an exploration step (the reference's accounting); False: free views, no stop check."""
    doorway_frontiers: bool = True
    """Global exploration heads for narrow openings first (False: plain frontiers)."""
    local_relevance: bool = True
    """Walk toward relevant rooms seen from outside and spin inside them (FAST-EQA's local step)."""
    doorway_commit: bool = False
    """Keep walking to the chosen doorway until it is reached (or unreachable), as the reference
    code keeps its ``current_target``; False re-ranks the doorway queue every step (ours: an
    opening seen on the way that scores higher is taken at once)."""
    doorway_leads_somewhere: bool = True
    """Skip doorways with little unexplored space around them (under 15 % of the 3 m square):
    openings between rooms already seen all round (ours; the reference has no such filter)."""
    frontier_fallback: str = "scored"
    """Frontier goals when no doorway is left: "scored" (deterministic, best size/max_size -
    ``mapping.frontier_distance_weight`` · distance/max_distance first; ours) or "weighted"
    (Explore-EQA's weighted random frontier sampling with ``agent.explore_eqa``'s weights and no
    value terms, seeded per episode and kept until reached: the reference code falls back to
    Explore-EQA's planner, whose semantic value map FAST-EQA never fills). "weighted" ends more
    episodes "explored" with floor left unseen (README deviations table)."""
    local_fraction: float = 0.6
    """Fraction of the way walked toward the back-projected room centroid."""
    heatmap_threshold: float = 0.75
    """Room heatmap threshold before the largest contour is taken: the reference code's 0.75 (it
    applies it after min-max normalisation, ``heatmap_normalize``; ours thresholds the backend's
    heatmap as it is). Was 0.5: 0.75 scored better on two procedural sets (README deviations)."""
    heatmap_normalize: bool = False
    """Min-max normalise the room heatmap to [0, 1] before thresholding, as the reference code
    does (ours: the backends' heatmaps are already in [0, 1])."""
    heatmap_morph_px: int = 0
    """Side of the square kernel of a morphological opening then closing of the thresholded
    heatmap, pixels (0: none, ours; the reference: 10)."""
    heatmap_min_area_px: int = 0
    """Blobs of at most this many pixels are ignored before the largest is taken (0: none, ours;
    the reference: contours of area > 500 px)."""
    heatmap_depth: str = "median"
    """The depth that back-projects the blob's centre: "median" (the blob's median depth, with
    the blob pixel nearest the centroid; ours, robust to one bad pixel) or "centroid" (the depth
    at the centroid pixel itself, as the reference; no goal where that depth is invalid)."""
    heatmap_inside_rule: bool = True
    """Also count the agent as inside a relevant room when the room's heatmap covers
    ``inside_fraction`` of the view's lower centre (ours); the reference uses only its
    one-room rule (the room classifier names exactly one room)."""
    min_room_confidence: float = 0.05
    """Room detections below this confidence are ignored."""
    inside_fraction: float = 0.6
    """The agent is inside a room when the room covers this much of the view's lower centre."""
    local_turn_deg: float = 90.0
    """Turn of each in-room look-around."""
    local_max_turns: int = 3
    """In-room turns before the room is marked explored."""
    look_min_gain_m2: float = 0.5
    """In-room look-around: each turn faces the heading whose view would see the most floor not
    yet explored (in line of sight, within ``mapping.explored_max_depth_m``), and the turns end
    early once no heading would see this much (m²). Ours; 0: fixed turns of ``local_turn_deg``
    whatever was seen already (the reference)."""
    local_revisit_m: float = 2.0
    """A room approached or spun in within this distance is not approached again."""
    doorway_distance_weight: float = 0.5
    """Doorway order: the score loses this x (distance from the agent / the farthest opening's),
    so that of two openings alike the nearer is taken first (the frontier score's distance term).
    Ours; 0: the reference score alone, which rewards distance from the places visited and has no
    travel cost."""
    frontier_hysteresis: float = 0.0
    """When no doorway is left, the frontier walked toward on the last global step stays the goal
    while it is still a frontier (a cluster within 0.6 m of it) scoring within this of the best
    (scores are in [-1, 1]), instead of re-ranking every step (the size and distance terms move
    as the map grows and the agent walks). 0: off, the reference and our default: at the
    reference budget it measured neutral on held-out houses; at two thirds of it, 0.2 answered
    3 more of 200 held-out questions (README, "Exploration also differs")."""
    room_prior_weight: float = 2.0
    """Doorway score bonus toward relevant rooms seen from outside: + this / (1 + distance in
    metres from the opening to the nearest such sighting). 0 ranks openings by the reference
    score alone."""
    stop_query: str = "memory"
    """When the stop decider is asked: "memory" (ours: in-room spins, and whenever the memory gains
    a view and its best score reaches ``stop_check_min_score``) or "local" (the reference: only
    during or on the step right after the look-around in a relevant room, and only while the
    current view shows a relevant room; in the initial spin only when exactly one room, a
    relevant one, is in view)."""
    stop_check_min_score: float = 0.5
    """Ask the stop decider outside the in-room spin only when the best memory score reaches this
    (``stop_query`` "memory")."""
    min_steps_before_stop: int = 1
    """Never stop before this many exploration steps."""
    stop_skip_unchanged: bool = False
    """Ask the stop decider only when the memory changed since it was last asked. Today (False)
    it is asked whenever the trigger says so (``stop_query``), e.g. on every turn of an in-room
    look-around, even when no view entered the memory: the prompt then differs from the last one
    only by the current view. True skips those checks (the memory's kept views, their steps and
    scores, are what must have changed)."""
    stop_guard_min_score: float | None = None
    """Early-stop guard against a weak stop decider: a "stop" is accepted only when every target
    has a memory view whose memory score (the perception's own relevance, never ground truth)
    reaches this, or when ``stop_guard_budget_fraction`` of the budget is spent; else the agent
    explores on. None: every "stop" is accepted (ours and the reference so far)."""
    stop_guard_budget_fraction: float = 0.8
    """The share of the step budget after which the guard accepts any "stop"."""
    obstruction_depth_m: float = 0.35
    """A view whose central median depth is below this (or blank) triggers a turn."""
    slide_on_collision: bool = True
    """A move blocked by an obstacle slides along it (tries the leg's x and y components), as
    Habitat's sliding navigation does; False stops at the first collision."""
    bump_radius_m: float = 0.15
    """A blocked move marks a disc of this radius where it bumped as not traversable in the map,
    so that the next paths go round the obstacle the map missed (0 disables it)."""
    blocked_retries: int = 3
    """A goal is dropped after this many blocked moves toward it (the reference drops it at once)."""
    blocked_goal_radius_m: float = 0.3
    """A dropped blocked goal takes the openings and frontiers centred within this distance with
    it (reached goals drop those within ``mapping.visited_radius_m``)."""
    explored_second_looks: int = 2
    """Times per episode that, with no goal and no fallback left, the goals reached are forgotten
    and the map's doorways and frontiers are tried again before the house counts as explored (0:
    declare it at once, as the reference does)."""
    chain_of_thought: bool = True
    """Answer with a chain-of-thought prompt (False for the paper's ablation)."""
    explore_eqa: ExploreEQAConfig = field(default_factory=ExploreEQAConfig)
    """The Explore-EQA baseline (policy ``explore-eqa``): value-weighted frontier sampling and
    confidence stopping; unused by the other policies."""
    fine_eqa: FineEQAConfig = field(default_factory=FineEQAConfig)
    """The Fine-EQA peer (policy ``fine-eqa``): target regions, the region grid and goal points;
    unused by the other policies."""
    three_d_mem: ThreeDMemConfig = field(default_factory=ThreeDMemConfig)
    """The 3D-Mem peer (policy ``3d-mem``): snapshot memory, Snapshot-or-Frontier choice; unused
    by the other policies."""

    def step_budget(self, area_m2: float) -> int:
        """The step budget of an episode: int(sqrt(area) · budget_factor), at least 1, capped by
        ``max_steps`` (the one definition; the runner's progress total uses it too)."""
        budget = max(1, int(math.sqrt(max(area_m2, 0.0)) * self.budget_factor))
        return min(budget, self.max_steps) if self.max_steps else budget

    def budget_area_m2(self, navigable_area_m2: float, navigable_bbox_area_m2: float) -> float:
        """The area ``budget_area`` names, of the two a simulator reports."""
        return navigable_bbox_area_m2 if self.budget_area == "bbox" else navigable_area_m2

    def __post_init__(self) -> None:
        check_positive("agent.budget_factor", self.budget_factor)
        if self.max_steps is not None and (not isinstance(self.max_steps, int) or self.max_steps < 1):
            raise ConfigError(f"agent.max_steps must be None or an integer >= 1, got {self.max_steps!r}")
        check_positive("agent.max_step_m", self.max_step_m)
        if isinstance(self.spin_views, bool) or not isinstance(self.spin_views, int) or self.spin_views < 0:
            raise ConfigError(f"agent.spin_views must be an integer >= 0, got {self.spin_views!r}")
        if not isinstance(self.spin_counts_as_steps, bool):
            raise ConfigError(
                f"agent.spin_counts_as_steps must be true or false, got {self.spin_counts_as_steps!r}"
            )
        if self.budget_area not in BUDGET_AREAS:
            raise ConfigError(
                f"agent.budget_area must be one of {', '.join(BUDGET_AREAS)}, got {self.budget_area!r}"
            )
        check_range("agent.local_fraction", self.local_fraction, 0.0, 1.0)
        for name in ("doorway_commit", "doorway_leads_somewhere", "heatmap_normalize", "heatmap_inside_rule"):
            check_bool(f"agent.{name}", getattr(self, name))
        check_choice("agent.frontier_fallback", self.frontier_fallback, FRONTIER_FALLBACKS)
        check_choice("agent.heatmap_depth", self.heatmap_depth, HEATMAP_DEPTHS)
        check_choice("agent.stop_query", self.stop_query, STOP_QUERIES)
        for name in ("heatmap_morph_px", "heatmap_min_area_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"agent.{name} must be an integer >= 0, got {value!r}")
        check_range("agent.heatmap_threshold", self.heatmap_threshold, 0.0, 1.0)
        check_range("agent.min_room_confidence", self.min_room_confidence, 0.0, 1.0)
        check_range("agent.inside_fraction", self.inside_fraction, 0.0, 1.0)
        check_range("agent.local_turn_deg", self.local_turn_deg, 1.0, 360.0)
        if not isinstance(self.local_max_turns, int) or self.local_max_turns < 0:
            raise ConfigError(f"agent.local_max_turns must be an integer >= 0, got {self.local_max_turns!r}")
        check_range("agent.local_revisit_m", self.local_revisit_m, 0.0, 100.0)
        check_range("agent.look_min_gain_m2", self.look_min_gain_m2, 0.0, 1e6)
        check_range("agent.room_prior_weight", self.room_prior_weight, 0.0, 100.0)
        check_range("agent.doorway_distance_weight", self.doorway_distance_weight, 0.0, 100.0)
        check_range("agent.frontier_hysteresis", self.frontier_hysteresis, 0.0, 2.0)
        check_range("agent.stop_check_min_score", self.stop_check_min_score, 0.0, 1.0)
        check_range("agent.bump_radius_m", self.bump_radius_m, 0.0, 10.0)
        if not isinstance(self.blocked_retries, int) or self.blocked_retries < 1:
            raise ConfigError(f"agent.blocked_retries must be an integer >= 1, got {self.blocked_retries!r}")
        check_range("agent.blocked_goal_radius_m", self.blocked_goal_radius_m, 0.0, 100.0)
        if not isinstance(self.explored_second_looks, int) or self.explored_second_looks < 0:
            raise ConfigError(
                f"agent.explored_second_looks must be an integer >= 0, got {self.explored_second_looks!r}"
            )
        check_range("agent.obstruction_depth_m", self.obstruction_depth_m, 0.0, 10.0)
        check_bool("agent.stop_skip_unchanged", self.stop_skip_unchanged)
        if self.stop_guard_min_score is not None:
            check_range("agent.stop_guard_min_score", self.stop_guard_min_score, 0.0, 1.0)
        check_range("agent.stop_guard_budget_fraction", self.stop_guard_budget_fraction, 0.0, 1.0)
