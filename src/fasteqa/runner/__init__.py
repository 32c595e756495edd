"""Helpers of the evaluation runner: one episode on the worker side, the simulator choice and the
executors (local pool, Ray). The run-directory format they write is ``fasteqa.rundir``.

Nothing here imports the simulator, the agent or a benchmark; ``fasteqa.evaluate`` joins them.
"""
