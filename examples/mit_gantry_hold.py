#!/usr/bin/env python3
"""Hold every MIT-mode joint of the emulated robot still: an external controller that shares
nothing with this project.

It imports only python-can and the Python standard library and builds and parses the MIT-mode
bytes itself, from the table in docs/protocols.md ("MIT mode"). Use it as a template for driving
the emulated robot (`hil rig`) with your own code:

    terminal 1:  hil rig --bus udp_multicast --ready-file /tmp/rig.json --hold-s 10
    terminal 2:  python examples/mit_gantry_hold.py --ready-file /tmp/rig.json

What it does:
1. waits for the rig's ready file (JSON: run id, mode, dt_s, buses, motors with their MIT
   ranges), written once the rig's buses are open; opens those buses with python-can;
2. enters motor mode on every MIT motor (motors of other protocols are skipped) and takes each
   motor's first reply as its hold target (`--targets NAME=RAD,...` overrides);
3. for `--hold-s` seconds, once per dt_s: sends each motor p_des = target, v_des = 0, `--kp`,
   `--kd`, t_ff = 0 and waits for its reply. round(hold_s / dt_s) cycles: in lock-step mode the
   rig steps one tick per complete set of commands; in realtime mode the sleep paces the loop;
4. exits motor mode on every motor (also on Ctrl-C or an error) and closes the buses.

Angles are the protocol's: the joint-side (output) angle in the motor's own frame, the motor's
direction and zero offset not applied. Targets and the report are in that frame too, which is
all that holding needs.

Progress goes to stderr. At the end one JSON line goes to stdout:

    {"motors": {NAME: {"target_rad", "final_rad", "max_error_rad", "commands", "replies",
                       "missing_replies", "exit_answered"}}, "cycles": N}

final_rad is the last reply's position (normally the exit-motor-mode reply's); max_error_rad is
the largest |position - target| over the second half of the hold. Exit code 0 when every frame
was answered, 1 when a reply was missing, 2 for a setup error (ready file, bus, a motor that never
answers), 130 on Ctrl-C.
"""

import argparse
import json
import math
import sys
import time
from array import array
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

PROG = "mit_gantry_hold"
DESCRIPTION = "Hold every MIT-mode joint of the emulated robot (hil rig) at a fixed angle."
ENTER_MOTOR_MODE = bytes.fromhex("FF FF FF FF FF FF FF FC")
EXIT_MOTOR_MODE = bytes.fromhex("FF FF FF FF FF FF FF FD")
KATZ_REPLY_BYTES = 6
CUBEMARS_REPLY_BYTES = 8
MODE_RETRY_PERIOD_S = 0.5
"""Enter/exit motor mode is resent at this period until answered (both are idempotent)."""
FILE_POLL_PERIOD_S = 0.05
PARTIAL_WRITE_GRACE_S = 1.0
"""How long invalid JSON is re-read, in case the file was caught half-written."""
RANGE_KEYS = (
    "position_max_rad",
    "velocity_max_rad_s",
    "torque_max_nm",
    "kp_max_nm_per_rad",
    "kd_max_nm_s_per_rad",
)


class SetupError(Exception):
    """A problem that stops the run; printed as one line, without a traceback."""


# ---------------------------------------------------------------------------------------------
# MIT-mode bytes


def f32(x: float) -> float:
    """x rounded to IEEE float32, as C rounds every float operation of the Katz firmware."""
    return array("f", (x,))[0]


