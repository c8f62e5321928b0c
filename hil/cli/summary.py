"""What `hil run` prints at the end: one table of the run, and (with --compare) the same
scenario's direct loop beside it."""

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from controller.walk_run import (
    OFF_COMMAND_WINDOW_S,
    WalkConfig,
    WalkLog,
    mean_speed_m_s,
    mean_speed_text,
    off_command,
    segment_speeds,
)
from hil.histogram import Histogram, summary_us
from hil.runtime.node import RSS_AFTER_TICKS, LoopStats
from hil.runtime.result import HilResult

if TYPE_CHECKING:
    from hil.rig.node import RigReport


def _percentiles_us(values_s: Histogram) -> str:
    p50, p99, most, count = summary_us(values_s)
    if count == 0:
        return "-"
    return f"p50 {p50:.0f}, p99 {p99:.0f}, max {most:.0f} µs"


def distance_m(result: HilResult) -> float:
    """Ground-truth COM travel over the run (the rig's record)."""
    rig = result.rig
    if rig is None or rig.com_x_m.size < 2:
        return float("nan")
    return float(rig.com_x_m[-1] - rig.com_x_m[0])


def hil_mean_speed_m_s(result: HilResult) -> float:
    rig = result.rig
    if rig is None:
        return float("nan")
    return mean_speed_m_s(result.experiment.walk, rig.time_s, rig.com_x_m)


def hil_mean_speed_text(result: HilResult) -> str:
    """`hil_mean_speed_m_s` as printed (`mean_speed_text`: "n/a (...)" for a short run)."""
    rig = result.rig
    if rig is None:
        return "n/a (no rig record)"
    return mean_speed_text(result.experiment.walk, rig.time_s, rig.com_x_m)


def _commanded(walk: WalkConfig) -> str:
    steps = "".join(f", {p.speed_m_s:g} from {p.time_s:g} s" for p in walk.speed_profile)
    return f"{walk.speed_m_s:g}{steps}"


OUTCOMES = ("walked", "off_command", "fell", "stopped", "failed", "interrupted")


def outcome_kind(result: HilResult) -> tuple[str, float | None]:
    """(one of OUTCOMES, when it happened in simulated seconds or None), in this precedence:
    Ctrl-C, a joint the controller failed, a fall, a node's error, a robot that walked but not
    at its command at the end (`controller.walk_run.off_command`)."""
    rig, controller = result.rig, result.controller
    if result.interrupted:
        return "interrupted", None
    if controller is not None and controller.failure is not None:
        return "stopped", controller.failure_s
    if rig is not None and rig.fall_reason:
        return "fell", rig.fall_time_s
    if result.errors:
        return "failed", None
    if _off_command(result) is not None:
        return "off_command", None
    return "walked", None


def _off_command(result: HilResult) -> tuple[float, float] | None:
    rig = result.rig
    if rig is None:
        return None
    return off_command(result.experiment.walk, rig.time_s, rig.com_x_m)


def outcome(result: HilResult) -> str:
    """`outcome_kind` as the summary prints it, with its cause."""
    kind, at_s = outcome_kind(result)
    if kind == "interrupted":
        return "INTERRUPTED (Ctrl-C)"
    if kind == "stopped":
        assert result.controller is not None and at_s is not None
        return f"STOPPED at {at_s:.3f} s: {result.controller.failure}; stop commands sent"
    if kind == "fell":
        assert result.rig is not None
        return f"FELL at {at_s:.2f} s: {result.rig.fall_reason}"
    if kind == "failed":
        return "FAILED: " + "; ".join(f"{k}: {v.message}" for k, v in result.errors.items())
    if kind == "off_command":
        speed, command = _off_command(result) or (math.nan, math.nan)
        return (
            f"OFF COMMAND: walked {speed:.3f} m/s over the last {OFF_COMMAND_WINDOW_S:g} s "
            f"against {command:g} m/s"
        )
    return "walked"


def drivers_zeroed(result: HilResult) -> str | None:
    """When the controller died or stopped the run: how long after the last command frame every
    driver's torque was zero, against the bound (the drivers' command timeout plus one plant
    step, `docs/hil.md`); None for a run that ended otherwise, or before any command."""
    rig = result.rig
    if rig is None or rig.last_command_s is None or rig.all_zero_s is None:
        return None
    if "controller" not in result.errors and not result.stopped:
        return None
    silent_ms = (rig.all_zero_s - rig.last_command_s) * 1e3
    text = f"{silent_ms:.1f} ms after the last command"
    if rig.command_timeout_s is None:
        return text
    timeout_ms, step_ms = rig.command_timeout_s * 1e3, result.experiment.walk.dt_s * 1e3
    late = "  LATE" if silent_ms > timeout_ms + step_ms + ZEROED_SLACK_MS else ""
    return f"{text} (timeout {timeout_ms:g} ms + one step){late}"


