"""Telemetry of real runs: a recorder in its own process receives every message of a 10 s
lock-step run and the MCAP file reads back with the mcap library, schemas included; killing a
subscriber mid-run changes nothing in the run; a recorder killed hard leaves a readable file;
undecodable payloads are counted and reported once per key; a subscriber started before the
node listens joins at once; the live view serves the robot's frames and shapes to a Foxglove
WebSocket client."""

import json
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import foxglove.messages as fm
import numpy as np
from foxglove_messages import parsed
from mcap.reader import make_reader
from processes import Reader, await_line
from websockets.sync.client import connect

from controller.walk_run import WalkConfig
from hil.bus.ports import BusConfig, BusTiming
from hil.bus.timing.faults import Faults
from hil.config.experiment import Experiment
from hil.runtime.launch import HilSession
from hil.telemetry.config import TelemetryConfig, open_session
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.record import read_recording
from hil.telemetry.schema import JOINTS, encode
from hil.telemetry.subscribe import Subscription

PER_TICK_KEYS = (
    "joints/command",
    "controller/qp",
    "gait/state",
    "drivers/state",
    "ground_truth/state",
)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def _experiment(duration_s: float, wait_for_subscribers_s: float = 0.0) -> Experiment:
    """A run whose telemetry endpoints are known before it starts (subscribers connect to
    them); with `wait_for_subscribers_s`, its first tick waits until every key is subscribed."""
    telemetry = TelemetryConfig(wait_for_subscribers_s=wait_for_subscribers_s).resolved()
    return Experiment(walk=WalkConfig(duration_s=duration_s), telemetry=telemetry)