@dataclass(frozen=True)
class UintField:
    """A float over [x_min, x_max] carried as a `bits`-bit unsigned integer."""

    x_min: float
    x_max: float
    bits: int

    @property
    def max_code(self) -> int:
        return (1 << self.bits) - 1

    def encode(self, x: float) -> int:
        """Clamp (NaN to x_min, as fmaxf does), then u = (int)((x - x_min)·(2^bits - 1)/span),
        each step in float32 and truncated: the firmware's float_to_uint, bit for bit."""
        lo, hi = f32(self.x_min), f32(self.x_max)
        clamped = lo if math.isnan(x) else f32(min(max(x, lo), hi))
        scaled = f32(f32(clamped - lo) * self.max_code)
        return min(int(f32(scaled / f32(hi - lo))), self.max_code)

    def decode(self, u: int) -> float:
        """x = u·span/(2^bits - 1) + x_min, each step in float32 (the firmware's uint_to_float)."""
        lo, hi = f32(self.x_min), f32(self.x_max)
        return f32(f32(f32(u * f32(hi - lo)) / self.max_code) + lo)


@dataclass(frozen=True)
class MitRanges:
    """One motor model's MIT scales (the ready file's "ranges")."""

    position_max_rad: float
    velocity_max_rad_s: float
    torque_max_nm: float
    kp_max_nm_per_rad: float
    kd_max_nm_s_per_rad: float

    @property
    def position(self) -> UintField:
        return UintField(-self.position_max_rad, self.position_max_rad, 16)

    @property
    def velocity(self) -> UintField:
        return UintField(-self.velocity_max_rad_s, self.velocity_max_rad_s, 12)

    @property
    def torque(self) -> UintField:
        return UintField(-self.torque_max_nm, self.torque_max_nm, 12)

    @property
    def kp(self) -> UintField:
        return UintField(0.0, self.kp_max_nm_per_rad, 12)

    @property
    def kd(self) -> UintField:
        return UintField(0.0, self.kd_max_nm_s_per_rad, 12)


def pack_command(
    ranges: MitRanges,
    position_rad: float,
    velocity_rad_s: float,
    kp_nm_per_rad: float,
    kd_nm_s_per_rad: float,
    torque_nm: float,
) -> bytes:
    """B0-B1 p[15:0], B2 v[11:4], B3 v[3:0]<<4 | kp[11:8], B4 kp[7:0], B5 kd[11:4],
    B6 kd[3:0]<<4 | t[11:8], B7 t[7:0]; out-of-range values are clamped."""
    p = ranges.position.encode(position_rad)
    v = ranges.velocity.encode(velocity_rad_s)
    kp = ranges.kp.encode(kp_nm_per_rad)
    kd = ranges.kd.encode(kd_nm_s_per_rad)
    t = ranges.torque.encode(torque_nm)
    return bytes(
        (
            p >> 8,
            p & 0xFF,
            v >> 4,
            (v & 0xF) << 4 | kp >> 8,
            kp & 0xFF,
            kd >> 4,
            (kd & 0xF) << 4 | t >> 8,
            t & 0xFF,
        )
    )


@dataclass(frozen=True)
class MitReply:
    driver_id: int
    position_rad: float
    velocity_rad_s: float
    torque_nm: float
    temperature_c: int | None = None
    """Only in the 8-byte CubeMars reply."""
    error_code: int | None = None
    """Only in the 8-byte CubeMars reply: 0 none, 1 over-temperature, ... 6."""


def parse_reply(ranges: MitRanges, data: bytes | bytearray) -> MitReply | None:
    """B0 id, B1-B2 p, B3 v[11:4], B4 v[3:0]<<4 | t[11:8], B5 t[7:0] (Katz, 6 bytes), plus B6
    temperature and B7 error code (CubeMars, 8 bytes). None for any other length."""
    if len(data) not in (KATZ_REPLY_BYTES, CUBEMARS_REPLY_BYTES):
        return None
    p = data[1] << 8 | data[2]
    v = data[3] << 4 | data[4] >> 4
    t = (data[4] & 0xF) << 8 | data[5]
    cubemars = len(data) == CUBEMARS_REPLY_BYTES
    return MitReply(
        driver_id=data[0],
        position_rad=ranges.position.decode(p),
        velocity_rad_s=ranges.velocity.decode(v),
        torque_nm=ranges.torque.decode(t),
        temperature_c=data[6] if cubemars else None,
        error_code=data[7] if cubemars else None,
    )


