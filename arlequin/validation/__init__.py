"""Helpers that only tests and benchmarks use: a pulse through an overlap, beam checks."""
