"""Output noise from the data themselves: the local polynomial method.

Around each frequency k, over the 2R+1 neighbouring lines, fit
``Y_{k+r} = (h0 + h1 r + h2 r^2 + h3 r^3) U_{k+r} + (t0 + t1 r)`` (a locally cubic frequency
response plus a locally linear transient term, Pintelon and Schoukens). Whatever the input
does not explain there — sensor noise and turbulence response — is left in the residual,
whose variance, with the degrees of freedom given back, estimates the output noise density
without any parametric model.

Applied to the outputs themselves the local polynomial misses sharp resonances and
overestimates the noise of low-noise records by up to 50 %; applied to the residuals of
any reasonable parametric fit (which leaves a smooth remainder) it is unbiased within
about 10 % (checked in tests/model/test_noise.py). The discrepancy workflow uses it that way.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt
from scipy import special


def local_polynomial_noise(U: npt.ArrayLike, Y: npt.ArrayLike, *, R: int = 6, order_h: int = 3,
                           order_t: int = 1) -> np.ndarray:
    """Noise density estimate E|v_k|^2 per output and frequency, shape (n_outputs, n_freq).

    Parameters
    ----------
    U : (n,) complex array
        Input transform on an equally spaced frequency grid.
    Y : (n_outputs, n) complex array
        Output transforms (or residuals) on the same grid.
    R : int
        Half-width of the local window [lines].
    order_h, order_t : int
        Polynomial orders of the local frequency response and of the transient term.
    """
    U = np.asarray(U, dtype=complex)
    Y = np.atleast_2d(np.asarray(Y, dtype=complex))
    n, n_par = U.size, order_h + order_t + 2
    if 2 * R + 1 <= n_par or n < 2 * R + 1:
        raise ValueError(f"need 2R+1 > {n_par} parameters and n >= 2R+1; got R={R}, n={n}")
    out = np.empty(Y.shape, dtype=float)
    for k in range(n):
        lo = min(max(k - R, 0), n - 2 * R - 1)
        idx = np.arange(lo, lo + 2 * R + 1)
        r = (idx - k).astype(float)
        A = np.column_stack([r**i * U[idx] for i in range(order_h + 1)] + [r**i for i in range(order_t + 1)])
        q, _ = np.linalg.qr(A)
        y = Y[:, idx]
        res = y - (q @ (q.conj().T @ y.T)).T
        out[:, k] = np.sum(np.abs(res) ** 2, axis=1) / (idx.size - n_par)
    return out


def noise_level(U: npt.ArrayLike, Y: npt.ArrayLike, *, R: int = 6, order_h: int = 3, order_t: int = 1) -> np.ndarray:
    """One noise density per output over the band: the median local estimate, corrected to a mean."""
    local = local_polynomial_noise(U, Y, R=R, order_h=order_h, order_t=order_t)
    dof = 2 * (2 * R + 1 - (order_h + order_t + 2))  # real degrees of freedom of each local estimate
    # Each local estimate is S chi^2(dof)/dof; its median lies below its mean by this factor.
    # chi2.median(dof) is chi2.ppf(0.5, dof) = 2 gammaincinv(dof / 2, 0.5), bit for bit, without scipy.stats
    return np.median(local, axis=1) / (2.0 * special.gammaincinv(dof / 2, 0.5) / dof)


def noise_spectrum(U: npt.ArrayLike, Y: npt.ArrayLike, *, R: int = 6, order_h: int = 3, order_t: int = 1,
                   smooth_lines: int = 9) -> np.ndarray:
    """Noise density per output and frequency, shape (n_outputs, n_freq): the local estimates,
    smoothed by a running median over ``smooth_lines`` lines (the band's ends detrended by the
    colour's slope, ``_smoothed``) and corrected to a mean (``_median_filter_mean``).

    Turbulence makes the output noise coloured (strongest near the short period), so one level
    per output would call the low band a misfit and the high band a good fit.
    """
    # A short record's band can hold fewer than 2R+1 lines (a doublet on 0.3-1.2 Hz over 10 s
    # holds 10): narrow the window to the lines there are while it still leaves degrees of
    # freedom, rather than refusing a maneuver that identify fits.
    n_par = order_h + order_t + 2
    R = max(min(R, (np.size(U) - 1) // 2), n_par // 2)
    local = local_polynomial_noise(U, Y, R=R, order_h=order_h, order_t=order_t)
    size = max(1, min(smooth_lines, local.shape[1]))
    smooth = _smoothed(local, R, order_h, order_t, size)
    return smooth / _median_filter_mean(local.shape[1], R, order_h, order_t, size)


#: Windows the end slope must be fitted to (from ``_slope_start`` on) before a band's ends are
#: moved along it: a band of 2R + (R + 1) + 20 = 39 lines for R = 6; shorter bands keep the
#: clamped median and its end bias. With 7 windows (26 lines and up) the diagnose workflow's
#: 29-30-line bands moved their ends by up to exp(0.8) along slopes of 2-3 standard errors,
#: partly the base model's own misfit leaking into the residuals' local estimates, and a
#: located discrepancy (tests/pipeline/test_diagnose.py, Cmadot: q 0.95-2.42 rad/s at 2.17 x
#: the noise) fell to 1.91, under the 2.0 that locates it. From 20 windows the slope's standard
#: error is under 0.036 per line for white noise.
_MIN_TREND_WINDOWS = 20

#: Windows the end slope is fitted to at most: those of the 4 (R + size) = 60-line band that
#: ``_median_filter_mean`` simulates for R = 6 and size 9, so that every longer band's end factors
#: are those of the same procedure; far enough in to make the slope precise (its standard error
#: over the 41 windows from ``_slope_start`` is 0.014 per line for white noise, against 0.066
#: over all 8 windows of a 20-line band).
_SLOPE_WINDOWS = 48


def _smoothed(local: np.ndarray, R: int, order_h: int, order_t: int, size: int) -> np.ndarray:
    """The running median of the local estimates, its first and last R lines moved along the
    colour's slope from the clamped window's centre.

    The first and last R + 1 lines share one clamped window, whose estimate is the density near
    its centre, R lines in: a density falling 3:1 across a 60-line band was read 0.90 x at the
    first line and 1.12 x at the last (0.72 and 1.44 over 20 lines). The running median's value
    at those lines is that window's (its other lines, R + 1 .. R + size // 2, read windows centred
    about themselves), so line k < R takes it times exp(b (k - R)), b the slope of log S fitted
    further in (``_end_slope``): the level still comes from the end's own window, only the slope
    from the interior, so the scatter at the first line grows only by the slope's, carried R lines.
    Bands under 39 lines (``_MIN_TREND_WINDOWS``) keep the clamped median.
    """
    from scipy import ndimage

    smooth = ndimage.median_filter(local, size=(1, size), mode="nearest")
    n = local.shape[1]
    if n - 2 * R - _slope_start(R) < _MIN_TREND_WINDOWS:
        return smooth
    k = np.arange(R) - R
    smooth[:, :R] *= np.exp(_end_slope(local, R, order_h, order_t)[:, None] * k[None, :])
    smooth[:, n - R:] *= np.exp(_end_slope(local[:, ::-1], R, order_h, order_t)[:, None] * k[None, ::-1])
    return smooth


def _slope_start(R: int) -> int:
    """The first window the end slope is fitted to: R + 1, which shares at most R of the clamped
    window's 2R + 1 lines. Fitted from window 0 on, the slope is correlated with the clamped
    estimate it corrects (a high first estimate tilts the slope so as to raise itself further):
    the first line's log std was then 0.59 for white noise over 20 lines, against 0.39."""
    return R + 1


