"""Experiment and wiring files, validated once at load."""
