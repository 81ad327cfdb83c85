"""Discrete parameter adaptation with the projection of the paper's (16).

The continuous law is thetahat_dot = Proj(Gamma eta) with Proj zeroing a component that would
leave [theta_min, theta_max] through a face it already sits on. Sampled at T_s with forward
Euler, the step can overshoot a bound from the inside, so the discrete form clips the result:

    thetahat <- clip(thetahat + T_s Gamma eta, theta_min, theta_max)

which equals (16) on the bounds (a component at a bound with an outward update stays there)
and keeps thetahat inside the box always. With eta = -Y^T s this is the chassis ARC's update
(docs/model.md (16), (22)); the belt ARC uses it too (docs/model.md (39)).
"""

from __future__ import annotations

import math
from collections.abc import Sequence


class ProjectedAdaptation:
    """Diagonal-gain adaptation law with box projection, on plain floats (fast per call).

    Attributes:
        estimate: current thetahat (list of floats, in the units of each parameter).
        gain: Gamma diagonal (one adaptation rate per parameter).
        lower: theta_min.
        upper: theta_max.
        projected: per parameter, True if the last update was cut by a bound.
    """

    __slots__ = ("estimate", "gain", "lower", "upper", "projected", "_initial")

    def __init__(
        self,
        initial: Sequence[float],
        gain: Sequence[float],
        lower: Sequence[float],
        upper: Sequence[float],
    ) -> None:
        n = len(initial)
        if not len(gain) == len(lower) == len(upper) == n:
            raise ValueError("adaptation: initial, gain, lower and upper must have equal length")
        for i in range(n):
            if not lower[i] <= initial[i] <= upper[i]:
                raise ValueError(
                    f"adaptation: initial[{i}] = {initial[i]} outside [{lower[i]}, {upper[i]}]"
                )
            if gain[i] < 0 or not math.isfinite(gain[i]):
                raise ValueError(f"adaptation: gain[{i}] must be finite and >= 0")
        self._initial = [float(x) for x in initial]
        self.estimate = list(self._initial)
        self.gain = [float(x) for x in gain]
        self.lower = [float(x) for x in lower]
        self.upper = [float(x) for x in upper]
        self.projected = [False] * n

    def reset(self) -> None:
        """Returns the estimate to its initial value."""
        self.estimate = list(self._initial)
        self.projected = [False] * len(self.estimate)

    def update(self, eta: Sequence[float], period_s: float) -> list[float]:
        """Applies one sampled step thetahat <- clip(thetahat + T_s Gamma eta, min, max).

        Args:
            eta: adaptation function (one value per parameter; the chassis ARC uses -Y^T s,
                docs/model.md (22)).
            period_s: T_s, s.

        Returns:
            The new estimate (the same list object as ``estimate``).
        """
        est, gain, lo, hi, proj = self.estimate, self.gain, self.lower, self.upper, self.projected
        for i in range(len(est)):
            g = gain[i]
            if g == 0.0:
                proj[i] = False
                continue
            new = est[i] + period_s * g * eta[i]
            if new < lo[i]:
                new, proj[i] = lo[i], True
            elif new > hi[i]:
                new, proj[i] = hi[i], True
            else:
                proj[i] = False
            est[i] = new
        return est
