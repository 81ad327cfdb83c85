"""ISO 8608 road roughness: class PSDs and 2-D spectral synthesis of isotropic rough ground.

ISO 8608 gives, per road class, the one-sided displacement PSD of a longitudinal profile

    G_d(n) = G_d(n0) (n / n0)^-2,   n0 = 0.1 cycles/m,

with n the spatial frequency in cycles/m and G_d in m^3 (m^2 per cycle/m). For an isotropic
surface z(x, y) the two-sided 2-D PSD S2(k), k = |(k_x, k_y)| in cycles/m, whose line integral
over k_y gives every straight profile the 1-D PSD above, is

    S2(k) = G_d(n0) n0^2 / (4 k^3)   (m^4),

derived in docs/terrain.md. The surface is synthesised on a periodic grid by filtering white
Gaussian noise with sqrt(S2) in the Fourier domain, band-limited to k_min <= k <= k_max.
"""

from __future__ import annotations

import math

import numpy as np

from ssmr_mj.errors import ConfigError

ISO8608_REFERENCE_FREQUENCY_CPM = 0.1
"""n0: the reference spatial frequency of ISO 8608, cycles/m."""

ISO8608_CLASSES: dict[str, float] = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
}
"""G_d(n0) per road class (the geometric mean of each class's range), m^3."""


def _reference_psd(road_class: str) -> float:
    try:
        return ISO8608_CLASSES[road_class]
    except KeyError:
        allowed = ", ".join(ISO8608_CLASSES)
        raise ConfigError(
            f"terrain.iso_class: unknown ISO 8608 class {road_class!r}; allowed: {allowed}"
        ) from None


def displacement_psd_m3(road_class: str, n_cpm: np.ndarray | float) -> np.ndarray:
    """Returns the one-sided 1-D displacement PSD G_d(n) of a profile, m^3.

    Args:
        road_class: ISO 8608 class, "A" .. "E".
        n_cpm: spatial frequency n > 0, cycles/m (any shape).
    """
    n = np.asarray(n_cpm, dtype=float)
    n0 = ISO8608_REFERENCE_FREQUENCY_CPM
    return _reference_psd(road_class) * (n / n0) ** -2


def isotropic_psd_2d_m4(road_class: str, k_cpm: np.ndarray | float) -> np.ndarray:
    """Returns the two-sided 2-D PSD S2(k) = G_d(n0) n0^2 / (4 k^3) of the surface, m^4.

    Args:
        road_class: ISO 8608 class, "A" .. "E".
        k_cpm: radial wavenumber |k| > 0, cycles/m (any shape).
    """
    k = np.asarray(k_cpm, dtype=float)
    n0 = ISO8608_REFERENCE_FREQUENCY_CPM
    return _reference_psd(road_class) * n0**2 / (4.0 * k**3)


def expected_rms_m(road_class: str, k_min_cpm: float, k_max_cpm: float) -> float:
    """Returns the RMS height of the band-limited surface, m (continuous-spectrum value).

    sigma^2 = integral of S2 over the annulus k_min <= |k| <= k_max
            = 2 pi G_d(n0) n0^2 / 4 (1/k_min - 1/k_max).

    Args:
        road_class: ISO 8608 class, "A" .. "E".
        k_min_cpm: lowest wavenumber kept, cycles/m.
        k_max_cpm: highest wavenumber kept, cycles/m.
    """
    n0 = ISO8608_REFERENCE_FREQUENCY_CPM
    c = _reference_psd(road_class) * n0**2 / 4.0
    return math.sqrt(2.0 * math.pi * c * (1.0 / k_min_cpm - 1.0 / k_max_cpm))


def synthesize_surface(
    road_class: str,
    *,
    shape: tuple[int, int],
    cell_m: float,
    rng: np.random.Generator,
    k_min_cpm: float,
    k_max_cpm: float,
) -> np.ndarray:
    """Synthesises one periodic, isotropic rough surface of an ISO 8608 class.

    White Gaussian noise w (unit variance per sample) is filtered in the Fourier domain with
    A(k) = sqrt(S2(k) / cell^2) on the annulus k_min <= |k| <= k_max (zero elsewhere, so the mean
    is zero). With numpy's unnormalised forward FFT this gives each Fourier bin the variance
    S2(k) dk_x dk_y with dk = 1/(N cell), so the height variance is the Riemann sum of S2 over
    the annulus (``expected_rms_m``).

    Args:
        road_class: ISO 8608 class, "A" .. "E".
        shape: (ny, nx) samples; the surface is periodic with period (ny, nx) * cell_m.
        cell_m: grid spacing, m.
        rng: the seeded generator that draws the noise (the only source of randomness).
        k_min_cpm: lowest radial wavenumber kept, cycles/m.
        k_max_cpm: highest radial wavenumber kept, cycles/m.

    Returns:
        (ny, nx) heights, m; row i is y = i cell_m, column j is x = j cell_m.
    """
    ny, nx = shape
    noise = rng.standard_normal((ny, nx))
    kx = np.fft.rfftfreq(nx, d=cell_m)
    ky = np.fft.fftfreq(ny, d=cell_m)
    k = np.hypot(ky[:, None], kx[None, :])
    # Tolerance so that a band edge equal to a grid frequency (e.g. 1/L) is kept.
    band = (k >= k_min_cpm * (1.0 - 1e-9)) & (k <= k_max_cpm * (1.0 + 1e-9)) & (k > 0)
    amplitude = np.zeros_like(k)
    amplitude[band] = np.sqrt(isotropic_psd_2d_m4(road_class, k[band])) / cell_m
    return np.fft.irfft2(np.fft.rfft2(noise) * amplitude, s=(ny, nx))
