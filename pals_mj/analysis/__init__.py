"""Metrics of a run (one module, used by the CLI, the outputs and later the batch)."""
