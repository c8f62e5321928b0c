"""A sweep cell's process: `python -m hil.sweep.child PARENT_PID hil-args...` is `hil
hil-args...` that dies with the process that started it (`die_with_parent`), so that a killed
sweep, or a killed Ray worker, leaves no run behind."""

import sys

from hil.runtime.lifetime import die_with_parent


def main() -> None:
    die_with_parent(int(sys.argv[1]))
    from hil.cli import main as hil_main  # after the death signal is armed

    hil_main(sys.argv[2:])


if __name__ == "__main__":
    main()
