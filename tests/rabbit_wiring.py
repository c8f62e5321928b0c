"""Test helper: RABBIT's wiring with every joint pointed at one motor-spec file."""

from pathlib import Path

import yaml

import configs

WIRING = configs.path("robots/rabbit/wiring.yaml")


def wiring_with_motor_file(motor_file: Path) -> Path:
    """Write `wiring.yaml` beside `motor_file`, every joint's motor read from that file."""
    wiring = yaml.safe_load(WIRING.read_text())
    wiring["robot"] = str(WIRING.parent / wiring["robot"])
    for entry in wiring["joints"].values():
        del entry["motor"]
        entry["calibration"] = motor_file.name
    path = motor_file.parent / "wiring.yaml"
    path.write_text(yaml.safe_dump(wiring))
    return path
