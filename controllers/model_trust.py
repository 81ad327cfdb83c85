"""How far the controller's tyre model has predicted the plant's lateral motion.

The proposed controller's lateral feed-forwards need the tyres' lateral forces Fhat_yi from its
own tyre model (controllers/tyre.py). Where that model is the plant's (the reference plant) they
are exact; on MuJoCo's contact Fhat_yi is wrong by more than the terms, and they hurt. This
check decides from the measurements, not from the plant's name: each period it compares the
measured lateral acceleration, (v_y(k) - v_y(k-1)) / T_s, with the one the model predicted at
the previous period, sum Fhat_yi / m - omega v_x (docs/model.md (6)), and keeps exponentially
weighted mean squares of the measurement and of the residual. The ratio

    R = rms(residual) / max(rms(measured), floor)

gives the trust weight w = clip((distrust_ratio - R) / (distrust_ratio - trust_ratio), 0, 1).
It starts at 0, with R at twice distrust_ratio (not trusted until shown). Measured on the S
path: R 0.075 (median) on the reference plant, 4.7 on MuJoCo, never below 1.96 (its contact-
point slip differs from the slip the sensors give by more than the tyre model's linear zone;
docs/results.md); on the MuJoCo figure-eight the median is 1.14.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ssmr_mj.controllers.tyre import TWO_OVER_PI
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import CHI

try:  # the prediction compiled (controllers/_allocation_native.c), where it could be built
    from ssmr_mj.controllers import _allocation_native as native
except ImportError:  # pragma: no cover - no compiler at install time: the Python loop runs
    native = None


@dataclass(frozen=True)
class ModelTrustSettings:
    """Settings of the tyre-model check (docs/controllers.md, "Fidelity").

    Attributes:
        enabled: False: the weight stays 0 (the model-based lateral terms never act).
        window_s: time constant of the exponentially weighted mean squares, s.
        trust_ratio: R at and below which the weight is 1.
        distrust_ratio: R at and above which the weight is 0.
        floor_mps2: lowest rms(measured) in R, m/s^2 (driving straight, both are near 0).
    """

    enabled: bool = True
    window_s: float = 1.0
    trust_ratio: float = 0.5
    distrust_ratio: float = 1.0
    floor_mps2: float = 0.05

    def __post_init__(self) -> None:
        """Rejects a window <= 0, ratios out of order and a floor <= 0."""
        if not self.window_s > 0:
            raise ConfigError(f"fidelity.model_trust.window_s: must be > 0 s, got {self.window_s}")
        if not 0 <= self.trust_ratio < self.distrust_ratio:
            raise ConfigError(
                "fidelity.model_trust: need 0 <= trust_ratio < distrust_ratio, got "
                f"{self.trust_ratio}, {self.distrust_ratio}"
            )
        if not self.floor_mps2 > 0:
            raise ConfigError(
                f"fidelity.model_trust.floor_mps2: must be > 0 m/s^2, got {self.floor_mps2}"
            )


class TyreModelTrust:
    """The running check; ``weight`` is the trust in [0, 1] after the last ``update``.

    Attributes:
        weight: w in [0, 1].
        ratio: R of the last update (2 ``distrust_ratio`` before the first prediction).
    """

    def __init__(
        self,
        settings: ModelTrustSettings,
        mass_kg: float,
        half_wheelbase_m: float,
        slip_speed_constant_spm: float,
        control_period_s: float,
    ) -> None:
        self.settings = settings
        self._m = mass_kg
        self._half_l = half_wheelbase_m
        self._k_s = slip_speed_constant_spm
        self._g0 = TWO_OVER_PI * slip_speed_constant_spm  # G(0)
        self._chi_half_l = tuple(CHI[i] * half_wheelbase_m for i in range(4))  # x_i
        # (floats: what Python's mixed arithmetic makes of them)
        self._native_consts = tuple(
            float(v) for v in (slip_speed_constant_spm, self._g0, mass_kg, *self._chi_half_l)
        )
        self._ts = control_period_s
        self._gain = control_period_s / (settings.window_s + control_period_s)
        # update's settings, read once (the settings are frozen)
        self._enabled = settings.enabled
        self._floor = settings.floor_mps2
        self._r_off = settings.distrust_ratio
        self._r_span = settings.distrust_ratio - settings.trust_ratio
        self.reset()

    def reset(self) -> None:
        """Forgets everything: the model is not trusted again until shown."""
        floor, r_off = self.settings.floor_mps2, self.settings.distrust_ratio
        self._meas_ms = 0.0
        # R starts at twice distrust_ratio: w = 0 until the residuals have shown otherwise
        self._resid_ms = (2.0 * r_off * floor) ** 2
        self._prev_v_y: float | None = None
        self._predicted = 0.0
        self.ratio = 2.0 * r_off
        self.weight = 0.0

    def predicted_lateral_accel(
        self,
        slip_x_mps: list[float],
        v_y: float,
        v_x: float,
        omega: float,
        friction: float,
        loads_n: list[float],
    ) -> float:
        """Returns sum Fhat_yi / m - omega v_x, m/s^2, at the measured lateral slips.

        Args:
            slip_x_mps: the commanded longitudinal slips s_x* (4,), m/s.
            v_y: measured lateral speed, m/s.
            v_x: measured forward speed, m/s.
            omega: measured yaw rate, rad/s.
            friction: f_k the controller assumes.
            loads_n: Nhat_i (4,), N.
        """
        if native is not None:
            # the loop below, compiled (the same numbers, bit for bit:
            # tests/plants/test_native_kernels.py); None: the case is the loop's
            out = native.lateral_accel(
                slip_x_mps, v_y, v_x, omega, friction, loads_n, self._native_consts
            )
            if out is not None:
                return out
        # normalized_force(s_x, s_y, k_s)[1] inlined, operation for operation (the same
        # numbers; tests/controllers/test_model_trust.py checks it against the function)
        k_s, g0 = self._k_s, self._g0
        total = 0.0
        for i, x_i in enumerate(self._chi_half_l):
            s_x = slip_x_mps[i]
            s_y = -(v_y + x_i * omega)
            a = math.sqrt(s_x * s_x + s_y * s_y)
            g = TWO_OVER_PI * math.atan(k_s * a) / a if a > 1e-12 else g0
            total += g * s_y * friction * loads_n[i]
        return total / self._m - omega * v_x

    def update(self, v_y: float, predicted_mps2: float) -> float:
        """Scores the last prediction against the measured v_y, stores the next; returns w.

        Args:
            v_y: this period's measured lateral speed, m/s.
            predicted_mps2: the model's lateral acceleration for the coming period, m/s^2.
        """
        if not self._enabled:
            return 0.0
        if self._prev_v_y is not None:
            measured = (v_y - self._prev_v_y) / self._ts
            residual = measured - self._predicted
            if math.isfinite(residual):
                g = self._gain
                self._meas_ms += g * (measured * measured - self._meas_ms)
                self._resid_ms += g * (residual * residual - self._resid_ms)
        self._prev_v_y, self._predicted = v_y, predicted_mps2
        self.ratio = ratio = math.sqrt(self._resid_ms) / max(math.sqrt(self._meas_ms), self._floor)
        w = (self._r_off - ratio) / self._r_span
        self.weight = w = min(max(w, 0.0), 1.0)
        return w
