"""examples/mit_gantry_hold.py: the external controller that shares nothing with the project.

Its MIT-mode bytes are checked against the project's codec, its setup errors are checked as a
subprocess, and a whole enter / hold / exit runs in-process against a fake driver on python-can's
virtual bus (no rig needed).
"""

import _thread
import ast
import importlib.util
import json
import math
import random
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import can
import pytest

from motor_models.catalog import default_catalog
from motor_models.protocols.mit import (
    MitCodec,
    MitCommand,
    MitErrorCode,
    MitReply,
    MitSpecial,
    parse_special,
)
from motor_models.spec import MitProtocol

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mit_gantry_hold.py"
MODELS = ("RABBIT-HD50", "AK80-9")


def _load_example() -> ModuleType:
    spec = importlib.util.spec_from_file_location("mit_gantry_hold", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


ex = _load_example()


def _protocol(model: str) -> MitProtocol:
    protocol = default_catalog()[model].protocol
    assert isinstance(protocol, MitProtocol)
    return protocol


def _ranges(protocol: MitProtocol) -> Any:
    return ex.MitRanges(*(getattr(protocol, key) for key in ex.RANGE_KEYS))


def _ranges_json(protocol: MitProtocol) -> dict[str, float]:
    return {key: getattr(protocol, key) for key in ex.RANGE_KEYS}


# --- imports ------------------------------------------------------------------------------------


def test_the_example_imports_only_the_standard_library_and_python_can() -> None:
    tree = ast.parse(EXAMPLE.read_text(encoding="utf-8"))
    imported: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "relative import"
            assert node.module is not None
            imported.add(node.module.split(".")[0])
    assert "can" in imported
    assert imported - {"can"} <= sys.stdlib_module_names, imported - sys.stdlib_module_names


# --- bytes --------------------------------------------------------------------------------------


def _field_values(x_min: float, x_max: float, bits: int, rng: random.Random) -> list[float]:
    """Edges, out-of-range, non-finite, the truncation boundaries and random values."""
    span = x_max - x_min
    max_code = (1 << bits) - 1
    values = [0.0, -0.0, x_min, x_max, x_min - 1.0, x_max + 1.0, 3 * x_min - 7.0, 3 * x_max]
    values += [math.inf, -math.inf, math.nan, 1e-9, -1e-9, 1e30, -1e30]
    for code in [*range(0, 9), *rng.sample(range(max_code + 1), 60), max_code - 1, max_code]:
        x = x_min + code * span / max_code
        values += [math.nextafter(x, -math.inf), x, math.nextafter(x, math.inf)]
    values += [rng.uniform(x_min - 0.1 * span, x_max + 0.1 * span) for _ in range(200)]
    return values


def _fields(protocol: MitProtocol) -> dict[str, tuple[float, float, int]]:
    p, v, t = protocol.position_max_rad, protocol.velocity_max_rad_s, protocol.torque_max_nm
    return {
        "position_rad": (-p, p, 16),
        "velocity_rad_s": (-v, v, 12),
        "kp_nm_per_rad": (0.0, protocol.kp_max_nm_per_rad, 12),
        "kd_nm_s_per_rad": (0.0, protocol.kd_max_nm_s_per_rad, 12),
        "torque_nm": (-t, t, 12),
    }


def _pack(ranges: Any, command: MitCommand) -> bytes:
    packed: bytes = ex.pack_command(
        ranges,
        command.position_rad,
        command.velocity_rad_s,
        command.kp_nm_per_rad,
        command.kd_nm_s_per_rad,
        command.torque_nm,
    )
    return packed


@pytest.mark.parametrize("model", MODELS)
def test_command_bytes_equal_the_projects_encoder(model: str) -> None:
    protocol = _protocol(model)
    codec, ranges = MitCodec(protocol), _ranges(protocol)
    rng = random.Random(model)
    values = {name: _field_values(*f, rng) for name, f in _fields(protocol).items()}
    commands = [MitCommand()]
    for name, field_values in values.items():  # one field swept, the others zero
        commands += [MitCommand(**{name: x}) for x in field_values]
    for _ in range(2000):  # all fields at once
        commands.append(MitCommand(**{name: rng.choice(vs) for name, vs in values.items()}))
    for command in commands:
        assert _pack(ranges, command) == codec.encode_command(command), command


def test_the_documented_all_zero_command() -> None:
    """docs/protocols.md: with the AK80-9 ranges an all-zero command is 7F FF 7F F0 00 00 07 FF."""
    assert _pack(_ranges(_protocol("AK80-9")), MitCommand()) == bytes.fromhex("7FFF7FF0000007FF")


def test_special_frames_equal_the_projects() -> None:
    assert MitSpecial.ENTER_MOTOR_MODE.frame_data == ex.ENTER_MOTOR_MODE
    assert MitSpecial.EXIT_MOTOR_MODE.frame_data == ex.EXIT_MOTOR_MODE
    assert parse_special(ex.ENTER_MOTOR_MODE) is MitSpecial.ENTER_MOTOR_MODE
    assert parse_special(ex.EXIT_MOTOR_MODE) is MitSpecial.EXIT_MOTOR_MODE


@pytest.mark.parametrize("reply_format", ["cubemars8", "katz6"])
@pytest.mark.parametrize("model", MODELS)
def test_reply_parser_agrees_with_the_projects_replies(model: str, reply_format: str) -> None:
    protocol = _protocol(model).model_copy(update={"reply_format": reply_format})
    codec, ranges = MitCodec(protocol), _ranges(protocol)
    rng = random.Random(f"{model} {reply_format}")
    fields = _fields(protocol)
    positions = _field_values(*fields["position_rad"], rng)
    velocities = _field_values(*fields["velocity_rad_s"], rng)
    torques = _field_values(*fields["torque_nm"], rng)
    for i in range(1500):
        sent = MitReply(
            driver_id=rng.randrange(256),
            position_rad=positions[i % len(positions)],
            velocity_rad_s=rng.choice(velocities),
            torque_nm=rng.choice(torques),
            temperature_c=rng.uniform(-5.0, 300.0),
            error_code=rng.choice(list(MitErrorCode)),
        )
        data = codec.encode_reply(sent)
        expected = codec.decode_reply(data)
        parsed = ex.parse_reply(ranges, data)
        assert parsed is not None
        assert (parsed.driver_id, parsed.position_rad, parsed.velocity_rad_s, parsed.torque_nm) == (
            expected.driver_id,
            expected.position_rad,
            expected.velocity_rad_s,
            expected.torque_nm,
        )
        if reply_format == "katz6":
            assert (parsed.temperature_c, parsed.error_code) == (None, None)
        else:
            assert parsed.temperature_c == expected.temperature_c
            assert parsed.error_code == int(expected.error_code or 0)


def test_frames_of_other_lengths_are_not_replies() -> None:
    ranges = _ranges(_protocol("AK80-9"))
    for length in (0, 1, 5, 7):
        assert ex.parse_reply(ranges, bytes(length)) is None


# --- setup errors, as a subprocess ---------------------------------------------------------------


def _run_example(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(EXAMPLE), *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def _assert_one_line_error(result: subprocess.CompletedProcess[str], *words: str) -> None:
    assert result.returncode not in (0, 1), result
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert result.stdout == ""


def _ready_document(
    interface: str, channel: str, kwargs: dict[str, Any], motors: dict[str, dict[str, Any]]
) -> dict[str, Any]:
    return {
        "run_id": "hil-test",
        "mode": "lockstep",
        "dt_s": 0.001,
        "buses": {"can0": {"interface": interface, "channel": channel, "kwargs": kwargs}},
        "motors": motors,
        "sensors": {},
        "telemetry": {"listen": []},
        "gating_motors": sorted(motors),
    }


def _mit_motor(can_id: int, model: str = "AK80-9") -> dict[str, Any]:
    return {
        "bus": "can0",
        "can_id": can_id,
        "protocol": "mit",
        "motor": model,
        "direction": 1,
        "zero_offset_rad": 0.0,
        "reply_id": 0,
        "ranges": _ranges_json(_protocol(model)),
    }


def test_a_ready_file_that_never_appears_is_a_one_line_error(tmp_path: Path) -> None:
    missing = tmp_path / "rig.json"
    result = _run_example("--ready-file", str(missing), "--wait-s", "0.2")
    _assert_one_line_error(result, str(missing), "did not appear")


@pytest.mark.parametrize("text", ["{not json", "", "[1, 2]"])
def test_a_ready_file_that_is_not_a_json_object_is_a_one_line_error(
    tmp_path: Path, text: str
) -> None:
    path = tmp_path / "rig.json"
    path.write_text(text, encoding="utf-8")
    _assert_one_line_error(_run_example("--ready-file", str(path), "--wait-s", "0.2"), str(path))


def test_a_bus_that_will_not_open_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "rig.json"
    document = _ready_document("no_such_interface", "x", {}, {"hip": _mit_motor(1)})
    path.write_text(json.dumps(document), encoding="utf-8")
    _assert_one_line_error(_run_example("--ready-file", str(path)), "can0")


def test_a_ready_file_without_mit_motors_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "rig.json"
    odrive = {**_mit_motor(1), "protocol": "odrive"}
    path.write_text(json.dumps(_ready_document("virtual", "x", {}, {"hip": odrive})), "utf-8")
    result = _run_example("--ready-file", str(path))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "not MIT mode" in result.stderr and "no motor speaks MIT mode" in result.stderr


def test_a_motor_that_never_answers_enter_motor_mode_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "rig.json"
    document = _ready_document("virtual", uuid.uuid4().hex, {}, {"hip": _mit_motor(1)})
    path.write_text(json.dumps(document), encoding="utf-8")
    result = _run_example("--ready-file", str(path), "--mode-timeout-s", "0.3")
    assert "Traceback" not in result.stderr
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "enter-motor-mode" in errors[0] and "hip" in errors[0], errors
    # it still tried to leave motor mode
    assert "exit-motor-mode" in result.stderr


# --- a whole run against a fake driver on the virtual bus ----------------------------------------


class FakeDrivers:
    """MIT drivers answering with the project's codec on a virtual bus, plus bus noise."""

    def __init__(self, channel: str, can_ids: dict[int, float], answer_commands: int) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.codec = MitCodec(_protocol("AK80-9"))
        self.position_rad = dict(can_ids)
        self.answer_commands = answer_commands
        self.received: list[can.Message] = []
        self.commands = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self) -> "FakeDrivers":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5)
        self.bus.shutdown()

    def _serve(self) -> None:
        while not self._stop.is_set():
            message = self.bus.recv(timeout=0.01)
            if message is None or message.arbitration_id not in self.position_rad:
                continue
            self.received.append(message)
            can_id = message.arbitration_id
            if parse_special(message.data) is None:
                self.commands += 1
                if self.commands > self.answer_commands:
                    continue
                command = self.codec.decode_command(message.data)
                moved = 0.5 * (command.position_rad - self.position_rad[can_id])
                self.position_rad[can_id] += moved
            self._send(0x100, bytes(8))  # a sensor frame
            self._send(0, bytes([0x42]) + bytes(7))  # a reply of a motor nobody waits for
            reply = MitReply(can_id, self.position_rad[can_id], 0.0, 0.0, 40.0)
            self._send(0, self.codec.encode_reply(reply))

    def _send(self, arbitration_id: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))


