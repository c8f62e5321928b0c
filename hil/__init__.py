"""Processes and wiring of the HIL stack: buses, rig, controller node, telemetry, CLI."""
