"""The HIL path's benchmark: lock-step throughput over each transport side by side (both
controllers, telemetry on and off); then, over each of udp_multicast and shm (two spawned
processes), real time under each scheduling (SCHED_FIFO, CPU pinning, mlockall; root or
CAP_SYS_NICE), held on the gantry and walking, and 30 s runs of real time with their deadline
misses, tick jitter, command → torque latency and the controller tick's time breakdown. The
tables that compare run their rows in turns, `--rounds` times: this VM's speed drifts by tens
of percent within minutes, and a row's spread over the rounds shows by how much.

The machine's own floor comes first: two processes pacing an empty 1 kHz loop, side by side;
then the shm bus's own cost, a frame to another process and back.

Run: ./dev.sh bench   (or .venv/bin/python -m bench.bench_hil [--realtime-s 30]
[--scheduling-s 30] [--lockstep-s 10] [--rounds 2] [--transports udp_multicast,shm])
"""

import argparse
import multiprocessing as mp
import os
import time
from typing import Any

import numpy as np

from bench.timing import machine_line
from controller.walk_run import WalkConfig
from hil.cli.summary import distance_m, outcome
from hil.config.experiment import Experiment
from hil.histogram import Histogram, summary_us
from hil.runtime.launch import HilSession
from hil.runtime.result import HilResult


def _us(values_s: Histogram) -> str:
    p50, p99, most, count = summary_us(values_s)
    if count == 0:
        return f"{'-':>8}{'-':>8}{'-':>9}"
    return f"{p50:>8.0f}{p99:>8.0f}{most:>9.0f}"


STALE_LIMIT_S = 10.0
"""The controller's stale-reply watchdog, widened: this benchmark measures the loops' timing
over the whole run, and this machine stalls for tens of ms (the machine floor), which the
default 20 ms watchdog would end the run on."""


def _run(
    kind: str,
    mode: str,
    duration_s: float,
    dt_s: float = 0.001,
    held: bool = False,
    bitrate: int | None = None,
    controller: str = "tsc",
    telemetry: bool = True,
    scheduling: dict[str, Any] | None = None,
) -> HilResult:
    """`bitrate`: on a timed bus (`hil.bus.timing`) at that bitrate."""
    hold_s = duration_s + 1.0 if held else WalkConfig().hold_s
    walk = WalkConfig(duration_s=duration_s, dt_s=dt_s, hold_s=hold_s, controller=controller)
    bus = {"kind": kind, "timing": None if bitrate is None else {"bitrate": bitrate}}
    experiment = Experiment(
        mode=mode,
        bus=bus,
        walk=walk,
        stale_limit_s=STALE_LIMIT_S,
        telemetry={"enabled": telemetry},
        scheduling=scheduling or {},
    )
    return HilSession(experiment).run()


LOCKSTEP_ROWS = (  # (controller, label, bus, bitrate, telemetry); each virtual row beside its shm
    ("tsc", "virtual", "virtual", None, True),
    ("tsc", "shm", "shm", None, True),
    ("tsc", "virtual", "virtual", None, False),
    ("tsc", "shm", "shm", None, False),
    ("clf", "virtual", "virtual", None, True),
    ("clf", "shm", "shm", None, True),
    ("clf", "virtual", "virtual", None, False),
    ("clf", "shm", "shm", None, False),
    ("tsc", "virtual, timed", "virtual", 1_000_000, True),
    ("tsc", "udp_multicast", "udp_multicast", None, True),
)


def lockstep_table(duration_s: float, rounds: int) -> None:
    """Every row once per round, rounds one after the other; then per row the median real-time
    factor, and shm's over the virtual bus's, round by round (the two ran one after the other)."""
    print(
        f"\nLock-step, {duration_s:g} s at 0.5 m/s: wall s the whole run (start-up included), "
        "ticks s from the first tick to the last, RTF simulated s per ticks s"
    )
    print(
        f"{'round':<6}{'ctrl':<5}{'bus':<15}{'telemetry':>10}{'result':>10}{'distance m':>12}"
        f"{'wall s':>8}{'ticks s':>8}{'RTF':>6}{'frames':>9}"
    )
    factors: dict[tuple[str, str, bool], list[float]] = {}
    for round_ in range(1, rounds + 1):
        for controller, label, kind, bitrate, telemetry in LOCKSTEP_ROWS:
            result = _run(
                kind,
                "lockstep",
                duration_s,
                bitrate=bitrate,
                controller=controller,
                telemetry=telemetry,
            )
            assert result.controller is not None
            frames = sum(p["sent"] + p["received"] for p in result.controller.ports.values())
            ticking_s = result.controller.stats.ticking_s
            factors.setdefault((controller, label, telemetry), []).append(duration_s / ticking_s)
            print(
                f"{round_:<6}{controller:<5}{label:<15}{'on' if telemetry else 'off':>10}"
                f"{outcome(result)[:10]:>10}{distance_m(result):>12.2f}"
                f"{result.wall_s:>8.1f}{ticking_s:>8.2f}{duration_s / ticking_s:>6.2f}{frames:>9}"
            )
    print(f"\n{'ctrl':<5}{'bus':<15}{'telemetry':>10}{'RTF median':>11}  shm / virtual, per round")
    for (controller, label, telemetry), values in factors.items():
        ratios = ""
        if label == "shm":
            virtual = factors[(controller, "virtual", telemetry)]
            ratios = "  " + " ".join(f"{a / b:.2f}" for a, b in zip(values, virtual, strict=True))
        print(
            f"{controller:<5}{label:<15}{'on' if telemetry else 'off':>10}"
            f"{float(np.median(values)):>11.2f}{ratios}"
        )


