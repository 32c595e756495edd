"""The independent model requests of one agent step, issued concurrently.

Per step the agent asks three roles about the current view: room classification, target
relevance (one score per target) and question relevance. None of them depends on another, so when
their backends are model servers the requests can be in flight together: the step then waits for
the slowest of them instead of their sum. ``sense_view`` does that.

A backend takes part when it declares ``max_concurrency`` > 1 (the ``openai`` backend, from
``perception.openai.max_concurrency``); local backends (``semantic``, ``lexical``, ``hf``) run in
the calling thread, as before. The requests, their cache keys and the results are those of the
sequential calls; only their timing differs. When several calls fail, the error of the first in
the order above is raised (the sequential order), after the others have finished.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from fasteqa.perception.base import VIEW_ROLES as PER_VIEW
from fasteqa.perception.base import Perception, RoomDetection, concurrency_of, joint_sensing
from fasteqa.types import Observation

__all__ = ["concurrency_of", "sense_view"]


def sense_view(
    perception: Perception,
    obs: Observation,
    vocabulary: Sequence[str],
    targets: Sequence[str],
    question: str,
    roles: Sequence[str] | None = None,
) -> tuple[list[RoomDetection], list[float] | None, float | None]:
    """(rooms in view, relevance per target, p("yes")) of ``obs``: the three per-step calls,
    concurrently where their backends allow it (module docstring), or one request where the
    room classifier serves all three (``base.joint_sensing``). ``roles``: the calls to make
    (``room_classifier``, ``target_relevance``, ``question_relevance``; None: all three), one after
    the other when only some are named; a role left out gives [] rooms or a None score."""
    if roles is not None and set(PER_VIEW) - set(roles):
        rooms = perception.room_classifier.classify(obs, vocabulary) if PER_VIEW[0] in roles else []
        clip = perception.target_relevance.score(obs, list(targets)) if PER_VIEW[1] in roles else None
        vqa = perception.question_relevance.p_yes(obs, question) if PER_VIEW[2] in roles else None
        return rooms, clip, vqa
    joint = joint_sensing(perception)
    if joint is not None:
        rooms, clip, vqa = joint.sense_view(obs, vocabulary, list(targets), question)
        return rooms, clip, vqa
    calls: list[tuple[object, Callable[[], Any]]] = [
        (perception.room_classifier, lambda: perception.room_classifier.classify(obs, vocabulary)),
        (perception.target_relevance, lambda: perception.target_relevance.score(obs, list(targets))),
        (perception.question_relevance, lambda: perception.question_relevance.p_yes(obs, question)),
    ]
    remote = [i for i, (backend, _) in enumerate(calls) if concurrency_of(backend) > 1]
    if len(remote) < 2:
        rooms, clip, vqa = (fn() for _, fn in calls)
        return rooms, clip, vqa
    workers = min(len(remote), min(concurrency_of(calls[i][0]) for i in remote))
    results: list[Any] = [None] * len(calls)
    errors: list[BaseException | None] = [None] * len(calls)
    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="fasteqa-sense") as pool:
        futures = {i: pool.submit(calls[i][1]) for i in remote}
        for i, (_, fn) in enumerate(calls):  # local calls run here while the requests are out
            if i in futures:
                continue
            try:
                results[i] = fn()
            except Exception as e:  # noqa: BLE001 - raised below, in the sequential order
                errors[i] = e
        for i, fut in futures.items():
            try:
                results[i] = fut.result()
            except Exception as e:  # noqa: BLE001
                errors[i] = e
    for e in errors:
        if e is not None:
            raise e
    rooms, clip, vqa = results
    return rooms, clip, vqa
