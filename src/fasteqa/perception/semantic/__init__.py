"""The built-in ``semantic`` backend (an oracle: perception from the simulator's label images).

``backend`` (``SemanticBackend``, every role), ``scene`` (the bound scene's tables, per-view pixel
counts and evidence), ``reasoner`` (``SemanticReasoner``), ``options`` (scoring the answer options
of a question) and ``noise`` (optional perception noise).
"""

from fasteqa.perception.semantic.backend import SemanticBackend

__all__ = ["SemanticBackend"]