SCHEDULINGS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("default (SCHED_OTHER)", {}),
    ("SCHED_FIFO 80", {"priority": 80}),
    ("+ CPU pinned", {"priority": 80, "cpus": {"controller": 1, "rig": 0}}),
    ("+ memory locked", {"priority": 80, "cpus": {"controller": 1, "rig": 0}, "lock_memory": True}),
)


def scheduling_table(kind: str, duration_s: float, rounds: int, held: bool) -> None:
    """Real time over `kind` (each node its own process) under each scheduling in turn, the
    turns repeated `rounds` times; `held`: on the gantry, so that every row lasts its whole
    duration (the controller: I/O, estimation, standby PD), else walking."""
    what = "held on the gantry" if held else "walking"
    print(f"\nScheduling, real time over {kind}, TSC-QP at 1 kHz, {duration_s:g} s {what}")
    print(
        f"{'round':<6}{'scheduling':<24}{'misses %':>9}{'skipped':>8}{'late p50':>9}{'p99':>7}"
        f"{'rig late p50':>13}{'p99':>7}{'cmd→τ p50':>10}{'p99':>7}  in effect (controller)"
    )
    for round_ in range(1, rounds + 1):
        for label, scheduling in SCHEDULINGS:
            result = _run(kind, "realtime", duration_s, held=held, scheduling=scheduling)
            controller, rig = result.controller, result.rig
            if controller is None or rig is None:
                print(f"{round_:<6}{label:<24} {outcome(result)}")
                continue
            stats = controller.stats
            misses = 100 * stats.deadline_misses / max(controller.ticks, 1)
            latencies = (stats.lateness_s, rig.stats.lateness_s, rig.latency_s)
            cells = [summary_us(h)[:2] for h in latencies]
            print(
                f"{round_:<6}{label:<24}{misses:>9.2f}{stats.skipped_ticks:>8}"
                + "".join(
                    f"{p50:>{width}.0f}{p99:>7.0f}"
                    for (p50, p99), width in zip(cells, (9, 13, 10), strict=True)
                )
                + f"  {stats.scheduling}{'' if held else ', ' + outcome(result)[:20]}"
            )


def realtime_table(kind: str, duration_s: float, dt_s: float, held: bool = False) -> None:
    """`held`: the robot stays on the gantry under the standby PD (every tick's I/O and
    estimation, no QP), so that the run lasts its whole duration whatever the misses do."""
    result = _run(kind, "realtime", duration_s, dt_s, held)
    controller, rig = result.controller, result.rig
    assert controller is not None and rig is not None
    stats = controller.stats
    ticks = max(controller.ticks, 1)
    print(
        f"\nReal time over {kind}, TSC-QP at {1 / dt_s:.0f} Hz, {duration_s:g} s"
        f"{', held on the gantry (standby)' if held else ', walking'}: {outcome(result)}"
    )
    print(
        f"deadline misses {stats.deadline_misses} of {ticks} ticks "
        f"({100 * stats.deadline_misses / ticks:.2f}%), {stats.skipped_ticks} skipped; "
        f"driver timeouts {sum(d.counters.timeouts for d in rig.drivers)}; "
        f"rig step misses {rig.stats.deadline_misses} of {rig.ticks}"
    )
    print(f"{'µs':<34}{'p50':>8}{'p99':>8}{'max':>9}")
    timing = controller.timing
    rows = [
        ("controller tick start lateness", stats.lateness_s),
        ("controller tick, all of it", stats.busy_s),
        ("  I/O (receive, decode, send)", stats.io_s),
        ("  estimation (+ model terms)", timing.estimate_s),
        ("  planning (gait, task terms)", timing.plan_s),
        ("  QP (build + solve)", timing.qp_s),
        ("  compute (the three above)", timing.compute_s),
        ("rig step lateness", rig.stats.lateness_s),
        ("rig step (plant, sensors)", rig.stats.busy_s),
        ("latency command → torque applied", rig.latency_s),
    ]
    for name, values in rows:
        print(f"{name:<34}{_us(values)}")


