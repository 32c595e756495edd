"""The ``learned`` perception backend: a compact network trained on rendered procedural views."""
