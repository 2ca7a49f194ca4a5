"""How well a fit fits: CIFER's cost per output, a whiteness test of the residuals, the residual
against the noise (adequacy), a sign check.

CIFER's cost (Tischler and Remple, *Aircraft and Rotorcraft System Identification*, ch. 11)
compares the model's frequency response T_c with the measured one T_m of each output (alpha/de,
q/de) on the n frequencies fitted::

    J = (20 / n) sum_k W_gamma,k [ W_g (|T_c| - |T_m|)^2 + W_p (angle T_c - angle T_m)^2 ]

with magnitudes in dB, phases in deg (the difference wrapped to +-180), W_g = 1, W_p = 0.01745
and W_gamma = (1.58 (1 - exp(-gamma^2)))^2 from the coherence gamma^2 (1 at gamma^2 = 1).
J <= 100 is the guideline for a good fit, J < 50 a very good one. As CIFER fits only the range
where the response is measured, the mean is over the lines with gamma^2 >= 0.6 (``MIN_COHERENCE``).

The measured response needs a coherence. For a measured frequency response (averaged over
segments) it is the one the response carries. For one maneuver's Fourier coefficients, a
single record has coherence 1 at every line by construction, so the response and its
coherence are estimated the way one record allows: the auto- and cross-spectra smoothed over
``SMOOTH_LINES`` neighbouring lines (a Daniell window, within the band and within one
maneuver), T_m = G_uy / G_uu and gamma^2 = |G_uy|^2 / (G_uu G_yy). The model's response is
passed through the same window (T_c = sum |U|^2 H / sum |U|^2), so that the smoothing biases
neither side: an exact model on noise-free data gives J = 0.

Whiteness. Output noise that is stationary (white or coloured, e.g. the response to
turbulence) has Fourier coefficients that are independent from one line to the next, though
their variance may change with frequency; what the model misses (a wrong structure, a delay
not modelled) leaves residuals that vary smoothly with frequency. The test takes each
output's residual on the lines where the input has power (>= ``INPUT_POWER_FLOOR`` of its
peak), turned by the input's phase (z_k = v_k exp(-i arg U_k), which keeps noise circular and
independent and makes a model error ``dH(w) |U(w)|`` smooth for any input), and forms the
self-normalised lag products::

    r_m = sum_k z_{k+m} conj(z_k) / sqrt(sum_k |z_{k+m}|^2 |z_k|^2),   m = 1..L

(pairs within one maneuver). For independent circular residuals of any variance profile each
r_m is asymptotically complex normal with E|r_m|^2 = 1 and the r_m are uncorrelated, so the
portmanteau Q = 2 sum_m |r_m|^2 is chi-square with 2L degrees of freedom (Ljung-Box's idea on
the frequency-ordered residuals; self-normalised, so a variance that changes with frequency,
as turbulence gives, does not count as structure); for many lines Q is chi-square with 2L
degrees of freedom. The p-value is taken from reference residuals instead (``whiteness``):
the observed magnitudes with independent random phases, passed through the fit's projection,
which is exact for independent circular residuals at any record length and includes the
slight negative correlation that fitting the parameters leaves between neighbours. Each
output is tested on its own, so a sound fit is flagged at about twice ``alpha`` (two outputs).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Final

import numpy as np
import numpy.typing as npt
from scipy.special import chdtrc  # chi2.sf itself, without importing scipy.stats (0.15 s of start-up)

from .noise import noise_spectrum
from .response import OUTPUTS

#: Lines of the Daniell window that estimates one record's response and coherence [-].
SMOOTH_LINES: Final = 9
#: Lines whose coherence is below this are left out of J, as CIFER fits only where the
#: response is measured (Tischler's guideline gamma^2 >= 0.6) [-].
MIN_COHERENCE: Final = 0.6
#: Fewest coherent lines that give a J (NaN below) [-].
MIN_LINES: Final = 3
#: CIFER's phase weight (deg^-2 against dB^-2) [-].
PHASE_WEIGHT: Final = 0.01745
#: Lines whose input power is below this share of the maneuver's peak are left out of the
#: whiteness test (their residual is noise whatever the model) [-].
INPUT_POWER_FLOOR: Final = 1e-2
#: Most lags of the whiteness test; fewer for short records (one per 10 lines) [-].
MAX_LAGS: Final = 5
#: Reference draws behind a whiteness p-value (its resolution is 1 / (draws + 1)) [-].
WHITENESS_DRAWS: Final = 4999
#: Below this chi-square p-value the reference draws replace it (above, it is accurate enough) [-].
REFINE_BELOW: Final = 0.05
#: The reference draws stop, in batches of 1000, once every output has this many exceedances: its
#: p-value is then above 20/draws >= 0.004, far from a flag, and the rest of the draws would only
#: sharpen a number nobody acts on (a sequential Monte Carlo p-value, Besag and Clifford 1991).
STOP_AFTER_EXCEED: Final = 20


def coherence_weight(gamma2: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """CIFER's coherence weighting W_gamma = (1.58 (1 - exp(-gamma^2)))^2 of gamma^2 [-]."""
    return (1.58 * (1.0 - np.exp(-np.asarray(gamma2, float)))) ** 2