def _empty_pacer(duration_s: float, results: Any) -> None:
    """A 1 kHz loop that does nothing but keep its deadlines (sleep, then spin)."""
    from hil.runtime.clocks import sleep_until

    start, lateness, k, n = time.perf_counter(), [], 0, round(duration_s * 1000)
    skipped = 0
    while k < n:
        sleep_until(start + k * 0.001)
        lateness.append(time.perf_counter() - start - k * 0.001)
        k += 1
        behind = int((time.perf_counter() - start) / 0.001) - k
        if behind > 0:
            skipped += behind
            k += behind
    results.put((np.asarray(lateness), skipped))


def machine_floor(duration_s: float) -> None:
    """What the machine gives two processes that do no work at all: the floor under any
    real-time number below (a shared VM's vCPUs stall for tens of ms now and then)."""
    context = mp.get_context("spawn")
    results = context.Queue()
    pacers = [context.Process(target=_empty_pacer, args=(duration_s, results)) for _ in range(2)]
    for p in pacers:
        p.start()
    outcomes = [results.get() for _ in pacers]
    for p in pacers:
        p.join()
    print(f"\nMachine floor: two processes pacing an empty 1 kHz loop for {duration_s:g} s")
    print(f"{'':<12}{'late>1ms %':>11}{'skipped':>9}{'p50 µs':>8}{'p99 µs':>8}{'max µs':>9}")
    for i, (lateness, skipped) in enumerate(outcomes):
        late = 100 * (np.mean(lateness > 0.001) + skipped / (lateness.size + skipped))
        a = lateness * 1e6
        print(
            f"{'process ' + str(i):<12}{late:>11.2f}{skipped:>9}"
            f"{np.median(a):>8.0f}{np.percentile(a, 99):>8.0f}{a.max():>9.0f}"
        )


def _echo_frames(channel: str, count: int, ready: Any) -> None:
    """The far end of `shm_round_trip`: answer each frame at once."""
    import can

    bus = can.Bus(interface="shm", channel=channel)
    ready.set()
    try:
        for _ in range(count):
            message = bus.recv(10.0)
            assert message is not None
            bus.send(message)
    finally:
        bus.shutdown()


def shm_round_trip(count: int = 20_000) -> None:
    """A frame to another process over the shm bus and back (both ends spinning), and one send
    alone: the transport's own cost, beside udp_multicast's ~27 µs a send."""
    import can

    channel = f"bench-{os.getpid()}"
    context = mp.get_context("spawn")
    ready = context.Event()
    peer = context.Process(target=_echo_frames, args=(channel, count, ready))
    peer.start()
    bus = can.Bus(interface="shm", channel=channel)
    try:
        if not ready.wait(30.0):
            raise RuntimeError(f"the echo process did not open shm channel {channel} in 30 s")
        message = can.Message(arbitration_id=0x101, data=bytes(8), is_extended_id=False)
        trips, sends = np.empty(count), np.empty(count)
        for i in range(count):
            started = time.perf_counter()
            bus.send(message)
            sent = time.perf_counter()
            assert bus.recv(10.0) is not None
            trips[i], sends[i] = time.perf_counter() - started, sent - started
        peer.join(10.0)
    finally:
        bus.shutdown()
        if peer.is_alive():
            peer.kill()
    print(f"\nshm bus, {count} frames to another process and back (python-can's Bus API)")
    print(f"{'µs':<24}{'p50':>8}{'p99':>8}")
    for name, values in (("round trip", trips), ("send", sends)):
        a = values * 1e6
        print(f"{name:<24}{np.median(a):>8.1f}{np.percentile(a, 99):>8.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--lockstep-s", type=float, default=10.0)
    parser.add_argument(
        "--rounds", type=int, default=2, help="of the lock-step and scheduling tables"
    )
    parser.add_argument("--realtime-s", type=float, default=30.0)
    parser.add_argument("--scheduling-s", type=float, default=30.0)
    parser.add_argument(
        "--transports", default="udp_multicast,shm", help="the real-time tables' buses"
    )
    args = parser.parse_args()
    print(machine_line() + f", {time.strftime('%Y-%m-%d %H:%M')}")
    machine_floor(args.realtime_s)
    shm_round_trip()
    lockstep_table(args.lockstep_s, args.rounds)
    for kind in args.transports.split(","):
        scheduling_table(kind, args.scheduling_s, args.rounds, held=True)
        scheduling_table(kind, args.scheduling_s, args.rounds, held=False)
        realtime_table(kind, args.realtime_s, 0.001, held=True)
        for dt_s in (0.001, 0.002):
            realtime_table(kind, args.realtime_s, dt_s)


if __name__ == "__main__":
    main()
