"""The uncertainty of an output-error fit: the Cramer-Rao covariance and the one corrected for coloured residuals.

For circular complex Gaussian residuals the Fisher information is M = 2 Re sum_k J_k^H W J_k and
the conventional Cramer-Rao covariance is M^{-1}. It is only honest when the residuals are white
noise of the assumed density; unmodelled dynamics and turbulence make them coloured. The corrected
covariance is the sandwich M^{-1} B M^{-1} with B = sum_{k,l} w(|k-l|) g_k g_l^T, g_k = 2 Re(J_k^H W
v_k) the score contribution of frequency k and w the Bartlett weights over ``correction_lags``
neighbouring frequencies: it accounts for residual power that varies with frequency and for
residuals correlated across frequency, and reduces to M^{-1} for white residuals.

Apart from ``model.estimate`` (the fit) as the statistics a fit's result is assembled from: numbers
in, matrices out, no estimator state.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Covariances(NamedTuple):
    """Both covariances of the free parameters, their std, and what the correction used: the lag-1
    correlation of the weighted residuals, the Bartlett lags, and the Jacobian with the held
    parameters' columns zeroed (what the residual tests project with)."""

    cov: np.ndarray
    cov_corrected: np.ndarray
    std: np.ndarray
    std_corrected: np.ndarray
    rho1: float
    lags: int
    jacobian: np.ndarray


def covariances(Jm: np.ndarray, Wk: np.ndarray, v: np.ndarray, seg: np.ndarray, held: np.ndarray,
                correction_lags: int | None, prior_jac: np.ndarray | None = None) -> Covariances:
    """The covariances of a fit with model derivative ``Jm`` (output, parameter, frequency), weights
    ``Wk`` and residuals ``v`` (output, frequency), each frequency's maneuver ``seg``.

    A parameter ``held`` at its physical limit is held there, as the fit held it: the others'
    covariance is the one given it (the constrained estimate's), not one that lets it cross the
    limit; its own std is how well these data would measure it, were it free.

    ``prior_jac`` (rows, parameter): the rows a prior adds to the fit's real least squares (the held
    input steps' shifts, ``model.input_steps``), its cost ``|rows|^2`` beside sum |v|^2 W: its
    information 2 rows^T rows joins M, and, an observation of its own, the corrected covariance's B.
    """
    Mp = np.zeros((Jm.shape[1], Jm.shape[1])) if prior_jac is None else 2.0 * prior_jac.T @ prior_jac
    M_all = 2.0 * np.einsum("opk,ok,oqk->pq", Jm.conj(), Wk, Jm).real + Mp
    M = M_all
    if held.any():
        Jm = Jm * (~held)[None, :, None]
        Mp = Mp * np.outer(~held, ~held)
        M = 2.0 * np.einsum("opk,ok,oqk->pq", Jm.conj(), Wk, Jm).real + Mp
    g = 2.0 * np.einsum("opk,ok,ok->kp", Jm.conj(), Wk, v).real  # score per frequency
    cov = pinv_sym(M)
    # Leverage of each frequency, h_k = tr(M_k M^-1): a fitted residual's variance is the
    # noise's times (1 - h_k), least where the information is concentrated (a doublet's
    # few lines). Scaling the scores by 1 / sqrt(1 - h_k) is the HC2 sandwich (MacKinnon
    # and White), unbiased for independent residuals of any spectrum.
    Mk = 2.0 * np.einsum("opk,ok,oqk->kpq", Jm.conj(), Wk, Jm).real
    h = np.clip(np.einsum("kpq,qp->k", Mk, cov), 0.0, 0.9)
    g = g / np.sqrt(1.0 - h)[:, None]
    rho1 = lag1_correlation(v, Wk)
    L = bartlett_lags(v.shape[1], rho1, correction_lags)
    B = g.T @ g + Mp
    for m in range(1, min(L, v.shape[1] - 1) + 1):
        same = seg[m:] == seg[:-m]  # neighbours within one maneuver only
        C = (g[m:] * same[:, None]).T @ g[:-m]
        B += (1.0 - m / (L + 1.0)) * (C + C.T)
    cov_c = cov @ B @ cov
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    std_c = np.sqrt(np.clip(np.diag(cov_c), 0, None))
    if held.any():  # the held one's own std: how well these data would measure it, were it free
        free_std = np.sqrt(np.clip(np.diag(pinv_sym(M_all)), 0, None))
        std, std_c = np.where(held, free_std, std), np.where(held, free_std, std_c)
    return Covariances(cov=cov, cov_corrected=cov_c, std=std, std_corrected=std_c, rho1=rho1, lags=L, jacobian=Jm)


def bartlett_lags(n: int, rho1: float, correction_lags: int | None) -> int:
    """Bartlett lags: ``correction_lags`` as set, else Newey-West's rule when neighbouring residuals correlate.

    Stationary noise on a Fourier grid gives residuals independent across frequency, where
    lags only add bias (the scores sum to zero at the optimum); model error gives smooth,
    correlated residuals, where they are needed. The switch is a 1 % test on the lag-1
    correlation, whose standard deviation for white residuals is 1 / sqrt(2 n).
    """
    if correction_lags is not None:
        return correction_lags
    if abs(rho1) * np.sqrt(2.0 * n) < 2.58:
        return 0
    return max(1, int(np.floor(4.0 * (n / 100.0) ** (2.0 / 9.0))))


def lag1_correlation(v: np.ndarray, W: np.ndarray) -> float:
    """Correlation of weighted residuals with their neighbour in frequency, both outputs pooled."""
    x = v * np.sqrt(W)
    num = np.sum((x[:, 1:] * np.conj(x[:, :-1])).real)
    den = np.sum(np.abs(x) ** 2)
    return float(num / den) if den > 0 else 0.0


def pinv_sym(M: np.ndarray) -> np.ndarray:
    """Inverse of an information matrix, scaled for conditioning; pseudo-inverse if singular."""
    d = np.sqrt(np.clip(np.diag(M), 1e-300, None))
    Ms = M / np.outer(d, d)
    try:
        inv = np.linalg.inv(Ms)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(Ms)
    return inv / np.outer(d, d)
