"""Per-role model-call, token and fallback accounting of a backend (``Usage``), shared by every
model backend; ``perception.base`` re-exports it."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field


@dataclass
class Usage:
    """Per-role model-call and token accounting of one backend (mutable counters)."""

    calls: Counter = field(default_factory=Counter)
    prompt_tokens: Counter = field(default_factory=Counter)
    completion_tokens: Counter = field(default_factory=Counter)
    cached: Counter = field(default_factory=Counter)
    served: dict = field(default_factory=dict)
    """role -> Counter of the model ids the server said answered (``response.model``)."""
    fallbacks: dict = field(default_factory=dict)
    """role -> Counter of fallback kinds (``parser``, ``json_schema``, ``json_mode``, ``logprobs``,
    ``p_yes_text``, ``unread_stop``, ``unread_answer``)."""

    def add(
        self, role: str, prompt_tokens: int = 0, completion_tokens: int = 0, cached: bool = False
    ) -> None:
        self.calls[role] += 1
        self.prompt_tokens[role] += prompt_tokens
        self.completion_tokens[role] += completion_tokens
        if cached:
            self.cached[role] += 1

    def served_by(self, role: str, model: str) -> None:
        """Note that ``model`` (the id the server reported) answered a ``role`` call."""
        if model:
            self.served.setdefault(role, Counter())[model] += 1

    def fallback(self, role: str, kind: str, n: int = 1) -> None:
        """Count ``n`` fallbacks of ``kind`` in ``role``."""
        self.fallbacks.setdefault(role, Counter())[kind] += n

    def provenance(self) -> dict[str, dict[str, int]]:
        """Per role, ``served:<model id>`` and ``fallback:<kind>`` counts (flat, so that the runner
        takes per-episode differences of them like of the call counts)."""
        out: dict[str, dict[str, int]] = {}
        for role, c in self.served.items():
            out.setdefault(role, {}).update({f"served:{m}": n for m, n in c.items()})
        for role, c in self.fallbacks.items():
            out.setdefault(role, {}).update({f"fallback:{k}": n for k, n in c.items()})
        return out

    def snapshot(self) -> dict[str, dict[str, int]]:
        roles = set(self.calls) | set(self.prompt_tokens) | set(self.completion_tokens)
        return {
            r: {
                "calls": self.calls[r],
                "prompt_tokens": self.prompt_tokens[r],
                "completion_tokens": self.completion_tokens[r],
                "cached": self.cached[r],
            }
            for r in sorted(roles)
        }
