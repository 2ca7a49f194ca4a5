"""The output-error fit's weighting of its residuals, held as a whitening.

The fit minimises sum_k v_k^H W_k v_k over the frequencies k, v_k the residuals of all outputs at k.
Held as T_k with T_k^H T_k = W_k, every weighted quantity is T_k times the unweighted one (the
residuals, the model's derivative, the steps' and the transients' columns), so one least squares
serves either weighting:

- diagonal: each output by its own noise density, W_k = diag(w_k) and T_k = diag(sqrt(w_k));
- across outputs: W = S^-1 per maneuver, S the residuals' covariance matrix across the outputs.

Why the second. A gust moves alpha, q and nz at once: on the fleet's noisy logs of the heavy
aircraft the residuals of alpha and nz are 0.9-0.95 coherent, alpha and q 0.8 (measured on the
A320 chirp and the B747 doublet, band-averaged and over 13-line windows alike). Weighted each by its
own density, the fit counts one gust three times, as three independent errors; weighted by S^-1 it
counts what the outputs see in common once and measures the parameters from what they do not share
(Maine and Iliff's output error with the full measurement-noise covariance). The coherence's phase
holds across the band there (band and window coherence agree), so one S per maneuver serves.

Measured. On the model's own response with a gust (tests/model/test_weighting.py) Cmq, Cmde and CLa_t
scatter a third as much as weighted per output, the corrected error bars within 0.84-0.98 of the
scatter and covering the truth in 95-97 % of seeds. On the JSBSim fleet (``python -m bench.fleet``,
docs/FLEET.md) 84 of 108 logs come within the any-aircraft issue's tolerance (71 per output; M_q of the
noisy doublets of the global5000, A320 and B747 -29, -13, +24 % -> -2.9, -5.6, +2.3 %, though some
move the other way: the 737's noisy doublet +8 -> -13 %, the A320's noisy 3211 -3 -> +11 %), but the
truth lies within two corrected std in 86 % of the sound fits' (parameter, fit) pairs against 92 % per
output (over 8 fresh noise seeds, ``python -m bench.fleet_coverage``: 84.2 % against 89.2 %): with the
gust counted once the error bars shrink to where the 2-state model's own departure from JSBSim's
aircraft shows (the lift terms of the A320 and B747, the T37 chirp's Cmq), a bias common to both
weightings (on the noisy logs of the B747, A320, T37, DHC6 and 737 the two fits differ by more than
their difference's std only in the A320 chirp's CLa). So it is not the default: an error bar is a
promise, and per output it is the one the fleet keeps more often.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .equation_error import segment_mean

#: The smallest eigenvalue the residuals' correlation matrix keeps: outputs correlated beyond
#: 0.99 are weighted as if 0.99. Noise-free logs leave residuals of model error alone, which can
#: be nearly collinear across outputs; their exact inverse would weight a combination the
#: residuals hold almost nothing of by up to 1e6, and fit that combination's numerical noise.
MIN_CORRELATION_EIGENVALUE = 0.02


@dataclass(frozen=True)
class Weighting:
    """W_k = T_k^H T_k: ``sw`` (output, n), T_k = diag(sw[:, k]); or ``root`` (n, output, output) for T_k."""

    sw: np.ndarray | None = None
    root: np.ndarray | None = None

    @classmethod
    def diagonal(cls, weights: np.ndarray) -> Weighting:
        return cls(sw=np.sqrt(np.asarray(weights, dtype=float)))

    @classmethod
    def across_outputs(cls, v: np.ndarray, seg: np.ndarray, dof_ratio: float) -> Weighting:
        """S per maneuver from the residuals ``v`` (output, n), (sum_k v_k v_k^H) / n_i times ``dof_ratio``
        (the degrees of freedom the fit used given back), its correlations kept below collinearity."""
        no, n = v.shape
        root = np.zeros((n, no, no), dtype=complex)
        for i in np.unique(seg):
            sel = seg == i
            S = (v[:, sel] @ v[:, sel].conj().T) / np.count_nonzero(sel) * dof_ratio
            d = np.sqrt(np.maximum(np.diag(S).real, 1e-300))
            C = _kept_apart(S / np.outer(d, d))
            L = np.linalg.cholesky(C)  # C = L L^H, so W = S^-1 = D^-1 L^-H L^-1 D^-1 and T = L^-1 D^-1
            root[sel] = (np.linalg.inv(L) / d[None, :])[None]
        return cls(root=root)

    def apply(self, X: np.ndarray) -> np.ndarray:
        """T X for X (output, ..., n): the residuals, the model's derivative, a basis of columns."""
        if self.root is None:
            assert self.sw is not None
            return self.sw.reshape(self.sw.shape[:1] + (1,) * (X.ndim - 2) + self.sw.shape[1:]) * X
        return np.einsum("nij,j...n->i...n", self.root, X)

    @property
    def across(self) -> bool:
        return self.root is not None

    def close_to(self, other: Weighting, rtol: float = 1e-3) -> bool:
        """Whether two weightings agree (the noise passes' convergence)."""
        if self.across != other.across:
            return False
        if self.across:
            assert self.root is not None and other.root is not None
            return bool(np.allclose(self.root, other.root, rtol=rtol, atol=0.0))
        assert self.sw is not None and other.sw is not None  # the weights themselves, as the passes always compared
        return bool(np.allclose(other.sw**2, self.sw**2, rtol=rtol))


Whitening = np.ndarray | Weighting


def whiten(sw: Whitening, X: np.ndarray) -> np.ndarray:
    """``sw`` applied to X (output, ..., n): a Weighting's T, or an array of sqrt weights (output, n)."""
    return (sw if isinstance(sw, Weighting) else Weighting(sw=sw)).apply(X)


def residual_weighting(v: np.ndarray, seg: np.ndarray, used: int, across: bool) -> tuple[np.ndarray, Weighting]:
    """Each output's noise density S_jj per maneuver (output, n), mean |v_j|^2 with the ``used`` degrees of
    freedom of the fit given back, and the weighting it gives: 1 / S_jj, or, ``across`` (and two outputs or
    more), S^-1 with the outputs' cross terms and the same degrees of freedom."""
    n_real = 2 * v.size
    ratio = n_real / max(n_real - used, 1)
    S = segment_mean(np.abs(v) ** 2, seg) * ratio
    if across and v.shape[0] >= 2:
        return S, Weighting.across_outputs(v, seg, ratio)
    return S, Weighting.diagonal(1.0 / np.maximum(S, 1e-300))


def _kept_apart(C: np.ndarray) -> np.ndarray:
    """The correlation matrix with its eigenvalues floored at ``MIN_CORRELATION_EIGENVALUE`` and its unit
    diagonal restored."""
    lam, V = np.linalg.eigh(C)
    if lam.min() >= MIN_CORRELATION_EIGENVALUE:
        return C
    C = (V * np.maximum(lam, MIN_CORRELATION_EIGENVALUE)) @ V.conj().T
    d = np.sqrt(np.diag(C).real)
    return C / np.outer(d, d)
