"""The ``openai`` backend: any OpenAI-compatible chat-completions server (extra ``openai``).

``backend`` (``OpenAIBackend``), ``chat`` (``ChatClient``: requests, retries, fallbacks, usage),
``config`` (``OpenAIConfig``, its settings) and ``text`` (relevance from the views' captions for
text-only endpoints). The ``openai`` library itself is imported only when a client is first
needed (``BackendNotInstalled`` naming the extra when it is absent), never by importing this
package.
"""

from fasteqa.perception.openai.backend import OpenAIBackend
from fasteqa.perception.openai.config import OpenAIConfig

__all__ = ["OpenAIBackend", "OpenAIConfig"]