def _end_slope(local: np.ndarray, R: int, order_h: int, order_t: int) -> np.ndarray:
    """The slope of log S per line at the band's low end, per row, shrunk toward 0 by its scatter.

    log local_j regressed on j over windows ``_slope_start`` .. ``_SLOPE_WINDOWS`` - 1 (or as many
    as there are), then shrunk as a Wiener filter would, by b^2 / (b^2 + se^2), se^2 the slope's
    variance for white noise on as many windows (``_slope_variance``: simulated, since the windows
    overlap and a regression's own standard error would mean nothing). White noise keeps nearly
    the clamped median (a slope within its scatter is mostly dropped); a slope many standard
    errors from 0 is kept nearly whole. The shrinkage leaves part of a slope of a few standard
    errors uncorrected: 3 % at the last line of a 3:1 colour over 60 lines.
    """
    j0 = _slope_start(R)
    m = min(local.shape[1] - 2 * R, _SLOPE_WINDOWS) - j0
    ell = np.log(np.maximum(local[:, R + j0:R + j0 + m], np.finfo(float).tiny))
    b = _regression_slope(ell)
    var = _slope_variance(m, R, order_h, order_t)
    return b * b**2 / (b**2 + var)


def _regression_slope(ell: np.ndarray) -> np.ndarray:
    """Least-squares slope of each row of ``ell`` on its column index."""
    x = np.arange(ell.shape[1]) - (ell.shape[1] - 1) / 2
    return np.sum((ell - ell.mean(axis=1, keepdims=True)) * x, axis=1) / np.sum(x * x)


