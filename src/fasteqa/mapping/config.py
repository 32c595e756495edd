"""Configuration of the mapping and exploration core (TSDF, 2D maps, doorways, frontiers, paths).

Defaults start from the reference research code (Explore-EQA / FAST-EQA): 0.1 m voxels, free space
at 0.4 m above the floor, DBSCAN eps 5 voxels and min_samples 3, steps of 3 m. Where ours differ
(truncation, the "explored" image window, the doorway filters, ...), the field's docstring says so
and ``fasteqa.agent.reference.DEVIATIONS`` lists the reference value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fasteqa.config import check_bool, check_choice, check_positive, check_range
from fasteqa.errors import ConfigError

DOORWAY_SCORE_UNITS = ("m", "voxels")
"""The values of ``MappingConfig.doorway_score_units``."""


@dataclass(frozen=True)
class MappingConfig:
    """Every threshold of the mapper; heights are metres above the floor (the lowest z bound)."""

    voxel_size_m: float = 0.1
    """Edge length of a TSDF voxel and of a 2D map cell, metres."""
    truncation_voxels: int = 3
    """TSDF truncation distance in voxels (the signed distance is clipped to ±this). Ours 3; the
    reference code's 5 (0.5 m) puts negative values up to 0.5 m behind a 0.1 m wall, into the next
    room, where they make its floor occupied until it is seen from inside: a 1.2 m hallway next to
    a room the agent stood in can close in the map."""
    integrate_max_depth_m: float | None = 5.0
    """Depth beyond this is ignored when integrating (as are 0, NaN and inf); None: no cap. Ours:
    far depth is noisy on real sensors and a 5 m cap keeps the frustum (and the integration time)
    bounded. The reference code integrates every positive depth (no cap; None here)."""
    explored_max_depth_m: float = 3.5
    """A voxel counts as explored only when it lies closer than this to the camera (z-depth)."""
    explored_rows_fraction: float = 0.6
    """Only the lowest this fraction of image rows marks space as explored. The reference code
    uses 0.4 (with 0.5 of the columns); with one view per step that leaves unexplored pockets in
    rooms already seen, and the agent spends its budget on them (benchmarks/agent_acceptance.py
    measured about +12 success-rate points for 0.6 / 1.0 on procedural houses)."""
    explored_cols_fraction: float = 1.0
    """Only the middle this fraction of image columns marks space as explored (reference: 0.5)."""
    free_height_m: float = 0.4
    """Height of the slice on which free space is decided (and the height of the 2D maps)."""
    floor_clearance_m: float = 0.2
    """Surfaces below this height are floor ("ground below"); obstacles start above it."""
    obstacle_max_height_m: float = 1.6
    """Observed surfaces between floor_clearance_m and this height make a cell occupied."""
    floor_margin_m: float = 0.2
    """The volume extends this far below the floor so that the floor surface is inside it."""
    agent_radius_m: float = 0.3
    """Cells closer than this to a non-free cell are not "safe" (planning avoids them)."""
    init_clearance_m: float = 0.5
    """Radius of the disc around the first agent position that counts as free (the agent's own
    footprint is never seen by its camera)."""
    walked_clearance_m: float = 0.15
    """Cells within this of the path the agent has walked count as free whatever the volume says:
    its body was there. A door the map later closes (projective TSDF values behind a jamb seen at a
    grazing angle) stays open behind the agent. Keep it at most the agent's body radius; 0: off
    (the reference)."""
    unsafe_cost: float = 10.0
    """Path cost multiplier of a reachable cell that is not safe (close to an obstacle)."""
    doorway_delta_m: float = 0.6
    """Doorway test distance Δ: a free cell with occupied cells within Δ on both sides along x, or
    on both sides along y, is a narrow-opening candidate (paper eq. 1), so gaps up to 2Δ wide are
    found. The paper gives no value; the reference code tests ±5 voxels (0.5 m). 0.6 m also finds
    the 1.0-1.1 m doors of the procedural houses."""
    doorway_min_width_m: float = 0.4
    """Gaps narrower than this are not doorways (notches in jagged walls); 0 disables the filter.
    Ours: the reference code has no width filter (0)."""
    doorway_max_depth_m: float | None = 1.3
    """A doorway gap may be at most this deep (across its wall); longer narrow runs are corridors
    and are not doorway candidates (their ends and side doors still are). Gaps bounded along x
    and along y are then clustered apart. None disables the filter and clusters all candidates
    together in one DBSCAN, as the reference code does. Ours: the reference has no depth
    filter."""
    lintel_band_m: tuple[float, float] | None = (1.9, 2.5)
    """Heights (min, max) where a doorway has wall above it (a lintel). A cluster whose cells have
    that band observed and empty (free space above, as between furniture) is not a doorway;
    unobserved bands are given the benefit of the doubt. None disables the test. Ours: the
    reference code has no lintel test (None)."""
    lintel_min_solid: float = 0.1
    """The share of a cluster's observed lintel band that must hold a surface for it to stay a
    doorway candidate (``lintel_band_m``); below it the band counts as empty and the cluster is
    dropped. benchmarks/lintel_rejections.py measures how often clusters at real doors fall
    below it: at 0.2 (the hard-coded value before) 4.3 % of the observed checks at doors
    (primitive houses 8000-8011) and 7.4 % (furnished 8000-8007), at 0.1 3.7 % and 2.2 %, while
    81 % / 80 % of the checks elsewhere are still rejected (88 % / 86 % at 0.2). On 60 held-out
    questions (houses 8500-8519, semantic perception, an oracle) SR stayed 98.0, E_path went
    62.8 -> 63.2, normalized steps 0.332 -> 0.341."""
    dbscan_eps_voxels: float = 5.0
    """DBSCAN neighbourhood radius for doorway candidates, in cells (Euclidean, inclusive)."""
    dbscan_min_samples: int = 3
    """DBSCAN core-point threshold: candidates within eps (the point itself included)."""
    min_doorway_cluster_cells: int = 6
    """Doorway clusters with fewer cells are dropped (jagged wall cells fire the test too). Ours:
    the reference code keeps every DBSCAN cluster (1; min_samples 3 already drops lone cells)."""
    min_frontier_cluster_cells: int = 5
    """Frontier clusters with fewer cells are dropped."""
    frontier_unknown: bool = True
    """Cells flagged explored but never seen free or occupied (floor beyond an opening seen at a
    slant, where the "explored" rule marks the column from voxels near the camera ray) count as
    unexplored for frontiers, so the reachable floor next to them is a frontier. Ours; the
    reference's frontiers border unexplored cells only (False): an opening whose far side is
    flagged explored but unknown offers no goal."""
    unexplored_weight: float = 1.0
    """Weight of (1 - explored fraction of the 7x7 patch) in the doorway score. The reference
    code's HM-EQA configuration uses 3 (``planner.unexp_w``); the paper gives no value."""
    span_weight: float = 0.5
    """Weight of the cluster span (largest extent, in ``doorway_score_units``) in the doorway
    score (the reference's 0.5)."""
    doorway_score_units: str = "m"
    """Units of the span and of the distance to the nearest visited place in the doorway score:
    "m" (metres, ours: the terms stay comparable with size/max_size and the unexplored share
    whatever the voxel size) or "voxels" (cells, as the reference code scores its clusters)."""
    frontier_max_cluster_cells: int = 40
    """Frontier components with more cells are split into arcs of at most this many cells."""
    frontier_distance_weight: float = 0.5
    """Frontier score = size/max_size - this · distance/max_distance (distance from the agent)."""
    visited_radius_m: float = 1.0
    """Doorways and frontiers whose centre lies within this of a visited point are done."""
    snap_radius_m: float = 1.0
    """Cluster centres are snapped to a reachable cell at most this far away, or dropped."""
    map_height_m: float = 3.0
    """Height above the floor that the agent's own map covers (``Mapper.around``)."""
    grow_step_m: float = 4.0
    """``Mapper.around`` maps grow when a view reaches beyond them: by what the view needs plus
    this much on that side (fewer, larger reallocations)."""
    plan_window_margin_m: float = 3.0
    """A* first searches the box around start and goal grown by this; then the whole map."""

    def __post_init__(self) -> None:
        check_positive("mapping.voxel_size_m", self.voxel_size_m)
        if int(self.truncation_voxels) != self.truncation_voxels or self.truncation_voxels < 1:
            raise ConfigError(
                f"mapping.truncation_voxels must be an integer >= 1, got {self.truncation_voxels!r}")
        if self.integrate_max_depth_m is not None:
            check_positive("mapping.integrate_max_depth_m", self.integrate_max_depth_m)
        check_positive("mapping.explored_max_depth_m", self.explored_max_depth_m)
        check_range("mapping.explored_rows_fraction", self.explored_rows_fraction, 0.0, 1.0)
        check_range("mapping.explored_cols_fraction", self.explored_cols_fraction, 0.0, 1.0)
        check_positive("mapping.free_height_m", self.free_height_m)
        check_positive("mapping.floor_clearance_m", self.floor_clearance_m)
        if not self.floor_clearance_m < self.free_height_m <= self.obstacle_max_height_m:
            raise ConfigError(
                "mapping heights must satisfy floor_clearance_m < free_height_m <= obstacle_max_height_m, "
                f"got {self.floor_clearance_m!r}, {self.free_height_m!r}, {self.obstacle_max_height_m!r}"
            )
        check_positive("mapping.floor_margin_m", self.floor_margin_m)
        check_range("mapping.agent_radius_m", self.agent_radius_m, 0.0, 5.0)
        check_range("mapping.init_clearance_m", self.init_clearance_m, 0.0, 10.0)
        check_range("mapping.walked_clearance_m", self.walked_clearance_m, 0.0, 1.0)
        check_range("mapping.unsafe_cost", self.unsafe_cost, 1.0, 1e6)
        check_positive("mapping.doorway_delta_m", self.doorway_delta_m)
        if self.doorway_delta_m < self.voxel_size_m:
            raise ConfigError(
                f"mapping.doorway_delta_m must be >= voxel_size_m ({self.voxel_size_m}), "
                f"got {self.doorway_delta_m!r}"
            )
        if self.doorway_max_depth_m is not None:
            check_positive("mapping.doorway_max_depth_m", self.doorway_max_depth_m)
        check_choice("mapping.doorway_score_units", self.doorway_score_units, DOORWAY_SCORE_UNITS)
        check_range("mapping.doorway_min_width_m", self.doorway_min_width_m, 0.0, 2 * self.doorway_delta_m)
        if self.lintel_band_m is not None:
            try:
                lo, hi = (float(v) for v in self.lintel_band_m)
            except (TypeError, ValueError) as e:
                raise ConfigError("mapping.lintel_band_m must be (min, max) or None, "
                                  f"got {self.lintel_band_m!r}") from e
            object.__setattr__(self, "lintel_band_m", (lo, hi))  # JSON configs give a list
            if not 0 < lo < hi:
                raise ConfigError("mapping.lintel_band_m must be (min, max) with 0 < min < max, "
                                  f"got {self.lintel_band_m!r}")
        check_range("mapping.lintel_min_solid", self.lintel_min_solid, 0.0, 1.0)
        check_positive("mapping.dbscan_eps_voxels", self.dbscan_eps_voxels)
        if self.dbscan_eps_voxels > 50:
            raise ConfigError(f"mapping.dbscan_eps_voxels must be <= 50, got {self.dbscan_eps_voxels!r}")
        for name in ("dbscan_min_samples", "min_doorway_cluster_cells", "min_frontier_cluster_cells",
                     "frontier_max_cluster_cells"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ConfigError(f"mapping.{name} must be an integer >= 1, got {value!r}")
        for name in ("unexplored_weight", "span_weight", "frontier_distance_weight"):
            check_range(f"mapping.{name}", getattr(self, name), 0.0, 1e6)
        check_bool("mapping.frontier_unknown", self.frontier_unknown)
        check_positive("mapping.visited_radius_m", self.visited_radius_m)
        check_positive("mapping.snap_radius_m", self.snap_radius_m)
        check_positive("mapping.map_height_m", self.map_height_m)
        check_range("mapping.grow_step_m", self.grow_step_m, 0.0, 1e3)
        check_range("mapping.plan_window_margin_m", self.plan_window_margin_m, 0.0, 1e6)

    @property
    def integrate_depth_cap_m(self) -> float:
        """``integrate_max_depth_m``, infinite when there is no cap."""
        return math.inf if self.integrate_max_depth_m is None else float(self.integrate_max_depth_m)

    @property
    def truncation_m(self) -> float:
        return self.truncation_voxels * self.voxel_size_m
