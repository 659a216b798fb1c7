"""Post-processing of a run: extrema of probe histories, crater measures, comparison with `reference:`."""
