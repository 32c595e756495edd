"""Helpers of the evaluation runner: the run directory and the executors (local pool, Ray).

Nothing here imports the simulator, the agent or a benchmark; ``fasteqa.evaluate`` joins them.
"""
