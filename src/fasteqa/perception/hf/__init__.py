"""The ``hf`` backend: local Hugging Face models (extra ``hf``).

``backend`` (``HFBackend`` and its settings ``HFConfig``) and ``models`` (the model wrappers).
torch and transformers are imported only when a model is first loaded (``BackendNotInstalled``
naming the extra when they are absent), never by importing this package.
"""

from fasteqa.perception.hf.backend import HFBackend, HFConfig

__all__ = ["HFBackend", "HFConfig"]
