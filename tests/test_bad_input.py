"""Bad input is refused at load, before anything starts, with one line per problem
(`file: field.path: reason`), exit code 1 and no traceback: a corpus of experiment, wiring,
robot description, motor-spec, faults and calibration inputs and command lines, each run
through `main()` as the `hil` console script runs it; the experiment files also through the
Python API (the same text). And a property: any experiment dict over the schema's keys, with
NaN, inf, negative, huge and unknown values, is accepted (then its wiring loads and its run is
set up) or refused with a ConfigError or HilError, never another exception."""

import math
import sys
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import configs
from hil.cli import main
from hil.config.experiment import Experiment, load_experiment
from hil.runtime.launch import HilSession, n_ticks
from motor_models.config_io import parse_yaml, validate
from motor_models.errors import ConfigError, HilError

RABBIT = configs.path("robots/rabbit")
JOINTS = {
    "left_hip": {"bus": "can0", "can_id": 1},
    "left_knee": {"bus": "can0", "can_id": 2},
    "right_hip": {"bus": "can1", "can_id": 1},
    "right_knee": {"bus": "can1", "can_id": 2},
}
ROBOT = (RABBIT / "robot.yaml").read_text()
MOTOR = """name: bench-motor
sources: [test]
gear_ratio: 9.0
envelope:
  positive: {peak_torque_nm: 18, knee_speed_rad_s: 20, no_load_speed_rad_s: 40}
  continuous_torque_nm: 6
protocol: {kind: mit, velocity_max_rad_s: 50, torque_max_nm: 20}
"""


def wiring(robot: str = str(RABBIT / "robot.yaml"), **joints: dict[str, object]) -> str:
    """The rabbit's wiring as YAML, with some joints' entries changed (or added)."""
    entries = {name: {"motor": "RABBIT-HD50", **entry} for name, entry in JOINTS.items()}
    for name, change in joints.items():
        entries[name] = {**entries.get(name, {"motor": "RABBIT-HD50"}), **change}
    return yaml.safe_dump({"robot": robot, "joints": entries})


def robot(**changes: object) -> str:
    """The rabbit's robot description (model and scene absolute), some keys changed."""
    document = yaml.safe_load(ROBOT)
    document.update(model=str(RABBIT / "robot.xml"), scene=str(RABBIT / "scene.xml"))
    document.update(changes)
    return yaml.safe_dump(document)


def experiment_on(wiring_file: str, **more: object) -> str:
    return yaml.safe_dump({"wiring": wiring_file, **more})


