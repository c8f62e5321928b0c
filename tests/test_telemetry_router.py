"""Telemetry through a Zenoh router, three processes: `hil telemetry router`, a run whose nodes
connect to it (`telemetry.connect`), and subscribers in client mode (an application's usual
mode) connected to the router only. A client hears both nodes; `--run` keeps one run's samples;
each sample's encoding names its schema."""

import os
import signal
import threading
from pathlib import Path

import yaml
import zenoh
from processes import HIL, Reader, await_line, finish, start

import configs
from hil.ports import free_tcp_ports
from hil.telemetry.config import TelemetryConfig, open_session
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.schema import GAIT, MESSAGE_TYPES


def _stats_rows(text: str) -> dict[str, list[str]]:
    return {line.split()[0]: line.split() for line in text.splitlines()[1:] if line.strip()}


def test_a_client_behind_a_router_hears_both_nodes_and_picks_a_run(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_ports(1)[0]}"
    experiment = tmp_path / "via_router.yaml"
    experiment.write_text(
        yaml.safe_dump(
            {
                "wiring": str(configs.path("robots/rabbit/wiring.yaml")),
                # the nodes' first tick waits until every key reaches a subscriber
                "telemetry": {"connect": [endpoint], "wait_for_subscribers_s": 120.0},
            }
        )
    )
    processes = []
    try:
        router = start(*HIL, "telemetry", "router", "--listen", endpoint)
        processes.append(router)
        await_line(router, "router listening on ", timeout_s=60.0)
        client = [*HIL, "telemetry", "stats", "--zenoh-mode", "client", "--connect", endpoint]
        every_run = start(*client)
        other_run = start(*client, "--run", "hil-00000000")
        processes += [every_run, other_run]
        for subscriber in (every_run, other_run):
            await_line(subscriber, "subscribed to ", timeout_s=60.0)
        readers = [Reader(every_run), Reader(other_run)]
        nodes = start(*HIL, "run", str(experiment), "--duration", "1")
        processes.append(nodes)
        out, err = finish(nodes)
        assert nodes.returncode == 0, out + err
        for subscriber in (every_run, other_run):  # the run is over: Ctrl-C, each prints
            subscriber.send_signal(signal.SIGINT)
        every, other = (reader.text(timeout_s=60) for reader in readers)
    finally:
        for process in processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    rows = _stats_rows(every)  # key, count, Hz, gaps, lost, bad, latency p50, p99
    controller_keys = ("joints/command", "controller/qp", "gait/state")
    for key in (*controller_keys, "drivers/state", "ground_truth/state"):  # and the rig's
        row = rows[f"hil/rabbit/{key}"]
        assert (row[1], row[3], row[4], row[5]) == ("1000", "0", "0", "0"), row
    assert "hil/rabbit/events/log/rig" in rows and "hil/rabbit/events/log/controller" in rows
    assert _stats_rows(other) == {}  # another run's samples: none shown


def test_each_sample_names_its_schema_and_carries_the_run_id() -> None:
    """One node's publisher and a peer subscriber in this process: the encoding and the
    attachment a sample arrives with."""
    config = TelemetryConfig().resolved()
    publisher = TelemetryPublisher(config, "bot", "controller", (GAIT,), {"run_id": "r1"}, True)
    session = open_session([], [config.listen["controller"]])
    samples: list[zenoh.Sample] = []
    arrived = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        samples.append(sample)
        arrived.set()

    try:
        subscriber = session.declare_subscriber("hil/bot/**", on_sample)
        publisher.wait_for_subscribers(30.0)
        values = {"phase": 0.5, "stance": 0, "step_target_m": 0.1, "speed_command_m_s": 0.2}
        publisher.publish(GAIT.name, 0.0, values)
        assert arrived.wait(30.0), "no sample"
        subscriber.undeclare()  # type: ignore[no-untyped-call]
    finally:
        publisher.close()
        session.close()  # type: ignore[no-untyped-call]
    sample = samples[0]
    assert str(sample.encoding) == "application/octet-stream;hil-telemetry/v1/gait/state"
    assert sample.attachment is not None and sample.attachment.to_bytes() == b"r1"
    assert {t.encoding_schema for t in MESSAGE_TYPES.values()} >= {
        "hil-telemetry/v1/joints/command",
        "hil-telemetry/v1/events/log",
    }
