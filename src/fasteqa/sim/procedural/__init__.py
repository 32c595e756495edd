"""The embedded procedural house simulator (no downloads, no GPU)."""
