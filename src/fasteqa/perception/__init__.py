"""Perception and reasoning roles (``base``), the backend registry (``registry.BACKENDS``), the
built-in ``semantic`` backend, the lexical parser and judge, ``build_perception`` that assembles a
``Perception`` from a config, and ``check_perception``, the conformance checker of a backend.

Model backends (``openai_api``, ``hf``) are imported only when a config asks for them.
"""

from fasteqa.perception.base import (
    DEFAULT_ROOM_VOCABULARY,
    ROLES,
    Perception,
    RoomDetection,
    Usage,
)
from fasteqa.perception.check import PerceptionContractError, check_perception
from fasteqa.perception.config import NoiseConfig, PerceptionConfig, SemanticConfig
from fasteqa.perception.factory import build_perception
from fasteqa.perception.lexical import LexicalParser
from fasteqa.perception.lexical_judge import LexicalJudge
from fasteqa.perception.registry import BACKENDS, register_backend
from fasteqa.perception.semantic import SemanticBackend

__all__ = [
    "BACKENDS",
    "DEFAULT_ROOM_VOCABULARY",
    "ROLES",
    "LexicalJudge",
    "LexicalParser",
    "NoiseConfig",
    "Perception",
    "PerceptionConfig",
    "PerceptionContractError",
    "RoomDetection",
    "SemanticBackend",
    "SemanticConfig",
    "Usage",
    "build_perception",
    "check_perception",
    "register_backend",
]
