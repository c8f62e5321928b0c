"""A run's MCAP recording as Foxglove and other outside tools read it: opened with the mcap
package's seeking reader, every message decodes (JSON valid against its channel's JSON Schema,
NaN written as null included; events also as foxglove.Log, protobuf), log time on the run's
clock (simulated time in lock-step), wall time kept as publish time and in the payload."""

import json
from pathlib import Path
from typing import Any

import foxglove.messages as fm
import jsonschema
import numpy as np
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap.writer import Writer

from hil.cli import cli, main
from hil.telemetry.check import check_recording, protobuf_class
from hil.telemetry.foxglove_log import event_log
from hil.telemetry.schema import CONTROLLER, EVENTS, Telemetry, json_schema, to_json_values

INFO, ERROR = 2, 4
"""foxglove.Log levels (Foxglove's Log schema: UNKNOWN 0, DEBUG 1, INFO 2, WARNING 3, ERROR 4)."""


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    result = CliRunner().invoke(cli, ["run", "--duration", "1", "--record", str(path)])
    assert result.exit_code == 0, result.output
    return path


def test_every_channel_of_a_recording_decodes_and_validates(recording: Path) -> None:
    checks = {c.topic: c for c in check_recording(recording)}
    base = "hil/rabbit"
    for topic, schema, count in (
        ("joints/command", "joints/command", 1000),
        ("controller/qp", "controller/qp", 1000),
        ("gait/state", "gait/state", 1000),
        ("drivers/state", "drivers/state", 1000),
        ("ground_truth/state", "ground_truth/state", 1000),
        ("buses/stats", "buses/stats", 10),
        ("events/log/rig/foxglove.Log", "foxglove.Log", 1),  # the release
    ):
        check = checks[f"{base}/{topic}"]
        assert (check.schema, check.messages, check.failed) == (schema, count, 0), check
    assert all(c.failed == 0 for c in checks.values())
    assert {c.encoding for c in checks.values()} == {"json", "protobuf"}
    result = CliRunner().invoke(cli, ["telemetry", "check", str(recording)])
    assert result.exit_code == 0, result.output
    assert f"{base}/controller/qp  controller/qp (json): 1000 of 1000 decoded" in result.stdout


def test_log_time_is_the_runs_clock_and_events_are_foxglove_logs(recording: Path) -> None:
    with recording.open("rb") as stream:
        messages = list(make_reader(stream).iter_messages())
    qp_nulls = 0
    for schema, channel, message in messages:
        if channel.message_encoding == "json":
            payload = json.loads(message.data)
            assert message.log_time == round(payload["sim_time_s"] * 1e9)
            assert message.publish_time == payload["time_ns"]  # the publisher's wall clock
            assert payload["time_ns"] > 1.7e18  # Unix ns, not the run's clock
            if channel.topic.endswith("controller/qp"):
                qp_nulls += payload["clf_value"] is None  # NaN: the TSC-QP has no CLF
        else:
            assert schema is not None and schema.name == "foxglove.Log"
            assert channel.topic == "hil/rabbit/events/log/rig/foxglove.Log" or channel.topic == (
                "hil/rabbit/events/log/controller/foxglove.Log"
            )
    assert qp_nulls == 1000
    assert max(m.log_time for _, _, m in messages) <= 1_000_000_000
    logs = [(c.topic, m) for _, c, m in messages if c.message_encoding == "protobuf"]
    json_events = {
        c.topic: json.loads(m.data) for _, c, m in messages if c.topic.endswith("events/log/rig")
    }
    rig_log = next(m for topic, m in logs if topic.endswith("rig/foxglove.Log"))
    event = json_events["hil/rabbit/events/log/rig"]
    assert event["kind"] == "release"
    assert rig_log.log_time == round(event["sim_time_s"] * 1e9) > 0
    log = _parse_log(rig_log.data)
    assert (log.level, log.name, log.message) == (INFO, "rig", "release: harness released")
    assert log.timestamp.seconds * 10**9 + log.timestamp.nanos == rig_log.log_time


def test_foxglove_log_fields_of_an_event() -> None:
    message = Telemetry(EVENTS, 0, 0, 1.25, {"kind": "fall", "detail": "torso below 0.4 m"})
    log = _parse_log(event_log(message, "hil/rabbit/events/log/rig").encode())
    assert (log.level, log.name, log.message) == (ERROR, "rig", "fall: torso below 0.4 m")
    assert (log.timestamp.seconds, log.timestamp.nanos) == (1, 250_000_000)


def _parse_log(data: bytes) -> Any:
    schema = fm.Log.get_schema()
    return protobuf_class(schema.name, schema.data).FromString(data)


def test_nan_and_inf_are_null_and_valid() -> None:
    values = {f.name: np.nan for f in CONTROLLER.fields}
    values.update(outputs=np.array([np.nan, np.inf, 1.0]), desired=np.array([-np.inf]))
    values.update(qp_ok=1, qp_iterations=3)
    document = to_json_values(Telemetry(CONTROLLER, 0, 0, 0.0, values))
    json.dumps(document, allow_nan=False)
    jsonschema.Draft202012Validator(json_schema(CONTROLLER)).validate(document)
    assert document["outputs"] == [None, None, 1.0]


def test_check_reports_a_message_that_fails_its_schema_and_refuses_a_cut_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema(
            "controller/qp", "jsonschema", json.dumps(json_schema(CONTROLLER)).encode()
        )
        channel = writer.register_channel("hil/x/controller/qp", "json", schema)
        writer.add_message(channel, log_time=0, data=b'{"qp_ok": "yes"}', publish_time=0)
        writer.finish()  # type: ignore[no-untyped-call]
    with pytest.raises(SystemExit) as exit_:
        main(["telemetry", "check", str(path)])
    assert exit_.value.code == 1
    out = capsys.readouterr()
    assert "0 of 1 decoded; first: 'yes' is not of type 'integer'" in out.out
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-40])
    with pytest.raises(SystemExit):
        main(["telemetry", "check", str(cut)])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a complete MCAP file" in err[0] and "repair" in err[0], err
