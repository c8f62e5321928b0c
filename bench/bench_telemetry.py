"""Telemetry's cost and latency: what publishing costs a node per tick (measured inside a
lock-step HIL run, both nodes), and the end-to-end latency at 1 kHz between processes (a
spawned publisher pacing the five per-tick messages of a controller + rig at 1 kHz, received
here), for both congestion-control settings.

Run: ./dev.sh bench   (or .venv/bin/python -m bench.bench_telemetry)
"""

import multiprocessing as mp
import socket
import time
from typing import Any

import numpy as np

from bench.timing import machine_line
from controller.walk_run import WalkConfig
from hil.config.experiment import Experiment
from hil.histogram import summary_us
from hil.runtime.launch import HilSession
from hil.telemetry.config import TelemetryConfig
from hil.telemetry.nodes import CONTROLLER_TYPES
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.schema import JOINTS
from hil.telemetry.subscribe import Subscription


def _free_endpoint() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


def _row(name: str, seconds: Any) -> str:
    p50, p99, most, count = summary_us(seconds)
    return f"{name:<40}{p50:>9.1f}{p99:>9.1f}{most:>10.0f}{count:>8}"


def publish_cost_in_a_run(duration_s: float) -> None:
    listen = {role: _free_endpoint() for role in ("controller", "rig")}
    experiment = Experiment(
        walk=WalkConfig(duration_s=duration_s), telemetry=TelemetryConfig(listen=listen)
    )
    result = HilSession(experiment).run()
    assert result.controller is not None and result.rig is not None
    print(f"\nPublishing cost per tick inside a {duration_s:g} s lock-step run (no subscriber)")
    print(f"{'µs':<40}{'p50':>9}{'p99':>9}{'max':>10}{'n':>8}")
    print(_row("controller: 3 messages + events (+ buses)", result.controller.stats.telemetry_s))
    print(_row("rig: 2 messages + events", result.rig.stats.telemetry_s))
    compute = result.controller.timing.compute_s
    ratio = result.controller.stats.telemetry_s.percentile_s(50) / compute.percentile_s(50)
    print(f"controller publishing / controller compute (medians): {ratio:.2f}")


def _pacer(endpoint: str, seconds: float, block: bool, ready: Any, go: Any, out: Any) -> None:
    """Publish the controller's per-tick messages at 1 kHz; report put times."""
    config = TelemetryConfig(listen={"controller": endpoint})
    publisher = TelemetryPublisher(config, "bench", "controller", CONTROLLER_TYPES, {}, block)
    ready.set()
    go.wait()
    values = {f.name: np.zeros(4) for f in JOINTS.fields}
    costs, start, k = [], time.perf_counter(), 0
    while k < seconds * 1000:
        deadline = start + k * 0.001
        while time.perf_counter() < deadline:
            pass
        began = time.perf_counter()
        publisher.publish(JOINTS.name, k * 0.001, values)
        costs.append(time.perf_counter() - began)
        k += 1
    out.put(np.asarray(costs))
    time.sleep(0.5)
    publisher.close()


def latency_between_processes(seconds: float) -> None:
    print(f"\nEnd to end at 1 kHz between processes, {seconds:g} s, 198-byte joint messages")
    print(f"{'µs':<40}{'p50':>9}{'p99':>9}{'max':>10}{'n':>8}")
    context = mp.get_context("spawn")
    for block in (False, True):
        endpoint = _free_endpoint()
        ready, go, out = context.Event(), context.Event(), context.Queue()
        pacer = context.Process(target=_pacer, args=(endpoint, seconds, block, ready, go, out))
        pacer.start()
        ready.wait(30)
        subscription = Subscription([endpoint])
        deadline = time.monotonic() + 10
        while not subscription.nodes_alive("hil") and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)  # the subscription reaches the publisher
        go.set()
        end = time.monotonic() + seconds + 2.0
        while time.monotonic() < end:
            if subscription.receive(0.1) is not None:
                for _ in subscription.drain():
                    pass
        costs = out.get(timeout=30)
        pacer.join()
        account = next(iter(subscription.accounts.values()))
        name = "BLOCK" if block else "DROP"
        print(_row(f"{name}: put() in the publisher", costs))
        print(_row(f"{name}: publisher clock → subscriber", account.latency_s))
        print(f"{name}: received {account.count} of {costs.size}, gaps {account.gaps}")
        subscription.close()


def main() -> None:
    print(machine_line())
    publish_cost_in_a_run(10.0)
    latency_between_processes(10.0)


if __name__ == "__main__":
    main()
