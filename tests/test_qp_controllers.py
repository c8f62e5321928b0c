"""CLF-QP and TSC-QP on exact expectations (the five-link walker, hung or standing)."""

import numpy as np
import pinocchio as pin
import pytest
from pydantic import ValidationError

import configs
from controller.clf import ResClf
from controller.clf_qp import ClfQp
from controller.contact import constrained_dynamics, friction_pyramid, grf_rows
from controller.outputs import ComHeight, FramePitch, JointAngles, RelativePosition
from controller.qp import QpError, make_backend
from controller.qp.backends import OsqpBackend, ProxqpBackend, QpoasesBackend
from controller.robot_description import load_robot_description
from controller.robot_model import RobotModel
from controller.settings import ClfSettings, ControllerSettings, TscSettings
from controller.trajectories import Desired, constant
from controller.tsc_qp import TscQp
from controller.walk_run import WalkConfig
from motor_models.catalog import default_catalog
from motor_models.envelope import DirectionParams, EnvelopeParams, TorqueEnvelope
from motor_models.errors import ConfigError

DESCRIPTION = load_robot_description(configs.path("robots/rabbit/robot.yaml"))
RABBIT_ENVELOPE = TorqueEnvelope([default_catalog()["RABBIT-HD50"].envelope] * 4)
JOINTS = DESCRIPTION.actuated_joints


def hung() -> tuple[RobotModel, list[JointAngles]]:
    robot = RobotModel(DESCRIPTION, fix_base=True)
    return robot, [JointAngles(robot, JOINTS)]


def walking_outputs(robot: RobotModel) -> list[object]:
    return [
        ComHeight(),
        FramePitch("imu"),
        RelativePosition("right_foot", "left_foot", "xz", name="swing_foot"),
    ]