def cifer_cost(H_meas: np.ndarray, H_model: np.ndarray, coherence: np.ndarray | None) -> npt.NDArray[np.float64]:
    """CIFER's J of each output (row): (20/n) sum W_gamma [dB error^2 + 0.01745 deg error^2].

    ``H_meas``, ``H_model`` (outputs, n) complex; ``coherence`` gamma^2 of the same shape, or
    None for 1. The mean is over the lines whose coherence is at least ``MIN_COHERENCE`` (the
    range CIFER fits) and where both responses are finite and not zero; NaN where fewer than
    ``MIN_LINES`` lines are left.
    """
    H_meas, H_model = np.atleast_2d(H_meas), np.atleast_2d(H_model)
    g2 = np.ones(H_meas.shape) if coherence is None else np.broadcast_to(np.asarray(coherence, float), H_meas.shape)
    ok = (np.abs(H_meas) > 0) & (np.abs(H_model) > 0) & np.isfinite(H_meas) & np.isfinite(H_model)
    ok &= g2 >= MIN_COHERENCE  # NaN too
    ratio = np.where(ok, H_meas / np.where(ok, H_model, 1.0), 1.0)
    mag_db = 20.0 * np.log10(np.abs(ratio))  # |T_m| - |T_c| in dB
    ph_deg = np.rad2deg(np.angle(ratio))  # angle T_m - angle T_c, wrapped to +-180
    terms = np.where(ok, coherence_weight(np.where(ok, g2, 0.0)) * (mag_db**2 + PHASE_WEIGHT * ph_deg**2), 0.0)
    n = ok.sum(axis=1)
    return np.where(n >= MIN_LINES, 20.0 * terms.sum(axis=1) / np.maximum(n, 1), np.nan)


def _window_sum(x: np.ndarray, seg: np.ndarray, half: int) -> np.ndarray:
    """Sum of x (..., n) over the lines k-half..k+half of the same segment."""
    out = x.copy()
    n = x.shape[-1]
    for m in range(1, min(half, n - 1) + 1):
        same = (seg[m:] == seg[:-m]).astype(float)
        out[..., :-m] += x[..., m:] * same
        out[..., m:] += x[..., :-m] * same
    return out


