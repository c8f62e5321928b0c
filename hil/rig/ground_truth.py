"""`hil rig --json FILE`: what the emulated robot saw, as one JSON document for a test or
a script: why the run ended, whether the robot fell, how far it went, the base's path, and per
driver its end state and counters (commands, clipped, timeouts, faults, malformed frames)."""

from dataclasses import asdict
from typing import Any

from hil.histogram import Histogram, summary_us
from hil.rig.node import RigReport

TRAJECTORY_PERIOD_S = 0.01
"""The base path in the document (x, z, pitch; COM x) is sampled at 100 Hz (the recording has
every tick)."""


def end_reason(
    report: RigReport, interrupted: bool, duration_s: float, dt_s: float
) -> tuple[str, str]:
    """(kind, sentence): interrupted, fell, controller_done (lock-step: every driver out of
    motor mode, then silence; real time: the rig ends once none is in motor mode),
    controller_lost, failed, duration."""
    if interrupted:
        return "interrupted", "Ctrl-C"
    if report.fall_reason is not None and report.fall_time_s is not None:
        return "fell", f"fell at {report.fall_time_s:.2f} s: {report.fall_reason}"
    error = report.error
    if error is not None and error.type == "PeerLost":
        if not any(d.active for d in report.drivers) and report.last_command_s is not None:
            return "controller_done", f"every driver out of motor mode, then {error.message}"
        return "controller_lost", error.message
    if error is not None:
        return "failed", str(error)
    if report.ticks < round(duration_s / dt_s) and not any(d.active for d in report.drivers):
        return "controller_done", f"every driver out of motor mode at {report.ticks * dt_s:g} s"
    return "duration", f"{duration_s:g} s simulated"


def _trajectory(report: RigReport, dt_s: float) -> dict[str, list[float]]:
    stride = max(1, round(TRAJECTORY_PERIOD_S / dt_s))
    return {
        "time_s": report.time_s[::stride].round(6).tolist(),
        "base_x_m": report.base_x_m[::stride].round(6).tolist(),
        "base_z_m": report.base_z_m[::stride].round(6).tolist(),
        "base_pitch_rad": report.base_pitch_rad[::stride].round(6).tolist(),
        "com_x_m": report.com_x_m[::stride].round(6).tolist(),
    }


def _percentiles_us(values_s: Histogram) -> dict[str, float] | None:
    p50, p99, most, count = summary_us(values_s)
    return None if count == 0 else {"p50": p50, "p99": p99, "max": most}


def ground_truth(
    report: RigReport, run_id: str, mode: str, dt_s: float, duration_s: float, interrupted: bool
) -> dict[str, Any]:
    kind, detail = end_reason(report, interrupted, duration_s, dt_s)
    com = report.com_x_m
    return {
        "run_id": run_id,
        "mode": mode,
        "ended": {"reason": kind, "detail": detail, "time_s": report.ticks * dt_s},
        "fell": report.fall_reason is not None,
        "fall": None
        if report.fall_reason is None
        else {"time_s": report.fall_time_s, "reason": report.fall_reason},
        "ticks": report.ticks,
        "distance_m": float(com[-1] - com[0]) if com.size >= 2 else 0.0,
        "trajectory": _trajectory(report, dt_s),
        "drivers": {
            d.joint: {
                "bus": d.bus,
                "can_id": d.can_id,
                "in_motor_mode": d.active,
                "timed_out": d.timed_out,
                "torque_nm": d.torque_nm,
                "position_rad": d.position_rad,
                "velocity_rad_s": d.velocity_rad_s,
                "counters": asdict(d.counters),
                "hottest_c": d.hottest_c,
                "least_derating": d.least_derating,
            }
            for d in report.drivers
        },
        "last_command_s": report.last_command_s,
        "all_zero_s": report.all_zero_s,
        "frames": {"unaddressed": report.unaddressed, "ports": report.ports},
        "latency_cmd_to_torque_us": _percentiles_us(report.latency_s),
        "events": [[t, text] for t, text in report.events],
        "error": None if report.error is None else str(report.error),
    }
