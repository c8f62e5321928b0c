"""The HIL path with ODrive CANSimple motors: the same walker, its actuators driven by ODrive
firmware (torque control, RTR encoder requests each tick), walks over CAN in lock-step."""

from pathlib import Path

from rabbit_wiring import wiring_with_motor_file

from controller.walk_run import WalkConfig
from hil.calibration.procedure import write_spec
from hil.config.experiment import Experiment
from hil.robot.motor_client import OdriveClient, make_client
from hil.runtime.launch import HilSession
from motor_models.catalog import default_catalog
from motor_models.firmware import JointMeasurement, make_firmware
from motor_models.spec import OdriveProtocol


def _odrive_wiring(tmp_path: Path) -> Path:
    """RABBIT's actuator behind an ODrive instead of an MIT-mode driver."""
    spec = default_catalog()["RABBIT-HD50"]
    odrive = spec.model_copy(update={"name": "RABBIT-HD50-ODrive", "protocol": OdriveProtocol()})
    motor = tmp_path / "rabbit_odrive.yaml"
    write_spec(odrive, motor)
    return wiring_with_motor_file(motor)


def test_the_client_round_trips_through_the_odrive_firmware(tmp_path: Path) -> None:
    joint = Experiment(wiring=_odrive_wiring(tmp_path)).load_wiring().joints[0]
    client = make_client(joint)
    assert isinstance(client, OdriveClient)
    driver = make_firmware(joint.motor, joint.can_id)
    measured = JointMeasurement(position_rad=0.3, velocity_rad_s=-1.5)
    driver.step(0.0, measured, client.enable_frames())
    assert driver.active
    step = driver.step(0.001, measured, client.torque_frames(45.0))
    assert abs(step.torque_nm - 45.0) < 1e-3  # joint torque = gear × the motor-side command
    states = [client.handle(f) for f in step.replies if client.accepts(f)]
    last = [s for s in states if s is not None][-1]
    assert abs(last.position_rad - 0.3) < 1e-4 and abs(last.velocity_rad_s + 1.5) < 1e-4
    driver.step(0.002, measured, client.disable_frames())
    assert not driver.active


def test_the_walker_walks_on_odrive_motors(tmp_path: Path) -> None:
    experiment = Experiment(wiring=_odrive_wiring(tmp_path), walk=WalkConfig(duration_s=4.0))
    result = HilSession(experiment).run()
    assert result.ok, (result.errors, result.rig and result.rig.fall_reason)
    assert result.rig is not None and result.controller is not None
    assert result.rig.com_x_m[-1] - result.rig.com_x_m[0] > 1.0
    assert result.controller.counters["malformed"] == 0
    assert result.controller.counters["unknown"] == 0
    assert all(not d.active and d.counters.commands == 4000 for d in result.rig.drivers)