@pytest.fixture
def virtual_rig(tmp_path: Path) -> Iterator[tuple[Path, str]]:
    channel = uuid.uuid4().hex
    motors = {"hip": _mit_motor(1), "knee": _mit_motor(2), "wheel": {"protocol": "odrive"}}
    # receive_own_messages: the controller sees its own commands, as on udp multicast
    document = _ready_document("virtual", channel, {"receive_own_messages": True}, motors)
    document["gating_motors"] = ["hip", "knee"]
    path = tmp_path / "rig.json"
    path.write_text(json.dumps(document), encoding="utf-8")
    yield path, channel


def _report(capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1, lines
    report: dict[str, Any] = json.loads(lines[0])
    return report


def test_a_whole_hold_against_fake_drivers(
    virtual_rig: tuple[Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    path, channel = virtual_rig
    codec = MitCodec(_protocol("AK80-9"))
    with FakeDrivers(channel, {1: 0.3, 2: -0.2}, answer_commands=10**6) as drivers:
        args = ["--ready-file", str(path), "--hold-s", "0.05", "--targets", "knee=0.1"]
        assert ex.main(args) == 0
    report = _report(capsys)
    assert report["cycles"] == 50
    assert set(report["motors"]) == {"hip", "knee"}
    hip, knee = report["motors"]["hip"], report["motors"]["knee"]
    for joint in (hip, knee):
        assert joint["commands"] == joint["replies"] == 50
        assert joint["missing_replies"] == 0 and joint["exit_answered"]
    # hip holds where its first reply put it; knee was told 0.1 rad
    first_hip_rad = codec.decode_reply(codec.encode_reply(MitReply(1, 0.3, 0.0, 0.0))).position_rad
    assert hip["target_rad"] == pytest.approx(first_hip_rad, abs=1e-6)
    assert hip["max_error_rad"] < 1e-3
    assert knee["target_rad"] == 0.1
    assert knee["final_rad"] == pytest.approx(0.1, abs=2e-3)
    assert knee["max_error_rad"] < 2e-3
    # each driver saw enter, 50 commands with kp 150 and kd 3, exit
    for can_id in (1, 2):
        frames = [m.data for m in drivers.received if m.arbitration_id == can_id]
        assert parse_special(frames[0]) is MitSpecial.ENTER_MOTOR_MODE
        assert parse_special(frames[-1]) is MitSpecial.EXIT_MOTOR_MODE
        commands = [codec.decode_command(f) for f in frames[1:-1]]
        assert len(commands) == 50
        assert commands[0].kp_nm_per_rad == pytest.approx(150.0, abs=0.2)
        assert commands[0].kd_nm_s_per_rad == pytest.approx(3.0, abs=0.002)
        assert commands[0].velocity_rad_s == pytest.approx(0.0, abs=0.02)
        assert commands[0].torque_nm == pytest.approx(0.0, abs=0.01)


def test_missing_replies_are_counted_and_the_exit_code_is_1(
    virtual_rig: tuple[Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    path, channel = virtual_rig
    with FakeDrivers(channel, {1: 0.0, 2: 0.0}, answer_commands=6):
        args = ["--ready-file", str(path), "--hold-s", "0.01", "--reply-timeout-s", "0.2"]
        assert ex.main(args) == 1
    report = _report(capsys)
    joints = report["motors"].values()
    assert sum(j["replies"] for j in joints) == 6
    assert sum(j["missing_replies"] for j in joints) == 20 - 6
    assert all(j["exit_answered"] for j in joints)


def _last_is_exit(drivers: "FakeDrivers", can_id: int) -> bool:
    mine = [m.data for m in list(drivers.received) if m.arbitration_id == can_id]
    return bool(mine) and parse_special(mine[-1]) is MitSpecial.EXIT_MOTOR_MODE


def test_ctrl_c_leaves_motor_mode(
    virtual_rig: tuple[Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    path, channel = virtual_rig
    with FakeDrivers(channel, {1: 0.0, 2: 0.0}, answer_commands=10**6) as drivers:
        timer = threading.Timer(0.3, _thread.interrupt_main)
        timer.start()
        started_s = time.monotonic()
        try:
            assert ex.main(["--ready-file", str(path), "--hold-s", "30"]) == 130
        finally:
            timer.cancel()
        assert time.monotonic() - started_s < 10
        # the fake drivers' thread reads the last frames a moment later (a busy host: seen)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not all(
            _last_is_exit(drivers, can_id) for can_id in (1, 2)
        ):
            time.sleep(0.01)
    report = _report(capsys)
    assert 0 < report["cycles"] < 30_000
    for can_id in (1, 2):
        last = [m.data for m in drivers.received if m.arbitration_id == can_id][-1]
        assert parse_special(last) is MitSpecial.EXIT_MOTOR_MODE