# ---------------------------------------------------------------------------------------------
# The ready file


@dataclass(frozen=True)
class Motor:
    name: str
    bus: str
    can_id: int
    reply_id: int
    ranges: MitRanges


def read_ready_file(path: Path, wait_s: float) -> dict[str, Any]:
    """Wait up to wait_s for the file to exist, then parse it."""
    deadline_s = time.monotonic() + wait_s
    while not path.exists():
        if time.monotonic() >= deadline_s:
            raise SetupError(
                f"ready file {path} did not appear within {wait_s:g} s "
                f"(is `hil rig --ready-file {path}` running?)"
            )
        time.sleep(FILE_POLL_PERIOD_S)
    grace_end_s = time.monotonic() + PARTIAL_WRITE_GRACE_S
    while True:
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
            break
        except OSError as error:
            raise SetupError(f"cannot read ready file {path}: {error.strerror}") from None
        except ValueError as error:  # JSONDecodeError, UnicodeDecodeError
            if time.monotonic() >= grace_end_s:
                raise SetupError(f"ready file {path} is not valid JSON: {error}") from None
            time.sleep(FILE_POLL_PERIOD_S)
    if not isinstance(document, dict):
        raise SetupError(f"ready file {path}: expected a JSON object")
    return document


def section(document: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = document.get(key)
    if not isinstance(value, dict):
        raise SetupError(f"ready file: {key!r} is missing or not an object")
    return value


def mit_motors(ready: Mapping[str, Any]) -> list[Motor]:
    """The MIT-mode motors of the ready file; the others are skipped with a note on stderr."""
    bus_names = section(ready, "buses").keys()
    motors: list[Motor] = []
    for name, entry in section(ready, "motors").items():
        if not isinstance(entry, dict):
            raise SetupError(f"ready file: motor {name!r} is not an object")
        if entry.get("protocol") != "mit":
            note(f"skipping motor {name}: protocol {entry.get('protocol')!r} is not MIT mode")
            continue
        try:
            ranges = MitRanges(*(float(entry["ranges"][key]) for key in RANGE_KEYS))
            motor = Motor(
                str(name), str(entry["bus"]), int(entry["can_id"]), int(entry["reply_id"]), ranges
            )
        except KeyError as error:
            raise SetupError(f"ready file: motor {name!r} lacks {error}") from None
        except (TypeError, ValueError) as error:
            raise SetupError(f"ready file: motor {name!r} is malformed: {error}") from None
        check_motor(motor, bus_names, motors)
        motors.append(motor)
    if not motors:
        raise SetupError("ready file: no motor speaks MIT mode; nothing to hold")
    return motors


def check_motor(motor: Motor, bus_names: Iterable[str], earlier: Sequence[Motor]) -> None:
    if motor.bus not in bus_names:
        raise SetupError(f"motor {motor.name}: bus {motor.bus!r} is not in the ready file")
    if not 0 <= motor.can_id <= 0xFF:
        raise SetupError(f"motor {motor.name}: can_id {motor.can_id} does not fit reply byte 0")
    if motor.can_id == motor.reply_id:
        raise SetupError(f"motor {motor.name}: can_id and reply_id are both {motor.can_id}")
    for other in earlier:
        if (other.bus, other.can_id) == (motor.bus, motor.can_id):
            raise SetupError(f"motors {other.name} and {motor.name} share id {motor.can_id}")


def check_lockstep_gating(ready: Mapping[str, Any], motors: Sequence[Motor]) -> None:
    """In lock-step the rig waits for a command to every gating motor before each tick."""
    ungated = set(ready.get("gating_motors", [])) - {m.name for m in motors}
    if ready.get("mode") == "lockstep" and ungated:
        note(f"warning: lock-step rig gates on {sorted(ungated)}, which get no command here")


def parse_targets(text: str | None, motors: Sequence[Motor]) -> dict[str, float]:
    """'NAME=RAD,NAME=RAD' -> {name: rad}."""
    if not text:
        return {}
    names = {m.name for m in motors}
    targets: dict[str, float] = {}
    for item in text.split(","):
        name, _, value = item.partition("=")
        name = name.strip()
        try:
            target_rad = float(value)
        except ValueError:
            raise SetupError(f"--targets: {item!r} is not NAME=RAD") from None
        if name not in names:
            raise SetupError(f"--targets: no MIT motor {name!r} (have: {', '.join(sorted(names))})")
        if not math.isfinite(target_rad):
            raise SetupError(f"--targets: {name} target must be finite")
        targets[name] = target_rad
    return targets


# ---------------------------------------------------------------------------------------------
# Buses


def open_buses(ready: Mapping[str, Any], names: Iterable[str]) -> dict[str, can.BusABC]:
    buses_doc = section(ready, "buses")
    opened: dict[str, can.BusABC] = {}
    for name in sorted(set(names)):
        entry = buses_doc[name]
        try:
            interface, channel = entry["interface"], entry["channel"]
            kwargs = dict(entry.get("kwargs", {}))
        except (KeyError, TypeError, ValueError, AttributeError):
            close_buses(opened)
            raise SetupError(f"ready file: bus {name!r} lacks interface/channel/kwargs") from None
        try:
            opened[name] = can.Bus(interface=interface, channel=channel, **kwargs)
        except Exception as error:  # python-can raises CanError, OSError, ValueError, ImportError
            close_buses(opened)
            reason = " ".join(str(error).split()) or type(error).__name__
            raise SetupError(f"bus {name} ({interface} {channel}) won't open: {reason}") from None
    return opened


def close_buses(buses: Mapping[str, can.BusABC]) -> None:
    for bus in buses.values():
        bus.shutdown()


def send(bus: can.BusABC, can_id: int, data: bytes) -> None:
    """Classic CAN, standard 11-bit id."""
    bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False, is_fd=False))