@functools.lru_cache(maxsize=64)
def _slope_variance(m: int, R: int, order_h: int, order_t: int) -> float:
    """E[b^2] of ``_end_slope``'s unshrunk slope over m windows for unit white noise (its mean is 0;
    1024 replicates: good to about 5 %)."""
    rng = np.random.default_rng(20240608)  # fixed: the same shrinkage in every run
    n, reps = m + 2 * R, 1024
    u = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    v = (rng.standard_normal((reps, n)) + 1j * rng.standard_normal((reps, n))) / np.sqrt(2)
    local = local_polynomial_noise(u, v, R=R, order_h=order_h, order_t=order_t)
    return float(np.mean(_regression_slope(np.log(local[:, R:R + m])) ** 2))


#: Replicates of the white-noise simulation in ``_median_filter_mean``: its factors are then
#: good to about 0.1 % in the interior and 0.3 % per line at the ends.
_REPLICATES = 4096


def _median_filter_mean(n: int, R: int, order_h: int, order_t: int, size: int) -> np.ndarray:
    """E[smoothed local estimates] / noise density for white noise, per line, for n lines.

    The running median's neighbours are not independent chi^2(dof)/dof draws: their 2R+1-line
    windows share all but one line, so the median of ``size`` of them sits near their mean, not
    near the chi^2 median. Correcting by chi2.median(dof)/dof (0.953 for R = 6, dof 14)
    overestimated white noise by about 5 %; the factor simulated here is 0.997 in the interior
    (R = 6, size 9). Near the ends the windows are clamped, so the first and last R + 1 lines
    share one window and the factor is 1 there, or a little above where the ends move along the
    shrunk slope (``_smoothed``: E[exp] of its scatter); in a band of 7-12 lines (the narrowed
    window) it is 1 at every line but one of an 8-line band (1.30: an even-sized filter there
    takes the larger of its two distinct windows).

    No closed form: it is simulated with unit complex white noise through the same local fit
    and filter, over white inputs (a multisine or a doublet spectrum moves the interior factor by under 0.1 %).
    E[local] is exactly 1 (the residual keeps 2R+1 - n_par of the lines' unit variance), so
    1 + E[smooth - local] is the factor with the local estimate's own scatter taken out. Only
    the ends differ from the interior, and they depend on the band's length until the end slope
    reads all its ``_SLOPE_WINDOWS`` windows (white noise over 39 lines: 1.015 at the first line,
    against 1.003 at 60 and more), so a band longer than 4 (R + size) lines uses the factors of
    one 4 (R + size)-line simulation: its ends at the ends, its interior between.
    """
    edge = R + size  # lines from either end whose smoothing reaches a clamped window
    if n <= 4 * edge:
        return _simulated_factor(n, R, order_h, order_t, size)
    sim = _simulated_factor(4 * edge, R, order_h, order_t, size)
    factor = np.full(n, sim[edge:-edge].mean())
    factor[:edge], factor[-edge:] = sim[:edge], sim[-edge:]
    return factor


