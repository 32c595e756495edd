"""Simulators: the procedural house simulator (default) and the habitat-sim backend."""
