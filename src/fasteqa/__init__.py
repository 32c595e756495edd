"""fasteqa: FAST-EQA embodied question answering, runnable without HM3D or a GPU."""

__version__ = "0.1.0"