ZEROED_SLACK_MS = 0.5
"""Tolerance on the zeroing bound (half a step: float rounding of the rig's tick times)."""


def bus_row(result: HilResult) -> tuple[str, str]:
    bus = result.bus
    channels = ", ".join(f"{name}={channel}" for name, channel in bus.channels.items())
    port = f" port {bus.udp_port}+" if bus.kind == "udp_multicast" else ""
    return ("bus", f"{bus.kind} ({channels}{port})")


def summary_rows(result: HilResult) -> list[tuple[str, str]]:
    """The whole run's table (`hil run`; `hil controller` alone: no ground truth)."""
    walk = result.experiment.walk
    rows = [
        bus_row(result),
        ("mode", result.experiment.mode),
        ("controller", f"{walk.controller.upper()}-QP at {1 / walk.dt_s:.0f} Hz"),
        ("result", outcome(result)),
    ]
    if result.rig is not None:
        rows.append(("distance", f"{distance_m(result):.2f} m (ground truth)"))
        rows.append(("mean speed", f"{hil_mean_speed_text(result)} (commanded {_commanded(walk)})"))
        if walk.speed_profile:
            rows.append(("speed by segment", _segments_text(result)))
    rows += controller_rows(result) + rig_rows(result) + _bus_rows(result)
    return rows + tail_rows(result)


def _segments_text(result: HilResult) -> str:
    """Each speed-profile stretch's command → mean speed from 2 s after its start."""
    assert result.rig is not None
    segments = segment_speeds(result.experiment.walk, result.rig.time_s, result.rig.com_x_m)
    return "; ".join(f"{a:g}-{b:g} s {cmd:g} → {v:.3f}" for a, b, cmd, v in segments) + " m/s"


def spatial_rows(log: WalkLog, source: str = "estimate") -> list[tuple[str, str]]:
    """A 3D gait's sideways speed and heading change (none for a planar one), from the state
    the controller used (`source`: the estimate over HIL, the ground truth in the direct
    loop)."""
    if log.config.gait.lateral is None:
        return []
    lateral = log.mean_lateral_speed_m_s()
    command = log.config.lateral_speed_m_s
    end_deg, largest_deg = log.heading_deg()
    return [
        ("lateral speed", f"{lateral:.3f} m/s (commanded {command:g}; {source})"),
        ("heading", f"{end_deg:+.1f}° at the end, {largest_deg:.1f}° at most ({source})"),
    ]


def spatial_figures(log: WalkLog) -> dict[str, float | None]:
    """`spatial_rows` as JSON figures (none for a planar gait; null where not finite)."""
    if log.config.gait.lateral is None:
        return {}
    end_deg, largest_deg = log.heading_deg()
    figures = {
        "mean_lateral_speed_m_s": log.mean_lateral_speed_m_s(),
        "heading_end_deg": end_deg,
        "heading_max_deg": largest_deg,
    }
    return {k: v if math.isfinite(v) else None for k, v in figures.items()}


def controller_rows(result: HilResult) -> list[tuple[str, str]]:
    controller = result.controller
    if controller is None:
        return []
    log = controller.walk
    rows = [("steps", str(len(log.events))), *spatial_rows(log)]
    rows += [(f"RMS {name}", f"{v:.4f}") for name, v in log.tracking_rms().items()]
    timing = controller.timing
    rows.append(("tick compute", _percentiles_us(timing.compute_s)))
    rows.append(("  estimate", _percentiles_us(timing.estimate_s)))
    rows.append(("  plan", _percentiles_us(timing.plan_s)))
    rows.append(("  QP", _percentiles_us(timing.qp_s)))
    if result.experiment.mode == "realtime":
        stats = controller.stats
        ticks = max(controller.ticks, 1)
        rows.append(("scheduling", stats.scheduling))
        rows.append(("tick total", _percentiles_us(stats.busy_s)))
        rows.append(("  I/O", _percentiles_us(stats.io_s)))
        rows.append(("tick lateness", _percentiles_us(stats.lateness_s)))
        rows.append(
            (
                "deadline misses",
                f"{stats.deadline_misses} of {ticks} "
                f"({100 * stats.deadline_misses / ticks:.2f}%), "
                f"{stats.skipped_ticks} ticks skipped",
            )
        )
    sent = sum(p["sent"] for p in controller.ports.values())
    received = sum(p["received"] for p in controller.ports.values())
    c = controller.counters
    rows.append(
        (
            "frames (controller)",
            f"sent {sent}, received {received}, malformed {c['malformed']}, "
            f"unknown {c['unknown']}, driver faults {c['driver_faults']}",
        )
    )
    if controller.can_log_frames:
        rows.append(("CAN log", f"{controller.can_log_frames} frames"))
    return rows


