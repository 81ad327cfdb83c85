"""The controllers' tyre model (the paper's (8)) and its inverse along the slip s_x.

Forces are normalised by f_k N: F_x / (f_k N) = G(a) s_x, F_y / (f_k N) = G(a) s_y with
a = |s|, S_f(a) = (2/pi) atan(k_s a) and G(a) = S_f(a) / a (G(0) = (2/pi) k_s).

For fixed s_y, f(s_x) = G(a) s_x is odd, increasing and concave for s_x >= 0, and stays below
1: the inverse exists for |f| < 1. Newton's method started below the root (at the pure-slip
inverse tan(pi f / 2) / k_s, which is never above it since G decreases) converges monotonically.
"""

from __future__ import annotations

import math

TWO_OVER_PI = 2.0 / math.pi


def normalized_force(s_x: float, s_y: float, k_s: float) -> tuple[float, float]:
    """Returns (F_x, F_y) / (f_k N) at slip (s_x, s_y) m/s for S_f's constant k_s s/m."""
    a = math.sqrt(s_x * s_x + s_y * s_y)
    g = TWO_OVER_PI * math.atan(k_s * a) / a if a > 1e-12 else TWO_OVER_PI * k_s
    return g * s_x, g * s_y


def inverse_slip(
    f: float,
    s_y: float,
    k_s: float,
    guess: float | None = None,
    tol_mps: float = 1e-6,
    max_iter: int = 20,
) -> tuple[float, float, float]:
    """Solves G(|s|) s_x = f for s_x at fixed s_y (the reference slip, docs/model.md (M11)).

    Args:
        f: normalised longitudinal force F_x / (f_k N), |f| < 1.
        s_y: lateral slip, m/s.
        k_s: S_f's constant, s/m.
        guess: warm start for s_x (e.g. the previous solution), m/s; None: cold start.
        tol_mps: stop when the Newton step is below this, m/s.
        max_iter: most Newton steps.

    Returns:
        (s_x m/s, F_y / (f_k N), dF_y/dF_x at fixed s_y).
    """
    sign = 1.0 if f >= 0.0 else -1.0
    fa = abs(f)
    if fa >= 1.0:
        raise ValueError(f"inverse_slip: |f| must be < 1, got {f}")
    s_y2 = s_y * s_y
    k2 = k_s * k_s
    lower = math.tan(0.5 * math.pi * fa) / k_s  # pure-slip inverse: never above the root
    x = lower
    if guess is not None and sign * guess > lower:
        x = sign * guess
    g = dsf = a = 0.0
    for _ in range(max_iter):
        a2 = x * x + s_y2
        a = math.sqrt(a2)
        if a < 1e-12:
            g = dsf = TWO_OVER_PI * k_s
            x_new = fa / g
        else:
            g = TWO_OVER_PI * math.atan(k_s * a) / a
            dsf = TWO_OVER_PI * k_s / (1.0 + k2 * a2)
            x_new = x - (g * x - fa) * a2 / (dsf * x * x + g * s_y2)
        if x_new < lower:  # from above a concave curve Newton can undershoot: restart below
            x_new = lower
        if abs(x_new - x) < tol_mps:
            break  # keep g, dsf of x: the step is below the tolerance
        x = x_new
    if a > 1e-12:
        dg = (dsf - g) / a  # G'(a)
        dfy_dfx = dg * x * s_y / (a * g + dg * x * x)
    else:
        dfy_dfx = 0.0
    return sign * x, g * s_y, sign * dfy_dfx