@functools.lru_cache(maxsize=64)
def _simulated_factor(n: int, R: int, order_h: int, order_t: int, size: int) -> np.ndarray:
    rng = np.random.default_rng(20240607)  # fixed: the same factors in every run
    n_inputs = 16
    diff = np.zeros(n)
    for _ in range(n_inputs):
        u = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        v = (rng.standard_normal((_REPLICATES // n_inputs, n))
             + 1j * rng.standard_normal((_REPLICATES // n_inputs, n))) / np.sqrt(2)
        local = local_polynomial_noise(u, v, R=R, order_h=order_h, order_t=order_t)
        smooth = _smoothed(local, R, order_h, order_t, size)
        diff += (smooth - local).mean(axis=0) / n_inputs
    sim = 1 + diff
    sim.flags.writeable = False  # cached: shared by every caller
    return sim


# --- the noise-only reference: what a misfit of pure noise looks like against S_hat -------------------

#: Replicate-lines of the noise-only simulation of one maneuver (replicates x lines): c to about
#: 0.3 % per line on a 25-line grid (8192 replicates), 1 % on a 400-line one (1000; 512 at the fewest).
_SIM_SIZE = 400_000


def noise_only(U: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(c, cum) for pure noise on the grid of input spectrum U, S_hat = ``noise_spectrum`` of the noise itself.

    c per line is E[|v|^2 / S_hat] for noise v of density S: the weights 1 / (c S_hat) give a misfit of 1 in
    expectation (``model.diagnose``'s docstring). cum (replicates, n + 1) holds the cumulative sums over lines
    of |v|^2 / (c S_hat) per replicate: the noise-only distribution of any contiguous band's statistic.

    Simulated, since S_hat is a running median of overlapping local fits that share lines with v, and over
    this maneuver's own input: the local fits' columns are r^i U, and a smooth input spectrum (a doublet's)
    lowers c by 1-2 % from a white one's. E|v|^2 = 1 exactly, so 1 + E[|v|^2 (1 / S_hat - 1)] is c with the
    scatter of |v|^2 itself taken out.
    """
    U = np.ascontiguousarray(U, dtype=complex)
    return _noise_only(U.tobytes())


@functools.lru_cache(maxsize=32)
def _noise_only(u_bytes: bytes) -> tuple[np.ndarray, np.ndarray]:
    U = np.frombuffer(u_bytes, dtype=complex)
    n = U.size
    replicates = int(np.clip(_SIM_SIZE // max(n, 1), 512, 8192))
    rng = np.random.default_rng(20240611)  # fixed: the same factors in every run
    v = (rng.standard_normal((replicates, n)) + 1j * rng.standard_normal((replicates, n))) / np.sqrt(2)
    e = np.abs(v) ** 2
    r = e / noise_spectrum(U, v)
    c = 1.0 + (r - e).mean(axis=0)
    cum = np.zeros((replicates, n + 1))
    np.cumsum(r / c, axis=1, out=cum[:, 1:])
    for a in (c, cum):
        a.flags.writeable = False  # cached: shared by every caller
    return c, cum


def band_variance(U: npt.ArrayLike, lines: np.ndarray) -> float:
    """Variance under noise only of sum |v|^2 / (c S_hat) over the contiguous ``lines`` of U's grid."""
    cum = noise_only(U)[1]
    return float(np.var(cum[:, lines[-1] + 1] - cum[:, lines[0]]))


def noise_weights(U: npt.ArrayLike, residuals: npt.ArrayLike) -> np.ndarray:
    """The noise density each line's misfit is measured against: ``noise_spectrum`` of the residuals times
    ``noise_only``'s c (so that the exact model on pure noise has misfit 1 in expectation)."""
    return np.maximum(noise_spectrum(U, residuals) * noise_only(U)[0][None, :], 1e-300)


def band_p(chi2: float, dof: int, var: float) -> float:
    """P(statistic >= chi2) under noise only, for a statistic of mean ``dof`` and variance ``var``.

    With a known noise density it would be chi^2(dof) (variance 2 dof); against S_hat its variance
    differs (S_hat shares lines with v), so it is matched by its first two moments with g chi^2(h),
    g = var / (2 dof), h = 2 dof^2 / var (Satterthwaite).
    """
    from scipy import stats  # here: scipy.stats costs 0.15 s of start-up, and only diagnose asks this

    g = var / (2.0 * dof) if var > 0 else 1.0
    return float(stats.chi2.sf(chi2 / g, dof / g))