def windings_row(rig: "RigReport") -> str | None:
    """The hottest winding of the run and how far its driver derated (None: no thermal
    model): a long fast run slows as its drivers derate."""
    heated = [(d.hottest_c, d) for d in rig.drivers if d.hottest_c is not None]
    if not heated:
        return None
    hottest_c, hottest = max(heated, key=lambda pair: pair[0])
    text = f"hottest {hottest_c:.1f} °C ({hottest.joint})"
    derated = [d for _, d in heated if d.least_derating < 1.0]
    if not derated:
        return f"{text}, no driver derated"
    most = min(derated, key=lambda d: d.least_derating)
    return (
        f"{text}; {len(derated)} of {len(heated)} drivers derated, {most.joint}'s down to "
        f"{100 * most.least_derating:.0f}% of its current limit"
    )


def rig_rows(result: HilResult) -> list[tuple[str, str]]:
    """The drivers' counters, when they zeroed, and (real time) the rig's timing."""
    rig = result.rig
    if rig is None:
        return []

    def total(counter: str) -> int:
        return sum(d.total(counter) for d in rig.drivers)

    rows = [
        (
            "drivers",
            f"commands {total('commands')}, malformed {total('malformed')}, "
            f"torque clipped {total('clipped')} times ({total('clipped_speed_changed')} speed "
            f"changed since the reply, {total('clipped_over_envelope')} over the envelope), "
            f"timeouts {total('timeouts')}, "
            f"faults {total('faults')}",
        )
    ]
    windings = windings_row(rig)
    if windings is not None:
        rows.append(("windings", windings))
    if rig.unaddressed:
        ids = ", ".join(f"{key} ×{n}" for key, n in sorted(rig.unaddressed.items()))
        rows.append(("frames for no driver", ids))
    zeroed = drivers_zeroed(result)
    if zeroed is not None:
        rows.append(("drivers zeroed", zeroed))
    if result.experiment.mode == "realtime":
        rows.append(("rig scheduling", rig.stats.scheduling))
        rows.append(("latency cmd→torque", _percentiles_us(rig.latency_s)))
        rows.append(("rig step lateness", _percentiles_us(rig.stats.lateness_s)))
        rows.append(("rig steps skipped", f"{rig.stats.skipped_ticks} (its plant's time slipped)"))
    return rows


def memory_text(stats: LoopStats) -> str:
    """RSS after the first ticks and at the end, and (a run of a minute or more) the growth per
    minute of wall time."""
    grown_mb, minutes = stats.rss_end_mb - stats.rss_start_mb, stats.rss_minutes
    rate = f", {grown_mb / minutes:+.2f} MB/min" if minutes >= 1.0 else ""
    return (
        f"RSS {stats.rss_start_mb:.1f} MB after {RSS_AFTER_TICKS} ticks, "
        f"{stats.rss_end_mb:.1f} MB at the end ({grown_mb:+.1f} MB in {minutes:.1f} min{rate})"
    )


def tail_rows(result: HilResult) -> list[tuple[str, str]]:
    """Datagrams that were no CAN frame, telemetry cost, wall time."""
    rows = []
    noise = {
        role: sum(p.get("undecodable", 0) for p in report.ports.values())
        for role, report in (("controller", result.controller), ("rig", result.rig))
        if report is not None
    }
    if any(noise.values()):
        counts = ", ".join(f"{role} {n}" for role, n in noise.items())
        rows.append(("undecodable datagrams", f"{counts} (dropped: not python-can packets)"))
    for role, report in (("controller", result.controller), ("rig", result.rig)):
        if report is not None and report.stats.telemetry_s:
            rows.append((f"telemetry ({role})", _percentiles_us(report.stats.telemetry_s)))
    shared = result.bus.kind == "virtual" and result.rig is not None
    for role, report in (("controller", result.controller), ("rig", result.rig)):
        if report is not None and math.isfinite(report.stats.rss_start_mb):
            text = memory_text(report.stats)
            rows.append(
                (f"memory ({role})", text + (" (one process: both nodes)" if shared else ""))
            )
    rows.append(("wall time", wall_text(result)))
    return rows


