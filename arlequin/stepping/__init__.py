"""Time integration: the central-difference kernels, the solver loop and per-zone steps (subcycling)."""
