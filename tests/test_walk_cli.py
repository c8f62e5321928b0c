import json
from pathlib import Path

import numpy as np
from click.testing import CliRunner

import configs
from controller.walk_run import WalkConfig, mean_speed_m_s, mean_speed_text
from hil.cli import cli
from hil.config.wiring import load_wiring
from motor_models.envelope import DirectionParams, EnvelopeParams

WIRING_PATH = configs.path("robots/rabbit/wiring.yaml")


def test_walk_command_summarizes_and_plots(tmp_path: Path) -> None:
    summary = tmp_path / "walk.json"
    args = [
        "walk",
        "--duration",
        "1.5",
        "--plot-dir",
        str(tmp_path),
        "--json",
        str(summary),
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    document = json.loads(summary.read_text())
    assert document["outcome"] == "walked" and document["controller"] == "tsc"
    assert document["mean_speed_m_s"] is None  # too short to average (the text says why)
    assert document["distance_m"] > 0 and document["qp_fallback_ticks"] == 0
    # stderr is no terminal here: a plain line per tenth instead of a bar
    progress = [line for line in result.stderr.splitlines() if line.startswith("simulating")]
    percents = [int(line.removeprefix("simulating: ").removesuffix("%")) for line in progress]
    assert percents[-1] == 100 and percents == sorted(set(percents)), progress
    assert "result            walked" in result.output
    assert "controller        TSC-QP" in result.output
    assert "nan" not in result.output
    assert (
        "mean speed        n/a (run shorter than the 0.3 s hold + 1 s speed ramp + 2 s "
        "settling: 3.3 s needed) (commanded 0.5)"
    ) in result.output
    for name in ("outputs", "torques", "phase_portrait", "steps"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


def test_walk_command_rejects_a_malformed_push() -> None:
    result = CliRunner().invoke(cli, ["walk", "--duration", "0.5", "--push", "five"])
    assert result.exit_code != 0
    assert "expected TIME_S:FORCE_N" in result.output


def test_joint_envelope_swaps_directions_for_reversed_joints() -> None:
    wiring = load_wiring(WIRING_PATH)
    asymmetric = EnvelopeParams(
        positive=DirectionParams(peak_torque_nm=20, knee_speed_rad_s=5, no_load_speed_rad_s=10),
        negative=DirectionParams(peak_torque_nm=10, knee_speed_rad_s=5, no_load_speed_rad_s=10),
        continuous_torque_nm=5,
    )
    motor = wiring.joints[0].motor.model_copy(update={"envelope": asymmetric})
    reversed_joint = type(wiring.joints[0])("left_hip", motor, "can0", 1, -1, 0.0)
    forward_joint = type(wiring.joints[0])("left_knee", motor, "can0", 2, 1, 0.0)
    rewired = type(wiring)(wiring.description, (reversed_joint, forward_joint))
    lower, upper = rewired.joint_envelope().bounds([0.0, 0.0])
    np.testing.assert_allclose(upper, [10.0, 20.0])  # the motor's negative side is the joint's +
    np.testing.assert_allclose(lower, [-20.0, -10.0])


def test_mean_speed_text_gives_the_speed_or_the_time_a_run_needs() -> None:
    config = WalkConfig(speed_m_s=0.8, hold_s=0.5)  # ramp 0.8 / 0.5 m/s² = 1.6 s
    time_s = np.arange(0.0, 10.0, 1e-3)
    com_x_m = 0.75 * time_s
    assert mean_speed_text(config, time_s, com_x_m) == "0.750 m/s"
    short = time_s < 4.05
    assert np.isnan(mean_speed_m_s(config, time_s[short], com_x_m[short]))
    assert mean_speed_text(config, time_s[short], com_x_m[short]) == (
        "n/a (run shorter than the 0.5 s hold + 1.6 s speed ramp + 2 s settling: 4.1 s needed)"
    )
    just_enough = time_s <= 4.102
    assert mean_speed_text(config, time_s[just_enough], com_x_m[just_enough]) == "0.750 m/s"
    shorter = time_s < 3.0
    assert mean_speed_text(config, time_s[shorter], com_x_m[shorter], settle_s=1.0).endswith(
        "+ 1 s settling: 3.1 s needed)"
    )
    assert mean_speed_text(config, time_s[short], com_x_m[short], settle_s=1.0) == "0.750 m/s"
