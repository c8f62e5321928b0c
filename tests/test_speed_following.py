"""How a run followed its commanded speed: per speed-profile segment, and whether it ended off
its command (walked, but not at the speed asked)."""

import numpy as np
import pytest

from controller.walk_run import (
    Push,
    SpeedStep,
    WalkConfig,
    off_command,
    segment_speeds,
    steady_since_s,
)

DT_S = 0.001


def _trajectory(duration_s: float, speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Ticks and a COM moving at a constant speed (the rig's record, time and com x)."""
    time_s = np.arange(round(duration_s / DT_S)) * DT_S
    return time_s, speed_m_s * time_s


@pytest.mark.parametrize(
    ("command", "walked", "off"),
    [
        (1.2, -0.887, True),  # stuck walking backward, the trap of docs/controllers.md
        (1.0, 0.234, True),  # stepping in place backward against 1.0 m/s
        (0.0, 0.37, True),  # asked to step in place, walking off forward
        (1.2, 1.025, False),  # 15% short: within half the command
        (-0.5, -0.428, False),
        (0.0, 0.2, False),  # within 0.3 m/s of standing still
    ],
)
def test_a_run_is_judged_by_its_last_two_seconds(command: float, walked: float, off: bool) -> None:
    config = WalkConfig(speed_m_s=command, duration_s=20.0)
    time_s, com_x_m = _trajectory(20.0, walked)
    found = off_command(config, time_s, com_x_m)
    if off:
        assert found is not None
        speed, commanded = found
        assert speed == pytest.approx(walked) and commanded == command
    else:
        assert found is None


def test_only_the_last_two_seconds_count() -> None:
    """Off its command for 15 s, then back on it: it followed."""
    config = WalkConfig(speed_m_s=0.5, duration_s=20.0)
    time_s = np.arange(20_000) * DT_S
    speed = np.where(time_s < 15.0, -0.5, 0.5)
    com_x_m = np.cumsum(speed) * DT_S
    assert off_command(config, time_s, com_x_m) is None
    assert off_command(config, time_s[:15_000], com_x_m[:15_000]) is not None


def test_a_run_too_soon_after_a_ramp_or_a_push_is_not_judged() -> None:
    time_s, still = _trajectory(5.5, 0.0)
    pushed = WalkConfig(speed_m_s=0.5, duration_s=5.5, pushes=[Push(time_s=3.0, force_n=200)])
    assert steady_since_s(pushed) == pytest.approx(3.1)
    assert off_command(pushed, time_s, still) is None  # window from 3.5 s, push ended 3.1 s
    phase_push = Push(time_s=2.0, force_n=200, phase=0.5)
    late = WalkConfig(speed_m_s=0.5, duration_s=5.5, pushes=[phase_push])
    assert steady_since_s(late) == pytest.approx(2.0 + 1.5 * late.gait.step_duration_s + 0.1)
    ramp = WalkConfig(speed_m_s=0.5, speed_profile=[SpeedStep(time_s=2.0, speed_m_s=1.5)])
    assert steady_since_s(ramp) == pytest.approx(2.0 + 1.0 / ramp.gait.acceleration_m_s2)
    assert off_command(WalkConfig(speed_m_s=0.5, duration_s=5.5), time_s, still) is not None


def test_the_command_judged_is_the_one_at_the_end() -> None:
    profile = [SpeedStep(time_s=5.0, speed_m_s=-0.5)]
    config = WalkConfig(speed_m_s=0.5, duration_s=20.0, speed_profile=profile)
    time_s, com_x_m = _trajectory(20.0, -0.5)
    assert off_command(config, time_s, com_x_m) is None
    time_s, com_x_m = _trajectory(20.0, 0.5)
    assert off_command(config, time_s, com_x_m) == (pytest.approx(0.5), -0.5)


def test_each_profile_segment_gets_its_mean_speed_from_two_seconds_in() -> None:
    profile = [SpeedStep(time_s=6.0, speed_m_s=1.0), SpeedStep(time_s=12.0, speed_m_s=-0.5)]
    config = WalkConfig(speed_m_s=0.25, duration_s=13.0, speed_profile=profile)
    time_s = np.arange(13_000) * DT_S
    speed = np.select([time_s < 6.0, time_s < 12.0], [0.25, 1.0], -0.5)
    speed[(time_s >= 6.0) & (time_s < 8.0)] = 5.0  # the settling, not counted
    com_x_m = np.cumsum(speed) * DT_S
    segments = segment_speeds(config, time_s, com_x_m)
    assert [s[:3] for s in segments] == [(0.0, 6.0, 0.25), (6.0, 12.0, 1.0), (12.0, 13.0, -0.5)]
    assert segments[0][3] == pytest.approx(0.25, rel=1e-3)
    assert segments[1][3] == pytest.approx(1.0, rel=1e-3)
    assert np.isnan(segments[2][3])  # 1 s long: nothing after its 2 s of settling
