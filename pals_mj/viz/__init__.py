"""Pictures of a run: summary plots, rerun recordings, offscreen video."""
