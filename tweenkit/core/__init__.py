"""The core: clips, quaternions, keys, time lines, curves and metrics (no I/O)."""
