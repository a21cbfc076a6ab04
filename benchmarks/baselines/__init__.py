"""Baselines of the engine benchmark: the same job written without the framework."""
