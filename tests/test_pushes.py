"""The scenario's pushes start at their time, or at a phase of the step after a touchdown."""

import mujoco
import numpy as np
import pytest

import configs
from controller.walk_run import Push, WalkConfig
from hil.config.wiring import load_wiring
from hil.rig.plant import Plant
from hil.rig.scenario import Scenario

WIRING = load_wiring(configs.path("robots/rabbit/wiring.yaml"))
DT_S = 0.001


def _contact(time_s: float) -> list[bool]:
    """Both feet down, the left lifted at 3 ms and down at 6 ms (a touchdown before the push's
    time), lifted again at 20 ms and down at 50 ms (the touchdown a phase push waits for)."""
    left_up = 0.003 <= time_s < 0.006 or 0.020 <= time_s < 0.050
    return [not left_up, True]


def _pushed_ticks(push: Push, ticks: int = 300) -> list[int]:
    """The ticks whose plant step applied the push's force to the torso."""
    config = WalkConfig(hold_s=0.0, dt_s=DT_S, pushes=[push])
    plant = Plant(WIRING.description, timestep_s=DT_S)
    scenario = Scenario(plant, config)
    torso = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    pushed = []
    for k in range(ticks):
        scenario.act(k * DT_S, _contact(k * DT_S))
        plant.step()
        pushed.append(plant.data.xfrc_applied[torso, 0] == push.force_n)
    return [int(k) for k in np.flatnonzero(pushed)]


def test_a_push_without_a_phase_starts_at_its_time() -> None:
    assert _pushed_ticks(Push(time_s=0.010, force_n=50.0))[0] == 10


@pytest.mark.parametrize("phase", [0.0, 0.25, 0.5])
def test_a_phase_push_starts_that_fraction_of_a_step_after_the_next_touchdown(
    phase: float,
) -> None:
    """The touchdown at 6 ms is before the push's time: the one at 50 ms counts."""
    step_s = WalkConfig().gait.step_duration_s
    expected = round((0.050 + phase * step_s) / DT_S)
    assert _pushed_ticks(Push(time_s=0.010, force_n=50.0, phase=phase))[0] == expected


def test_a_phase_push_lasts_its_duration() -> None:
    """Phase 0 from t = 0: the touchdown at 6 ms starts it, for 0.1 s."""
    assert _pushed_ticks(Push(time_s=0.0, force_n=-80.0, phase=0)) == list(range(6, 106))


def test_a_phase_outside_a_step_is_refused() -> None:
    with pytest.raises(ValueError, match="phase"):
        Push(time_s=1.0, force_n=50.0, phase=1.0)


@pytest.mark.parametrize(("robot", "base"), [("rabbit", "torso"), ("bolt", "base_link")])
def test_a_push_naming_no_body_pushes_the_robots_base(robot: str, base: str) -> None:
    """Each robot's base has its own name; a push without `body` finds it (the root joint's)."""
    wiring = load_wiring(configs.path(f"robots/{robot}/wiring.yaml"))
    plant = Plant(wiring.description, timestep_s=DT_S)
    plant.push(None, [3.0, -2.0, 0.0], 0.01)
    plant.step()  # the force stays in xfrc_applied after the step it acted on
    base_id = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, base)
    np.testing.assert_array_equal(plant.data.xfrc_applied[base_id, :3], [3.0, -2.0, 0.0])
    assert np.count_nonzero(plant.data.xfrc_applied) == 2
