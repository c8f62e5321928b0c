"""The five-link walker walks in the direct loop (simulated time), and a push over the HIL path."""

import math

import numpy as np
import pytest

import configs
from controller.gait import GaitParams, GaitPlanner, StepShape
from controller.hlip import Hlip
from controller.qp.backends import OsqpBackend, ProxqpBackend
from controller.settings import ControllerSettings
from controller.walk_brain import WalkBrain
from controller.walk_run import Push, WalkConfig, WalkLog
from hil.config.experiment import Experiment
from hil.config.wiring import load_wiring
from hil.rig.direct import run_direct
from hil.rig.node import RigReport
from hil.rig.plant import Plant
from hil.rig.scenario import standing_pose
from hil.runtime.launch import HilSession

WIRING = load_wiring(configs.path("robots/rabbit/wiring.yaml"))


def test_hlip_orbit_is_period_one() -> None:
    hlip = Hlip(0.68, 0.4)
    u, p_pre, v_pre = hlip.orbit(0.5)
    assert u == pytest.approx(0.2)
    p, v = hlip.predict(p_pre - u, v_pre, 0.4)  # from post-impact back to pre-impact
    assert (p, v) == pytest.approx((p_pre, v_pre), rel=1e-12)


def test_hlip_deadbeat_and_placed_poles() -> None:
    hlip = Hlip(0.68, 0.4)
    k_p, k_v = hlip.gain
    assert k_p == pytest.approx(1.0)
    assert k_v == pytest.approx(1.0 / (hlip.lam * math.tanh(hlip.lam * 0.4)))
    placed = Hlip(0.68, 0.4, poles=(0.3, 0.5))
    a, b = placed.step_to_step()
    eig = np.sort(np.linalg.eigvals(a + np.outer(b, placed.gain)).real)
    np.testing.assert_allclose(eig, [0.3, 0.5], atol=1e-9)
    with pytest.raises(ValueError, match="inside the unit circle"):
        Hlip(0.68, 0.4, poles=(1.2, 0.0))


def test_the_step_to_step_gain_moves_from_the_slow_poles_to_the_fast_with_speed() -> None:
    params = GaitParams(
        step_to_step_poles=(0.1, 0.2),
        fast_step_to_step_poles=(0.5, 0.6),
        pole_schedule_m_s=(0.4, 0.9),
    )
    planner = GaitPlanner(params, {"left": "left_foot", "right": "right_foot"}, "imu")
    a, b = planner.hlip.step_to_step()

    def poles(speed_m_s: float) -> np.ndarray:
        return np.sort(np.linalg.eigvals(a + np.outer(b, planner.gain(speed_m_s))))

    for speed in (0.0, 0.4, -0.4):
        np.testing.assert_allclose(poles(speed), [0.1, 0.2], atol=1e-9)
    for speed in (0.9, 1.5, -0.9):
        np.testing.assert_allclose(poles(speed), [0.5, 0.6], atol=1e-9)
    slow, fast = np.array(planner.gain(0.0)), np.array(planner.gain(0.9))
    np.testing.assert_allclose(planner.gain(0.65), (slow + fast) / 2, rtol=1e-12)  # linear
    assert all(abs(z) < 0.6 + 1e-9 for v in np.linspace(0.4, 0.9, 11) for z in poles(v))


def test_deadbeat_step_settles_the_lip_velocity_in_one_step() -> None:
    hlip = Hlip(0.68, 0.4)
    _, p_star, v_star = hlip.orbit(0.5)
    p, v = p_star + 0.03, v_star - 0.1
    u = hlip.step_length(p, v, 0.5)
    _, v_next = hlip.predict(p - u, v, 0.4)
    assert v_next == pytest.approx(v_star, rel=1e-12)


@pytest.mark.parametrize("step_s", [0.42, 0.37])
def test_swing_height_lifts_and_strikes_at_the_planned_end(step_s: float) -> None:
    params = GaitParams()
    lift = StepShape.build(params, step_s).lift
    z0, dz0, _ = lift(0.0)
    z1, dz1, _ = lift(1.0)
    assert z0[0] == 0.0 and dz0[0] == 0.0 and z1[0] == pytest.approx(0.0, abs=1e-15)
    assert dz1[0] / step_s == pytest.approx(-params.touchdown_velocity_m_s)
    peak = max(lift(s)[0][0] for s in np.linspace(0, 1, 101))
    assert peak == pytest.approx(params.swing_height_m, rel=0.05)


def test_the_cadence_rises_with_speed() -> None:
    """T is `step_duration_s` up to the schedule's lower speed, the fast one from its upper,
    linear between (to 1 ms), both directions."""
    params = GaitParams(
        step_duration_s=0.42, fast_step_duration_s=0.36, cadence_schedule_m_s=(1.0, 1.2)
    )
    assert [params.step_duration_at(v) for v in (0.0, 0.5, 1.0, -1.0)] == [0.42] * 4
    assert [params.step_duration_at(v) for v in (1.2, 1.5, -1.3)] == [0.36] * 3
    assert params.step_duration_at(1.1) == pytest.approx(0.39)
    assert params.step_duration_at(1.0437) == 0.407
    with pytest.raises(ValueError, match="cadence_schedule_m_s"):
        GaitParams(cadence_schedule_m_s=(1.2, 1.0))


