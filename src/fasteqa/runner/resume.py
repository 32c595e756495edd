"""What a saved config.json that an older fasteqa wrote stands for: its missing fields at today's
defaults, or at what their absence means where that could have changed the run
(``rundir.resume_difference`` compares the result with the rerun's config)."""

from __future__ import annotations

from typing import Any

from fasteqa.config import ABSENT_MEANS, FastEQAConfig
from fasteqa.perception.base import ROLES
from fasteqa.perception.registry import BACKENDS


def complete_config(saved: Any) -> dict[str, Any]:
    """A saved resolved config with the fields it lacks (written by an older fasteqa) at today's
    defaults, or at what their absence means (``config.ABSENT_MEANS``: the value the code had
    before the field existed) where that could have changed what the run did
    (``absence_matters``) (``rundir.ConfigCompleter``)."""
    parsed = FastEQAConfig.from_dict(saved)
    filled = parsed.to_dict()
    for path, value in ABSENT_MEANS.items():
        *parents, last = path.split(".")
        old, new = saved, filled
        for p in parents:
            old = old.get(p) if isinstance(old, dict) else None
            new = new[p]
        if isinstance(old, dict) and last not in old and absence_matters(path, parsed):
            new[last] = value
    return filled


POLICY_FIELDS = {
    "agent.explore_eqa.values": ("explore-eqa",),
    "agent.explore_eqa.view_roles": ("explore-eqa",),
}
"""Fields of ``ABSENT_MEANS`` that only some policies read (fine-eqa reads explore-eqa's frontier
weights, not these)."""


def absence_matters(path: str, config: FastEQAConfig) -> bool:
    """Whether the config field ``path``, which a saved ``config`` lacks, could have changed what
    that run did: a backend's settings (``perception.<backend>.*``) only when the run served a role
    with that backend; a field of ``POLICY_FIELDS`` only for a run of a policy that reads it;
    everything else always. A semantic run made before an openai setting existed resumes whatever
    that setting's default is now; a fast-eqa run made before explore-eqa's prompt points, whatever
    explore-eqa's defaults are now."""
    if path in POLICY_FIELDS:
        return config.policy in POLICY_FIELDS[path]
    parts = path.split(".")
    if parts[0] == "perception" and len(parts) > 2 and parts[1] in BACKENDS.names():
        used = {config.perception.backend_of(role) for role in ROLES}
        return parts[1] in used
    return True
