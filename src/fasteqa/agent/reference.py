"""The reference preset: every point where fasteqa's defaults differ from FAST-EQA's released
code, as (config field, reference value) pairs, and the one-field presets of the deviations
table (``fasteqa ablate --suite deviations``). README "Deviations from the reference code" gives
each field's paper value, reference value, our default, why, and its measured effect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Deviation:
    field: str
    """Dotted config field."""
    reference: Any
    """The reference code's value (or behaviour, as this field's value)."""
    slug: str
    """Name of its one-field preset: ``dev-<slug>``."""

    @property
    def preset(self) -> str:
        return f"dev-{self.slug}"


DEVIATIONS: tuple[Deviation, ...] = (
    # doorway queue
    Deviation("mapping.doorway_score_units", "voxels", "doorway-score-units"),
    Deviation("mapping.unexplored_weight", 3.0, "unexplored-weight"),
    Deviation("agent.doorway_commit", True, "doorway-commit"),
    Deviation("mapping.doorway_delta_m", 0.5, "doorway-delta"),
    Deviation("mapping.doorway_min_width_m", 0.0, "doorway-min-width"),
    Deviation("mapping.doorway_max_depth_m", None, "doorway-max-depth"),
    Deviation("mapping.lintel_band_m", None, "lintel"),
    Deviation("mapping.min_doorway_cluster_cells", 1, "doorway-min-cells"),
    Deviation("agent.doorway_leads_somewhere", False, "leads-somewhere"),
    Deviation("agent.room_prior_weight", 0.0, "room-prior"),
    Deviation("agent.doorway_distance_weight", 0.0, "doorway-distance"),
    # frontier fallback
    Deviation("agent.frontier_fallback", "weighted", "frontier-fallback"),
    # room-entry heatmap
    Deviation("agent.heatmap_normalize", True, "heatmap-normalize"),
    Deviation("agent.heatmap_morph_px", 10, "heatmap-morph"),
    Deviation("agent.heatmap_min_area_px", 500, "heatmap-min-area"),
    Deviation("agent.heatmap_depth", "centroid", "heatmap-depth"),
    Deviation("agent.heatmap_inside_rule", False, "inside-rule"),
    Deviation("agent.look_min_gain_m2", 0.0, "look-gain"),
    # stop query, map, memory
    Deviation("agent.stop_query", "local", "stop-query"),
    Deviation("mapping.integrate_max_depth_m", None, "integrate-depth"),
    Deviation("mapping.truncation_voxels", 5, "truncation"),
    Deviation("mapping.walked_clearance_m", 0.0, "walked"),
    Deviation("mapping.frontier_unknown", False, "frontier-unknown"),
    Deviation("mapping.explored_rows_fraction", 0.4, "explored-rows"),
    Deviation("mapping.explored_cols_fraction", 0.5, "explored-cols"),
    Deviation("agent.memory.dedup", False, "memory-dedup"),
    Deviation("agent.blocked_retries", 1, "blocked-retries"),
    Deviation("agent.explored_second_looks", 0, "second-looks"),
    # prompts (model backends only: the semantic backend reads no prompt)
    Deviation("perception.prompt_set", "reference", "prompt-set"),
)
"""Fields whose default differs from the reference code, in the README table's order. The
early-stop guard (``agent.stop_guard_min_score``) and ``agent.stop_skip_unchanged`` are off, the
reference behaviour, until measured (docs/deviations.md, "Candidate deviations"): one flipped
joins this list."""

SHARED: dict[str, Any] = {
    "agent.spin_views": 3,
    "agent.spin_counts_as_steps": True,
    "agent.budget_area": "bbox",
    "agent.heatmap_threshold": 0.75,
    "agent.frontier_hysteresis": 0.0,
}
"""Reference behaviour that is already our default (the step accounting, the heatmap threshold,
no frontier hysteresis): pinned in the preset so that it stays the reference whatever the
defaults become."""

REFERENCE_OVERRIDES: dict[str, Any] = {**{d.field: d.reference for d in DEVIATIONS}, **SHARED}
"""The ``reference`` preset's overrides."""
