"""Perception and reasoning roles (``base``), the backend registry (``registry.BACKENDS``), the
built-in ``semantic`` backend, the lexical parser and judge, ``build_perception`` that assembles a
``Perception`` from a config, and ``check_perception``, the conformance checker of a backend.

Layout: one folder per backend, the shared parts at the top.

- shared parts here: ``base`` (the role protocols, ``Perception``), ``registry``, ``factory``,
  ``check``, ``config``, ``vocabulary`` (object and room words), ``cache`` (the response cache)
  and ``object_rooms`` (where objects usually are: the lexical parser's room guess);
- ``shared/``: what the backends share besides: ``prompts`` and ``prompt_sets`` (the prompt
  templates), ``captions`` (working from captions), ``images`` (encoding, hashing) and
  ``concurrent`` (the per-step calls issued at once);
- ``semantic/`` (the oracle backend), ``lexical/`` (parser, judge, lexicon), ``openai/`` and
  ``hf/``: one backend each, its ``__init__`` re-exporting its main class.

Model backends (``openai``, ``hf``) are imported only when a config asks for them (the registry
names them by ``"module:Class"``), and their model libraries only when a model is first used.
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
from fasteqa.perception.lexical.judge import LexicalJudge
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.registry import BACKENDS, register_backend
from fasteqa.perception.semantic.backend import SemanticBackend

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
