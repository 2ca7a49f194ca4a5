r"""The finite Fourier transform of uniformly sampled records, with end corrections.

``fourier_transform`` evaluates, on any set of frequencies,

.. math:: X(f) = \Delta t \sum_{k=0}^{n-1} x_k e^{-i 2\pi f t_k},

through the chirp z-transform (``scipy.signal.czt``) when the frequencies are equally
spaced and by direct summation otherwise. On the FFT grid it is ``scipy.fft.fft(x) * dt``.

End corrections (``end_correction=True``): the sum above is the rectangle rule for
:math:`\int_0^T x(t) e^{-i\omega t} dt`, :math:`T = (n-1)\Delta t`. Its error is first
order when the record does not start and end at zero, and grows with frequency. The
corrected transform is instead the exact integral of the piecewise-linear interpolant
:math:`x(t) = \sum_k x_k \Lambda((t - t_k)/\Delta t)` (:math:`\Lambda` the unit hat),
which is what SIDPAC's end-corrected finite Fourier transform and Filon-type quadrature
compute. With :math:`\theta = \omega \Delta t`:

* an interior hat transforms to :math:`\Delta t\, e^{-i\omega t_k} W(\theta)`, with the
  attenuation factor :math:`W = (\sin(\theta/2)/(\theta/2))^2`;
* only half of the first and of the last hat lies inside :math:`[0, T]`; the half inside
  is :math:`\Delta t \int_0^1 (1-u) e^{\mp i\theta u} du =
  \Delta t\,(W/2 \mp i g)` with :math:`g(\theta) = (\theta - \sin\theta)/\theta^2`
  (upper sign for the last sample, measured from :math:`t_{n-1}`, lower for the first).

Summing the hats,

.. math:: X_{lin}(f) = \Delta t \left[ W \left(S - \frac{x_0}{2}
          - \frac{x_{n-1}}{2} e^{-i\omega T}\right)
          - i g \left(x_0 - x_{n-1} e^{-i\omega T}\right) \right],
          \quad S = \sum_k x_k e^{-i\omega t_k}.

At :math:`\theta \to 0` (``W -> 1``, ``g -> 0``) this is the trapezoid rule; for a
transient from zero to zero it is the plain sum times ``W``. ``g`` is evaluated by its
series for small :math:`\theta`, where the closed form cancels.
"""

from __future__ import annotations

from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

Float1D = npt.NDArray[np.float64]
Complex = npt.NDArray[np.complex128]
Method = Literal["auto", "czt", "direct"]

#: Largest (frequencies x samples) block of complex exponentials built at once.
_DIRECT_BLOCK: Final = 1 << 20
#: Below this |theta| the closed form of g(theta) loses digits; use its series instead.
_G_SERIES_BELOW: Final = 0.05


def _is_uniform(f: Float1D) -> bool:
    """True when ``f`` has at least two points equally spaced (to 1e-9 of its scale)."""
    if f.size < 2:
        return False
    d = np.diff(f)
    scale = max(float(np.max(np.abs(f))), abs(float(d[0])))
    return bool(d[0] != 0 and np.max(np.abs(d - d[0])) <= 1e-9 * scale)


def _sum_direct(x: npt.NDArray[Any], dt: float, f: Float1D) -> Complex:
    """``sum_k x_k exp(-i 2 pi f t_k)`` by explicit exponentials, in blocks of frequencies."""
    n = x.shape[-1]
    t = np.arange(n) * dt
    out = np.empty((*x.shape[:-1], f.size), dtype=np.complex128)
    step = max(1, _DIRECT_BLOCK // n)
    for j in range(0, f.size, step):
        out[..., j:j + step] = x @ np.exp(-2j * np.pi * np.outer(t, f[j:j + step]))
    return out


def _sum_czt(x: npt.NDArray[Any], dt: float, f: Float1D) -> Complex:
    """The same sum on an equally spaced grid, as a chirp z-transform."""
    df = f[1] - f[0]
    w = np.exp(-2j * np.pi * df * dt)  # ratio between successive frequencies
    a = np.exp(2j * np.pi * f[0] * dt)  # starting point on the unit circle
    from scipy import signal  # here, not at the top: importing scipy.signal imports scipy.stats (0.2 s)

    return np.asarray(signal.czt(x, m=f.size, w=w, a=a, axis=-1), dtype=np.complex128)


def _g(theta: Float1D) -> Float1D:
    """(theta - sin theta) / theta**2, accurate for every theta."""
    small = np.abs(theta) < _G_SERIES_BELOW
    th = np.where(small, 1.0, theta)  # keep the closed form away from 0/0
    closed = (th - np.sin(th)) / th**2
    t2 = theta * theta
    series = theta * (1 / 6 - t2 * (1 / 120 - t2 * (1 / 5040 - t2 / 362880)))
    return np.where(small, series, closed)


def fourier_transform(x: npt.ArrayLike, dt: float, freq_hz: npt.ArrayLike, *, end_correction: bool = True,
                      method: Method = "auto") -> Complex:
    """Finite Fourier transform of uniformly sampled records on any frequency grid.

    Parameters
    ----------
    x : (..., n) array
        Records along the last axis, n >= 2, sample ``k`` at ``t_k = k dt``; unit [u].
    dt : float
        Sample interval [s], > 0.
    freq_hz : (m,) array
        Frequencies [Hz], any order and spacing (negative allowed).
    end_correction : bool
        True (default): the exact transform of the piecewise-linear interpolant of ``x``
        (see the module notes). False: the plain sum ``dt * sum_k x_k exp(-i 2 pi f t_k)``.
    method : {"auto", "czt", "direct"}
        How the sum is evaluated: ``"auto"`` uses the chirp z-transform for an equally
        spaced grid and direct summation otherwise.

    Returns
    -------
    (..., m) complex array
        :math:`X(f)` [u s].
    """
    xa = np.asarray(x)
    f = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    if f.ndim != 1:
        raise ValueError(f"freq_hz must be one-dimensional, got shape {f.shape}")
    if xa.ndim < 1 or xa.shape[-1] < 2:
        raise ValueError(f"x needs at least two samples along its last axis, got shape {xa.shape}")
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"{dt=} must be a positive finite interval [s]")
    if method not in ("auto", "czt", "direct"):
        raise ValueError(f"Bad value of `method`: {method!r}. Valid options are auto, czt, direct")
    if method == "czt" and not _is_uniform(f):
        raise ValueError("method='czt' needs at least two equally spaced frequencies")
    use_czt = method == "czt" or (method == "auto" and _is_uniform(f))
    s = (_sum_czt if use_czt else _sum_direct)(xa, dt, f)
    if not end_correction:
        return dt * s
    theta = 2 * np.pi * f * dt
    w = np.sinc(f * dt) ** 2  # numpy's sinc is sin(pi x)/(pi x): this is W(theta)
    tail = np.exp(-2j * np.pi * f * (xa.shape[-1] - 1) * dt) * xa[..., -1:]
    head = xa[..., :1]
    out: Complex = dt * (w * (s - 0.5 * head - 0.5 * tail) - 1j * _g(theta) * (head - tail))
    return out
