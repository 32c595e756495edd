"""Checks the runner makes around the episodes: the pre-flight request to every model endpoint,
the circuit breaker on consecutive identical model errors, and the model copies an ``hf`` run
loads (and the GPUs its Ray tasks ask for)."""

from __future__ import annotations

import dataclasses as dc
import os
from dataclasses import dataclass
from typing import Any

from fasteqa.errors import ConfigError, ModelResponseError
from fasteqa.perception.base import serving


class CircuitOpen(ModelResponseError):
    """The run was stopped because consecutive episodes failed with the same model error."""


def check_streak(streak: list[tuple[Any, ...]], row: dict, limit: int) -> None:
    """The circuit breaker: raise ``CircuitOpen`` once ``limit`` consecutive rows failed with the
    same model error (role and kind)."""
    err = row.get("model_error")
    if not limit or not row.get("error") or not isinstance(err, dict):
        streak.clear()
        return
    sig = (err.get("role"), err.get("kind"), err.get("model"), err.get("server"))
    if streak and streak[-1] != sig:
        streak.clear()
    streak.append(sig)
    if len(streak) >= limit:
        raise CircuitOpen(
            f"stopped after {len(streak)} consecutive episodes failed with the same {err.get('role')} "
            f"model error: {row['error'][:300]}",
            role=err.get("role"),
            model=err.get("model"),
            server=err.get("server"),
            kind=err.get("kind"),
        )


def hf_resources(config: Any, opts: Any) -> tuple[float, str | None]:
    """(GPUs per Ray task, the line saying how many model copies load) for the roles on the hf
    backend; (0.0, None) when no role is. Every worker process loads its own copy of each model:
    ``--workers N`` loads N copies, Ray one per task process (each task asks for 1 GPU on CUDA)."""
    perception = getattr(config, "perception", None)
    try:
        from fasteqa.perception.base import ROLES
    except ImportError:
        return 0.0, None
    roles = [r for r in getattr(perception, "active_roles", ROLES) if getattr(perception, r, None) == "hf"]
    settings = getattr(perception, "hf", None)
    if not roles or settings is None:
        return 0.0, None
    from fasteqa.perception.hf.models import models_for_roles, wants_gpu

    models = ", ".join(models_for_roles(settings, roles)) or "(none named)"
    gpu = wants_gpu(settings)
    if opts.executor == "ray":
        where = "on a GPU each (num_gpus=1)" if gpu else "on CPU"
        line = f"hf backend ({', '.join(roles)}): every Ray worker process loads its own copy of {models}"
        return (1.0 if gpu else 0.0), f"{line}, {where}"
    n = opts.workers
    where = "on the GPU" if gpu else "on CPU"
    copies = "1 copy" if n == 1 else f"{n} copies, one per worker"
    return 0.0, f"hf backend ({', '.join(roles)}): --workers {n} loads {copies} of {models} {where}"


@dataclass(frozen=True)
class EndpointCheck:
    """What the pre-flight measured of one endpoint: the roles it serves, its speed
    (``OpenAIConfig.measured_speed``) and the line that says so."""

    roles: tuple[str, ...]
    speed: dict[str, float]
    line: str


def preflight(config: Any) -> list[EndpointCheck]:
    """Check every model endpoint ``config`` uses before the first episode: the key variable is
    set (for the OpenAI API) and the server answers a one-token request; one short request more
    measures its latency and generation rate (``perception.openai.speed``). Raises ``ModelResponseError`` (one
    line naming the roles, the model and the server) otherwise. Returns one ``EndpointCheck``
    per endpoint (``with_measured_speed`` gives the episodes those figures)."""
    perception = getattr(config, "perception", None)
    settings = getattr(perception, "openai", None)
    try:
        from fasteqa.perception.base import ROLES
    except ImportError:
        return []
    active = getattr(perception, "active_roles", ROLES)  # an unused captioner is not called
    backend_of = getattr(perception, "backend_of", None)  # the chooser may follow the reasoner
    if not callable(backend_of):
        backend_of = lambda r: getattr(perception, r, None)  # noqa: E731
    roles = [r for r in active if backend_of(r) == "openai"]
    if not roles or settings is None:
        return []
    endpoints = getattr(settings, "endpoints", None)
    groups = endpoints(roles) if callable(endpoints) else {None: roles}
    # each endpoint once (per-role overrides: perception.openai.roles)
    return [_preflight_endpoint(serving(settings, group[0]), group) for group in groups.values()]


def with_measured_speed(config: Any, checks: list[EndpointCheck]) -> Any:
    """``config`` with each checked endpoint's speed in ``perception.openai.measured_speed``
    (or in the override of the roles on their own endpoint), where none was set by hand: what
    the episodes run with (config.json keeps the configured values)."""
    settings = getattr(getattr(config, "perception", None), "openai", None)
    if settings is None or not checks:
        return config
    shared, roles = None, {r: dict(v) for r, v in settings.roles.items()}
    for check in checks:
        own = [r for r in check.roles if r in roles]
        for r in own:
            roles[r].setdefault("measured_speed", check.speed)
        if len(own) < len(check.roles):
            shared = check.speed
    new = dc.replace(settings, roles=roles)
    if shared is not None and not settings.measured_speed:
        new = dc.replace(new, measured_speed=shared)
    return dc.replace(config, perception=dc.replace(config.perception, openai=new))


def _preflight_endpoint(settings: Any, roles: list[str]) -> EndpointCheck:
    from fasteqa.perception.openai.chat import OPENAI_API_URL, ChatClient, resolved_base_url
    from fasteqa.perception.openai.speed import PROBE_TIMEOUT_S, measure_speed, speed_line

    names = ", ".join(roles)
    if resolved_base_url(settings.base_url) == OPENAI_API_URL and not os.environ.get(settings.api_key_env):
        raise ConfigError(
            f"environment variable {settings.api_key_env} holds no API key (needed by the openai "
            f"backend for {names})"
        )
    quick = dc.replace(
        settings, timeout_s=min(settings.timeout_s, 15.0), max_retries=min(settings.max_retries, 1),
        derive_timeouts=False,
    )
    patient = dc.replace(quick, timeout_s=max(settings.timeout_s, PROBE_TIMEOUT_S), max_retries=0)
    try:
        speed, reply = measure_speed(ChatClient(quick), ChatClient(patient))
    except ModelResponseError as e:
        raise ModelResponseError(
            f"pre-flight check failed for the openai backend ({names}): {e}",
            role=roles[0],
            model=e.model,
            server=e.server,
            kind=e.kind,
        ) from e
    except ConfigError as e:
        raise ConfigError(f"pre-flight check failed for the openai backend ({names}): {e}") from e
    measured = ChatClient(dc.replace(settings, measured_speed=settings.measured_speed or speed))
    return EndpointCheck(tuple(roles), speed, speed_line(measured, reply, roles))