def wall_text(result: HilResult) -> str:
    """The whole run's wall time and, lock-step, its ticks' own real-time factor."""
    text = f"{result.wall_s:.1f} s for {result.experiment.walk.duration_s:g} s simulated"
    controller = result.controller
    if result.experiment.mode != "lockstep" or controller is None:
        return text
    ticking_s = controller.stats.ticking_s
    if not math.isfinite(ticking_s) or ticking_s <= 0.0:
        return text
    simulated_s = controller.ticks * result.experiment.walk.dt_s
    return f"{text}; ticks {ticking_s:.1f} s, {simulated_s / ticking_s:.2f}x real time"


def _bus_rows(result: HilResult) -> list[tuple[str, str]]:
    """Per timed bus: load, latency, losses; then the faults seen and the events."""
    controller = result.controller
    rows = []
    if controller is not None:
        for name, load in controller.buses.items():
            flag = "  OVERLOADED" if load.overloaded else ""
            rows.append(
                (
                    f"bus {name}",
                    f"{load.bitrate / 1e6:g} Mbit/s, load {100 * load.load:.1f}% "
                    f"(offered {100 * load.offered:.1f}%), {load.frames} frames{flag}",
                )
            )
            rows.append(
                (
                    "  queued → received",
                    f"p50 {load.latency_p50_s * 1e6:.0f}, p99 {load.latency_p99_s * 1e6:.0f}, "
                    f"max {load.latency_max_s * 1e6:.0f} µs",
                )
            )
            rows.append(
                (
                    "  lost",
                    f"dropped {load.dropped}, error frames {load.error_frames}, bus-off "
                    f"{load.lost_bus_off}, tx queue full {load.tx_overflow}, "
                    f"still queued {load.undelivered}"
                    + (
                        f", transport errors {load.transport_errors}"
                        if load.transport_errors
                        else ""
                    ),
                )
            )
        link = controller.link
        if controller.buses or link["missed_replies"] or link["missed_sensor_samples"]:
            rows.append(
                (
                    "faults seen",
                    f"missed replies {link['missed_replies']:.0f}, missed sensor samples "
                    f"{link['missed_sensor_samples']:.0f}, oldest measurement used "
                    f"{link['max_age_s'] * 1e3:.0f} ms, drivers re-enabled {link['reenabled']:.0f}",
                )
            )
    rows += [("event", f"{t:.3f} s  {text}") for t, text in result.events]
    return rows


def comparison_rows(result: HilResult, direct: WalkLog) -> list[tuple[str, str]]:
    """The HIL run beside the direct loop of the same scenario (ground truth on both sides)."""
    direct_outcome = (
        "walked"
        if direct.fall_reason is None
        else f"fell at {direct.fall_time_s:.2f} s ({direct.fall_reason})"
    )
    rows = [
        ("result", f"HIL {outcome(result)}, direct {direct_outcome}"),
        (
            "distance",
            f"HIL {distance_m(result):.3f} m, "
            f"direct {direct.com_x_m[-1] - direct.com_x_m[0]:.3f} m",
        ),
        (
            "mean speed",
            f"HIL {hil_mean_speed_text(result)}, direct {direct.mean_speed_text()}",
        ),
    ]
    if result.rig is not None and min(result.rig.com_x_m.size, direct.com_x_m.size) > 0:
        n = min(result.rig.com_x_m.size, direct.com_x_m.size)
        difference = result.rig.com_x_m[:n] - direct.com_x_m[:n]
        rows.append(
            (
                "COM x difference",
                f"RMS {np.sqrt(np.mean(difference**2)):.4f} m, end {difference[-1]:+.4f} m",
            )
        )
    if result.controller is not None:
        hil_rms = result.controller.walk.tracking_rms()
        for name, value in direct.tracking_rms().items():
            rows.append((f"RMS {name}", f"HIL {hil_rms[name]:.4f}, direct {value:.4f}"))
    return rows


def format_table(rows: Sequence[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
