"""A CAN bus with physics: exact frame lengths, arbitration, queueing, load, and fault
injection, as a python-can interface (`timed`) wrapping any other python-can bus."""
