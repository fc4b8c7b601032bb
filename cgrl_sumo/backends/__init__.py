"""Simulator backends: each supplies raw vehicle states and ego flags, nothing more."""
