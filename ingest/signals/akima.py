"""The modified Akima interpolant in numpy: ``scipy.interpolate.Akima1DInterpolator(t, v, method="makima",
extrapolate=False)``, bit for bit (``tests/ingest/test_resample.py``).

Resampling interpolates every channel with it; importing ``scipy.interpolate`` imports
``scipy.optimize`` and ``scipy.linalg`` (0.1 s of every command's start-up, ``inspect``'s
included) for this one interpolant. The slopes are scipy's (Akima's weights with the modified
``|m_i + m_(i+1)| / 2`` terms, the same break-point rule), the piecewise cubic is scipy's
``CubicHermiteSpline`` coefficients, and it is evaluated as scipy's ``PPoly`` does (the interval
closed on the left, the last one on both sides; the powers summed in the same order), so that
every operation and its rounding are the same.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

Float1D = npt.NDArray[np.float64]

#: scipy's cut-off: a break point's slope falls back to the mean where the weights sum below this x their largest.
_BREAK = 1.0e-9


def _slopes(t: Float1D, v: Float1D) -> Float1D:
    """The interpolant's derivative at each sample (``Akima1DInterpolator.__init__``, method "makima")."""
    if t.size == 2:  # two points: a straight line
        return np.full(2, (v[1] - v[0]) / (t[1] - t[0]))
    m = np.empty(t.size + 3)
    m[2:-2] = np.diff(v) / np.diff(t)
    m[1] = 2.0 * m[2] - m[3]
    m[0] = 2.0 * m[1] - m[2]
    m[-2] = 2.0 * m[-3] - m[-4]
    m[-1] = 2.0 * m[-2] - m[-3]
    slope = 0.5 * (m[3:] + m[:-3])  # where the slope is not defined (m1 == m2 != m3 == m4)
    dm = np.abs(np.diff(m))
    pm = np.abs(m[1:] + m[:-1])
    f1 = dm[2:] + 0.5 * pm[2:]
    f2 = dm[:-2] + 0.5 * pm[:-2]
    f12 = f1 + f2
    ind = np.nonzero(f12 > _BREAK * (np.max(f12) if f12.size else -np.inf))[0]
    slope[ind] = m[ind + 1] + (f2[ind] / f12[ind]) * (m[ind + 2] - m[ind + 1])
    return slope


def makima(t: Float1D, v: Float1D) -> Callable[[Float1D], Float1D]:
    """The modified Akima interpolant of samples ``v`` at strictly increasing, finite ``t`` (at least 2);
    NaN outside ``[t[0], t[-1]]``."""
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if t.ndim != 1 or t.shape != v.shape or t.size < 2:
        raise ValueError(f"t and v must be 1-D of one length, at least 2; got {t.shape} and {v.shape}")
    dt = np.diff(t)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))) or np.any(dt <= 0):
        raise ValueError("t must be finite and strictly increasing and v finite")
    d = _slopes(t, v)
    secant = np.diff(v) / dt
    k = (d[:-1] + d[1:] - 2 * secant) / dt
    c0, c1, c2, c3 = k / dt, (secant - d[:-1]) / dt - k, d[:-1], v[:-1]  # CubicHermiteSpline's coefficients

    def evaluate(tq: Float1D) -> Float1D:
        tq = np.asarray(tq, dtype=np.float64)
        i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
        s = tq - t[i]
        s2 = s * s
        out = c3[i] + c2[i] * s + c1[i] * s2 + c0[i] * (s2 * s)  # PPoly's sum: c3 + c2 s + c1 s^2 + c0 s^3
        out[~((tq >= t[0]) & (tq <= t[-1]))] = np.nan  # outside (or NaN): extrapolate=False
        return out

    return evaluate