@pytest.mark.parametrize(("ease", "peak"), [(0.0, 5.77), (0.14, 4.83)])
def test_swing_advances_from_rest_to_rest_with_the_eased_peak_acceleration(
    ease: float, peak: float
) -> None:
    planner = GaitPlanner(
        GaitParams(swing_x_ease=ease), {"left": "left_foot", "right": "right_foot"}, "imu"
    )
    (b0, db0, ddb0), (b1, db1, ddb1) = planner._advance(0.0), planner._advance(1.0)
    assert (b0[0], db0[0], b1[0]) == (0.0, 0.0, pytest.approx(1.0))
    assert db1[0] == pytest.approx(0.0, abs=1e-12)
    assert (ddb0[0], ddb1[0]) == (pytest.approx(20 * ease), pytest.approx(-20 * ease))
    accelerations = [abs(planner._advance(s)[2][0]) for s in np.linspace(0, 1, 2001)]
    assert max(accelerations) == pytest.approx(peak, abs=0.01)


def test_gait_settings_out_of_range_are_refused() -> None:
    with pytest.raises(ValueError, match="swing_x_ease"):
        GaitParams(swing_x_ease=0.7)


def _check_walk(log: WalkLog, speed: float, rel: float = 0.05) -> None:
    assert log.fall_reason is None, f"fell at {log.fall_time_s} s: {log.fall_reason}"
    assert log.time_s[-1] == pytest.approx(log.config.duration_s - log.config.dt_s)
    assert log.torque_violation_nm() <= 1e-9  # the QP bound is the driver's envelope
    walking = log.walking
    assert np.all(log.outputs[walking, 0] > 0.55)  # COM height in a sane band
    assert np.all(np.abs(log.outputs[walking, 1]) < 0.3)  # torso pitch
    if speed == 0.0:
        assert abs(log.mean_speed_m_s()) < 0.05
    else:
        assert log.mean_speed_m_s() == pytest.approx(speed, rel=rel)


@pytest.mark.parametrize(("controller", "backend"), [("clf", "osqp"), ("tsc", "proxqp")])
def test_the_settings_backend_solves_the_walking_qp(controller: str, backend: str) -> None:
    qp = ControllerSettings.model_validate({"backend": backend, backend: {"max_iter": 321}})
    config = WalkConfig(controller=controller, hold_s=0.0, qp=qp)  # type: ignore[arg-type]
    brain = WalkBrain(WIRING.description, WIRING.joint_envelope(), config)
    plant = Plant(WIRING.description, timestep_s=config.dt_s)
    plant.set_state(standing_pose(plant, pitch_rad=config.gait.torso_pitch_rad))
    truth = plant.ground_truth()
    terms = brain.robot.compute(truth.q, truth.v)
    contact = {"left": True, "right": True}
    tick = brain.tick(0.0, terms, plant.measure().joint_velocity_rad_s, contact)
    assert tick.qp_success and tick.qp_iterations > 0 and not tick.qp_fallback
    left, right = (brain.walker.controllers[side].backend for side in ("left", "right"))
    assert left.name == right.name == backend
    assert left is not right  # one workspace per stance domain
    for solver in (left, right):
        assert isinstance(solver, OsqpBackend | ProxqpBackend)
        limit = solver.settings["max_iter"] if isinstance(solver, OsqpBackend) else solver.max_iter
        assert limit == 321


@pytest.mark.parametrize("controller", ["clf", "tsc"])
def test_walks_60_s_at_half_a_metre_per_second(controller: str) -> None:
    config = WalkConfig(controller=controller, speed_m_s=0.5, duration_s=60.0)  # type: ignore[arg-type]
    log = run_direct(WIRING.description, WIRING, config)
    _check_walk(log, 0.5)
    assert len(log.events) > 120
    assert all(e.by_contact for e in log.events[2:])


