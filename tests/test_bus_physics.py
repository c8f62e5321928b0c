"""The HIL path on a bus with physics (`hil.bus.timing`): load as the frames say, overload and
the replies it costs, frame loss walked through, a dead driver stopped in time, a reset driver
re-enabled, and the same seed giving the same frame log."""

from pathlib import Path

import can
import pytest

import configs
from controller.walk_run import WalkConfig
from hil.bus.ports import BusConfig, BusTiming
from hil.bus.timing.faults import Faults
from hil.bus.timing.frame_bits import frame_bits
from hil.config.experiment import Experiment
from hil.errors import ConfigError
from hil.runtime.launch import HilSession
from hil.runtime.result import HilResult
from motor_models.protocols.mit import MitSpecial

ONE_BUS = configs.path("robots/rabbit/wiring_one_bus.yaml")


def _run(
    duration_s: float,
    bitrate: int = 1_000_000,
    faults: dict[str, object] | None = None,
    can_log: Path | None = None,
    **experiment: object,
) -> HilResult:
    config = Experiment(
        bus=BusConfig(timing=BusTiming(bitrate=bitrate)),
        walk=WalkConfig(duration_s=duration_s),
        faults=Faults.model_validate(faults or {}),
        **experiment,  # type: ignore[arg-type]
    )
    return HilSession(config, can_log=str(can_log) if can_log else None).run()


