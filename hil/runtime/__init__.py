"""Nodes, clocks, the one loop, the lifecycle and the launchers."""