def smoothed_response(Y: np.ndarray, U: np.ndarray, seg: np.ndarray | None = None, lines: int = SMOOTH_LINES,
                      H_model: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """One record's response estimate T_m = G_uy / G_uu, its coherence gamma^2 and (given
    ``H_model`` (outputs, n)) the model's response through the same window, each (outputs, n)."""
    seg = np.zeros(U.size, int) if seg is None else np.asarray(seg)
    half = max(lines // 2, 0)
    Guu = _window_sum(np.abs(U) ** 2, seg, half)
    Guy = _window_sum(np.conj(U)[None, :] * Y, seg, half)
    Gyy = _window_sum(np.abs(Y) ** 2, seg, half)
    with np.errstate(divide="ignore", invalid="ignore"):
        T_m = Guy / Guu[None, :]
        gamma2 = np.clip(np.abs(Guy) ** 2 / (Guu[None, :] * Gyy), 0.0, 1.0)
        T_c = None if H_model is None else _window_sum(np.abs(U)[None, :] ** 2 * H_model, seg, half) / Guu[None, :]
    return T_m, np.nan_to_num(gamma2), T_c


def maneuver_cifer_cost(Y: np.ndarray, U: np.ndarray, H_model: np.ndarray,
                        seg: np.ndarray | None = None) -> dict[str, float]:
    """CIFER's J per output of a fit to Fourier coefficients Y (outputs, n) of input U (n,)."""
    T_m, gamma2, T_c = smoothed_response(Y, U, seg, H_model=H_model)
    assert T_c is not None
    return dict(zip(OUTPUTS, map(float, cifer_cost(T_m, T_c, gamma2))))


def _portmanteau(z: np.ndarray, seg: np.ndarray, L: int) -> np.ndarray:
    """Q = 2 sum_m |r_m|^2 over the last axis of z (..., n), pairs within one segment."""
    Q = np.zeros(z.shape[:-1])
    for m in range(1, L + 1):
        same = seg[m:] == seg[:-m]
        prod = (z[..., m:] * np.conj(z[..., :-m]))[..., same]
        den = np.sum(np.abs(prod) ** 2, axis=-1)
        Q += 2.0 * np.abs(np.sum(prod, axis=-1)) ** 2 / np.where(den > 0, den, np.inf)
    return Q


def whiteness(v: np.ndarray, U: np.ndarray, seg: np.ndarray | None = None, *, jacobian: np.ndarray | None = None,
              weights: np.ndarray | None = None, lags: int | None = None,
              draws: int = WHITENESS_DRAWS) -> dict[str, dict[str, float]]:
    """The portmanteau test of each output's residuals v (outputs, n) of a fit to input U (n,).

    Per output ``{"Q": statistic, "dof": 2L, "p": p-value, "lines": lines tested}``; p is NaN
    where fewer than 8 lines have input power. The p-value is P(Q* >= Q) over ``draws``
    reference residuals with the observed magnitudes (leverage-corrected), independent uniform
    phases, passed through the fit's own projection (``jacobian`` d(model output)/d theta
    (outputs, parameters, n) and ``weights`` 1/S (outputs, n) of the fit; none given: no
    projection): exact for independent circular residuals of any variance profile, and it
    carries the small correlation that fitting p parameters puts between neighbouring
    residuals, which the chi-square approximation of Q ignores (it is the p-value's limit for
    many lines). The draws are made only where the chi-square p-value is below ``REFINE_BELOW``
    (it is accurate above); reproducible: they come from a fixed seed.
    """
    seg = np.zeros(U.size, int) if seg is None else np.asarray(seg)
    power = np.abs(U) ** 2
    keep = np.zeros(U.size, bool)
    for s in np.unique(seg):
        sel = seg == s
        keep[sel] = power[sel] >= INPUT_POWER_FLOOR * max(float(power[sel].max()), 1e-300)
    keep &= power > 0
    n = int(keep.sum())
    L = max(1, min(MAX_LAGS, n // 10)) if lags is None else int(lags)
    nan = float("nan")
    if n < 8:
        return {o: {"Q": nan, "dof": float(2 * L), "p": nan, "lines": float(n)} for o in OUTPUTS}
    sw = np.ones(v.shape) if weights is None else np.sqrt(np.broadcast_to(np.asarray(weights, float), v.shape))
    x = v * sw  # standardised residuals
    turn = np.exp(-1j * np.angle(U[keep]))[None, :]
    sg = seg[keep]
    Q_obs = _portmanteau(x[:, keep] * turn, sg, L)
    p_chi2 = chdtrc(2 * L, Q_obs)  # scipy.stats.chi2.sf(Q_obs, 2 L), bit for bit (Q_obs >= 0, 2 L >= 2)
    if np.all(p_chi2 >= REFINE_BELOW):  # far from any flag: the asymptotic p-value is good here
        return {o: {"Q": float(Q_obs[j]), "dof": float(2 * L), "p": float(p_chi2[j]), "lines": float(n)}
                for j, o in enumerate(OUTPUTS)}
    rng = np.random.default_rng(20240623)
    mag = np.abs(x)
    basis = None
    if jacobian is not None:  # orthonormal basis of the fit's (real-stacked, weighted) Jacobian
        A = jacobian * sw[:, None, :]
        R = np.concatenate([A.real.transpose(0, 2, 1).reshape(-1, A.shape[1]),
                            A.imag.transpose(0, 2, 1).reshape(-1, A.shape[1])])
        R = R[:, np.linalg.norm(R, axis=0) > 0]  # a parameter the fit held (at a limit) has none
        basis, _ = np.linalg.qr(R)
        half = basis.shape[0] // 2
        h = 0.5 * (np.sum(basis[:half] ** 2, axis=1) + np.sum(basis[half:] ** 2, axis=1))
        mag = mag / np.sqrt(1.0 - np.clip(h, 0.0, 0.9)).reshape(v.shape)
    exceed = np.zeros(v.shape[0])
    drawn = 0
    for start in range(0, draws, 1000):
        if np.all(exceed >= STOP_AFTER_EXCEED):  # p is well above any flag already (Besag and Clifford)
            break
        b = min(1000, draws - start)
        drawn += b
        eps = mag[None] * np.exp(2j * np.pi * rng.random((b, *v.shape)))
        if basis is not None:
            flat = np.concatenate([eps.real.reshape(b, -1), eps.imag.reshape(b, -1)], axis=1)
            flat -= (flat @ basis) @ basis.T
            half = flat.shape[1] // 2
            eps = (flat[:, :half] + 1j * flat[:, half:]).reshape(b, *v.shape)
        Q_ref = _portmanteau(eps[:, :, keep] * turn[None], sg, L)
        exceed += np.sum(Q_ref >= Q_obs[None, :], axis=0)
    p = np.where(p_chi2 >= REFINE_BELOW, p_chi2, (1.0 + exceed) / (drawn + 1.0))
    return {o: {"Q": float(Q_obs[j]), "dof": float(2 * L), "p": float(p[j]), "lines": float(n)}
            for j, o in enumerate(OUTPUTS)}


#: Parameters with a sign fixed by the physics of a conventional aircraft: (sign, why).
_SIGN_RULES: Final = {
    "Cmq": (-1.0, "pitch damping is negative"),
    "CLa_t": (1.0, "the tail's lift slope is positive"),
    "CLa_w": (1.0, "the wing's lift slope is positive"),
}


def sign_problems(params: Mapping[str, float], nominal: Mapping[str, float]) -> tuple[str, ...]:
    """Free parameters whose fitted sign a conventional aircraft cannot have: Cmq > 0, a lift
    slope <= 0, or Cmde of the other sign than the aircraft file's nominal (the elevator's
    moment has the sign of its convention). One line each, e.g. "Cmq +3.6 has the wrong sign
    (pitch damping is negative)"."""
    out = []
    for name, value in params.items():
        if name in _SIGN_RULES:
            sign, why = _SIGN_RULES[name]
            bad = value > 0 if sign < 0 else value <= 0
        elif name == "Cmde" and nominal.get("Cmde", 0.0) != 0.0:
            sign = float(np.sign(nominal["Cmde"]))
            bad = value * sign <= 0
            why = f"the aircraft file's nominal Cmde is {nominal['Cmde']:+.3g}"
        else:
            continue
        if bad and np.isfinite(value):
            out.append(f"{name} {value:+.3g} has the wrong sign ({why})")
    return tuple(out)


# --- adequacy: the residual against the noise the data hold -----------------------------------------

#: A band whose residual is above this many times the noise, and significantly so, is a misfit the
#: model does not explain: the diagnosis's own rule (``model.diagnose.Diagnosis.adequate_within``).
ADEQUATE_WITHIN: Final = 1.5
#: Log-spaced bands of the fit's frequencies in which the residual is weighed against the noise [-].
ADEQUACY_BANDS: Final = 3
#: Reference residuals behind a fit's adequacy: a first ``ADEQUACY_FIRST`` give every band's reference
#: mean; then batches of ``ADEQUACY_BATCH`` while a band has fewer than ``ADEQUACY_DRAWS`` (so at most
#: 2600: the p-value's resolution 1 / (draws + 1) is 0.00038, below the 0.0011 of three outputs and the
#: 0.00067 of five), only for a band above
#: ``ADEQUATE_WITHIN`` whose p-value is undecided: not below a third of the level yet, and still able to
#: get below the level (2 exceedances already decide "not significant" at 0.0011) [-].
ADEQUACY_FIRST: Final = 200
ADEQUACY_BATCH: Final = 400
ADEQUACY_DRAWS: Final = 2400


def adequacy_level(alpha: float, n_outputs: int) -> float:
    """The p-value below which one band of one output is a misfit: ``alpha`` over the bands and outputs."""
    return alpha / (ADEQUACY_BANDS * max(n_outputs, 1))


def misses(band_misfit: float, p: float, level: float) -> bool:
    """The adequacy rule: a band above ``ADEQUATE_WITHIN`` x the noise and significant at ``level``."""
    return band_misfit > ADEQUATE_WITHIN and p < level


def adequacy(v: npt.ArrayLike, U: npt.ArrayLike, omega: npt.ArrayLike, seg: npt.ArrayLike | None = None, *,
             outputs: tuple[str, ...] = OUTPUTS, jacobian: npt.ArrayLike | None = None,
             weights: npt.ArrayLike | None = None, alpha: float = 0.01) -> dict[str, dict[str, float]]:
    """Each output's residual against the noise the data hold, as the discrepancy workflow measures it.

    The noise density S_hat is the local polynomial estimate of the residuals themselves
    (``model.noise.noise_spectrum``): a smooth model error is taken up by the local polynomial and left
    out of it, noise is not. Per output and per ``ADEQUACY_BANDS`` log-spaced band of the fit's lines,
    X = sum |v|^2 / S_hat. Its distribution for a model that explains all but the noise comes from
    reference residuals: independent circular noise of the fit's own weights, passed through the fit's
    projection (``jacobian``, as ``whiteness`` does, for the parameters take noise out where they are
    informed, which lowers S_hat around those lines) and through the same S_hat. ``band_misfit`` is X
    over its reference mean (1 = noise only); ``p`` the Monte Carlo p-value (1 + exceedances) / (1 +
    draws) of the band's own draws (a chi-square matched to the reference's mean and variance is too
    light in the tail: |v|^2 / S_hat is a ratio); ``adequate`` is 0 where a band is above
    ``ADEQUATE_WITHIN`` x the noise and significant at ``alpha`` / (bands x outputs). Reported per
    output: the most significant band above the threshold, else the highest, and ``misfit`` over the
    whole fit.

    Returns ``{output: {"misfit", "band_lo_hz", "band_hi_hz", "band_misfit", "p", "adequate"}}``; empty when
    a maneuver has too few lines for a local noise estimate.
    """
    v = np.atleast_2d(np.asarray(v, dtype=complex))
    U = np.asarray(U, dtype=complex)
    w = np.asarray(omega, dtype=float)
    seg = np.zeros(w.size, dtype=int) if seg is None else np.asarray(seg)
    n_out, n = v.shape
    segments = [np.flatnonzero(seg == k) for k in np.unique(seg)]
    if any(idx.size < 9 for idx in segments):  # the local polynomial needs 2R + 1 > 6 lines
        return {}
    sw = np.ones(v.shape) if weights is None else np.sqrt(np.broadcast_to(np.asarray(weights, float), v.shape))
    basis = None if jacobian is None else _fit_basis(jacobian, sw)

    rng = np.random.default_rng(20241224)  # fixed: the same verdict on every run

    def reference(b: int, rows: Sequence[int]) -> np.ndarray:
        """(b, outputs, n) ratios of reference residuals: circular noise of the fit's weights, projected
        (jointly: the fit couples the outputs), its ratios for the outputs ``rows`` (NaN elsewhere)."""
        eps = (rng.standard_normal((b, n_out, n)) + 1j * rng.standard_normal((b, n_out, n))) / np.sqrt(2.0)
        if basis is not None:
            flat = np.concatenate([eps.real.reshape(b, -1), eps.imag.reshape(b, -1)], axis=1)
            flat -= (flat @ basis) @ basis.T
            eps = (flat[:, :n_out * n] + 1j * flat[:, n_out * n:]).reshape(b, n_out, n)
        out = np.full((b, n_out, n), np.nan)
        rows = list(rows)
        scaled = (eps[:, rows] / sw[None, rows]).reshape(b * len(rows), n)
        out[:, rows] = _ratios(scaled, U, segments).reshape(b, len(rows), n)
        return out

    edges = np.geomspace(max(float(w.min()), 1e-9), float(w.max()) * (1 + 1e-9), ADEQUACY_BANDS + 1)
    sels = [(w >= lo) & (w < hi) for lo, hi in zip(edges[:-1], edges[1:])]
    level = adequacy_level(alpha, n_out)
    obs = _ratios(v, U, segments)
    X = np.array([[np.sum(obs[j, s]) for s in sels] for j in range(n_out)])  # (outputs, bands)
    ref = reference(ADEQUACY_FIRST, range(n_out))
    mean = np.array([[np.mean(np.sum(ref[:, j, s], axis=1)) if s.any() else np.nan for s in sels]
                     for j in range(n_out)])
    misfit = X / mean
    exceed = np.array([[np.sum(np.sum(ref[:, j, s], axis=1) >= X[j, b]) for b, s in enumerate(sels)]
                       for j in range(n_out)], dtype=float)
    drawn = np.full(exceed.shape, float(ADEQUACY_FIRST))  # per band: a band's p counts its own draws
    # More draws only where a band is above the threshold and its Monte Carlo p-value is undecided: able
    # to fall below the level within the draws left, and not yet below a third of it. Stopping as soon as
    # it dips under the level would be optimistic (600 draws without an exceedance read p = 0.0017, while
    # the true p may be 0.005): measured, 9 of 300 exact-model fits marked, against 6 with this rule.
    while True:
        p_mc = (1.0 + exceed) / (1.0 + drawn)
        open_ = ((misfit > ADEQUATE_WITHIN) & (p_mc >= level / 3.0) & (drawn < ADEQUACY_DRAWS)
                 & ((1.0 + exceed) / (1.0 + ADEQUACY_DRAWS) < level))
        if not open_.any():
            break
        ref = reference(ADEQUACY_BATCH, [int(j) for j in np.flatnonzero(open_.any(axis=1))])
        for j, b in zip(*np.nonzero(open_)):
            exceed[j, b] += np.sum(np.sum(ref[:, j, sels[b]], axis=1) >= X[j, b])
            drawn[j, b] += ADEQUACY_BATCH
    p = (1.0 + exceed) / (1.0 + drawn)
    return {name: _reported(j, sels, edges, obs, mean, misfit, p, level) for j, name in enumerate(outputs)}


def _ratios(x: np.ndarray, U: np.ndarray, segments: Sequence[np.ndarray]) -> np.ndarray:
    """|x|^2 / S_hat per line, S_hat the local estimate of x itself per maneuver; x (rows, n)."""
    out = np.empty(x.shape)
    for idx in segments:
        out[:, idx] = np.abs(x[:, idx]) ** 2 / np.maximum(noise_spectrum(U[idx], x[:, idx]), 1e-300)
    return out


def _fit_basis(jacobian: npt.ArrayLike, sw: np.ndarray) -> np.ndarray:
    """An orthonormal basis of what the fit's parameters take out of noise (the weighted Jacobian,
    real and imaginary parts stacked); a parameter held at a limit has a zero column and is left out."""
    A = np.asarray(jacobian) * sw[:, None, :]
    R = np.concatenate([A.real.transpose(0, 2, 1).reshape(-1, A.shape[1]),
                        A.imag.transpose(0, 2, 1).reshape(-1, A.shape[1])])
    basis, _ = np.linalg.qr(R[:, np.linalg.norm(R, axis=0) > 0])
    return basis


def _reported(j: int, sels: Sequence[np.ndarray], edges: np.ndarray, obs: np.ndarray, mean: np.ndarray,
              misfit: np.ndarray, p: np.ndarray, level: float) -> dict[str, float]:
    """Output ``j``'s entry of ``adequacy``: the most significant band above the threshold, else the highest."""
    ok = [b for b in range(len(sels)) if sels[b].any()]
    over = [b for b in ok if misfit[j, b] > ADEQUATE_WITHIN]
    b = min(over, key=lambda k: p[j, k]) if over else max(ok, key=lambda k: misfit[j, k])
    whole = float(np.sum(obs[j]) / np.nansum(mean[j]))
    bad = misses(float(misfit[j, b]), float(p[j, b]), level)
    return {"misfit": whole, "band_lo_hz": float(edges[b] / (2 * np.pi)),
            "band_hi_hz": float(edges[b + 1] / (2 * np.pi)), "band_misfit": float(misfit[j, b]),
            "p": float(p[j, b]), "adequate": float(not bad)}
