"""CAN buses: python-can ports, the receiver, CAN logs, bus timing."""
