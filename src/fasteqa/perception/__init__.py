"""Perception and reasoning roles (``base``), the built-in ``semantic`` backend, the lexical
parser and judge, and ``build_perception`` that assembles a ``Perception`` from a config.

Model backends (``openai_api``, ``hf``) are imported only when a config asks for them.
"""

from fasteqa.perception.base import (
    DEFAULT_ROOM_VOCABULARY,
    ROLES,
    Perception,
    RoomDetection,
    Usage,
)
from fasteqa.perception.config import NoiseConfig, PerceptionConfig, SemanticConfig
from fasteqa.perception.factory import build_perception
from fasteqa.perception.lexical import LexicalParser
from fasteqa.perception.lexical_judge import LexicalJudge
from fasteqa.perception.semantic import SemanticBackend

__all__ = [
    "DEFAULT_ROOM_VOCABULARY",
    "ROLES",
    "LexicalJudge",
    "LexicalParser",
    "NoiseConfig",
    "Perception",
    "PerceptionConfig",
    "RoomDetection",
    "SemanticBackend",
    "SemanticConfig",
    "Usage",
    "build_perception",
]
