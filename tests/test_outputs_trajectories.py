import numpy as np
import pytest

import configs
from controller.outputs import (
    ComHeight,
    ComVelocity,
    FramePitch,
    JointAngles,
    RelativePosition,
)
from controller.qp import QpProblem, available_backends, make_backend
from controller.robot_description import load_robot_description
from controller.robot_model import RobotModel
from controller.trajectories import Bezier, Sinusoid
from motor_models.errors import ConfigError

ROBOT = RobotModel(load_robot_description(configs.path("robots/rabbit/robot.yaml")))


def test_bezier_endpoints_and_derivatives() -> None:
    curve = Bezier([[0.0, 1.0], [0.2, 1.0], [0.7, 0.0], [1.0, 0.5]])
    value, d1, d2 = curve(0.0)
    np.testing.assert_allclose(value, [0.0, 1.0])
    np.testing.assert_allclose(d1, 3 * np.array([0.2, 0.0]))  # n (α1 − α0)
    np.testing.assert_allclose(d2, 6 * np.array([0.3, -1.0]))  # n(n−1)(α2 − 2α1 + α0)
    np.testing.assert_allclose(curve(1.0)[0], [1.0, 0.5])
    h = 1e-6
    for s in (0.2, 0.5, 0.9):
        np.testing.assert_allclose(
            curve(s)[1], (curve(s + h)[0] - curve(s - h)[0]) / (2 * h), atol=1e-8
        )
        np.testing.assert_allclose(
            curve(s)[2], (curve(s + h)[1] - curve(s - h)[1]) / (2 * h), atol=1e-6
        )


def test_bezier_in_time_scales_derivatives() -> None:
    curve = Bezier([0.0, 0.0, 1.0, 1.0])
    desired = curve.in_time(1.25, t0_s=1.0, duration_s=0.5)
    _, d1, d2 = curve(0.5)
    np.testing.assert_allclose(desired.velocity, d1 / 0.5)
    np.testing.assert_allclose(desired.acceleration, d2 / 0.25)
    with pytest.raises(ValueError, match="degree >= 2"):
        Bezier([0.0, 1.0])


def test_sinusoid_derivatives() -> None:
    wave = Sinusoid(np.array([1.0]), np.array([0.5]), frequency_hz=2.0)
    h = 1e-6
    d = wave(0.3)
    np.testing.assert_allclose(
        d.velocity, (wave(0.3 + h).value - wave(0.3 - h).value) / (2 * h), rtol=1e-6
    )
    np.testing.assert_allclose(
        d.acceleration, (wave(0.3 + h).velocity - wave(0.3 - h).velocity) / (2 * h), rtol=1e-5
    )


@pytest.mark.parametrize(
    "output",
    [
        ComHeight(),
        FramePitch("imu"),
        RelativePosition("right_foot", "left_foot", "xz"),
        JointAngles(ROBOT, ["left_knee", "right_hip"]),
    ],
    ids=lambda o: o.name,
)
def test_rd2_output_jacobian_and_drift_match_finite_differences(output: object) -> None:
    rng = np.random.default_rng(2)
    q, v = rng.uniform(-0.5, 0.5, ROBOT.nq), rng.uniform(-1, 1, ROBOT.nv)
    h = 1e-6
    now = output.evaluate(ROBOT.compute(q, v))  # type: ignore[attr-defined]
    ahead = output.evaluate(ROBOT.compute(q + h * v, v))  # type: ignore[attr-defined]
    behind = output.evaluate(ROBOT.compute(q - h * v, v))  # type: ignore[attr-defined]
    np.testing.assert_allclose(now.jacobian @ v, (ahead.value - behind.value) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(
        now.drift, (ahead.jacobian - behind.jacobian) @ v / (2 * h), atol=1e-5
    )


def test_rd1_com_velocity() -> None:
    rng = np.random.default_rng(4)
    q, v = rng.uniform(-0.5, 0.5, ROBOT.nq), rng.uniform(-1, 1, ROBOT.nv)
    terms = ROBOT.compute(q, v)
    out = ComVelocity("x").evaluate(terms)
    assert out.value[0] == pytest.approx((terms.com_jacobian @ v)[0])
    assert ComVelocity.relative_degree == 1


def test_problem_is_inspectable_and_backends_are_named() -> None:
    problem = QpProblem.empty({"tau": 2}, {"grf": 3})
    problem.add_cost("track", "tau", np.eye(2), np.zeros(2))
    text = problem.describe()
    assert "variable tau: 2" in text and "rows grf: 3" in text and "cost track" in text
    assert "osqp" in available_backends()
    with pytest.raises(ConfigError, match="unknown QP backend 'gurobi'"):
        make_backend("gurobi")


@pytest.mark.parametrize("name", ["osqp", "daqp", "proxqp", "qpoases"])
def test_every_backend_solves_the_same_problem(name: str) -> None:
    if name not in available_backends():
        pytest.fail(f"{name} should be installed by the dev extra")
    problem = QpProblem.empty({"x": 3}, {"row": 1})
    problem.add_cost("quad", "x", 2.0 * np.eye(3), np.array([-2.0, -4.0, 0.0]))
    problem.set_rows("row", {"x": np.array([[1.0, 1.0, 0.0]])}, upper=2.0)
    problem.set_bounds("x", -1.0, 1.5)
    result = make_backend(name).solve(problem)
    # minimize (x0-1)² + (x1-2)² + x2² with x0 + x1 ≤ 2, x ≤ 1.5: x = (0.5, 1.5, 0)
    assert result.success
    np.testing.assert_allclose(result.x, [0.5, 1.5, 0.0], atol=1e-6)
