"""End to end: the walker walks 10 s at 0.5 m/s through the HIL path (lock-step), over the
virtual bus (one process), over udp_multicast and over shared memory (two spawned processes each),
with each controller;
the frame logs are bit-identical across transports and decode to commands inside the envelope;
the HIL run is compared with the direct loop."""

from pathlib import Path

import pytest
from frame_log import TOLERANCE_NM, command_excess_nm

from controller.walk_run import WalkConfig, WalkLog
from hil.cli.summary import comparison_rows, distance_m, hil_mean_speed_m_s
from hil.config.experiment import Experiment
from hil.config.wiring import Wiring
from hil.rig.direct import run_direct
from hil.runtime.launch import HilSession
from hil.runtime.result import HilResult

SPEED_M_S = 0.5
KINDS = ("virtual", "udp_multicast", "shm")


def _experiment(kind: str, controller: str) -> Experiment:
    walk = WalkConfig(controller=controller, speed_m_s=SPEED_M_S, duration_s=10.0)
    return Experiment(bus={"kind": kind}, walk=walk)


@pytest.fixture(scope="module", params=["tsc", "clf"])
def runs(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, object]:
    """One controller's 10 s walk over both transports, with frame logs, and its direct loop."""
    controller = request.param
    out = tmp_path_factory.mktemp(controller)
    results: dict[str, object] = {}
    for kind in KINDS:
        log = out / f"{kind}.log"
        results[kind] = HilSession(_experiment(kind, controller), can_log=str(log)).run()
        results[f"{kind}_log"] = log
    experiment = _experiment("virtual", controller)
    wiring = experiment.load_wiring()
    results["direct"] = run_direct(wiring.description, wiring, experiment.walk)
    results["wiring"] = wiring
    return results


@pytest.mark.parametrize("kind", KINDS)
def test_walks_through_the_hil_path(runs: dict[str, object], kind: str) -> None:
    result = runs[kind]
    assert isinstance(result, HilResult)
    assert result.ok, (result.errors, result.rig and result.rig.fall_reason)
    assert result.rig is not None and result.controller is not None
    assert result.rig.ticks == 10_000 and result.controller.ticks == 10_000
    assert hil_mean_speed_m_s(result) == pytest.approx(SPEED_M_S, abs=0.1)
    assert distance_m(result) > 3.0
    counters = result.controller.counters
    assert counters["malformed"] == 0 and counters["unknown"] == 0
    assert counters["driver_faults"] == 0
    for driver in result.rig.drivers:
        assert driver.counters.commands == 10_000
        assert driver.counters.timeouts == 0 and driver.counters.malformed == 0
        assert not driver.active, f"{driver.joint} still in motor mode after the run"


def test_hil_run_is_close_to_the_direct_loop(runs: dict[str, object]) -> None:
    """Quantization, estimation and one tick of delay are all that differ."""
    result, direct = runs["virtual"], runs["direct"]
    assert isinstance(result, HilResult) and isinstance(direct, WalkLog)
    assert direct.fall_reason is None
    rows = dict(comparison_rows(result, direct))
    print("\n".join(f"{k}: {v}" for k, v in rows.items()))
    assert rows["result"] == "HIL walked, direct walked"
    assert hil_mean_speed_m_s(result) == pytest.approx(direct.mean_speed_m_s(), abs=0.05)
    assert result.controller is not None
    hil_rms = result.controller.walk.tracking_rms()
    for name, value in direct.tracking_rms().items():
        assert hil_rms[name] < 2.0 * value + 0.005, name


def test_frame_logs_are_bit_identical_across_transports(runs: dict[str, object]) -> None:
    logs = {kind: runs[f"{kind}_log"] for kind in KINDS}
    assert all(isinstance(log, Path) for log in logs.values())
    text = logs["virtual"].read_bytes()  # type: ignore[union-attr]
    assert len(text.splitlines()) > 100_000
    for kind in KINDS[1:]:
        assert logs[kind].read_bytes() == text, kind  # type: ignore[union-attr]


def test_logged_commands_stay_inside_the_envelope_at_the_speeds_they_meet(
    runs: dict[str, object],
) -> None:
    """Decode the candump log frame by frame: each torque command against the envelope at the
    speed (and temperature) reported by the reply that answered it, the measurement its driver
    limits it at."""
    log, wiring = runs["virtual_log"], runs["wiring"]
    assert isinstance(log, Path) and isinstance(wiring, Wiring)
    excess = command_excess_nm(log, wiring)
    assert excess.size >= 4 * 9_000
    assert excess.max() <= TOLERANCE_NM
    print(f"checked {excess.size} commands; worst excess over the envelope {excess.max():.3f} N·m")