def drain(buses: Mapping[str, can.BusABC]) -> None:
    """Drop frames already queued (late replies, echoes) so each cycle pairs with its replies."""
    for bus in buses.values():
        while bus.recv(timeout=0.0) is not None:
            pass


def collect_replies(
    buses: Mapping[str, can.BusABC], motors: Sequence[Motor], timeout_s: float
) -> dict[str, MitReply]:
    """One reply per motor, by name, within timeout_s; frames that are not a waited-for reply
    (sensor frames, echoed commands, other motors' repeats) are ignored."""
    deadline_s = time.monotonic() + timeout_s
    replies: dict[str, MitReply] = {}
    for bus_name, bus in buses.items():
        waiting = {(m.reply_id, m.can_id): m for m in motors if m.bus == bus_name}
        while waiting:
            message = bus.recv(timeout=max(deadline_s - time.monotonic(), 0.0))
            if message is None:
                break
            if message.is_extended_id or message.is_remote_frame or message.is_error_frame:
                continue
            if not message.data:
                continue
            motor = waiting.get((message.arbitration_id, message.data[0]))
            reply = None if motor is None else parse_reply(motor.ranges, message.data)
            if motor is not None and reply is not None:
                replies[motor.name] = reply
                del waiting[(motor.reply_id, motor.can_id)]
    return replies


def switch_mode(
    buses: Mapping[str, can.BusABC], motors: Sequence[Motor], frame: bytes, timeout_s: float
) -> dict[str, MitReply]:
    """Send an enter/exit-motor-mode frame to each motor until it answers or timeout_s passes."""
    deadline_s = time.monotonic() + timeout_s
    replies: dict[str, MitReply] = {}
    while True:
        pending = [m for m in motors if m.name not in replies]
        for motor in pending:
            send(buses[motor.bus], motor.can_id, frame)
        remaining_s = deadline_s - time.monotonic()
        replies |= collect_replies(buses, pending, min(MODE_RETRY_PERIOD_S, max(remaining_s, 0)))
        if len(replies) == len(motors) or time.monotonic() >= deadline_s:
            return replies


