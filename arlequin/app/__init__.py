"""The application layer: run a deck end to end, sweeps, the cost estimate and its calibration."""
