"""The policy family: exploration policies and the named presets built on them.

A policy is registered by the ``"module:function"`` of its builder, ``(FastEQAConfig, Perception)
-> Policy``; ``FastEQAConfig.policy`` names one. A preset is a named set of config overrides
(``fasteqa eval --preset NAME``). Adding a policy is its module plus one ``register_policy`` line;
adding a preset is one ``register_preset`` line.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from fasteqa.agent.peers.fine_eqa_config import FINE_EQA_REGIONS
from fasteqa.agent.reference import DEVIATIONS, REFERENCE_OVERRIDES
from fasteqa.errors import ConfigError
from fasteqa.registry import Registry, load_target, missing_members

if TYPE_CHECKING:
    from fasteqa.config import FastEQAConfig


@dataclass(frozen=True)
class PolicySpec:
    name: str
    target: str
    """``"module:function"`` of the builder ``(FastEQAConfig, Perception) -> Policy``."""
    help: str = ""
    senses_views: bool = True
    """Whether the loop senses views for it (the per-view roles, ``perception.base.SENSING_ROLES``);
    False (blind): a run of it calls none of them, and lists none among its oracle roles."""
    calls: tuple[str, ...] = ()
    """The on-demand perception roles it calls (``perception.base.ON_DEMAND_ROLES``: chooser,
    detector): a run lists them among its oracle roles when an oracle serves them, and only then."""
    roles: str | None = None
    """``"module:function"`` of ``(FastEQAConfig) -> tuple[str, ...]``: the sensing and on-demand
    roles (``perception.base.SENSING_ROLES``, ``ON_DEMAND_ROLES``) a run of that config calls, for
    a policy whose roles depend on its config (explore-eqa without prompt points calls no chooser);
    the run lists exactly those of them an oracle serves. None: ``senses_views`` and ``calls`` say."""


@dataclass(frozen=True)
class PresetSpec:
    name: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """Dotted config overrides applied to the defaults, e.g. ``{"agent.memory.k": 5}``."""
    help: str = ""
    target: str = "fasteqa.config:FastEQAConfig"
    """The config class the overrides apply to."""


POLICIES: Registry[PolicySpec] = Registry("policy")
PRESETS: Registry[PresetSpec] = Registry("preset")


def register_policy(
    name: str,
    target: str,
    help: str = "",
    replace: bool = False,
    senses_views: bool = True,
    calls: tuple[str, ...] = (),
    roles: str | None = None,
) -> PolicySpec:
    from fasteqa.perception.base import ON_DEMAND_ROLES

    unknown = [r for r in calls if r not in ON_DEMAND_ROLES]
    if unknown or isinstance(calls, str):
        raise ConfigError(
            f"policy {name!r}: calls must name on-demand roles ({', '.join(ON_DEMAND_ROLES)}), got {calls!r}"
        )
    spec = PolicySpec(name, target, help, senses_views, tuple(calls), roles)
    return POLICIES.register(spec, replace=replace)


def register_preset(name: str, help: str = "", replace: bool = False, **overrides: Any) -> PresetSpec:
    return PRESETS.register(PresetSpec(name, dict(overrides), help), replace=replace)


def get_preset(name: str) -> FastEQAConfig:
    """The config of preset ``name``; ConfigError listing the valid names otherwise."""
    spec = PRESETS.get(name)
    config = load_target(spec.target)()
    return config.with_overrides(spec.overrides) if spec.overrides else config


def build_policy(config: FastEQAConfig, perception: Any) -> Any:
    """The policy ``config.policy`` names, with its strategies injected; checked
    (``check_policy``), so that a policy missing a member fails here, not mid-episode."""
    policy = POLICIES.load(config.policy)(config, perception)
    check_policy(policy)
    return policy


def check_policy(policy: object) -> None:
    """Raise ``ConfigError`` naming what ``policy`` lacks of ``fasteqa.agent.policy.Policy``: a
    ``name`` (str), ``explores`` (bool), ``senses`` (a bool or a tuple of per-view role names,
    ``fasteqa.agent.policy.VIEW_ROLES``) and the methods ``reset``, ``observe``,
    ``decide``, ``spin_view``, ``looks`` and ``own_answer`` (``BasePolicy`` has no-op defaults for
    all but ``decide``). A policy with a
    ``FastEQAPolicy`` (or one wrapping it as ``base``) has its frontier strategy checked too
    (``fasteqa.agent.exploration.check_strategy``)."""
    from fasteqa.agent.exploration import check_strategy
    from fasteqa.agent.policy import POLICY_MEMBERS, BasePolicy, FastEQAPolicy, sensed_roles

    kind = type(policy).__name__
    missing = missing_members(policy, [("name", str), ("explores", bool)])
    if not isinstance(getattr(policy, "senses", None), (bool, tuple)):
        missing.append("senses (a bool or a tuple of role names)")
    missing += missing_members(policy, [(m, None) for m in POLICY_MEMBERS])
    if missing:
        raise ConfigError(
            f"policy {kind} lacks {', '.join(missing)}: subclass fasteqa.agent.policy.BasePolicy "
            "(its members default to doing nothing) and write decide(ctx)"
        )
    try:
        sensed_roles(policy.senses)
    except ConfigError as e:
        raise ConfigError(f"policy {kind}: {e}") from e
    if isinstance(policy, BasePolicy) and type(policy).decide is BasePolicy.decide:
        raise ConfigError(f"policy {kind} does not implement decide(ctx)")
    for base in (policy, getattr(policy, "base", None)):  # ExploreEQAPolicy wraps a FastEQAPolicy
        if isinstance(base, FastEQAPolicy):
            check_strategy(base.strategy)


register_policy("fast-eqa", "fasteqa.agent.policy:build_fast_eqa", "doorway frontiers + local room relevance")
register_policy("fbe", "fasteqa.agent.policy:build_fbe", "plain frontier-based exploration (baseline)")
register_policy("random", "fasteqa.agent.policy:build_random", "random reachable waypoints (baseline)")
register_policy(
    "blind", "fasteqa.agent.policy:build_blind", "answers without exploring (baseline)", senses_views=False
)
register_policy(
    "explore-eqa",
    "fasteqa.agent.peers.explore_eqa:build_explore_eqa",
    "Explore-EQA: frontiers sampled by a semantic value map, confidence stopping (baseline)",
    roles="fasteqa.agent.peers.explore_eqa:explore_eqa_roles",  # agent.explore_eqa.values, .view_roles
)
register_policy(
    "fine-eqa",
    "fasteqa.agent.peers.fine_eqa:build_fine_eqa",
    "Fine-EQA: Explore-EQA + target regions and goal points, a stop on the current view (peer)",
    roles="fasteqa.agent.peers.fine_eqa:fine_eqa_roles",  # agent.fine_eqa.region_point
)
register_policy(
    "3d-mem",
    "fasteqa.agent.peers.three_d_mem:build_three_d_mem",
    "3D-Mem: snapshot memory, Snapshot-or-Frontier choice through the chooser (peer)",
    senses_views=False,  # its own perception: the detector and the chooser
    calls=("chooser", "detector"),
)

BUDGET_SWEEP = (1.5, 2.0)
"""The budget factors of the budget sweep besides the default 3 (agent.budget_factor)."""

register_preset("fast-eqa", "FAST-EQA with the defaults")
register_preset("fbe", "frontier-based exploration baseline", policy="fbe")
register_preset("random", "random-waypoint baseline", policy="random")
register_preset("blind", "no exploration (what the question alone gives away)", policy="blind")
register_preset("explore-eqa", "Explore-EQA baseline (Ren et al. 2024)", policy="explore-eqa")
# Fine-EQA's camera (512x512, hfov 90, no tilt), its region vocabulary, and no initial spin.
register_preset(
    "fine-eqa", "Fine-EQA peer (Jiang et al. 2025): target regions, goal points, per-view stop",
    policy="fine-eqa",
    **{"camera.width": 512, "camera.height": 512, "camera.hfov_deg": 90.0, "camera.tilt_deg": 0.0,
       "agent.spin_views": 0, "perception.room_vocabulary": FINE_EQA_REGIONS},
)
# 3D-Mem's budget is 50 steps whatever the house (the factor only keeps the area formula above it),
# each step at most 1 m; its first step's seven views replace the spin.
register_preset(
    "3d-mem", "3D-Mem peer (Yang et al. 2025): snapshots + Snapshot-or-Frontier choice", policy="3d-mem",
    **{"agent.max_steps": 50, "agent.budget_factor": 1000.0, "agent.max_step_m": 1.0, "agent.spin_views": 0},
)
# The paper's ablations (Table 5): without doorway frontiers, without CLIP (λ = 0), without VLM
# scoring (λ = 1), without chain of thought; and the memory-size sweep k = 1..6.
register_preset(
    "no-doorways", "ablation: plain frontiers instead of doorways", **{"agent.doorway_frontiers": False}
)
register_preset("no-clip", "ablation: λ = 0 (no CLIP relevance)", **{"agent.memory.lam": 0.0})
register_preset("no-vlm", "ablation: λ = 1 (no VLM p(yes))", **{"agent.memory.lam": 1.0})
register_preset("no-cot", "ablation: answer without chain of thought", **{"agent.chain_of_thought": False})
for _k in range(1, 7):
    register_preset(f"k{_k}", f"memory sweep: k = {_k} views per target", **{"agent.memory.k": _k})
# The λ sweep (supplementary): λ = 0 is no-clip, 0.7 the default (fast-eqa), 1 is no-vlm.
for _lam in (0.5, 0.6):
    register_preset(
        f"lam{_lam}", f"λ sweep: λ = {_lam} (CLIP weight of the memory score)", **{"agent.memory.lam": _lam}
    )
# The budget sweep (``fasteqa ablate --suite budget``): FAST-EQA and FBE at tighter step budgets
# than the reference's sqrt(area) x 3, where the efficiency of the exploration decides the score.
for _f in BUDGET_SWEEP:
    for _policy in ("fast-eqa", "fbe"):
        register_preset(
            f"{_policy}-budget{_f:g}", f"budget sweep: {_policy} with agent.budget_factor = {_f:g}",
            **({"policy": "fbe"} if _policy == "fbe" else {}), **{"agent.budget_factor": _f},
        )
# The reference code's behaviour, point by point (agent/reference.py), and one preset per field
# that differs from our defaults (the deviations table, ``fasteqa ablate --suite deviations``).
register_preset("reference", "FAST-EQA's released code, point by point", **REFERENCE_OVERRIDES)
for _d in DEVIATIONS:
    register_preset(
        _d.preset, f"deviations table: {_d.field} = {_d.reference!r} (reference)", **{_d.field: _d.reference}
    )
