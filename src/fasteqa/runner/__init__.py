"""The evaluation runner: planning, running and finalizing a run (``evaluation``), one episode on
the worker side, the simulator choice and the executors (local pool, Ray). The run-directory
format they write is ``fasteqa.rundir``; ``fasteqa.evaluate`` is the public facade.

Nothing here imports the simulator, the agent or a benchmark at module level: they are loaded
where an episode or a run needs them (``worker``'s components, ``evaluation``'s benchmark), and
nothing here imports ``fasteqa.evaluate``, the tables, the reports or the command line.
"""