def standing_state(robot: RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Left foot on the ground at x = 0 (planar base q = [x, z, pitch])."""
    joints = np.array([0.25, -0.5, -0.35, 0.6]) + rng.normal(0, 0.05, 4)
    q = np.concatenate([[0.0, 0.0, rng.normal(0, 0.05)], joints])
    terms = robot.compute(q, np.zeros(robot.nv))
    q[:2] -= terms.frames["left_foot"].position[[0, 2]]  # put the stance foot at the origin
    v = rng.normal(0, 0.3, robot.nv)
    stance_jac = robot.compute(q, v).frames["left_foot"].linear_jacobian[[0, 2]]
    v -= np.linalg.pinv(stance_jac) @ (stance_jac @ v)  # stance foot at rest
    return q, v


def walking_desired(terms_q: np.ndarray) -> dict[str, Desired]:
    return {
        "com_height": constant([0.72]),
        "torso_pitch": constant([0.05]),
        "swing_foot": Desired(np.array([0.1, 0.08]), np.array([0.3, 0.0]), np.zeros(2)),
    }


def test_contact_elimination_satisfies_the_dynamics_and_the_contact() -> None:
    robot = RobotModel(DESCRIPTION)
    rng = np.random.default_rng(0)
    q, v = standing_state(robot, rng)
    terms = robot.compute(q, v)
    dyn = constrained_dynamics(terms, ["left_foot"], "xz")
    tau = rng.normal(0, 20, 4)
    qdd = dyn.accel_matrix @ tau + dyn.accel_offset
    force = dyn.force_matrix @ tau + dyn.force_offset
    jac = terms.frames["left_foot"].linear_jacobian[[0, 2]]
    drift = terms.frames["left_foot"].linear_drift[[0, 2]]
    np.testing.assert_allclose(jac @ qdd + drift, 0.0, atol=1e-10)
    residual = terms.mass_matrix @ qdd + terms.bias - terms.actuation @ tau - jac.T @ force
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)
    # the same as Pinocchio's constrained forward dynamics (KKT)
    model, data = robot.model, robot.data
    pin.computeAllTerms(model, data, q, v)
    kkt = np.block([[terms.mass_matrix, jac.T], [jac, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate([terms.actuation @ tau - terms.bias, -drift]))
    np.testing.assert_allclose(qdd, sol[: robot.nv], atol=1e-9)
    np.testing.assert_allclose(force, -sol[robot.nv :], atol=1e-7)


def test_contact_elimination_in_3d_with_two_feet_matches_pinocchio() -> None:
    """Bolt (free flyer, nv 12, six actuators) on both point feet, forces along x, y, z: the
    same accelerations and forces as Pinocchio's own contact dynamics (forwardDynamics), and
    five friction-pyramid rows a contact."""
    bolt = load_robot_description(configs.path("robots/bolt/robot.yaml"))
    robot = RobotModel(bolt)
    rng = np.random.default_rng(3)
    q = robot.neutral()
    q[7:] += rng.normal(0.0, 0.2, robot.nv - 6)
    v = rng.normal(0.0, 0.5, robot.nv)
    terms = robot.compute(q, v)
    feet = list(bolt.contact_points)
    dyn = constrained_dynamics(terms, feet, "xyz")
    tau = rng.normal(0.0, 2.0, robot.nu)
    qdd = dyn.accel_matrix @ tau + dyn.accel_offset
    force = dyn.force_matrix @ tau + dyn.force_offset
    jac = np.vstack([terms.frames[f].linear_jacobian for f in feet])
    drift = np.concatenate([terms.frames[f].linear_drift for f in feet])
    np.testing.assert_allclose(jac @ qdd + drift, 0.0, atol=1e-9)
    reference = pin.forwardDynamics(
        robot.model, robot.model.createData(), q, v, terms.actuation @ tau, jac, drift, 0.0
    )
    np.testing.assert_allclose(qdd, reference, atol=1e-8)
    residual = terms.mass_matrix @ qdd + terms.bias - terms.actuation @ tau - jac.T @ force
    np.testing.assert_allclose(residual, 0.0, atol=1e-8)
    rows, bound = grf_rows(dyn, len(feet), "xyz", 0.6)
    assert rows.shape == (10, robot.nu) and bound.shape == (10,)
    pyramids = np.kron(np.eye(2), friction_pyramid("xyz", 0.6))  # R F ≤ 0 per contact
    np.testing.assert_allclose(rows @ tau - bound, pyramids @ force, atol=1e-8)


@pytest.mark.parametrize("method", ["care", "ctle"])
def test_res_clf_solves_its_riccati_or_lyapunov_equation(method: str) -> None:
    clf = ResClf(1, 2, epsilon=0.1, method=method)  # type: ignore[arg-type]
    f, g, p, q = clf.F, clf.G, clf.P, clf.Q
    if method == "care":
        residual = f.T @ p + p @ f - p @ g @ g.T @ p + q
    else:
        gain = np.array([[-1, 0, 0, 0, 0], [0, -1, 0, -2, 0], [0, 0, -1, 0, -2]], dtype=float)
        closed = f + g @ gain
        residual = closed.T @ p + p @ closed + q
    np.testing.assert_allclose(residual, 0.0, atol=1e-10)
    assert np.all(np.linalg.eigvalsh(p) > 0)


def test_res_clf_feedback_linearizing_law_meets_the_rate() -> None:
    eps = 0.2
    clf = ResClf(1, 2, epsilon=eps)
    rng = np.random.default_rng(1)
    for _ in range(50):
        eta = rng.normal(size=5)
        y1, y2, dy2 = eta[:1], eta[1:3], eta[3:]
        mu = np.concatenate([-y1 / eps, -2 * dy2 / eps - y2 / eps**2])
        value = clf.evaluate(eta)
        v_dot = value.LfV + value.LgV @ mu
        assert v_dot <= -clf.rate * value.V + 1e-9
        # L_F V and L_G V are the derivative of V along η̇ = F η + G μ
        h = 1e-7
        eta_next = eta + h * (clf.F @ eta + clf.G @ mu)
        finite = (eta_next @ clf.P_eps @ eta_next - value.V) / h
        assert finite == pytest.approx(v_dot, rel=1e-5, abs=1e-6)


def test_tsc_without_active_inequalities_is_the_feedback_linearizing_torque() -> None:
    robot, outputs = hung()
    tsc = TscQp(robot, [], outputs, RABBIT_ENVELOPE, TscSettings(kp2=100.0, kd2=20.0))
    q, v = np.array([0.2, -0.3, -0.1, 0.4]), np.array([0.1, 0.0, -0.2, 0.3])
    result = tsc.compute(robot.compute(q, v), {"joints": constant([0.25, -0.35, -0.05, 0.45])}, [])
    task = result.task
    exact = np.linalg.solve(task.decoupling, tsc.desired_error_rates(task.eta) - task.drift)
    assert result.diagnostics.success
    assert np.all(exact < task.tau_upper_nm) and np.all(exact > task.tau_lower_nm)
    np.testing.assert_allclose(result.torque_nm, exact, rtol=1e-6, atol=1e-6)


def test_hard_clf_qp_meets_the_clf_inequality() -> None:
    robot, outputs = hung()
    settings = ClfSettings(epsilon=0.2, relaxed=False, torque_rate_weight=0.0)
    controller = ClfQp(robot, [], outputs, RABBIT_ENVELOPE, settings)
    q, v = np.array([0.2, -0.3, -0.1, 0.4]), np.array([0.1, 0.0, -0.2, 0.3])
    result = controller.compute(
        robot.compute(q, v), {"joints": constant([0.3, -0.2, 0.0, 0.5])}, []
    )
    problem = result.problem
    row = problem.row_blocks["clf"]
    lhs = problem.constraint_matrix[row] @ result.torque_nm
    assert result.diagnostics.success
    assert lhs[0] <= problem.upper[row][0] + 1e-6 * max(1.0, abs(problem.upper[row][0]))
    value = controller.clf.evaluate(result.task.eta)
    mu = result.task.decoupling @ result.torque_nm + result.task.drift
    assert value.LfV + value.LgV @ mu <= -controller.clf.rate * value.V + 1e-6


def _standing_sequence(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    robot = RobotModel(DESCRIPTION)
    rng = np.random.default_rng(5)
    return [standing_state(robot, rng) for _ in range(n)]


@pytest.mark.parametrize("kind", ["clf", "tsc"])
def test_standing_solutions_are_feasible_match_daqp_and_respect_friction(kind: str) -> None:
    robot = RobotModel(DESCRIPTION)
    outputs = walking_outputs(robot)
    controller = (
        ClfQp(robot, [], outputs, RABBIT_ENVELOPE, ClfSettings(torque_rate_weight=0.0))
        if kind == "clf"
        else TscQp(robot, [], outputs, RABBIT_ENVELOPE, TscSettings(kp2=100.0, kd2=20.0))
    )  # the QPs' own defaults before the settings carried the walking controller's
    reference = QpoasesBackend()  # the source's solver, exact like the default DAQP
    for q, v in _standing_sequence(40):
        result = controller.compute(robot.compute(q, v), walking_desired(q), ["left_foot"])
        assert result.diagnostics.success, result.diagnostics
        tau = result.torque_nm
        exact = reference.solve(result.problem).x
        assert np.linalg.norm(result_x(result) - exact) <= 1e-6 * max(1.0, np.linalg.norm(exact))
        assert result.problem.violation(result_x(result)) < 1e-9
        lower, upper = result.task.tau_lower_nm, result.task.tau_upper_nm
        assert np.all(tau >= lower - 1e-6) and np.all(tau <= upper + 1e-6)
        fx, fz = result.task.contact_forces(tau)
        assert fz >= -1e-5
        assert abs(fx) <= 0.6 * fz + 1e-5


def result_x(result: object) -> np.ndarray:
    problem = result.problem  # type: ignore[attr-defined]
    tau = result.torque_nm  # type: ignore[attr-defined]
    if "delta" in problem.variables:
        return np.concatenate([tau, [result.diagnostics.delta]])  # type: ignore[attr-defined]
    return tau


def test_torque_bounds_hold_when_they_bind() -> None:
    robot, outputs = hung()
    tsc = TscQp(robot, [], outputs, RABBIT_ENVELOPE, TscSettings(kp2=400.0, kd2=40.0))
    q, v = np.zeros(4), np.array([6.0, -6.0, 3.0, 8.0])  # fast joints: the voltage line binds
    result = tsc.compute(robot.compute(q, v), {"joints": constant([1.5, -1.5, 1.5, -1.5])}, [])
    lower, upper = result.task.tau_lower_nm, result.task.tau_upper_nm
    tau = result.torque_nm
    assert np.all(tau <= upper + 1e-6) and np.all(tau >= lower - 1e-6)
    at_bound = np.isclose(tau, upper, atol=1e-4) | np.isclose(tau, lower, atol=1e-4)
    assert at_bound.sum() >= 2
    assert upper[0] == pytest.approx(90.0 * (10.0 - 6.0) / 6.0)  # 60 N·m at 6 rad/s


def test_derated_bounds_bind_the_qp() -> None:
    """Hot windings (`derating` < 1): the QP's bounds are the envelope derated joint by joint,
    and the torques stay inside them."""
    robot, outputs = hung()
    tsc = TscQp(robot, [], outputs, RABBIT_ENVELOPE, TscSettings(kp2=400.0, kd2=40.0))
    q, v = np.zeros(4), np.array([0.5, -0.5, 0.3, 0.8])
    derating = np.array([0.5, 1.0, 0.25, 0.0])
    desired = {"joints": constant([1.5, -1.5, 1.5, -1.5])}
    result = tsc.compute(robot.compute(q, v), desired, [], derating)
    lower, upper = RABBIT_ENVELOPE.bounds(v, derating)
    np.testing.assert_allclose(result.task.tau_lower_nm, lower)
    np.testing.assert_allclose(result.task.tau_upper_nm, upper)
    assert upper[0] == pytest.approx(45.0) and upper[1] == pytest.approx(90.0)
    tau = result.torque_nm
    assert np.all(tau <= upper + 1e-6) and np.all(tau >= lower - 1e-6)
    assert np.isclose(tau[0], 45.0, atol=1e-4) and tau[3] == pytest.approx(0.0, abs=1e-6)


def _late_torques_outside_the_envelope(latency_s: float) -> tuple[int, int]:
    """Hung walker driven hard at 1 kHz, each torque applied one tick after the state it was
    computed from (the HIL path): (ticks whose applied torque was outside the envelope at the
    speed it met, ticks at a bound)."""
    robot, outputs = hung()
    settings = TscSettings(kp2=400.0, kd2=40.0)
    tsc = TscQp(robot, [], outputs, RABBIT_ENVELOPE, settings, command_latency_s=latency_s)
    desired = {"joints": constant([1.5, -1.5, 1.5, -1.5])}
    q, v, applied = np.zeros(4), np.array([6.0, -6.0, 3.0, 8.0]), np.zeros(4)
    outside = binding = 0
    for _ in range(300):
        result = tsc.compute(robot.compute(q, v), desired, [])
        lower, upper = RABBIT_ENVELOPE.bounds(v)  # the drivers' bounds where `applied` acts
        outside += bool(np.any(applied > upper + 1e-9) or np.any(applied < lower - 1e-9))
        task = result.task
        binding += bool(np.any(np.isclose(result.torque_nm, task.tau_upper_nm, atol=1e-6)))
        qdd = pin.aba(robot.model, robot.data, q, v, robot.actuation @ applied)
        v = v + 1e-3 * qdd
        q = q + 1e-3 * v
        applied = result.torque_nm  # reaches the joints one tick late
    return outside, binding


def test_delay_compensated_bounds_hold_at_the_speed_the_torque_meets() -> None:
    """With the latency given, the bounds are predicted with the torque being applied (the
    plant here is the model, so the prediction is exact): no late torque leaves the envelope.
    Without it, the same run's late torques do."""
    outside, binding = _late_torques_outside_the_envelope(1e-3)
    assert binding > 50  # the envelope binds for much of the run
    assert outside == 0
    uncompensated, _ = _late_torques_outside_the_envelope(0.0)
    assert uncompensated > 100


def _simulate_hung(controller, desired, q0, v0, seconds, dt=1e-3):  # type: ignore[no-untyped-def]
    """Semi-implicit Euler on Pinocchio's ABA at 1 kHz, torque held for each step."""
    robot = controller.robot
    q, v = q0.copy(), v0.copy()
    history = []
    for _ in range(round(seconds / dt)):
        result = controller.compute(robot.compute(q, v), desired, [])
        history.append(result)
        qdd = pin.aba(robot.model, robot.data, q, v, robot.actuation @ result.torque_nm)
        v = v + dt * qdd
        q = q + dt * v
    return history


def test_clf_qp_with_the_clf_rate_as_its_reference_is_the_feedback_linearizing_torque() -> None:
    """μ_ref = −Y2/ε² − 2Ẏ2/ε, the law the CLF's rate is built on (`ResClf`), meets the CLF row by
    itself, so the row is inactive and the QP returns the reference's torque; the source's
    minimum-norm cost (all gains 0) returns another, which the CLF row bends."""
    robot, outputs = hung()
    eps = 0.1
    base = {"epsilon": eps, "relaxation_penalty": 1e8, "torque_rate_weight": 0.0}
    referenced = ClfSettings(**base, reference_kp2=1.0 / eps**2, reference_kd2=2.0 / eps)
    q, v = np.array([0.2, -0.3, -0.1, 0.4]), np.array([0.1, 0.0, -0.2, 0.3])
    desired = {"joints": constant([0.25, -0.35, -0.05, 0.45])}
    terms = robot.compute(q, v)
    result = ClfQp(robot, [], outputs, RABBIT_ENVELOPE, referenced).compute(terms, desired, [])
    task = result.task
    mu_ref = -(task.y2_error / eps**2 + 2.0 * task.y2_rate_error / eps)
    exact = np.linalg.solve(task.decoupling, mu_ref - task.drift)
    assert result.diagnostics.success and result.diagnostics.delta < 1e-9
    assert np.all(exact < task.tau_upper_nm) and np.all(exact > task.tau_lower_nm)
    np.testing.assert_allclose(result.torque_nm, exact, rtol=1e-6, atol=1e-6)
    minimum_norm = ClfSettings(**base, reference_kp2=0.0, reference_kd2=0.0)
    plain = ClfQp(robot, [], outputs, RABBIT_ENVELOPE, minimum_norm).compute(terms, desired, [])
    assert np.abs(plain.torque_nm - exact).max() > 1.0


def test_clf_decays_at_least_at_gamma_over_epsilon_while_feasible() -> None:
    robot, outputs = hung()
    settings = ClfSettings(epsilon=0.1, relaxation_penalty=1e8, torque_rate_weight=0.0)
    controller = ClfQp(robot, [], outputs, RABBIT_ENVELOPE, settings)
    desired = {"joints": constant([0.2, -0.3, -0.1, 0.4])}
    q0 = np.array([0.1, -0.2, 0.0, 0.3])
    history = _simulate_hung(controller, desired, q0, np.zeros(4), seconds=0.6)
    v0 = history[0].diagnostics.V
    rate = controller.clf.rate
    for k, result in enumerate(history):
        assert result.diagnostics.success and result.diagnostics.delta < 1e-6
        assert v0 * np.exp(-rate * k * 1e-3) * 1.02 + 1e-12 >= result.diagnostics.V
    assert rate == pytest.approx(0.5858 / 0.1, rel=1e-3)  # γ = λmin(Q)/λmax(P) = 2 - √2
    assert v0 * np.exp(-rate * 0.6) > history[-1].diagnostics.V


def test_tsc_error_follows_the_gains() -> None:
    robot, outputs = hung()
    kp, kd = 100.0, 20.0  # critically damped, double pole at -10
    tsc = TscQp(robot, [], outputs, RABBIT_ENVELOPE, TscSettings(kp2=kp, kd2=kd))
    target = np.array([0.2, -0.3, -0.1, 0.4])
    q0 = target + np.array([0.05, -0.05, 0.04, -0.03])
    history = _simulate_hung(tsc, {"joints": constant(target)}, q0, np.zeros(4), seconds=0.5)
    e0 = q0 - target
    for k in (50, 100, 200, 400):
        t = k * 1e-3
        expected = (e0 + 10.0 * e0 * t) * np.exp(-10.0 * t)
        np.testing.assert_allclose(history[k].task.y2_error, expected, atol=0.02 * np.abs(e0).max())


def test_infeasible_qp_falls_back_flags_and_recovers() -> None:
    robot, outputs = hung()
    weak = EnvelopeParams(
        positive=DirectionParams(peak_torque_nm=1.0, knee_speed_rad_s=4, no_load_speed_rad_s=10),
        continuous_torque_nm=0.5,
    )
    settings = ClfSettings(epsilon=0.05, relaxed=False, torque_rate_weight=0.0)
    controller = ClfQp(robot, [], outputs, TorqueEnvelope([weak] * 4), settings)
    target = np.array([0.2, -0.3, -0.1, 0.4])
    near = robot.compute(target + 1e-4, np.zeros(4))
    good = controller.compute(near, {"joints": constant(target)}, [])
    assert good.diagnostics.success and not good.diagnostics.fallback
    far = robot.compute(target + 0.5, np.full(4, 2.0))
    bad = controller.compute(far, {"joints": constant(target)}, [])
    assert not bad.diagnostics.success and bad.diagnostics.fallback
    np.testing.assert_allclose(
        bad.torque_nm, np.clip(good.torque_nm * 0.9, bad.task.tau_lower_nm, bad.task.tau_upper_nm)
    )
    again = controller.compute(far, {"joints": constant(target)}, [])
    np.testing.assert_allclose(
        again.torque_nm,
        np.clip(bad.torque_nm * 0.9, again.task.tau_lower_nm, again.task.tau_upper_nm),
    )
    assert controller.fallback.failed_ticks == 2
    recovered = controller.compute(near, {"joints": constant(target)}, [])
    assert recovered.diagnostics.success and not recovered.diagnostics.fallback
    assert controller.fallback.failed_ticks == 0


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
def test_a_qp_error_gives_the_fallback_torque_and_the_backend_status(backend: str) -> None:
    """The backend raises QpError on the infeasible tick; the controller takes the decayed
    fallback torque and reports the failed solve's status, as before there was an error."""
    robot, outputs = hung()
    weak = EnvelopeParams(
        positive=DirectionParams(peak_torque_nm=1.0, knee_speed_rad_s=4, no_load_speed_rad_s=10),
        continuous_torque_nm=0.5,
    )
    controller = ClfQp(
        robot,
        [],
        outputs,
        TorqueEnvelope([weak] * 4),
        ClfSettings(epsilon=0.05, relaxed=False, torque_rate_weight=0.0),
        make_backend(backend),
    )
    target = np.array([0.2, -0.3, -0.1, 0.4])
    good = controller.compute(
        robot.compute(target + 1e-4, np.zeros(4)), {"joints": constant(target)}, []
    )
    assert good.diagnostics.success and not good.diagnostics.fallback
    bad = controller.compute(
        robot.compute(target + 0.5, np.full(4, 2.0)), {"joints": constant(target)}, []
    )
    with pytest.raises(QpError) as caught:
        make_backend(backend).solve(bad.problem)
    assert caught.value.result is not None
    assert bad.diagnostics.status == caught.value.result.status
    assert not bad.diagnostics.success and bad.diagnostics.fallback
    assert bad.diagnostics.backend == backend and np.isnan(bad.diagnostics.delta)
    np.testing.assert_allclose(
        bad.torque_nm, np.clip(good.torque_nm * 0.9, bad.task.tau_lower_nm, bad.task.tau_upper_nm)
    )


def test_missing_desired_trajectory_is_named() -> None:
    robot, outputs = hung()
    tsc = TscQp(robot, [], outputs, RABBIT_ENVELOPE)
    with pytest.raises(Exception, match=r"no desired trajectory for outputs \['joints'\]"):
        tsc.compute(robot.compute(np.zeros(4), np.zeros(4)), {}, [])


def test_osqp_workspace_persists_and_agrees_on_tsc() -> None:
    robot = RobotModel(DESCRIPTION)
    backend = OsqpBackend()
    tsc = TscQp(robot, [], walking_outputs(robot), RABBIT_ENVELOPE, backend=backend)
    exact = TscQp(robot, [], walking_outputs(robot), RABBIT_ENVELOPE)
    workspace = None
    for q, v in _standing_sequence(20):
        terms = robot.compute(q, v)
        result = tsc.compute(terms, walking_desired(q), ["left_foot"])
        assert result.diagnostics.success and result.diagnostics.backend == "osqp"
        reference = exact.compute(terms, walking_desired(q), ["left_foot"]).torque_nm
        np.testing.assert_allclose(result.torque_nm, reference, atol=1e-4)
        workspace = workspace or backend._solver
        assert backend._solver is workspace  # set up once, then updated


def test_torque_rate_cost_has_the_analytic_minimizer() -> None:
    robot, outputs = hung()
    weight = 0.05
    tsc = TscQp(
        robot,
        [],
        outputs,
        RABBIT_ENVELOPE,
        TscSettings(kp2=100.0, kd2=20.0, torque_rate_weight=weight, output_weights=1.0),
    )
    previous = np.array([5.0, -3.0, 2.0, 1.0])
    tsc.fallback.last_good = previous.copy()
    q, v = np.array([0.2, -0.3, -0.1, 0.4]), np.array([0.1, 0.0, -0.2, 0.3])
    result = tsc.compute(robot.compute(q, v), {"joints": constant([0.25, -0.35, -0.05, 0.45])}, [])
    a = result.task.decoupling
    residual = result.task.drift - tsc.desired_error_rates(result.task.eta)
    hessian = 2 * a.T @ a + 1e-8 * np.eye(4) + 2 * weight * np.eye(4)
    expected = np.linalg.solve(hessian, -2 * a.T @ residual + 2 * weight * previous)
    np.testing.assert_allclose(result.torque_nm, expected, rtol=1e-8, atol=1e-8)
    assert "torque_rate" in result.problem.cost_terms
    with pytest.raises(ValidationError, match="torque_rate_weight"):
        TscSettings(torque_rate_weight=-1.0)


def test_settings_defaults_are_the_old_walking_defaults() -> None:
    """The values WALKING_DEFAULTS, the QPs' keyword defaults and OSQP_SETTINGS held before the
    settings were typed, down to the arrays the walking QPs are built with."""
    settings = ControllerSettings()
    assert settings.backend == "daqp"
    assert settings.tsc.kp1 == 10.0
    assert settings.tsc.kp2 == (100.0, 100.0, 400.0, 400.0)
    assert settings.tsc.kd2 == (20.0, 20.0, 40.0, 40.0)
    assert settings.tsc.torque_rate_weight == 0.0
    assert settings.tsc.output_weights == (1.0, 1.0, 1.0, 2.0)  # changed since: W = I before 12-25
    clf = settings.clf
    assert (clf.epsilon, clf.torque_rate_weight, clf.relaxation_penalty) == (0.1, 0.03, 1e6)
    assert clf.relaxed and clf.clf_method == "ctle"
    assert clf.reference_kp2 == (36.0, 0.0, 324.0, 324.0)  # changed since: 0 before 12-25
    assert clf.reference_kd2 == (12.0, 0.0, 36.0, 36.0)
    for block in (settings.clf, settings.tsc):
        assert block.contact_axes == "xz" and block.friction_coefficient == 0.6
        assert block.torque_regularization == 1e-8 and block.fallback_decay == 0.9
    assert OsqpBackend().settings == {
        "eps_abs": 1e-8,
        "eps_rel": 1e-8,
        "polishing": False,
        "max_iter": 4000,
        "verbose": False,
        "warm_starting": True,
    }
    proxqp = ProxqpBackend()
    assert (proxqp.eps_abs, proxqp.max_iter) == (1e-9, 1000)
    robot = RobotModel(DESCRIPTION)
    tsc = TscQp(robot, [], walking_outputs(robot), RABBIT_ENVELOPE, settings.tsc)
    np.testing.assert_array_equal(tsc.kp2, [100.0, 100.0, 400.0, 400.0])
    np.testing.assert_array_equal(tsc.kd2, [20.0, 20.0, 40.0, 40.0])
    assert tsc.kp1.shape == (0,) and tsc.backend.name == "daqp"


def test_a_gain_vector_of_the_wrong_length_is_refused() -> None:
    rows = r"qp\.tsc\.kp2 has 3 gains, the outputs have 4 rows \(com_height, torso_pitch"
    with pytest.raises(ValidationError, match=rows):
        WalkConfig(qp=ControllerSettings(tsc=TscSettings(kp2=(100.0, 100.0, 400.0))))
    with pytest.raises(ValidationError, match=r"tsc\.kp1 has 1 gains, the outputs have 0 rows"):
        WalkConfig.model_validate({"qp": {"tsc": {"kp1": [10.0]}}})
    spatial = {"lateral": {"step_width_m": 0.1, "max_step_width_m": 0.2}}
    with pytest.raises(ValidationError, match=r"tsc\.kd2 has 4 gains, the outputs have 6 rows"):
        WalkConfig.model_validate({"gait": spatial, "qp": {"tsc": {"kp2": 100.0}}})
    robot, outputs = hung()
    with pytest.raises(ConfigError, match="kd2 has 2 gains, the outputs have 4 rows"):
        TscQp(robot, [], outputs, RABBIT_ENVELOPE, TscSettings(kd2=(20.0, 20.0)))
    with pytest.raises(
        ValidationError, match=r"clf\.reference_kp2 has 3 gains, the outputs have 4"
    ):
        WalkConfig.model_validate({"qp": {"clf": {"reference_kp2": [1.0, 2.0, 3.0]}}})
    with pytest.raises(ConfigError, match="reference_kd2 has 2 gains, the outputs have 4 rows"):
        ClfQp(robot, [], outputs, RABBIT_ENVELOPE, ClfSettings(reference_kd2=(20.0, 20.0)))
    with pytest.raises(ValidationError, match="epsilom"):
        ClfSettings.model_validate({"epsilom": 0.2})