@pytest.mark.slow
def test_two_1mbit_buses_walk_10s_and_the_load_is_the_frames_lengths(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    result = _run(10.0, can_log=log)
    assert result.ok, (result.errors, result.rig and result.rig.fall_reason)
    assert result.controller is not None
    frames: dict[str, list[can.Message]] = {}
    for message in can.LogReader(str(log)):
        frames.setdefault(message.channel, []).append(message)
    loads = result.controller.buses
    assert set(loads) == set(frames) == {"can0", "can1"}
    for bus, load in loads.items():
        bits = sum(frame_bits(m).total_bits for m in frames[bus])
        assert load.frames == len(frames[bus]) and load.bits == bits
        assert load.load == pytest.approx(bits / 1e6 / load.elapsed_s, rel=1e-9)
        assert not load.overloaded and load.dropped == 0 and load.undelivered == 0
        assert 0.3 < load.load < 0.9  # two motors (and, on can0, the sensors) at 1 kHz
    assert result.controller.link["missed_replies"] == 0


def test_four_motors_on_one_500kbit_bus_overload_it_and_miss_replies() -> None:
    result = _run(1.0, bitrate=500_000, wiring=ONE_BUS)
    controller = result.controller
    assert controller is not None and not result.errors
    load = controller.buses["can0"]
    assert load.overloaded and load.offered > 1.0 and load.load > 0.99
    assert load.tx_overflow > 0 and load.latency_max_s > 0.02
    assert controller.link["missed_replies"] > 100
    assert controller.failure is not None and "no reply for" in controller.failure


@pytest.mark.slow
def test_one_percent_frame_loss_on_every_bus_is_walked_through_for_20s() -> None:
    result = _run(20.0, faults={"seed": 7, "buses": {"*": {"drop_rate": 0.01}}})
    assert result.ok, (result.errors, result.rig and result.rig.fall_reason)
    assert result.controller is not None
    for load in result.controller.buses.values():
        assert load.dropped > 0.005 * load.frames
    assert result.controller.link["missed_replies"] > 100
    assert result.controller.failure is None


def test_a_dead_driver_gets_stop_commands_within_50ms_and_nothing_raises(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    dead_at_s = 2.0
    result = _run(
        4.0, can_log=log, faults={"drivers": [{"joint": "right_knee", "dead_at_s": dead_at_s}]}
    )
    controller, rig = result.controller, result.rig
    assert not result.errors and controller is not None and rig is not None
    assert controller.failure is not None and controller.failure.startswith("right_knee")
    exit_mode = MitSpecial.EXIT_MOTOR_MODE.frame_data
    stops = [m for m in can.LogReader(str(log)) if not m.is_rx and bytes(m.data) == exit_mode]
    assert stops, "no stop command in the frame log"
    assert {m.arbitration_id for m in stops} == {1, 2}  # every motor of both buses
    assert 0.0 < stops[0].timestamp - dead_at_s <= 0.05
    others = [d for d in rig.drivers if d.joint != "right_knee"]
    assert all(not d.active and d.torque_nm == 0.0 for d in others)
    assert any("right_knee: driver dead" in text for _, text in rig.events)


def test_a_reset_driver_is_re_enabled_and_the_walk_goes_on() -> None:
    result = _run(3.0, faults={"drivers": [{"joint": "left_hip", "reset_at_s": 1.5}]})
    assert result.ok, (result.errors, result.rig and result.rig.fall_reason)
    assert result.controller is not None
    assert result.controller.link["reenabled"] >= 1
    (when, text), *_ = result.controller.events
    assert 1.5 < when <= 1.52 and text.startswith("left_hip: driver not driving")


def test_same_seed_same_faults_same_frame_log(tmp_path: Path) -> None:
    faults = {
        "buses": {"*": {"drop_rate": 0.02, "corrupt_rate": 0.01, "jitter_s": 5e-5}},
        "nodes": {"controller": {"delay_s": 2e-5}},
    }
    logs = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        log = tmp_path / f"{name}.log"
        result = _run(1.5, faults={"seed": seed, **faults}, can_log=log)
        assert not result.errors
        logs.append(log.read_bytes())
    assert logs[0] == logs[1]
    assert logs[0] != logs[2]


def test_bus_faults_without_timing_and_timing_in_lockstep_over_udp_are_refused() -> None:
    drops = Faults.model_validate({"buses": {"*": {"drop_rate": 0.1}}})
    with pytest.raises(ConfigError, match="need a timed bus"):
        Experiment(faults=drops).load_wiring()
    udp = BusConfig(kind="udp_multicast", timing=BusTiming())
    with pytest.raises(ConfigError, match="simulated time in one process"):
        Experiment(bus=udp).load_wiring()
    dead_tail = Faults.model_validate({"drivers": [{"joint": "tail", "dead_at_s": 1}]})
    with pytest.raises(ConfigError, match="no such joint"):
        Experiment(bus=BusConfig(timing=BusTiming()), faults=dead_tail).load_wiring()
    dead_knee = Faults.model_validate({"drivers": [{"joint": "left_knee", "dead_at_s": 1}]})
    with pytest.raises(ConfigError, match="tell a dead driver from a slow peer"):
        Experiment(faults=dead_knee).load_wiring()
    with pytest.raises(ConfigError, match=r"bus 'can7'"):
        Experiment(
            bus=BusConfig(timing=BusTiming()),
            faults=Faults.model_validate({"buses": {"can7": {"drop_rate": 0.1}}}),
        ).load_wiring()


def test_real_time_over_udp_processes_on_timed_buses_reports_each_bus() -> None:
    """Wall clock: each process holds its own model of each bus, its own frames timed, the
    other process's counted as they arrive. The robot stays on the gantry, and the stale
    watchdog is widened past this machine's stalls: the test is about the buses, not 1 kHz."""
    experiment = Experiment(
        mode="realtime",
        bus=BusConfig(kind="udp_multicast", timing=BusTiming(bitrate=1_000_000)),
        walk=WalkConfig(duration_s=2.0, hold_s=10.0),
        stale_limit_s=1.0,
    )
    result = HilSession(experiment).run()
    controller = result.controller
    assert not result.errors and controller is not None and controller.failure is None
    assert set(controller.buses) == {"can0", "can1"}
    assert controller.ticks > 0
    for bus, load in controller.buses.items():
        sent_and_heard = controller.ports[bus]["sent"] + controller.ports[bus]["received"]
        # each tick sends a command to each of the bus's two motors and hears their replies:
        # a floor from the run's own ticks, however many this machine's wall clock allowed
        assert sent_and_heard >= 2 * controller.ticks
        assert load.frames >= 0.99 * sent_and_heard  # the other process's counted too
        # busy time covers at least every counted frame's shortest length (44 bits), however
        # few frames this machine's wall clock let through
        floor = load.frames * 44 / (load.bitrate * load.elapsed_s)
        assert floor <= load.load < 1.0 and load.latency_p50_s >= 101e-6  # ≥ one 6-byte reply
