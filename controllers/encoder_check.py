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
        # the settings ``update`` reads every period, as plain attributes
        self._enabled = settings.enabled
        self._frozen_tol = settings.frozen_tolerance_rad
        self._min_reference = settings.min_reference_speed_radps
        self._frozen_periods = settings.frozen_periods
        self._stall_periods = settings.stall_periods
        self._stall_min_motion = settings.stall_min_motion_rad
        self._stall_fraction = settings.stall_fraction
        self._lazy_sums = math.isfinite(self.jump_bound_rad)
        self._native_settings = (
            self._enabled,
            self._frozen_tol,
            self._min_reference,
            self._frozen_periods,
            self._stall_periods,
            self._stall_min_motion,
            self._stall_fraction,
            self._lazy_sums,
            self.jump_bound_rad,
            self._period_s,
        )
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
        # what controllers/_belt_native.c's compiled ``update`` reads and writes (these lists,
        # bound again at each reset) and calls back (the rare paths, fsum)
        self.native_context = (
            (
                self._last,
                self._frozen,
                self._last_speed,
                self._filled,
                self._moves,
                self._integral,
                self.bad,
                self.resynced,
            ),
            self._native_settings,
            self._recover,
            self._judge,
            math.fsum,
        )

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
        self.resynced[i] = False
        last = self._last[i]
        self._last[i] = angle_rad
        if not self._enabled or last is None:
            return True
        step = angle_rad - last
        if self.bad[i]:
            return self._recover(i, step, reference_speed_radps)
        frozen = self._frozen
        if abs(step) <= self._frozen_tol and abs(reference_speed_radps) >= self._min_reference:
            frozen[i] += 1
        else:
            frozen[i] = 0
        speed = math.nan if speed_radps is None else speed_radps
        last_speed = self._last_speed[i]
        self._last_speed[i] = speed
        # this period's moves into the rings of the last stall_periods (reading, speed integral)
        w = self._stall_periods
        filled = self._filled[i]
        slot = filled % w
        moves, integral = self._moves[i], self._integral[i]
        moves[slot] = step
        integral[slot] = 0.5 * (speed + last_speed) * self._period_s
        self._filled[i] = filled = filled + 1
        jump = abs(step) > self.jump_bound_rad
        if not (jump or frozen[i] >= self._frozen_periods) and self._lazy_sums:
            # The healthy period, decided as _judge would: the window's sums only as far as
            # the stall test needs them (with a finite jump bound every ring entry is
            # bounded or NaN, so the sum skipped could not have raised either).
            if filled < w:
                return True
            says = math.fsum(integral)
            if not abs(says) >= self._stall_min_motion:
                return True
            moved = math.fsum(moves)
            if not moved * math.copysign(1.0, says) < self._stall_fraction * abs(says):
                return True
            return self._judge(i, step, reference_speed_radps, jump, moved, says)
        if filled < w:  # both are 0 until the window is full (after a reset or a detection)
            return self._judge(i, step, reference_speed_radps, jump, 0.0, 0.0)
        moved, says = math.fsum(moves), math.fsum(integral)
        return self._judge(i, step, reference_speed_radps, jump, moved, says)

    def _judge(
        self,
        i: int,
        step: float,
        reference_speed_radps: float,
        jump: bool,
        moved: float,
        says: float,
    ) -> bool:
        """Gives a healthy reading's verdict from its tests; records a detection."""
        st = self.settings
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
                f"encoder fault: {WHEELS[i]} {reason}; belt loop on feed-forward, adaptation held"
            )
        return not self.bad[i]

    def _recover(self, i: int, step: float, reference_speed_radps: float) -> bool:
        """A bad reading's period: good again after ``good_periods`` plausible ones."""
        st = self.settings
        jump = abs(step) > self.jump_bound_rad
        must_move = abs(reference_speed_radps) >= st.min_reference_speed_radps
        expected = reference_speed_radps * self._period_s
        follows = step * math.copysign(1.0, expected) >= st.recovery_motion_fraction * abs(expected)
        plausible = not jump and (follows if must_move else True)
        self._good[i] = self._good[i] + 1 if plausible else 0
        if self._good[i] >= st.good_periods:
            self.bad[i] = False
            self.resynced[i] = True
            self._good[i] = 0
            self.pending.append(f"encoder recovered: {WHEELS[i]} plausible again, re-synchronised")
        return not self.bad[i]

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
