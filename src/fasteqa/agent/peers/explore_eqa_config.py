"""Configuration of the Explore-EQA baseline policy (``agent.explore_eqa``).

Defaults follow Explore-EQA's released configuration (Ren et al. 2024, "Explore until Confident"):
the frontier weight is exp(unexplored / 0.2) · exp(unoccupied / 2) · exp(value / 0.5) ·
exp(value ahead / 0.5) · exp(-distance / 10 m), the value map is smoothed with σ = 5 cells
(0.5 m), and the first 2 steps ignore the value map. Prompt points: up to 3 lettered points on the
view (at least 2), the chooser's letter probabilities · n / 3 (LSV) times exp(p_yes / 0.5) / 3
(GSV), written on 1 m discs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fasteqa.config import ConfigError, check_choice, check_count, check_positive, check_range
from fasteqa.mapping.value_map import VALUE_UPDATES
from fasteqa.perception.base import VIEW_ROLES

VALUE_SOURCES = ("prompt_points", "projection")
"""The values of ``ExploreEQAConfig.values``."""


@dataclass(frozen=True)
class PromptPointsConfig:
    """Explore-EQA's prompt points (``agent.peers.prompt_points``): lettered points on the current
    view toward the reachable frontiers, scored by the chooser (LSV) and a "worth exploring"
    p(yes) (GSV), written into the value map on discs."""

    max_points: int = 3
    """Most points drawn on one view (Explore-EQA: 3); LSV = p(letter) · n / max_points."""
    min_points: int = 2
    """Views with fewer points are not scored (no LSV, no GSV, nothing written)."""
    max_distance_m: float = 3.0
    """A point lies on the planned path toward its frontier, at most this far along it (one step)."""
    min_distance_m: float = 0.5
    """Points nearer the agent than this (a frontier at its feet) are left out."""
    min_separation_m: float = 1.0
    """Points closer than this to one already kept are left out (Explore-EQA's 1 m clusters)."""
    disc_radius_m: float = 1.0
    """Each point's value is written on the map cells within this radius of it."""
    circle_radius_px: int = 18
    """Radius of the drawn disc (Explore-EQA: 18 px); points nearer the border are left out."""
    occlusion_tolerance_m: float = 0.3
    """A point whose pixel shows something this much nearer than the point is hidden: left out."""
    free_space_points: bool = False
    """A view showing fewer than ``min_points`` frontier directions is filled up to ``min_points``
    with reachable floor it shows (Explore-EQA takes its points from the free space in view).
    Off: on 20 tuning questions (seeds 31500-31509) it answered one question fewer with both
    explore-eqa and fine-eqa (ORACLE)."""
    gsv_temperature: float = 0.5
    """GSV = exp(p_yes / this) / ``gsv_factor`` (Explore-EQA's gsv_T)."""
    gsv_factor: float = 3.0
    """See ``gsv_temperature`` (Explore-EQA's gsv_F)."""

    def __post_init__(self) -> None:
        p = "prompt_points"
        check_count(f"{p}.max_points", self.max_points)
        check_count(f"{p}.min_points", self.min_points)
        if self.min_points > self.max_points:
            raise ConfigError(
                f"{p}.min_points must be <= max_points, got {self.min_points} > {self.max_points}"
            )
        if self.max_points > 8:
            raise ConfigError(f"{p}.max_points must be <= 8 (letters A-H), got {self.max_points}")
        check_count(f"{p}.circle_radius_px", self.circle_radius_px, 3)
        for name in ("max_distance_m", "min_separation_m", "disc_radius_m", "gsv_temperature", "gsv_factor"):
            check_positive(f"{p}.{name}", getattr(self, name))
        check_range(f"{p}.min_distance_m", self.min_distance_m, 0.0, self.max_distance_m)
        check_range(f"{p}.occlusion_tolerance_m", self.occlusion_tolerance_m, 0.0, 10.0)


@dataclass(frozen=True)
class ExploreEQAConfig:
    """Value-weighted frontier sampling and confidence stopping (the ``explore-eqa`` policy)."""

    unexplored_temperature: float = 0.2
    """Frontier weight term exp(u / this), u the share of unexplored cells ahead of the frontier
    (along its normal into unexplored space, ``unexplored_check_m`` long)."""
    unoccupied_temperature: float = 2.0
    """Term exp(f / this), f the share of observed free cells ahead (``unoccupied_check_m``)."""
    value_temperature: float = 0.5
    """Term exp(v / this), v the smoothed value map at the frontier."""
    value_direction_temperature: float = 0.5
    """Term exp(v̄ / this), v̄ the mean non-zero smoothed value ahead (``value_check_m``)."""
    distance_temperature_m: float = 10.0
    """Term exp(-d / this), d the straight-line distance from the agent to the frontier, metres."""
    unexplored_check_m: float = 3.0
    """Length of the ray ahead of a frontier over which unexplored cells are counted, metres."""
    unoccupied_check_m: float = 1.0
    """Length of the ray over which free cells are counted, metres."""
    value_check_m: float = 3.0
    """Length of the ray over which the value ahead is averaged, metres."""
    value_smoothing_m: float = 0.5
    """σ of the Gaussian that smooths the value map before frontiers read it, metres (0: none)."""
    value_update: str = "mean"
    """How a cell accumulates the values of the views that saw it: ``mean`` (running mean, as
    Explore-EQA) or ``max``."""
    value_max_depth_m: float = 5.0
    """A view's value is projected onto the cells its depth pixels hit up to this depth, metres."""
    value_free_steps: int = 2
    """The first exploration steps sample frontiers without the value terms (the map is empty)."""
    commit: bool = True
    """Keep walking to the sampled frontier until it is reached or stops bordering unexplored space
    (False: sample again every step)."""
    stop_confidence: float = 0.5
    """Stop when the stop decider's confidence reaches this (decider without a confidence: its
    yes / no)."""
    stop_every_step: bool = True
    """Ask the stop decider at every exploration step, as Explore-EQA checks its confidence at
    every step (False: only when the memory gains a well-scored view, as fast-eqa)."""
    values: str = "prompt_points"
    """What fills the value map: ``prompt_points`` (Explore-EQA's: lettered points toward the
    frontiers, LSV x GSV on discs; needs the ``chooser`` role) or ``projection`` (each view's
    p(yes) on every cell it sees; the only mode before prompt points existed, so a saved config
    without this field means it)."""
    prompt_points: PromptPointsConfig = field(default_factory=PromptPointsConfig)
    """The prompt points (``values`` = ``prompt_points``)."""
    view_roles: tuple[str, ...] = ("question_relevance",)
    """The per-view roles the loop runs on every view (``Policy.senses``; room_classifier,
    target_relevance, question_relevance). Explore-EQA scores each view with 4 single-token VLM
    calls (answer, confidence, LSV, GSV): here question relevance (the memory's score, p(yes)
    alone), the stop decider's confidence, and the prompt points' chooser and GSV;
    ``("target_relevance",)`` makes as many calls and answered 5 more of 51 held-out questions
    (ORACLE; docs/deviations.md). A saved config without this field had all three (the memory
    scored as fast-eqa's)."""

    def __post_init__(self) -> None:
        for name in (
            "unexplored_temperature",
            "unoccupied_temperature",
            "value_temperature",
            "value_direction_temperature",
            "distance_temperature_m",
            "unexplored_check_m",
            "unoccupied_check_m",
            "value_check_m",
            "value_max_depth_m",
        ):
            check_positive(f"agent.explore_eqa.{name}", getattr(self, name))
        check_range("agent.explore_eqa.value_smoothing_m", self.value_smoothing_m, 0.0, 10.0)
        check_choice("agent.explore_eqa.value_update", self.value_update, VALUE_UPDATES)
        if (
            isinstance(self.value_free_steps, bool)
            or not isinstance(self.value_free_steps, int)
            or (self.value_free_steps < 0)
        ):
            raise ConfigError(
                f"agent.explore_eqa.value_free_steps must be an integer >= 0, got {self.value_free_steps!r}"
            )
        check_range("agent.explore_eqa.stop_confidence", self.stop_confidence, 0.0, 1.0)
        check_choice("agent.explore_eqa.values", self.values, VALUE_SOURCES)
        unknown = [r for r in self.view_roles if r not in VIEW_ROLES]
        if unknown or isinstance(self.view_roles, str):
            raise ConfigError(
                f"agent.explore_eqa.view_roles must name roles of {', '.join(VIEW_ROLES)}, "
                f"got {self.view_roles!r}"
            )
        if self.values == "projection" and "question_relevance" not in self.view_roles:
            raise ConfigError(
                "agent.explore_eqa.values 'projection' projects each view's question relevance: "
                f"view_roles must include question_relevance, got {self.view_roles!r}"
            )
