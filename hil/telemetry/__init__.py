"""Telemetry over Zenoh: the wire format, the nodes' publishers, and the subscribers."""