# ---------------------------------------------------------------------------------------------
# The hold


@dataclass
class JointReport:
    target_rad: float
    final_rad: float
    max_error_rad: float | None = None
    commands: int = 0
    replies: int = 0
    missing_replies: int = 0
    exit_answered: bool = False
    driver_error_code: int = 0
    """The last CubeMars error code seen (not reported; changes are noted on stderr)."""

    def as_json(self) -> dict[str, Any]:
        def rounded(x: float | None) -> float | None:
            return None if x is None else round(x, 7)

        return {
            "target_rad": rounded(self.target_rad),
            "final_rad": rounded(self.final_rad),
            "max_error_rad": rounded(self.max_error_rad),
            "commands": self.commands,
            "replies": self.replies,
            "missing_replies": self.missing_replies,
            "exit_answered": self.exit_answered,
        }


@dataclass(frozen=True)
class HoldSettings:
    hold_s: float
    dt_s: float
    kp_nm_per_rad: float
    kd_nm_s_per_rad: float
    reply_timeout_s: float
    mode_timeout_s: float


def enter_motor_mode(
    buses: Mapping[str, can.BusABC],
    motors: Sequence[Motor],
    overrides: Mapping[str, float],
    timeout_s: float,
) -> dict[str, JointReport]:
    """Enter motor mode; the first replies' positions are the hold targets unless overridden."""
    first = switch_mode(buses, motors, ENTER_MOTOR_MODE, timeout_s)
    silent = [f"{m.name} ({m.bus}, id {m.can_id})" for m in motors if m.name not in first]
    if silent:
        names = ", ".join(silent)
        raise SetupError(f"no reply to enter-motor-mode within {timeout_s:g} s: {names}")
    reports = {}
    for motor in motors:
        position_rad = first[motor.name].position_rad
        target_rad = overrides.get(motor.name, position_rad)
        reports[motor.name] = JointReport(target_rad=target_rad, final_rad=position_rad)
        note(f"{motor.name}: in motor mode at {position_rad:+.4f} rad, holding {target_rad:+.4f}")
    return reports


