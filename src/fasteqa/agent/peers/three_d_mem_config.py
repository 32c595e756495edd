"""Configuration of the 3D-Mem peer policy (``agent.three_d_mem``).

Defaults follow 3D-Mem's released configuration (Yang et al., CVPR 2025; its ``eval_aeqa.yaml``
and ConceptGraphs defaults): two side views at ±60° per step and six more on the first step
(seven views spanning ±120°), objects kept within 3.5 m of the camera, snapshots re-clustered
within 4 m of the agent, "explored" meaning seen within 1.7 m of a camera, frontier regions of at
least 20 cells split when they span more than 150° seen from the agent and kept while their
region overlaps the old one with IoU > 0.95, the ten most helpful object classes kept by the
prefilter, snapshot goals 0.75 m from their objects. The step budget (50) and the step length
(1 m) are the preset's ``agent.max_steps`` and ``agent.max_step_m``.
"""

from __future__ import annotations

from dataclasses import dataclass

from fasteqa.config import check_count, check_positive, check_range


@dataclass(frozen=True)
class ThreeDMemConfig:
    """Snapshot memory and Snapshot-or-Frontier choice (the ``3d-mem`` policy)."""

    side_view_deg: float = 60.0
    """Each step looks this far to either side of its heading as well (two extra views)."""
    first_step_views: int = 7
    """Views of the first step, evenly spanning ±``first_step_span_deg`` (the heading included)."""
    first_step_span_deg: float = 120.0
    """Half the span of the first step's views."""
    object_max_distance_m: float = 3.5
    """Detections whose centre lies farther than this from the camera (floor plane) are ignored."""
    min_mask_pixels: int = 50
    """Detections with fewer valid depth pixels than this are ignored."""
    merge_distance_m: float = 0.5
    """A detection without an instance id joins the nearest map object of its class whose centre
    lies within this (3D-Mem matches by overlap and CLIP similarity; there is no CLIP here)."""
    recluster_radius_m: float = 4.0
    """Objects within this of the agent are re-clustered every step (with the new ones and the
    objects of every snapshot holding one of them)."""
    explored_radius_m: float = 1.7
    """A floor cell is explored once a view saw it from at most this far (floor plane)."""
    min_frontier_cells: int = 20
    """Frontier regions smaller than this (cells) are dropped."""
    frontier_max_span_deg: float = 150.0
    """A frontier region spanning more than this seen from the agent is split by bearing."""
    frontier_keep_iou: float = 0.95
    """A frontier region overlapping an old one with IoU above this keeps the old one's glimpse."""
    top_k_classes: int = 10
    """Object classes the prefilter keeps (the chooser's ranking, most helpful first)."""
    snapshot_goal_m: float = 0.75
    """A chosen snapshot is approached to this distance from its objects' centre."""
    arrive_m: float = 0.3
    """The snapshot is reached when the agent stands within this of its goal."""
    image_downsample: int = 2
    """Frames, snapshots and glimpses are kept at 1/this of the camera resolution (the original
    shows 360² images to the model)."""

    def __post_init__(self) -> None:
        p = "agent.three_d_mem"
        check_range(f"{p}.side_view_deg", self.side_view_deg, 1.0, 180.0)
        check_count(f"{p}.first_step_views", self.first_step_views)
        check_range(f"{p}.first_step_span_deg", self.first_step_span_deg, 0.0, 180.0)
        for name in ("object_max_distance_m", "merge_distance_m", "recluster_radius_m", "explored_radius_m",
                     "snapshot_goal_m", "arrive_m"):
            check_positive(f"{p}.{name}", getattr(self, name))
        for name in ("min_mask_pixels", "min_frontier_cells", "top_k_classes", "image_downsample"):
            check_count(f"{p}.{name}", getattr(self, name))
        check_range(f"{p}.frontier_max_span_deg", self.frontier_max_span_deg, 1.0, 360.0)
        check_range(f"{p}.frontier_keep_iou", self.frontier_keep_iou, 0.0, 1.0)
