"""Vertical turbulence (Dryden) as a gust angle of attack.

The vertical gust velocity has the Dryden spectrum (MIL-F-8785C form, one-sided in
rad/s-free normalisation via the time series it produces)::

    Phi_w(omega) = sigma_w^2 (L_w / (pi U)) (1 + 3 (L_w omega / U)^2) / (1 + (L_w omega / U)^2)^2

and alpha_g = w_g / U. The series is made by shaping white noise in the frequency domain, so
its variance is sigma_w^2 for any record length (checked in the tests).
"""

from __future__ import annotations

import numpy as np
from scipy import fft


def dryden_psd(omega: np.ndarray, sigma_w: float, L_w: float, U: float) -> np.ndarray:
    """Two-sided Dryden vertical-gust PSD [(m/s)^2 / (rad/s)] at angular frequency omega [rad/s]."""
    x = (L_w * np.asarray(omega) / U) ** 2
    return sigma_w**2 * L_w / (np.pi * U) * (1.0 + 3.0 * x) / (1.0 + x) ** 2 / 2.0


def gust_alpha(n: int, dt: float, *, sigma_w: float, L_w: float, U: float, rng: np.random.Generator) -> np.ndarray:
    """A gust angle-of-attack series [rad] of n samples every dt [s].

    Parameters
    ----------
    sigma_w : float
        RMS vertical gust velocity [m/s] (light turbulence at low altitude is about 0.5-1).
    L_w : float
        Dryden scale length [m] (low altitude: about the height above ground).
    U : float
        True airspeed [m/s].
    """
    if sigma_w <= 0:
        return np.zeros(n)
    N = fft.next_fast_len(2 * n, real=True)  # generate longer and cut, so the series is not periodic
    omega = 2 * np.pi * fft.rfftfreq(N, dt)
    white = fft.rfft(rng.standard_normal(N))
    shaped = fft.irfft(white * np.sqrt(dryden_psd(omega, 1.0, L_w, U)), N)[:n]
    shaped *= sigma_w / max(np.std(shaped), 1e-300)  # exact sigma_w for the record
    return shaped / U
