"""What the controller does when replies go missing or a driver stops driving.

Each motor's and sensor's measurement carries its age: the time since the tick at which it was
last heard, and is used so, the joint angle extrapolated at its last velocity (q + q̇·age) and
everything else held. A motor whose command has waited longer than `stale_limit_s` for a reply
(a sensor silent that long) is declared failed (`STARTUP_LIMIT_S` until the first tick at which
everyone was fresh), which ends the walk: stop commands go out to every motor, and the run ends
as a controlled fall with the reason as its event. The wait is counted from the command, not
from the last reply: a controller that stalled sent nothing, so nothing was owed to it.

A driver that has reset comes back out of motor mode: it answers, but drives no torque. An MIT
reply reports the torque the driver applies; `RESET_TICKS` replies in a row that report less
than a tenth of a clearly non-zero command mark the driver for a new enter-motor-mode frame.
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
DEFAULT_STALE_LIMIT_S = 0.02
STARTUP_LIMIT_S = 1.0
"""Until the first tick at which every motor and sensor is fresh (a peer still starting up,
a first frame lost), the limit is this long instead."""
RESET_MIN_COMMAND_NM = 2.0
RESET_TICKS = 3


@dataclass
class LinkCounters:
    missed_replies: int = 0
    """Motor-ticks without a fresh reply (the held, extrapolated value was used)."""
    missed_sensor_samples: int = 0
    max_age_s: float = 0.0
    """The oldest measurement the controller still used."""
    reenabled: int = 0
    """Enter-motor-mode frames re-sent to drivers found not driving (a reset)."""


@dataclass
class LinkHealth:
    joints: list[str]
    stale_limit_s: float = DEFAULT_STALE_LIMIT_S
    counters: LinkCounters = field(default_factory=LinkCounters)
    armed: bool = False
    """Past the first tick at which every motor and sensor was fresh."""
    failure: str | None = None
    failure_s: float | None = None
    events: list[tuple[float, str]] = field(default_factory=list)
    _heard_s: dict[tuple[str, str], float] = field(default_factory=dict)
    """Per ("motor", joint) and ("sensor", name): the tick it was last heard at."""
    _owed_since_s: list[float | None] = field(default_factory=list)
    """Per motor: when the oldest command still without a reply was sent."""
    _not_driving: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._owed_since_s = [None] * len(self.joints)
        self._not_driving = [0] * len(self.joints)

    def _age_s(self, key: tuple[str, str], fresh: bool, time_s: float) -> tuple[float, bool]:
        """Age of `key`'s measurement at this tick, and whether it missed the tick (a first
        measurement counts as fresh)."""
        heard = self._heard_s.get(key)
        if fresh or heard is None:
            self._heard_s[key] = time_s
            return 0.0, False
        return time_s - heard, True

    def ages_s(
        self, time_s: float, answered: list[bool], sensors_fresh: dict[str, bool]
    ) -> FloatArray:
        """Each motor's measurement age at this tick, before this tick's commands go out;
        declares a failure past the limit."""
        ages, owed = np.empty(len(self.joints)), []
        for i, (joint, fresh) in enumerate(zip(self.joints, answered, strict=True)):
            ages[i], missed = self._age_s(("motor", joint), fresh, time_s)
            if missed:
                self.counters.missed_replies += 1
            else:
                self._owed_since_s[i] = None
            since = self._owed_since_s[i]
            owed.append(0.0 if since is None else time_s - since)
            self._owed_since_s[i] = time_s if since is None else since
        sensor_ages = {}
        for name, fresh in sensors_fresh.items():
            sensor_ages[name], missed = self._age_s(("sensor", name), fresh, time_s)
            self.counters.missed_sensor_samples += missed
        self.armed = self.armed or (all(answered) and all(sensors_fresh.values()))
        limit = self.stale_limit_s if self.armed else max(self.stale_limit_s, STARTUP_LIMIT_S)
        stale = [(a, f"{j}: no reply") for a, j in zip(owed, self.joints, strict=True) if a > limit]
        stale += [(a, f"{n}: no sample") for n, a in sensor_ages.items() if a > limit]
        if stale and self.failure is None:
            age, what = max(stale)
            self._fail(time_s, f"{what} for {age * 1e3:.0f} ms")
        used = max([0.0, *ages, *sensor_ages.values()])
        if self.failure is None:
            self.counters.max_age_s = max(self.counters.max_age_s, used)
        return ages

    def _fail(self, time_s: float, reason: str) -> None:
        self.failure, self.failure_s = reason, time_s
        self.events.append((time_s, f"failed: {reason}; stop commands sent"))

    def not_driving(self, commanded_nm: FloatArray, reported_nm: list[float]) -> list[int]:
        """Motors to re-enable: those whose replies have reported, `RESET_TICKS` ticks in a
        row, under a tenth of a command of at least `RESET_MIN_COMMAND_NM`."""
        again = []
        for i, (command, reported) in enumerate(zip(commanded_nm, reported_nm, strict=True)):
            idle = (
                abs(command) >= RESET_MIN_COMMAND_NM
                and np.isfinite(reported)
                and abs(reported) < 0.1 * abs(command)
            )
            self._not_driving[i] = self._not_driving[i] + 1 if idle else 0
            if self._not_driving[i] >= RESET_TICKS:
                self._not_driving[i] = 0
                again.append(i)
        return again

    def reenabled(self, time_s: float, joint: str) -> None:
        self.counters.reenabled += 1
        self.events.append((time_s, f"{joint}: driver not driving (reset?): motor mode re-entered"))
