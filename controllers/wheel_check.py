"""Detection of a wheel that gives no torque, from the motor torque residual (docs/controllers.md).

The drivers report the torque each motor applied over the last period (its current times the
torque constant: ``Observation.motor_torque_nm``). A healthy motor applies what it was told,
up to its limit; a failed driver, motor or phase applies (almost) nothing. The residual is the
achieved torque as a fraction of the commanded one, ``tau_meas tau_cmd / tau_cmd^2``, taken
only when the command is large enough to say something. A wheel is lost after
``detect_periods`` consecutive periods below ``lost_ratio``, and healthy again after
``recover_periods`` consecutive periods above ``recover_ratio``. The controller then
re-allocates over the other wheels (``ControlAllocation``'s availability) and holds the lost
wheel's adaptation (``BeltArc.step``'s ``hold``).

A broken belt (the motor turns, the wheel does not) would need the other residual, motor
against wheel encoder; the library's faults do not model it, so it is not built.
"""

from __future__ import annotations

from dataclasses import dataclass

from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import WHEELS


@dataclass(frozen=True)
class WheelCheckSettings:
    """Settings of the lost-wheel detector.

    Attributes:
        enabled: False: never detect (every wheel is always used; for comparisons).
        min_command_nm: |tau_cmd| below which a period says nothing, N m (4% of the 0.5 N m
            limit: the belt ARC's friction feed-forward alone is about this).
        lost_ratio: achieved / commanded torque below this counts as no torque.
        max_lost_torque_nm: a wheel applying more than this, N m, is never taken as lost
            (10% of the limit): a lowered torque limit (an overheated driver) caps the torque
            without losing it, and re-allocating away a working wheel would lose its force.
        detect_periods: consecutive low periods before the wheel is lost. 3 (30 ms): one low
            reading could be a driver's current-loop transient, three are not.
        recover_ratio: achieved / commanded above this counts as a working wheel.
        recover_periods: consecutive good periods before a lost wheel is used again.
    """

    enabled: bool = True
    min_command_nm: float = 0.02
    lost_ratio: float = 0.2
    max_lost_torque_nm: float = 0.05
    detect_periods: int = 3
    recover_ratio: float = 0.8
    recover_periods: int = 10

    def __post_init__(self) -> None:
        """Rejects counts below 1 and ratios outside (0, 1]."""
        if self.detect_periods < 1 or self.recover_periods < 1:
            raise ConfigError("wheel_check: detect_periods and recover_periods must be >= 1")
        if not 0 < self.lost_ratio < self.recover_ratio <= 1:
            raise ConfigError("wheel_check: need 0 < lost_ratio < recover_ratio <= 1")
        if not self.min_command_nm > 0:
            raise ConfigError("wheel_check: min_command_nm must be > 0")


class WheelCheck:
    """Per-wheel torque-residual state.

    Attributes:
        lost: (4,) True while a wheel is taken to give no torque.
        ratio: (4,) the last informative achieved / commanded torque ratio.
        pending: notices not yet collected (``take_notices``).
        detections: how many times a wheel was found lost in this run.
    """

    def __init__(self, settings: WheelCheckSettings) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Forgets the commands; every wheel starts healthy."""
        self._command: list[float] | None = None
        self._low = [0] * 4
        self._good = [0] * 4
        self.lost = [False] * 4
        self.ratio = [1.0] * 4
        self.pending: list[str] = []
        self.detections = 0

    def update(self, applied_nm: list[float]) -> list[bool]:
        """Compares the torque applied over the last period with what was commanded.

        Args:
            applied_nm: (4,) the drivers' reported torques, N m.

        Returns:
            ``lost`` (4,), after this period's evidence.
        """
        st, command = self.settings, self._command
        if not st.enabled or command is None:
            return self.lost
        min_command, lost, ratios, lows = st.min_command_nm, self.lost, self.ratio, self._low
        lost_ratio = st.lost_ratio
        for i in range(4):
            cmd = command[i]
            if abs(cmd) < min_command:
                continue  # too small a command to judge the wheel by
            applied = applied_nm[i]
            ratios[i] = ratio = applied * cmd / (cmd * cmd)
            if not lost[i]:
                if not (ratio < lost_ratio and abs(applied) <= st.max_lost_torque_nm):
                    lows[i] = 0
                    continue
                self._low[i] += 1
                if self._low[i] >= st.detect_periods:
                    self.lost[i], self._low[i], self._good[i] = True, 0, 0
                    self.detections += 1
                    self.pending.append(
                        f"wheel fault: {WHEELS[i]} gives no torque (applied {ratio:.0%} of the "
                        f"command for {st.detect_periods} periods); re-allocated over the others"
                    )
            else:
                self._good[i] = self._good[i] + 1 if ratio > st.recover_ratio else 0
                if self._good[i] >= st.recover_periods:
                    self.lost[i], self._good[i] = False, 0
                    self.pending.append(f"wheel recovered: {WHEELS[i]} applies its torque again")
        return self.lost

    def commanded(self, torque_nm: list[float]) -> None:
        """Remembers the torques sent this period (the next ``update`` compares with them)."""
        self._command = list(torque_nm)

    def take_notices(self) -> list[str]:
        """Returns the notices since the last call and forgets them."""
        out, self.pending = self.pending, []
        return out
