import os
import signal

os.environ.setdefault("MPLBACKEND", "Agg")

# A suite started as a background job of a non-interactive shell (`cmd &` in a CI script)
# inherits SIGINT ignored, and Python then leaves it ignored: the Ctrl-C tests' SIGINT (and
# `_thread.interrupt_main`) would do nothing, here and in every process they start. Python's
# own handler restores Ctrl-C; an exec'd child starts with the default disposition again.
signal.signal(signal.SIGINT, signal.default_int_handler)
