"""From a validated deck to arrays: the staged builder, the state dataclasses, geometry."""
