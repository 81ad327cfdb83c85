"""Plausibility check of the encoder reading the belt ARC closes on (docs/controllers.md).

A reading is bad when it is frozen while the reference wheel speed is clearly non-zero for
``frozen_periods`` consecutive control periods, when it moves by more than the motor can
turn in one period, or when over the last ``stall_periods`` its angle moved much less than
its own speed reading says (a held reading with noise on top is never exactly frozen, but
its angle does not advance while its held speed says it should). While a wheel's reading is
bad the belt ARC runs that wheel on feed-forward only (adaptation frozen, no feedback); it
is good again after ``good_periods`` consecutive periods in which it moves with the
reference, and the belt ARC then re-synchronises the wheel's error state from that reading
(docs/controllers.md, "Encoder faults").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import WHEELS


@dataclass(frozen=True)
class EncoderCheckSettings:
    """Settings of the encoder plausibility check.

    Attributes:
        enabled: False: no check (the reading is always used; for comparisons).
        frozen_periods: N: a reading unchanged for N consecutive periods while
            |thetadot_d| >= ``min_reference_speed_radps`` is frozen. 3 (30 ms at 100 Hz):
            one or two repeated readings could be a slow encoder update, three at a clearly
            moving reference are not.
        frozen_tolerance_rad: |delta theta| at or below this counts as unchanged, rad at the
            wheel. 1e-9: the simulated encoders are floats; a real one would use its count.
        min_reference_speed_radps: |thetadot_d| above which the wheel must be turning, rad/s.
            0.5 (7.5 cm/s at the rim): at that speed the wheel moves 5 mrad per period.
        motor_speed_limit_radps: the motor's top speed, rad/s. Not in the paper and not in
            the plants (they limit the torque only); assumed 30000 rpm (3141.6 rad/s, a
            high-speed BLDC motor). The jump bound per period is this / k * T_s at the wheel
            (k = 40, T_s = 10 ms: 0.785 rad). The fastest healthy reading measured on the
            library is 0.44 rad in one period (s-split-mu, a wheel spinning on ice at 44
            rad/s); 6000 rpm (0.157 rad) would flag the nominal S path (0.18 rad).
        stall_periods: W: the window of the stall test, periods (10: 0.1 s at 100 Hz).
        stall_fraction: a reading is stalled when its angle's net move over the window is
            below this fraction of the integral of its own speed reading (same sign). 0.25: a
            live encoder's angle is that integral (within discretisation, a few mrad), a held
            one with noise on top does not move. The encoder is checked against itself, not
            against a model: against the reference or the chassis motion, live wheels short
            of torque or grip, and the inner wheels of skid turns, were flagged.
        stall_min_motion_rad: the test runs only when the speed integral is at least this
            over the window, rad. 0.2 (2 rad/s, 15 cm/s at the rim): then 0.01 rad of angle
            noise is 3.5 sigma short of the 0.05 rad threshold, so it cannot flag a live
            reading; slower, a held reading is caught by the frozen test if exact.
        good_periods: a bad reading is good again after this many consecutive plausible
            periods (no jump, and moving with the reference, see below). 2: the return of a
            held reading is itself a jump; the next two moves show it is live.
        recovery_motion_fraction: while a reading is bad, a period counts as plausible only
            if the reading moves at least this fraction of thetadot_d T_s in its direction
            (or the reference is at rest). 0.5: a zeroed reading with 0.01 rad of angle noise
            otherwise looked live (the baseline's all-events case); it only gates recovery,
            so it cannot trigger on a healthy reading.
    """

    enabled: bool = True
    frozen_periods: int = 3
    stall_periods: int = 10
    stall_fraction: float = 0.25
    stall_min_motion_rad: float = 0.2
    frozen_tolerance_rad: float = 1e-9
    min_reference_speed_radps: float = 0.5
    motor_speed_limit_radps: float = 3141.6
    good_periods: int = 2
    recovery_motion_fraction: float = 0.5

    def __post_init__(self) -> None:
        """Rejects counts below 1 and non-positive limits."""
        if self.frozen_periods < 1 or self.good_periods < 1 or self.stall_periods < 1:
            raise ConfigError(
                "belt gains.encoder_check: frozen_periods, good_periods, stall_periods >= 1"
            )
        if not 0 < self.stall_fraction < 1:
            raise ConfigError("belt gains.encoder_check: stall_fraction must be in (0, 1)")
        if not (self.motor_speed_limit_radps > 0 and self.min_reference_speed_radps > 0):
            raise ConfigError(
                "belt gains.encoder_check: motor_speed_limit_radps, min_reference_speed_radps > 0"
            )


class EncoderCheck:
    """Per-wheel plausibility state of the encoder angles (at the wheel).

    Attributes:
        jump_bound_rad: the largest plausible move in one period, rad at the wheel.
        bad: (4,) True while a wheel's reading is bad.
        resynced: (4,) True in the period a wheel's reading became good again.
        pending: notices not yet collected (``take_notices``).
        detections: how many times a reading was found bad in this run.
    """

    def __init__(
        self, settings: EncoderCheckSettings, drive_ratio: float, control_period_s: float
    ) -> None:
        self.settings = settings
        self._period_s = float(control_period_s)
        self.jump_bound_rad = settings.motor_speed_limit_radps / drive_ratio * control_period_s
        self.reset()

    def reset(self) -> None:
        """Forgets the readings; the next one is taken as good."""
        self._last: list[float | None] = [None] * 4
        self._frozen = [0] * 4
        self._good = [0] * 4
        # the last stall_periods moves of reading and reference (rings), and their sums
        w = self.settings.stall_periods
        self._moves = [[0.0] * w for _ in range(4)]
        self._integral = [[0.0] * w for _ in range(4)]
        self._last_speed = [math.nan] * 4
        self._filled = [0] * 4
        self.bad = [False] * 4
        self.resynced = [False] * 4
        self.pending: list[str] = []
        self.detections = 0

    def update(
        self,
        i: int,
        angle_rad: float,
        reference_speed_radps: float,
        speed_radps: float | None = None,
    ) -> bool:
        """Checks wheel ``i``'s new reading; returns True if the loop may use it.

        Args:
            i: wheel index (fl, fr, rl, rr).
            angle_rad: the encoder angle at the wheel, rad.
            reference_speed_radps: thetadot_di, rad/s.
            speed_radps: the same encoder's speed reading at the wheel, rad/s (the stall test
                compares the angle with its integral); None: no stall test.
        """
        st = self.settings
        self.resynced[i] = False
        last, self._last[i] = self._last[i], angle_rad
        if not st.enabled or last is None:
            return True
        step = angle_rad - last
        jump = abs(step) > self.jump_bound_rad
        still = abs(step) <= st.frozen_tolerance_rad
        must_move = abs(reference_speed_radps) >= st.min_reference_speed_radps
        name = WHEELS[i]
        expected = reference_speed_radps * self._period_s
        if not self.bad[i]:
            self._frozen[i] = self._frozen[i] + 1 if still and must_move else 0
            speed = math.nan if speed_radps is None else speed_radps
            last_speed, self._last_speed[i] = self._last_speed[i], speed
            moved, says = self._window(i, step, 0.5 * (speed + last_speed) * self._period_s)
            reason = None
            if jump:
                reason = f"jump of {step:+.3f} rad in one period (bound {self.jump_bound_rad:.3f})"
            elif self._frozen[i] >= st.frozen_periods:
                reason = (
                    f"frozen for {self._frozen[i]} periods at thetadot_d "
                    f"{reference_speed_radps:+.2f} rad/s"
                )
            elif self._stalled(moved, says):
                reason = (
                    f"stalled: angle moved {moved:+.3f} rad in {st.stall_periods} periods, "
                    f"its speed reading says {says:+.3f} rad"
                )
            if reason is not None:
                self.bad[i] = True
                self._good[i] = self._frozen[i] = self._filled[i] = 0
                self.detections += 1
                self.pending.append(
                    f"encoder fault: {name} {reason}; belt loop on feed-forward, adaptation held"
                )
            return not self.bad[i]
        follows = step * math.copysign(1.0, expected) >= st.recovery_motion_fraction * abs(expected)
        plausible = not jump and (follows if must_move else True)
        self._good[i] = self._good[i] + 1 if plausible else 0
        if self._good[i] >= st.good_periods:
            self.bad[i] = False
            self.resynced[i] = True
            self._good[i] = 0
            self.pending.append(f"encoder recovered: {name} plausible again, re-synchronised")
        return not self.bad[i]

    def _window(self, i: int, step: float, integral: float) -> tuple[float, float]:
        """Adds this period's moves; returns the window's (angle, speed integral) net moves.

        Both are 0 until the window is full (after a reset or a detection).
        """
        w = self.settings.stall_periods
        slot = self._filled[i] % w
        self._moves[i][slot], self._integral[i][slot] = step, integral
        self._filled[i] += 1
        if self._filled[i] < w:
            return 0.0, 0.0
        return math.fsum(self._moves[i]), math.fsum(self._integral[i])

    def _stalled(self, moved: float, wanted: float) -> bool:
        """Whether a net move falls short of ``wanted`` (large enough to judge) by the fraction."""
        st = self.settings
        if not abs(wanted) >= st.stall_min_motion_rad:  # also False for NaN (no speed given)
            return False
        return moved * math.copysign(1.0, wanted) < st.stall_fraction * abs(wanted)

    def take_notices(self) -> list[str]:
        """Returns the notices since the last call and forgets them."""
        out, self.pending = self.pending, []
        return out