def _subscriber(command: str, experiment: Experiment, *args: str) -> subprocess.Popen[str]:
    connect = [a for e in experiment.telemetry.listen.values() for a in ("--connect", e)]
    return subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from hil.cli import main; main()",
            "telemetry",
            command,
            *args,
            *connect,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_recorder_receives_every_message_of_a_lockstep_run(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    result = HilSession(_experiment(10.0), record=path).run()
    assert result.ok and result.recording is not None
    assert result.recording.lost == 0 and result.recording.bad == 0
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {
            s.name: json.loads(s.data)
            for s in summary.schemas.values()
            if s.encoding == "jsonschema"  # not foxglove.Log's protobuf schema
        }
        topics = {c.topic: c for c in summary.channels.values()}
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        for suffix in PER_TICK_KEYS:
            channel = topics[f"hil/rabbit/{suffix}"]
            assert counts[channel.id] == 10_000, suffix
            assert channel.message_encoding == "json"
            assert summary.schemas[channel.schema_id].encoding == "jsonschema"
        assert "torque_command_nm" in schemas["joints/command"]["properties"]
        sequences = [
            m.sequence for _, c, m in reader.iter_messages(topics=["hil/rabbit/gait/state"])
        ]
    assert sequences == list(range(10_000))
    recording = read_recording(path)
    assert json.loads(recording.metadata["run_info"]["controller"])["mode"] == "lockstep"
    rig_events = [m["kind"] for m in recording.messages["hil/rabbit/events/log/rig"]]
    events = [m["kind"] for m in recording.messages["hil/rabbit/events/log/controller"]]
    assert "release" in rig_events and events.count("touchdown") >= 15


def test_each_nodes_events_have_their_own_key_and_sequence(tmp_path: Path) -> None:
    """Both nodes publish events (the rig the release, the controller its touchdowns; a driver
    reset on a timed bus besides): each node's on its own key, numbered from 0, so that the
    recording's accounts show no gap where nothing was lost."""
    path = tmp_path / "events.mcap"
    experiment = _experiment(1.5).model_copy(
        update={
            "bus": BusConfig(timing=BusTiming(bitrate=1_000_000)),
            "faults": Faults.model_validate(
                {"drivers": [{"joint": "left_knee", "reset_at_s": 0.5}]}
            ),
        }
    )
    result = HilSession(experiment, record=path).run()
    assert result.ok, result.errors
    assert result.recording is not None and result.recording.lost == 0
    recording = read_recording(path)
    accounts = {
        key: json.loads(text) for key, text in recording.metadata["telemetry_accounts"].items()
    }
    events = {key: account for key, account in accounts.items() if "/events/" in key}
    for key, account in events.items():
        assert account["gaps"] == 0 and account["lost"] == 0, (key, account)
        sequences = [m["sequence"] for m in recording.messages[key]]
        assert sequences == list(range(account["count"])), key
    assert set(events) == {"hil/rabbit/events/log/controller", "hil/rabbit/events/log/rig"}
    kinds = {key: [m["kind"] for m in recording.messages[key]] for key in events}
    assert kinds["hil/rabbit/events/log/rig"][0] == "release"
    assert kinds["hil/rabbit/events/log/controller"].count("touchdown") >= 2


def test_killing_a_subscriber_mid_run_changes_nothing() -> None:
    baseline = HilSession(_experiment(4.0)).run()
    experiment = _experiment(4.0, wait_for_subscribers_s=60.0)  # it listens from the start
    subscriber = _subscriber("stats", experiment)

    def kill_halfway(tick: int, n_ticks: int) -> None:
        if tick >= n_ticks // 2 and subscriber.poll() is None:
            subscriber.send_signal(signal.SIGKILL)

    try:
        session = HilSession(experiment, progress=kill_halfway)
        result = session.run()
    finally:
        subscriber.kill()
        subscriber.wait()
    assert subscriber.returncode == -signal.SIGKILL
    assert baseline.ok and result.ok
    assert baseline.rig is not None and result.rig is not None
    np.testing.assert_array_equal(result.rig.com_x_m, baseline.rig.com_x_m)


def _kill_when_written(
    process: subprocess.Popen[str], path: Path, size_bytes: int, timeout_s: float = 300.0
) -> threading.Thread:
    """SIGKILL the recorder once its file holds `size_bytes` (mid-run, whatever the machine's
    speed); after `timeout_s` without, kill it anyway and say so."""

    def kill() -> None:
        deadline = time.monotonic() + timeout_s
        while not (path.exists() and path.stat().st_size >= size_bytes):
            if time.monotonic() > deadline:
                print(f"the recorder never wrote {size_bytes} bytes within {timeout_s:g} s")
                break
            time.sleep(0.01)
        process.send_signal(signal.SIGKILL)

    thread = threading.Thread(target=kill)
    thread.start()
    return thread


def test_a_recorder_killed_hard_leaves_a_readable_file(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    experiment = _experiment(3.0, wait_for_subscribers_s=60.0)
    recorder = _subscriber("record", experiment, str(path))
    try:
        killer = _kill_when_written(recorder, path, size_bytes=200_000)
        HilSession(experiment).run()
    finally:
        killer.join()
        recorder.wait()
    assert recorder.returncode == -signal.SIGKILL
    recording = read_recording(path)
    assert not recording.complete
    joints = recording.messages["hil/rabbit/joints/command"]
    assert len(joints) > 100
    sequences = [m["sequence"] for m in joints]
    assert sequences == list(range(sequences[0], sequences[0] + len(sequences)))


@contextmanager
def _publisher_heard(key: str) -> Iterator[tuple[Any, Subscription]]:
    """A raw Zenoh publisher on `key` and a Subscription to it, matched before yielding."""
    port = _free_port()
    publisher = open_session([f"tcp/127.0.0.1:{port}"], [])
    subscription = Subscription([f"tcp/127.0.0.1:{port}"])
    try:
        pub = publisher.declare_publisher(key)
        deadline = time.monotonic() + 10
        while not pub.matching_status.matching:  # type: ignore[attr-defined]
            assert time.monotonic() < deadline
            time.sleep(0.01)
        yield pub, subscription
    finally:
        subscription.close()
        publisher.close()  # type: ignore[no-untyped-call]


def test_undecodable_payloads_are_counted_and_reported_once_per_key() -> None:
    key = "hil/test/joints/command"
    with _publisher_heard(key) as (pub, subscription):
        for payload in (b"HT\x09" + bytes(40), b"short", b"HT\x09" + bytes(40)):
            pub.put(payload)
        assert subscription.receive(1.0) is None
        account = subscription.accounts[key]
        assert account.bad == 3 and account.count == 0
        assert len(subscription.problems) == 1 and "schema version 9" in subscription.problems[0]


def test_a_drain_ends_with_the_messages_queued_when_it_began() -> None:
    """A consumer slower than its publishers (a recorder on a busy host) still gets back to its
    loop, and sees its stop: what arrives during a drain is left for the next one."""
    with _publisher_heard("hil/test/joints/command") as (pub, subscription):
        deadline = time.monotonic() + 10
        values = {f.name: np.zeros(2) for f in JOINTS.fields}
        sequence = iter(range(1000))

        def publish() -> None:
            pub.put(encode(JOINTS, next(sequence), time.time_ns(), 0.0, values))

        for _ in range(5):
            publish()
        first = subscription.receive(5.0)  # one taken; the other four arrive with it
        assert first is not None and first.message.sequence == 0
        while subscription.accounts["hil/test/joints/command"].count + subscription.queued() < 5:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        drained = []
        for arrival in subscription.drain():
            drained.append(arrival.message.sequence)
            assert len(drained) <= 4, drained
            queued = subscription.queued()
            publish()  # a publisher faster than this consumer: one more per message taken
            while subscription.queued() == queued:  # it has arrived, during the drain
                assert time.monotonic() < deadline
                time.sleep(0.001)
        assert drained == [1, 2, 3, 4]
        later = subscription.receive(5.0)
        assert later is not None and later.message.sequence == 5  # nothing was lost


class FoxgloveClient:
    """A Foxglove WebSocket client (protocol foxglove.sdk.v1) in a thread: it subscribes
    to `topics` as the server advertises them and keeps each one's first message (payload)."""

    def __init__(self, port: str, topics: tuple[str, ...], timeout_s: float) -> None:
        self.topics, self.timeout_s = topics, timeout_s
        self.schemas: dict[str, str] = {}
        """Every advertised topic's schema name."""
        self.first: dict[str, bytes] = {}
        self.error: BaseException | None = None
        """What ended the receiving thread early, if anything (a failed test names it)."""
        deadline = time.monotonic() + timeout_s
        while True:  # the server starts just after the subscription ("subscribed to")
            try:
                self._socket = connect(
                    f"ws://127.0.0.1:{port}",
                    subprotocols=["foxglove.sdk.v1"],  # type: ignore[list-item]
                    max_size=None,
                    proxy=None,
                )
                break
            except ConnectionRefusedError:
                assert time.monotonic() < deadline, f"no Foxglove server on port {port}"
                time.sleep(0.1)
        self.thread = threading.Thread(target=self._receive, daemon=True)
        self.thread.start()

    def _receive(self) -> None:
        try:
            self._subscribe_and_keep_firsts()
        except Exception as error:  # kept for the test's message: a thread's error is lost
            self.error = error

    def missing(self) -> str:
        """'' when every topic's first message came; else what did and did not, and why."""
        absent = sorted(set(self.topics) - set(self.first))
        if not absent:
            return ""
        advertised = sorted(t for t in self.schemas if t in self.topics)
        return f"no message on {absent}; advertised {advertised}; receiver error {self.error!r}"

    def _subscribe_and_keep_firsts(self) -> None:
        subscribed: dict[int, str] = {}
        deadline = time.monotonic() + self.timeout_s
        with self._socket as socket_:
            while set(self.first) < set(self.topics) and time.monotonic() < deadline:
                frame = socket_.recv(timeout=deadline - time.monotonic())
                if isinstance(frame, str):
                    message = json.loads(frame)
                    for channel in (
                        message.get("channels", []) if message["op"] == "advertise" else []
                    ):
                        self.schemas[channel["topic"]] = channel["schemaName"]
                        if channel["topic"] in self.topics:
                            subscription = len(subscribed)
                            subscribed[subscription] = channel["topic"]
                            request = {"id": subscription, "channelId": channel["id"]}
                            socket_.send(
                                json.dumps({"op": "subscribe", "subscriptions": [request]})
                            )
                else:  # message data: opcode 1, subscription id u32, log time u64, payload
                    opcode, subscription, _ = struct.unpack_from("<BIQ", frame)
                    if opcode == 1:
                        self.first.setdefault(subscribed[subscription], frame[13:])


def test_echo_stats_and_live_view_follow_a_run() -> None:
    """...and a Foxglove client of the live view, connected before the run, is served the
    robot: the truth's FrameTransforms as the run goes, and its SceneUpdate although that was
    first logged before the client subscribed (the view sends it again every second)."""
    experiment = _experiment(2.0, wait_for_subscribers_s=60.0)  # until a subscriber joined
    port = str(_free_port())
    followers = {
        "echo": _subscriber("echo", experiment, "--key", "hil/*/gait/**", "--duration", "600"),
        "stats": _subscriber("stats", experiment, "--duration", "600"),
        "live": _subscriber("live", experiment, "--port", port, "--duration", "600"),
    }
    try:
        for follower in followers.values():  # each has started and declared its subscription
            await_line(follower, "subscribed to ", timeout_s=120.0)
        truth = "hil/rabbit/ground_truth/configuration/foxglove."
        client = FoxgloveClient(port, (f"{truth}FrameTransforms", f"{truth}SceneUpdate"), 300.0)
        # their output is read while the run goes on: a full pipe would stall a follower
        readers = {name: Reader(p) for name, p in followers.items()}
        assert HilSession(experiment).run().ok
        client.thread.join(300.0)
        for follower in followers.values():  # the run is over: Ctrl-C, and each prints its end
            follower.send_signal(signal.SIGINT)
        out = {name: reader.text(timeout_s=60) for name, reader in readers.items()}
    finally:  # a failed step leaves no follower behind
        for follower in followers.values():
            if follower.poll() is None:
                follower.kill()
            follower.wait()
    gait_lines = [line for line in out["echo"].splitlines() if line.startswith("hil/rabbit/gait")]
    assert len(gait_lines) > 1000 and "'stance':" in gait_lines[-1]
    assert all("/joints/" not in line for line in out["echo"].splitlines())
    stats_rows = {line.split()[0]: line.split() for line in out["stats"].splitlines()[1:]}
    assert int(stats_rows["hil/rabbit/joints/command"][1]) > 1000
    assert "forwarded" in out["live"] and " on 10 channels" in out["live"]  # events: 2 keys
    assert not client.missing(), client.missing()
    assert client.schemas[f"{truth}FrameTransforms"] == "foxglove.FrameTransforms"
    assert client.schemas["hil/rabbit/ground_truth/configuration"] == "ground_truth/configuration"
    transforms = parsed(fm.FrameTransforms, client.first[f"{truth}FrameTransforms"])
    assert [t.child_frame_id for t in transforms.transforms][:2] == [
        "truth/torso",
        "truth/left_femur",
    ]
    scene = parsed(fm.SceneUpdate, client.first[f"{truth}SceneUpdate"])
    assert {e.frame_id for e in scene.entities} >= {"truth/torso", "truth/right_tibia"}


def test_a_subscriber_started_before_the_node_listens_joins_at_once() -> None:
    """Zenoh's default retry schedule (tries at 1, 3, 7 s) would leave a subscriber opened 3.5 s
    before the node listens deaf until 7 s; with `CONNECT_RETRY` it joins within ~0.2 s."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    subscription = Subscription([endpoint])
    try:
        time.sleep(3.5)
        config = TelemetryConfig(listen={"controller": endpoint})
        node = TelemetryPublisher(config, "test", "controller", (JOINTS,), {}, block=False)
        try:
            node.wait_for_subscribers(2.0)  # HilTimeout if the subscriber has not joined
        finally:
            node.close()
    finally:
        subscription.close()