nan, inf = math.nan, math.inf
CASES: list[tuple[str, dict[str, str], list[str], str]] = [
    # --- experiment files -------------------------------------------------------------------
    (
        "duration inf",
        {"e.yaml": "walk: {duration_s: .inf}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.duration_s: Input should be a finite number",
    ),
    (
        "duration over a day",
        {"e.yaml": "walk: {duration_s: 1e9}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.duration_s: Input should be less than or equal to 86400",
    ),
    (
        "push force nan",
        {"e.yaml": "walk: {pushes: [{time_s: 1, force_n: .nan}]}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.pushes.0.force_n: Input should be a finite number",
    ),
    (
        "push force inf",
        {"e.yaml": "walk: {pushes: [{time_s: 1, force_n: .inf}]}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.pushes.0.force_n: Input should be a finite number",
    ),
    (
        "push on no such body",
        {"e.yaml": "walk: {pushes: [{time_s: 1, force_n: 50, body: nose}]}\n"},
        ["run", "e.yaml"],
        "walk.pushes.0.body: no body 'nose' in robot.xml (bodies: left_femur, left_tibia,",
    ),
    (
        "standby kp nan",
        {"e.yaml": "walk: {standby_kp_nm_per_rad: .nan}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.standby_kp_nm_per_rad: Input should be a finite number",
    ),
    (
        "standby kp negative",
        {"e.yaml": "walk: {standby_kp_nm_per_rad: -400}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.standby_kp_nm_per_rad: Input should be greater than or equal to 0",
    ),
    (
        "standby kd negative",
        {"e.yaml": "walk: {standby_kd_nm_s_per_rad: -1}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.standby_kd_nm_s_per_rad: Input should be greater than or equal to 0",
    ),
    (
        "tsc gain negative",
        {"e.yaml": "walk: {qp: {tsc: {kp2: [100, -100, 400, 400]}}}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.qp.tsc.kp2: Value error, gain (row 1) -100 is negative: gains are ≥ 0",
    ),
    (
        "tsc gain nan",
        {"e.yaml": "walk: {qp: {tsc: {kd2: .nan}}}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.qp.tsc.kd2: Value error, gain nan is not finite",
    ),
    (
        "clf epsilon inf",
        {"e.yaml": "walk: {qp: {clf: {epsilon: .inf}}}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.qp.clf.epsilon: Input should be a finite number",
    ),
    (
        "unstable step-to-step pole",
        {"e.yaml": "walk: {gait: {step_to_step_poles: [1.5, 0]}}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.gait.step_to_step_poles.0: Input should be less than 1",
    ),
    (
        "pole schedule reversed",
        {"e.yaml": "walk: {gait: {pole_schedule_m_s: [1.0, 0.5]}}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.gait: Value error, pole_schedule_m_s must be 0 <= low < high, got [1.0, 0.5]",
    ),
    (
        "speed nan",
        {"e.yaml": "walk: {speed_m_s: .nan}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.speed_m_s: Input should be a finite number",
    ),
    (
        "peer timeout nan",
        {"e.yaml": "peer_timeout_s: .nan\n"},
        ["run", "e.yaml"],
        "e.yaml: peer_timeout_s: Input should be a finite number",
    ),
    (
        "unknown key",
        {"e.yaml": "walk: {durration_s: 3}\n"},
        ["run", "e.yaml"],
        "e.yaml: walk.durration_s: Extra inputs are not permitted",
    ),
    (
        "duplicate key",
        {"e.yaml": "mode: lockstep\nmode: realtime\n"},
        ["run", "e.yaml"],
        "e.yaml: line 2: key 'mode' given twice (first on line 1)",
    ),
    (
        "duplicate nested key",
        {"e.yaml": "walk:\n  duration_s: 2\n  speed_m_s: 0.2\n  duration_s: 3\n"},
        ["run", "e.yaml"],
        "e.yaml: line 4: key 'duration_s' given twice (first on line 2)",
    ),
    (
        "not YAML",
        {"e.yaml": "walk: {duration_s: 2\n"},
        ["run", "e.yaml"],
        "e.yaml: not valid YAML: while parsing a flow mapping",
    ),
    (
        "telemetry endpoint octet",
        {"e.yaml": 'telemetry: {listen: {controller: "tcp/999.1.1.1:7000"}}\n'},
        ["run", "e.yaml"],
        "e.yaml: telemetry.listen.controller: Value error, endpoint 'tcp/999.1.1.1:7000': "
        "999.1.1.1 is not an IPv4 address (four octets 0-255)",
    ),
    (
        "telemetry endpoint port",
        {"e.yaml": 'telemetry: {listen: {rig: "tcp/127.0.0.1:70000"}}\n'},
        ["run", "e.yaml"],
        "e.yaml: telemetry.listen.rig: Value error, endpoint 'tcp/127.0.0.1:70000': port "
        "'70000' is not in 1-65535",
    ),
    (
        "telemetry endpoint format",
        {"e.yaml": 'telemetry: {connect: ["127.0.0.1:7447"]}\n'},
        ["run", "e.yaml"],
        "e.yaml: telemetry.connect.0: Value error, endpoint '127.0.0.1:7447': expected "
        "PROTOCOL/HOST:PORT",
    ),
    (
        "missing wiring file",
        {"e.yaml": "wiring: nowhere/wiring.yaml\n"},
        ["run", "e.yaml"],
        "nowhere/wiring.yaml: cannot read: no such file",
    ),
    # --- command line -----------------------------------------------------------------------
    (
        "--duration inf",
        {},
        ["run", "--duration", "inf"],
        "hil run options: walk.duration_s: Input should be a finite number",
    ),
    (
        "--speed nan",
        {},
        ["run", "--speed", "nan"],
        "hil run options: walk.speed_m_s: Input should be a finite number",
    ),
    (
        "--faults missing file",
        {},
        ["run", "--faults", "missing.yaml"],
        "missing.yaml: cannot read: no such file",
    ),
    (
        "--faults missing path",
        {},
        ["run", "--faults", "faults/bus"],
        "faults/bus: cannot read: no such file",
    ),
    (
        "--can-log unwritable",
        {},
        ["run", "--can-log", "/proc/x.log"],
        "--can-log: cannot write /proc/x.log",
    ),
    (
        "--record unwritable",
        {},
        ["run", "--record", "/proc/x.mcap"],
        "--record: cannot write /proc/x.mcap",
    ),
    (
        "--bus-plot unwritable",
        {},
        ["run", "--bitrate", "1000000", "--bus-plot", "/proc/x.png"],
        "--bus-plot: cannot write /proc/x.png",
    ),
    (
        "walk --duration inf",
        {},
        ["walk", "--duration", "inf"],
        "hil walk options: duration_s: Input should be a finite number",
    ),
    (
        "walk --push nan",
        {},
        ["walk", "--push", "1:nan"],
        "hil walk options: pushes.0.force_n: Input should be a finite number",
    ),
    (
        "motors show --temperature-c nan",
        {},
        ["motors", "show", "AK80-9", "--temperature-c", "nan"],
        "--temperature-c: nan is not a finite number",
    ),
    # --- wiring files -----------------------------------------------------------------------
    (
        "zero offset nan",
        {"w.yaml": wiring(left_hip={"zero_offset_rad": nan}), "e.yaml": experiment_on("w.yaml")},
        ["run", "e.yaml"],
        "w.yaml: joints.left_hip.zero_offset_rad: Input should be a finite number",
    ),
    (
        "zero offset beyond pi",
        {"w.yaml": wiring(left_hip={"zero_offset_rad": 4.0}), "e.yaml": experiment_on("w.yaml")},
        ["run", "e.yaml"],
        "w.yaml: joints.left_hip.zero_offset_rad: Input should be less than or equal to 3.14159",
    ),
    (
        "wiring unknown joint",
        {"w.yaml": wiring(tail={"bus": "can0", "can_id": 9}), "e.yaml": experiment_on("w.yaml")},
        ["run", "e.yaml"],
        "w.yaml: joint 'tail' is not an actuated joint of rabbit",
    ),
    (
        "wiring shared id",
        {"w.yaml": wiring(left_knee={"can_id": 1}), "e.yaml": experiment_on("w.yaml")},
        ["run", "e.yaml"],
        "w.yaml: joints 'left_hip' and 'left_knee' share CAN id 1 on bus 'can0'",
    ),
    (
        "wiring direction",
        {"w.yaml": wiring(left_hip={"direction": 2}), "e.yaml": experiment_on("w.yaml")},
        ["run", "e.yaml"],
        "w.yaml: joints.left_hip.direction: Input should be 1 or -1",
    ),
    (
        "wiring unknown motor",
        {"w.yaml": wiring(left_hip={"motor": "NOPE"}), "e.yaml": experiment_on("w.yaml")},
        ["run", "e.yaml"],
        "w.yaml: joint 'left_hip': unknown motor 'NOPE'",
    ),
    (
        "wiring missing calibration",
        {
            "w.yaml": wiring(left_hip={"motor": None, "calibration": "cal/missing.yaml"}),
            "e.yaml": experiment_on("w.yaml"),
        },
        ["run", "e.yaml"],
        "w.yaml: joint 'left_hip': cal/missing.yaml: cannot read: no such file",
    ),
    (
        "wiring missing robot",
        {"w.yaml": wiring(robot="no_robot.yaml"), "e.yaml": experiment_on("w.yaml")},
        ["run", "e.yaml"],
        "no_robot.yaml: cannot read: no such file",
    ),
    # --- robot descriptions -----------------------------------------------------------------
    (
        "robot missing model",
        {
            "r.yaml": robot(model="gone.xml", scene=None),
            "w.yaml": wiring(robot="r.yaml"),
            "e.yaml": experiment_on("w.yaml"),
        },
        ["run", "e.yaml"],
        "r.yaml: model: model file",
    ),
    (
        "robot joint twice",
        {
            "r.yaml": robot(actuated_joints=["left_hip", "left_hip"]),
            "w.yaml": wiring(robot="r.yaml"),
            "e.yaml": experiment_on("w.yaml"),
        },
        ["run", "e.yaml"],
        "r.yaml: (top level): Value error, actuated_joints lists a joint twice",
    ),
    (
        "robot foot height nan",
        {
            "r.yaml": robot(foot_ground_height_m=nan),
            "w.yaml": wiring(robot="r.yaml"),
            "e.yaml": experiment_on("w.yaml"),
        },
        ["run", "e.yaml"],
        "r.yaml: foot_ground_height_m: Input should be a finite number",
    ),
    # --- motor-spec files -------------------------------------------------------------------
    (
        "motor spec gear ratio nan",
        {
            "m.yaml": MOTOR.replace("gear_ratio: 9.0", "gear_ratio: .nan"),
            "w.yaml": wiring(left_hip={"motor": None, "calibration": "m.yaml"}),
            "e.yaml": experiment_on("w.yaml"),
        },
        ["run", "e.yaml"],
        "w.yaml: joint 'left_hip': m.yaml: gear_ratio: Input should be a finite number",
    ),
    (
        "motor spec knee above no-load",
        {"m.yaml": MOTOR.replace("knee_speed_rad_s: 20", "knee_speed_rad_s: 50")},
        ["motors", "show", "m.yaml"],
        "m.yaml: envelope.positive: Value error, knee_speed_rad_s (50.0) must be below "
        "no_load_speed_rad_s (40.0)",
    ),
    (
        "motor spec timeout inf",
        {
            "m.yaml": MOTOR.replace(
                "torque_max_nm: 20}", "torque_max_nm: 20, command_timeout_ms: .inf}"
            )
        },
        ["motors", "show", "m.yaml"],
        "m.yaml: protocol.mit.command_timeout_ms: Input should be a finite number",
    ),
    # --- faults files -----------------------------------------------------------------------
    (
        "faults drop rate",
        {"f.yaml": "buses: {'*': {drop_rate: 2}}\n"},
        ["run", "--bitrate", "1000000", "--faults", "f.yaml"],
        "f.yaml: buses.*.drop_rate: Input should be less than or equal to 1",
    ),
    (
        "faults delay nan",
        {"f.yaml": "nodes: {controller: {delay_s: .nan}}\n"},
        ["run", "--bitrate", "1000000", "--faults", "f.yaml"],
        "f.yaml: nodes.controller.delay_s: Input should be a finite number",
    ),
    (
        "faults bus-off inf",
        {"f.yaml": "buses: {can0: {bus_off: [{start_s: 1, duration_s: .inf}]}}\n"},
        ["run", "--bitrate", "1000000", "--faults", "f.yaml"],
        "f.yaml: buses.can0.bus_off.0.duration_s: Input should be a finite number",
    ),
    (
        "faults unknown joint",
        {"f.yaml": "drivers: [{joint: tail, dead_at_s: 1}]\n"},
        ["run", "--bitrate", "1000000", "--faults", "f.yaml"],
        "driver fault on 'tail': no such joint",
    ),
    (
        "faults duplicate key",
        {"f.yaml": "seed: 1\nseed: 2\n"},
        ["run", "--faults", "f.yaml"],
        "f.yaml: line 2: key 'seed' given twice (first on line 1)",
    ),
    # --- calibration ------------------------------------------------------------------------
    (
        "calibrate output unwritable",
        {},
        ["calibrate", "AK80-9", "-o", "/proc/cal.yaml"],
        "--output: cannot write /proc/cal.yaml",
    ),
    (
        "calibrate plot unwritable",
        {},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--plot", "/proc/cal.png"],
        "--plot: cannot write /proc/cal.png",
    ),
    (
        "calibrate torque range nan",
        {},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--torque-range", "nan"],
        "--torque-range: nan is not a finite number > 0",
    ),
    (
        "calibrate max speed negative",
        {},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--max-speed", "-1"],
        "--max-speed: -1.0 is not a finite number > 0",
    ),
    (
        "calibrate one speed",
        {},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--speeds", "1"],
        "--speeds: 1: at least 2 speeds per direction",
    ),
    (
        "calibrate missing motor file",
        {},
        ["calibrate", "bench/missing.yaml", "-o", "cal.yaml"],
        "bench/missing.yaml: cannot read: no such file",
    ),
    (
        "calibrate bad bench motor",
        {"m.yaml": MOTOR.replace("continuous_torque_nm: 6", "continuous_torque_nm: -6")},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--bench-motor", "m.yaml"],
        "m.yaml: envelope.continuous_torque_nm: Input should be greater than 0",
    ),
    (
        "calibrate bench settings unknown key",
        {"b.yaml": "transducer_noise: 0.01\n"},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--bench-settings", "b.yaml"],
        "b.yaml: transducer_noise: Extra inputs are not permitted",
    ),
    (
        "calibrate bench settings negative noise",
        {"b.yaml": "transducer_noise_fs: -0.01\n"},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--bench-settings", "b.yaml"],
        "b.yaml: transducer_noise_fs: Input should be greater than or equal to 0",
    ),
    (
        "calibrate bench settings nan ripple",
        {"b.yaml": "speed_ripple_hz: .nan\n"},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--bench-settings", "b.yaml"],
        "b.yaml: speed_ripple_hz: Input should be a finite number",
    ),
    (
        "calibrate bench transducer below the peak",
        {"b.yaml": "transducer_range_nm: 10\n"},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--bench-settings", "b.yaml"],
        "bench settings: transducer_range_nm 10 N·m is below what the driver may deliver "
        "(21.6 N·m)",
    ),
    (
        "calibrate bench settings and ideal",
        {"b.yaml": "seed: 3\n"},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--bench-settings", "b.yaml", "--bench-ideal"],
        "--bench-settings and --bench-ideal: give one of them",
    ),
    (
        "calibrate report unwritable",
        {},
        ["calibrate", "AK80-9", "-o", "cal.yaml", "--report", "/proc/cal.txt"],
        "--report: cannot write /proc/cal.txt",
    ),
]


def hil(args: list[str]) -> tuple[int, str]:
    """`hil ARGS` as the console script runs it (`main()`): exit code and all output."""
    with CliRunner().isolation() as (_, _, output):
        try:
            main(args)
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        sys.stdout.flush()
        sys.stderr.flush()
        return code, output.getvalue().decode()


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


@pytest.mark.parametrize(
    ("files", "args", "fragment"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input_is_one_line_exit_1_before_anything_starts(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    files: dict[str, str],
    args: list[str],
    fragment: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    _write(tmp_path, files)
    before = set(tmp_path.rglob("*"))
    code, output = hil(args)
    assert code == 1, output
    assert fragment in output, output
    assert "Traceback" not in output
    assert output.startswith("error: "), output
    assert "run: hil-" not in output and "running" not in output  # before the banner
    assert set(tmp_path.rglob("*")) == before  # no output file left behind


EXPERIMENT_CASES = [c for c in CASES if c[2] == ["run", "e.yaml"]]


@pytest.mark.parametrize(
    ("files", "fragment"),
    [(c[1], c[3]) for c in EXPERIMENT_CASES],
    ids=[c[0] for c in EXPERIMENT_CASES],
)
def test_the_python_api_refuses_the_same_files_with_the_same_text(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: dict[str, str], fragment: str
) -> None:
    monkeypatch.chdir(tmp_path)
    _write(tmp_path, files)
    with pytest.raises(ConfigError) as error:
        HilSession(load_experiment(Path("e.yaml")))
    assert fragment in str(error.value)


# --- the property ---------------------------------------------------------------------------
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([nan, inf, -inf, -1.0, 0.0, 1e300, -1e300, 5e-324, 0.5, 2.0]),
    st.integers(min_value=-(10**30), max_value=10**30),
)
ANY = st.one_of(
    NUMBERS, st.text(max_size=6), st.none(), st.booleans(), st.lists(NUMBERS, max_size=4)
)


def _maybe(values: st.SearchStrategy[object]) -> st.SearchStrategy[object]:
    return st.one_of(values, ANY)


def _mapping(keys: dict[str, st.SearchStrategy[object]]) -> st.SearchStrategy[dict[str, object]]:
    """Some of `keys`, and now and then one the schema does not have."""
    known = st.fixed_dictionaries({}, optional=keys)
    unknown = st.dictionaries(st.sampled_from(["bogus", "durration_s", "x"]), ANY, max_size=1)
    return st.builds(lambda a, b: {**a, **b}, known, st.one_of(st.just({}), unknown))


PUSH = _mapping({"time_s": NUMBERS, "force_n": NUMBERS, "duration_s": NUMBERS, "body": ANY})
WALK = _mapping(
    {
        "controller": _maybe(st.sampled_from(["clf", "tsc"])),
        "speed_m_s": NUMBERS,
        "duration_s": _maybe(st.floats(0.001, 5.0)),
        "hold_s": NUMBERS,
        "dt_s": _maybe(st.sampled_from([0.001, 0.002])),
        "standby_kp_nm_per_rad": NUMBERS,
        "standby_kd_nm_s_per_rad": NUMBERS,
        "pushes": st.one_of(st.lists(PUSH, max_size=2), ANY),
        "speed_profile": st.lists(_mapping({"time_s": NUMBERS, "speed_m_s": NUMBERS}), max_size=2),
        "gait": _mapping(
            {"com_height_m": NUMBERS, "step_to_step_poles": st.lists(NUMBERS, max_size=3)}
        ),
        "qp": _mapping(
            {
                "backend": _maybe(st.sampled_from(["daqp", "osqp"])),
                "tsc": _mapping({"kp2": st.one_of(NUMBERS, st.lists(NUMBERS, max_size=5))}),
                "clf": _mapping({"epsilon": NUMBERS, "relaxation_penalty": NUMBERS}),
            }
        ),
    }
)
LINK = _mapping({"drop_rate": NUMBERS, "delay_s": NUMBERS, "jitter_s": NUMBERS})
EXPERIMENT = _mapping(
    {
        "wiring": _maybe(
            st.sampled_from(
                [str(RABBIT / "wiring.yaml"), str(RABBIT / "wiring_one_bus.yaml"), "nope.yaml"]
            )
        ),
        "mode": _maybe(st.sampled_from(["lockstep", "realtime"])),
        "bus": _mapping(
            {
                "kind": _maybe(st.sampled_from(["virtual", "udp_multicast"])),
                "timing": st.one_of(st.none(), _mapping({"bitrate": NUMBERS})),
                "udp_port": NUMBERS,
            }
        ),
        "sensor_bus": _maybe(st.sampled_from(["can0", "can1", "can9"])),
        "walk": WALK,
        "telemetry": _mapping(
            {
                "enabled": st.booleans(),
                "listen": st.dictionaries(
                    st.sampled_from(["controller", "rig", "other"]),
                    _maybe(st.sampled_from(["tcp/127.0.0.1:7447", "tcp/999.0.0.1:1", "udp/x"])),
                    max_size=2,
                ),
            }
        ),
        "peer_timeout_s": NUMBERS,
        "startup_timeout_s": NUMBERS,
        "stale_limit_s": NUMBERS,
        "faults": _mapping(
            {
                "seed": NUMBERS,
                "buses": st.dictionaries(st.sampled_from(["*", "can0", "can7"]), LINK, max_size=2),
                "nodes": st.dictionaries(
                    st.sampled_from(["controller", "rig", "x"]), LINK, max_size=1
                ),
                "drivers": st.lists(
                    _mapping({"joint": ANY, "dead_at_s": NUMBERS, "reset_at_s": NUMBERS}),
                    max_size=1,
                ),
            }
        ),
    }
)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(EXPERIMENT)
def test_any_experiment_is_accepted_and_set_up_or_refused_with_a_project_error(
    document: dict[str, object],
) -> None:
    try:
        text = yaml.safe_dump(document)
        experiment = validate(Experiment, parse_yaml(text, "e.yaml"), "e.yaml")
        experiment.load_wiring()
        ticks = n_ticks(experiment)
        session = HilSession(experiment)  # resolves the bus and telemetry; starts nothing
    except (ConfigError, HilError):
        return
    assert 0 < ticks <= 86_400 / 0.0001
    assert session.experiment.walk == experiment.walk