def hold(
    buses: Mapping[str, can.BusABC],
    motors: Sequence[Motor],
    reports: Mapping[str, JointReport],
    settings: HoldSettings,
    cycles_done: list[int],
) -> None:
    """round(hold_s / dt_s) cycles of one command and one reply per motor, paced at dt_s."""
    n_cycles = round(settings.hold_s / settings.dt_s)
    progress_every = max(round(1.0 / settings.dt_s), 1)
    commands = {
        m.name: pack_command(
            m.ranges,
            reports[m.name].target_rad,
            0.0,
            settings.kp_nm_per_rad,
            settings.kd_nm_s_per_rad,
            0.0,
        )
        for m in motors
    }
    start_s = time.monotonic()
    for cycle in range(n_cycles):
        drain(buses)
        for motor in motors:
            send(buses[motor.bus], motor.can_id, commands[motor.name])
            reports[motor.name].commands += 1
        replies = collect_replies(buses, motors, settings.reply_timeout_s)
        for motor in motors:
            record(reports[motor.name], replies.get(motor.name), cycle >= n_cycles // 2)
        cycles_done[0] = cycle + 1
        if (cycle + 1) % progress_every == 0:
            missing = sum(r.missing_replies for r in reports.values())
            note(f"cycle {cycle + 1}/{n_cycles}, missing replies so far: {missing}")
        time.sleep(max(start_s + (cycle + 1) * settings.dt_s - time.monotonic(), 0.0))


def record(report: JointReport, reply: MitReply | None, second_half: bool) -> None:
    if reply is None:
        report.missing_replies += 1
        return
    report.replies += 1
    report.final_rad = reply.position_rad
    if second_half:
        error_rad = abs(reply.position_rad - report.target_rad)
        report.max_error_rad = max(report.max_error_rad or 0.0, error_rad)
    if reply.error_code is not None and reply.error_code != report.driver_error_code:
        note(f"driver {reply.driver_id}: error code {reply.error_code} (0 is none)")
        report.driver_error_code = reply.error_code


def exit_motor_mode(
    buses: Mapping[str, can.BusABC],
    motors: Sequence[Motor],
    reports: Mapping[str, JointReport],
    timeout_s: float,
) -> None:
    replies = switch_mode(buses, motors, EXIT_MOTOR_MODE, timeout_s)
    for motor in motors:
        reply = replies.get(motor.name)
        if reply is None:
            note(f"warning: {motor.name} did not answer exit-motor-mode within {timeout_s:g} s")
        elif motor.name in reports:
            reports[motor.name].exit_answered = True
            reports[motor.name].final_rad = reply.position_rad


def control(
    buses: Mapping[str, can.BusABC],
    motors: Sequence[Motor],
    overrides: Mapping[str, float],
    settings: HoldSettings,
) -> int:
    """Enter, hold, and exit motor mode whatever happens; print the report; the exit code."""
    reports: dict[str, JointReport] = {}
    cycles_done = [0]
    interrupted = False
    try:
        reports = enter_motor_mode(buses, motors, overrides, settings.mode_timeout_s)
        hold(buses, motors, reports, settings, cycles_done)
    except KeyboardInterrupt:
        interrupted = True
        note("interrupted: leaving motor mode")
    finally:
        exit_motor_mode(buses, motors, reports, settings.mode_timeout_s)
    motors_json = {name: report.as_json() for name, report in reports.items()}
    print(json.dumps({"motors": motors_json, "cycles": cycles_done[0]}), flush=True)
    if interrupted:
        return 130
    all_answered = all(r.missing_replies == 0 and r.exit_answered for r in reports.values())
    return 0 if all_answered else 1


# ---------------------------------------------------------------------------------------------
# Command line


def note(text: str) -> None:
    print(f"{PROG}: {text}", file=sys.stderr, flush=True)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION)
    parser.add_argument("--ready-file", type=Path, required=True, help="the rig's ready file")
    parser.add_argument("--wait-s", type=float, default=60.0, help="wait this long for it")
    parser.add_argument("--hold-s", type=float, default=3.0, help="how long to hold")
    parser.add_argument("--kp", type=float, default=150.0, help="stiffness, N·m/rad")
    parser.add_argument("--kd", type=float, default=3.0, help="damping, N·m·s/rad")
    parser.add_argument("--targets", help="NAME=RAD,... instead of the first replies' positions")
    parser.add_argument("--reply-timeout-s", type=float, default=0.1, help="per command")
    parser.add_argument(
        "--mode-timeout-s", type=float, default=5.0, help="for the enter/exit-motor-mode replies"
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    buses: dict[str, can.BusABC] = {}
    try:
        ready = read_ready_file(args.ready_file, args.wait_s)
        dt_s = ready.get("dt_s")
        if not isinstance(dt_s, int | float) or not dt_s > 0:
            raise SetupError(f"ready file: dt_s must be a positive number, got {dt_s!r}")
        settings = HoldSettings(
            args.hold_s, float(dt_s), args.kp, args.kd, args.reply_timeout_s, args.mode_timeout_s
        )
        motors = mit_motors(ready)
        overrides = parse_targets(args.targets, motors)
        check_lockstep_gating(ready, motors)
        buses = open_buses(ready, (m.bus for m in motors))
        note(f"run {ready.get('run_id')}, {ready.get('mode')}, dt {dt_s:g} s, {len(motors)} motors")
        return control(buses, motors, overrides, settings)
    except SetupError as error:
        note(f"error: {error}")
        return 2
    except (can.CanError, OSError) as error:
        note(f"error: CAN: {' '.join(str(error).split())}")
        return 2
    except KeyboardInterrupt:
        note("interrupted")
        return 130
    finally:
        close_buses(buses)


if __name__ == "__main__":
    sys.exit(main())
