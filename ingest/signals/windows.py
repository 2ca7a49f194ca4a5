"""Tapers and trim removal for maneuver records, chosen by name from small tables.

A maneuver record handed to a Fourier transform should be a transient that starts and ends
at zero: the trim (the deflection or rate the aircraft flies with before and after the
input) carries no information about the dynamics and, left in, puts a large low-frequency
lobe into every spectrum. ``remove_trim`` takes it out; ``window_values`` tapers a record or
a Welch segment.

Named options live in tables (``_WINDOWS``, ``_TRIM_MODES``) so that the allowed names are
listed in one place and in every error message.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
WindowName = Literal["rectangular", "hann", "tukey"]
TrimMode = Literal["endpoints", "mean", "linear"]

#: Fraction of a Tukey window that is tapered (half at each end).
TUKEY_ALPHA: Final = 0.25


def _sw() -> Any:
    """``scipy.signal.windows``, imported when a window is asked for: importing ``scipy.signal`` imports
    ``scipy.stats``, 0.2 s that ``inspect`` (which tapers nothing) would pay at start-up."""
    from scipy.signal import windows

    return windows


#: name -> f(n, sym) giving the window of n points; sym=False is the periodic ("DFT-even")
#: form that Welch averaging uses, sym=True the symmetric form for tapering a whole record.
_WINDOWS: Final[Mapping[str, Callable[[int, bool], FloatArray]]] = MappingProxyType(
    {
        "rectangular": lambda n, sym: _sw().boxcar(n, sym=sym),
        "hann": lambda n, sym: _sw().hann(n, sym=sym),
        "tukey": lambda n, sym: _sw().tukey(n, alpha=TUKEY_ALPHA, sym=sym),
    }
)


def window_values(name: WindowName, n: int, *, sym: bool = True) -> FloatArray:
    """The window ``name`` evaluated on ``n`` points.

    Parameters
    ----------
    name : {"rectangular", "hann", "tukey"}
        Window shape (the Tukey window tapers ``TUKEY_ALPHA`` of its length).
    n : int
        Number of points, >= 1.
    sym : bool
        True for the symmetric window (zero at both ends, for tapering a record); False for
        the periodic form used for Welch segments (as ``scipy.signal.get_window``).

    Returns
    -------
    (n,) array
        Window weights [-].
    """
    if n < 1:
        raise ValueError(f"{n=} must be at least 1")
    try:
        make = _WINDOWS[name]
    except KeyError:
        raise ValueError(f"Bad value of `window`: {name!r}. Valid options are {', '.join(_WINDOWS)}") from None
    return np.asarray(make(n, sym), dtype=np.float64)


def _end_means(x: FloatArray, t: FloatArray, end_s: float) -> tuple[FloatArray, float, FloatArray, float]:
    """Mean value and mean time of the first and of the last ``end_s`` seconds."""
    span = float(t[-1] - t[0])
    end_s = min(end_s, span / 4.0)  # a short record keeps three quarters for the transient
    head = t <= t[0] + end_s
    tail = t >= t[-1] - end_s
    return (x[..., head].mean(axis=-1), float(t[head].mean()),
            x[..., tail].mean(axis=-1), float(t[tail].mean()))


def _trim_endpoints(x: FloatArray, t: FloatArray, end_s: float) -> FloatArray:
    """Subtract the line through the means of the two ends (SIDPAC style)."""
    x0, t0, x1, t1 = _end_means(x, t, end_s)
    if t1 <= t0:  # two samples or fewer: nothing but the mean can be removed
        return _trim_mean(x, t, end_s)
    slope = (x1 - x0) / (t1 - t0)
    out: FloatArray = x - (x0[..., None] + slope[..., None] * (t - t0))
    return out


def _trim_mean(x: FloatArray, t: FloatArray, end_s: float) -> FloatArray:
    """Subtract the record mean."""
    out: FloatArray = x - x.mean(axis=-1, keepdims=True)
    return out


def _trim_linear(x: FloatArray, t: FloatArray, end_s: float) -> FloatArray:
    """Subtract the least-squares line in time."""
    tc = t - t.mean()
    denom = float(tc @ tc)
    slope = (x - x.mean(axis=-1, keepdims=True)) @ tc / denom if denom > 0 else np.zeros(x.shape[:-1])
    out: FloatArray = x - x.mean(axis=-1, keepdims=True) - slope[..., None] * tc
    return out


_TRIM_MODES: Final[Mapping[str, Callable[[FloatArray, FloatArray, float], FloatArray]]] = MappingProxyType(
    {"endpoints": _trim_endpoints, "mean": _trim_mean, "linear": _trim_linear}
)


def remove_trim(x: npt.ArrayLike, time_s: npt.ArrayLike, *, mode: TrimMode = "endpoints",
                end_s: float = 0.5) -> FloatArray:
    """Remove the trim value and a linear trend so that a maneuver is a transient.

    Parameters
    ----------
    x : (..., n) array
        Signals along the last axis, in any unit; not modified.
    time_s : (n,) array
        Sample times [s], increasing.
    mode : {"endpoints", "mean", "linear"}
        ``"endpoints"`` (default) subtracts the straight line through the mean of the first
        ``end_s`` seconds (placed at their mean time) and the mean of the last ``end_s``
        seconds, as SIDPAC does, so that a maneuver flown from trim back to trim becomes a
        transient from about zero to about zero even when the trim drifts. ``"mean"``
        subtracts the record mean; ``"linear"`` the least-squares line.
    end_s : float
        Length of each end used by ``"endpoints"`` [s]; limited to a quarter of the record.

    Returns
    -------
    (..., n) array
        ``x`` less its trim, in the unit of ``x``.
    """
    xa = np.asarray(x, dtype=np.float64)
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or xa.shape[-1:] != t.shape:
        raise ValueError(f"x has shape {xa.shape}; its last axis must match time_s {t.shape}")
    if t.size < 2:
        raise ValueError(f"need at least two samples, got {t.size}")
    if not end_s > 0:
        raise ValueError(f"{end_s=} must be positive [s]")
    try:
        trim = _TRIM_MODES[mode]
    except KeyError:
        raise ValueError(f"Bad value of `mode`: {mode!r}. Valid options are {', '.join(_TRIM_MODES)}") from None
    return trim(xa, t, end_s)
