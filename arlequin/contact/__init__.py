"""Impact: rigid bodies and penalty contact."""
