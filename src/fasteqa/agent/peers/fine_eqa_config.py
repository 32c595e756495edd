"""Configuration of the Fine-EQA peer (``agent.fine_eqa``; EXPRESS-Bench, Jiang et al. 2025).

Defaults from Fine-EQA's released configuration: at most 3 goal points per target region, each
followed by 3 turn steps of 30°; region discs of 1 m, same-region points within 3 m joined; a goal
point within 0.5 m of one visited is not a new candidate. The planner between goal points is
Explore-EQA's (``agent.explore_eqa``) and the prompt points are Explore-EQA's (``prompt_points``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fasteqa.agent.peers.explore_eqa_config import PromptPointsConfig
from fasteqa.config import check_choice, check_count, check_positive, check_range

FINE_EQA_REGIONS = (
    "bathroom",
    "bedroom",
    "kitchen",
    "living room",
    "dining room",
    "hallway",
    "entryway",
    "home office",
    "laundry room",
    "storage room",
    "gym",
    "garage",
    "closet",
    "stairs",
    "balcony",
    "porch",
    "tv room",
    "library",
    "workshop",
    "cloakroom",
)
"""The region vocabulary of the ``fine-eqa`` preset (``perception.room_vocabulary``): 20 regions
from bathroom to cloakroom, as Fine-EQA's region prompt lists them, here the procedural houses'
room types plus eight more HM3D region names; a view none of them names is "unknown"."""

FILLED_POINTS = PromptPointsConfig(free_space_points=True)
"""Fine-EQA's default prompt points (``FineEQAConfig.prompt_points``)."""

REGION_POINTS = ("heatmap", "chooser")
"""The values of ``FineEQAConfig.region_point``."""


@dataclass(frozen=True)
class FineEQAConfig:
    """Target regions, the region grid and the goal-oriented state machine (the ``fine-eqa`` policy)."""

    prompt_points: PromptPointsConfig = field(default_factory=lambda: FILLED_POINTS)
    """The lettered points scored each step (LSV, GSV) and placed into regions. Views showing fewer
    than 2 frontier directions are filled with reachable floor in view (``free_space_points``, as
    the original's points come from the free space in view): at hfov 90 few views show two
    frontier directions (about 5 % of the steps on held-out houses), and without points the goal
    points never come into play (with the fill the goal-point and turn steps are about 15 % of
    all steps on 20 tuning questions, against 2 %)."""
    points_per_region: int = 3
    """Goal points visited per target region before going back to frontier exploration (max_exp)."""
    turn_steps: int = 3
    """Turn steps after each goal point."""
    turn_deg: float = 30.0
    """The turn of one turn step (3 x habitat's 10° in Fine-EQA)."""
    region_disc_m: float = 1.0
    """A point placed in a region marks the region grid within this radius."""
    region_join_m: float = 3.0
    """Points of the same region closer than this are joined by a line of discs."""
    visited_radius_m: float = 0.5
    """A candidate this near a goal point visited before is not offered again."""
    reached_m: float = 0.5
    """A goal point counts as reached this near it."""
    region_point: str = "heatmap"
    """Which prompt point lies in the view's region: ``heatmap`` (the ``room_heatmap`` role sampled
    at the points' pixels, the highest if at least ``region_min_heat``) or ``chooser`` ("which
    letter lies in the {region} area", as Fine-EQA asks its VLM)."""
    region_min_heat: float = 0.5
    """``heatmap``: no point is in the region when the heat at every point is below this."""

    def __post_init__(self) -> None:
        p = "agent.fine_eqa"
        check_count(f"{p}.points_per_region", self.points_per_region)
        check_count(f"{p}.turn_steps", self.turn_steps, 0)
        check_range(f"{p}.turn_deg", self.turn_deg, 1.0, 360.0)
        for name in ("region_disc_m", "reached_m"):
            check_positive(f"{p}.{name}", getattr(self, name))
        check_range(f"{p}.region_join_m", self.region_join_m, 0.0, 100.0)
        check_range(f"{p}.visited_radius_m", self.visited_radius_m, 0.0, 100.0)
        check_choice(f"{p}.region_point", self.region_point, REGION_POINTS)
        check_range(f"{p}.region_min_heat", self.region_min_heat, 0.0, 1.0)
