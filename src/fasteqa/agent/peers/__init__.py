"""The peer methods of the paper's Table 1, rebuilt on the shared stack (map, planner, perception
roles, step budget): Explore-EQA (``explore_eqa``, with its prompt points: ``prompt_points``),
Fine-EQA (``fine_eqa``) and 3D-Mem (``three_d_mem``). Each module's docstring says what one step
of its method is and where it differs from the original code.

Nothing is imported here: ``fasteqa.agent.config`` imports the config modules of this package,
and the policies are built through the registry's ``"module:function"`` targets.
"""
