"""The robot side runs where no simulator exists: a controller process (what the launcher
imports for it, and the `hil` CLI that a spawned process re-imports as its main module) loads
neither MuJoCo nor the rig. The static rule is the import contract
(`lint-imports` in ./dev.sh test); this checks the process as it really starts."""

import subprocess
import sys


def test_a_controller_process_imports_neither_mujoco_nor_the_rig() -> None:
    script = (
        "import sys\n"
        "import hil.cli, hil.runtime.launch, hil.robot.report\n"  # `hil`, then the node
        "loaded = [m for m in ('mujoco', 'hil.rig', 'hil.telemetry.rig') if m in sys.modules]\n"
        "print(loaded)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