@pytest.mark.parametrize("controller", ["clf", "tsc"])
def test_steps_in_place(controller: str) -> None:
    config = WalkConfig(controller=controller, speed_m_s=0.0, duration_s=15.0)  # type: ignore[arg-type]
    _check_walk(run_direct(WIRING.description, WIRING, config), 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("speed", [0.25, 0.75, 1.0, -0.25])
@pytest.mark.parametrize("controller", ["clf", "tsc"])
def test_walks_20_s_at_each_speed_of_the_sweep(controller: str, speed: float) -> None:
    """On the catalog's 90 N·m actuator, with the default gait (docs/controllers.md: the low COM,
    the eased swing and the forward torso are what make 1.0 m/s fit the actuator). Backward
    within 10%: the CLF-QP walks at −0.237 m/s for −0.25 (seen here)."""
    config = WalkConfig(controller=controller, speed_m_s=speed, duration_s=20.0)  # type: ignore[arg-type]
    _check_walk(
        run_direct(WIRING.description, WIRING, config), speed, rel=0.1 if speed < 0 else 0.05
    )


@pytest.mark.parametrize("force_n", [60.0, -60.0])
@pytest.mark.parametrize("controller", ["clf", "tsc"])
def test_recovers_a_60_n_push_at_mid_step(controller: str, force_n: float) -> None:
    """A 0.1 s horizontal push on the torso in the middle of a step, at 0.5 m/s: no fall, and
    back to the commanded speed 5 s later (seen here: within 5% after 4-5 s; the speed
    correction takes a few steps to unwind)."""
    probe = run_direct(
        WIRING.description,
        WIRING,
        WalkConfig(controller=controller, speed_m_s=0.5, duration_s=6.0),  # type: ignore[arg-type]
    )
    last = probe.events[-1]
    push_at = last.time_s + 0.5 * GaitParams().step_duration_s
    config = WalkConfig(
        controller=controller,  # type: ignore[arg-type]
        speed_m_s=0.5,
        duration_s=push_at + 8.0,
        pushes=[Push(time_s=push_at, force_n=force_n, duration_s=0.1)],
    )
    log = run_direct(WIRING.description, WIRING, config)
    assert log.fall_reason is None, f"fell at {log.fall_time_s} s: {log.fall_reason}"
    after = log.time_s > push_at + 5.0
    speed = np.diff(log.com_x_m[after][[0, -1]])[0] / np.ptp(log.time_s[after])
    assert speed == pytest.approx(0.5, rel=0.1)


def _push_30_n_s_at_mid_step(controller: str, force_n: float, qp: ControllerSettings) -> WalkConfig:
    """8 s at 0.5 m/s, 100 N × 0.3 s on the torso from the middle of the step after 3 s."""
    push = Push(time_s=3.0, phase=0.5, force_n=force_n, duration_s=0.3)
    return WalkConfig(
        controller=controller,  # type: ignore[arg-type]
        speed_m_s=0.5,
        duration_s=8.0,
        pushes=[push],
        qp=qp,
    )


def _pushed_30_n_s_at_mid_step(controller: str, force_n: float, qp: ControllerSettings) -> WalkLog:
    """That push in the direct loop."""
    config = _push_30_n_s_at_mid_step(controller, force_n, qp)
    return run_direct(WIRING.description, WIRING, config)


def _assert_walks_on_forward(run: WalkLog | RigReport) -> None:
    """No fall, and forward at 0.2-1.0 m/s over the last 2 s."""
    assert run.fall_reason is None, f"fell at {run.fall_time_s} s: {run.fall_reason}"
    last = run.time_s > run.time_s[-1] - 2.0
    speed = np.diff(run.com_x_m[last][[0, -1]])[0] / np.ptp(run.time_s[last])
    print(f"speed over the last 2 s: {speed:.3f} m/s")
    assert 0.2 < speed < 1.0


@pytest.mark.parametrize("force_n", [100.0, -100.0])
def test_the_tsc_qp_recovers_30_n_s_at_mid_step_with_the_swing_height_weighted(
    force_n: float,
) -> None:
    """With its default output weights (the swing foot's height at 2, `tsc.output_weights`) the
    TSC-QP recovers the push either way and walks on forward; with W = I the forward push fells
    it (the torque bound leaves the swing foot scraping the ground, `docs/controllers.md`)."""
    _assert_walks_on_forward(_pushed_30_n_s_at_mid_step("tsc", force_n, ControllerSettings()))
    if force_n > 0:
        unweighted = ControllerSettings(tsc={"output_weights": 1.0})  # type: ignore[arg-type]
        assert _pushed_30_n_s_at_mid_step("tsc", force_n, unweighted).fall_reason is not None


@pytest.mark.parametrize("force_n", [100.0, -100.0])
def test_the_clf_qp_recovers_30_n_s_at_mid_step_over_hil_with_its_output_reference(
    force_n: float,
) -> None:
    """Over the HIL path (lock-step, the virtual bus), with its default output reference
    (`clf.reference_kp2`, `reference_kd2`: ω 6 rad/s on the COM height, 18 on the swing foot)
    the CLF-QP recovers the push either way and walks on forward; with the source's minimum-norm
    cost (all gains 0) it falls either way, its swing foot short of its moved target. (In the
    direct loop, without the I/O path's delay, the forward push fells the default too:
    `docs/controllers.md`, "The CLF-QP's output reference".)"""

    def over_hil(qp: ControllerSettings) -> RigReport:
        walk = _push_30_n_s_at_mid_step("clf", force_n, qp)
        result = HilSession(Experiment(walk=walk, telemetry={"enabled": False})).run()  # type: ignore[arg-type]
        assert not result.errors and result.rig is not None, result.errors
        return result.rig

    _assert_walks_on_forward(over_hil(ControllerSettings()))
    minimum_norm = ControllerSettings(clf={"reference_kp2": 0.0, "reference_kd2": 0.0})  # type: ignore[arg-type]
    assert over_hil(minimum_norm).fall_reason is not None
