"""The held input's steps, each step's time refined from the aircraft's response.

A logged servo output shows a step at the first sample after it: the record places it at the middle
of that sample interval, right to within half the interval, and each step's error is its own
(``ingest.signals.steps``). The input delay ``tau_de`` shifts every step alike; what differs between
them it cannot take up, and at 25-100 Hz logging it biases a doublet's M_q and M_de by 5-10 %
(docs/FLEET.md). Shifting step i of height a_i from t_i to t_i + d_i changes the input's transform by

    U(w) -> U(w) - a_i (e^{-i w t_i} - e^{-i w (t_i + d_i)}) / (i w),

which is nearly linear in d_i, so at given parameters the shifts are solved for by a few Gauss-Newton
steps of weighted least squares (variable projection, as the 4-state model's record transients are:
``model.transients``), each shift with the prior the log gives it: uniform over the half width h_i,
taken as a Gaussian of its standard deviation h_i / sqrt(3). The prior keeps the common shift of all
steps, which the data cannot tell from the delay, on the delay. The estimator projects its Jacobian
off the shifts' directions, so the parameters' error bars carry what the steps' timing leaves open.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .measurements import ManeuverData
from .weighting import Whitening, whiten

#: A step is refined only where the data place it: its time's posterior standard deviation (the
#: parameters free beside it) at most this fraction of what the log alone says (its prior's). A step
#: the response barely shows (a slow aircraft's, a small one) stays where the log put it: a nuisance
#: the data cannot pin would take up whatever else the model misses (on JSBSim's 737 and B747 3211s
#: it took their speed changes, 2-3 points of M_q).
PLACED_FRACTION = 0.5
#: Gauss-Newton steps of the shifts at given parameters (the shift's phase w d is under 0.4 rad in
#: any band: three steps converge it to well below its error bar).
ITERATIONS = 3


class Steps(NamedTuple):
    """The steps of the maneuvers a fit stacks: time from each record's start [s], height [rad], the
    shift's prior standard deviation [s] and the maneuver's index (``seg``'s value)."""

    time: np.ndarray
    height: np.ndarray
    sigma: np.ndarray
    seg: np.ndarray


def steps_of(datas: Sequence[ManeuverData]) -> Steps | None:
    """The steps of the maneuvers (in stacking order) that hold two or more: a single step's time
    is the delay's to take; None where none holds two."""
    rows = [(d.steps, i) for i, d in enumerate(datas) if d.steps is not None and len(d.steps) >= 2]
    if not rows:
        return None
    st = np.concatenate([s for s, _ in rows])
    seg = np.concatenate([np.full(len(s), i) for s, i in rows])
    return Steps(time=st[:, 0], height=st[:, 1], sigma=st[:, 2] / np.sqrt(3.0), seg=seg)


def shifted_input(U: np.ndarray, omega: np.ndarray, seg: np.ndarray, steps: Steps,
                  shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The input's transform (n,) with step i moved by ``shift[i]`` [s], and its derivative (n, m)."""
    own = seg[:, None] == steps.seg[None, :]  # a step moves only its own record's lines
    w = omega[:, None]
    e0 = np.exp(-1j * w * steps.time[None, :])
    e1 = np.exp(-1j * w * (steps.time + shift)[None, :])
    a = own * steps.height[None, :]
    return U - np.sum(a * (e0 - e1) / (1j * w), axis=1), -a * e1


def _stack(x: np.ndarray) -> np.ndarray:
    """(output, frequency, k) complex -> (2 output frequency, k) real."""
    flat = x.reshape(-1, x.shape[-1])
    return np.concatenate([flat.real, flat.imag])


def _whiten_columns(sw: Whitening, G: np.ndarray) -> np.ndarray:
    """The weighting applied to columns laid out (output, n, column)."""
    return whiten(sw, G.transpose(0, 2, 1)).transpose(0, 2, 1)


class Shifts(NamedTuple):
    """The steps' shifts [s], the input at them (n,), the prediction's derivative by each shift
    (output, n, m), and which shifts the bounds hold (at +- the half width)."""

    shift: np.ndarray
    U: np.ndarray
    G: np.ndarray
    held: np.ndarray


def solve_shifts(H: np.ndarray, U: np.ndarray, Y: np.ndarray, sw: Whitening, omega: np.ndarray, seg: np.ndarray,
                 steps: Steps) -> Shifts:
    """The steps' shifts that fit ``Y`` (output, n) best through ``H`` (output, n) with weights ``sw``,
    under their prior and within the interval each step happened in (+- the half width: a step
    the response would put outside it says the model misses something, which the shifts must not
    take up)."""
    from scipy.optimize import lsq_linear  # here: inspect, which imports the model, needs no optimiser

    shift = np.zeros(steps.time.size)
    P = prior_precision(steps)
    h = np.sqrt(3.0) * steps.sigma
    root_p = np.sqrt(P)
    Hw = whiten(sw, H)  # the weighting acts across outputs per line, so it commutes with each line's dU
    for _ in range(ITERATIONS):
        Ue, dU = shifted_input(U, omega, seg, steps, shift)
        r = _stack(whiten(sw, Y - H * Ue)[:, :, None])[:, 0]
        A = _stack(-Hw[:, :, None] * dU[None, :, :])
        # min |r + A x|^2 + |sqrt(P) (shift + x)|^2 over -h <= shift + x <= h: bounded linear least squares
        sol = lsq_linear(np.vstack([A, np.diag(root_p)]), -np.concatenate([r, root_p * shift]),
                         bounds=(-h - shift, h - shift), method="bvls")
        shift = np.clip(shift + sol.x, -h, h)
    Ue, dU = shifted_input(U, omega, seg, steps, shift)
    held = np.abs(shift) >= h * (1.0 - 1e-9)
    return Shifts(shift, Ue, H[:, :, None] * dU[None, :, :], held)


def prior_precision(steps: Steps) -> np.ndarray:
    """The shifts' prior in the fit's cost, sum |v|^2 W (minus a Gaussian log-likelihood): d^2 / (2 sigma^2)."""
    return 1.0 / (2.0 * steps.sigma**2)


def project(Jm: np.ndarray, s: Shifts, sw: Whitening, steps: Steps) -> tuple[np.ndarray, np.ndarray]:
    """The Jacobian (output, parameter, n) off the free shifts' directions (``s.G``'s columns the bounds
    do not hold) in the fit's metric, what the parameters are left to explain once the shifts took
    theirs; and the shifts' derivative by the parameters, less its sign (m, parameter; 0 for a held
    one). The projected Jacobian alone counts the shifts' prior once, in their solve (error bars
    from it alone would be slightly conservative: the estimator adds the prior's rows)."""
    C = np.zeros((steps.time.size, Jm.shape[1]))
    free = ~s.held
    if not free.any():
        return Jm, C
    G = s.G[:, :, free]
    Gw = _stack(_whiten_columns(sw, G))
    Jw = _stack(whiten(sw, Jm).transpose(0, 2, 1))
    C[free] = np.linalg.solve(Gw.T @ Gw + np.diag(prior_precision(steps)[free]), Gw.T @ Jw)
    return Jm - np.einsum("onm,mp->opn", G, C[free]), C


def placement(J: np.ndarray, G: np.ndarray, sw: Whitening, steps: Steps) -> np.ndarray:
    """How well the data place each step against the others of its maneuver (m,): the posterior standard
    deviation of its shift less their mean, over the prior's of the same, from the joint information of
    the parameters (``J``: the prediction's derivative, output, parameter, n) and the shifts. Their
    mean is the delay's to take, held by the prior alone (no data can part them): it is left out."""
    Jw = _stack(whiten(sw, J).transpose(0, 2, 1))
    Gw = _stack(_whiten_columns(sw, G))
    A = np.hstack([Jw, Gw])
    info = 2.0 * A.T @ A  # the Fisher information of sum |v|^2 W
    p = Jw.shape[1]
    info[p:, p:] += np.diag(2.0 * prior_precision(steps))
    d = np.sqrt(np.clip(np.diag(info), 1e-300, None))
    cov = (np.linalg.pinv(info / np.outer(d, d)) / np.outer(d, d))[p:, p:]
    m = steps.time.size
    D = np.eye(m)  # each shift less its maneuver's mean
    prior = np.diag(steps.sigma**2)
    for i in np.unique(steps.seg):
        mine = np.flatnonzero(steps.seg == i)
        D[np.ix_(mine, mine)] -= 1.0 / mine.size
    post, before = np.diag(D @ cov @ D.T), np.diag(D @ prior @ D.T)
    return np.sqrt(np.clip(post, 0.0, None) / np.maximum(before, 1e-300))


def placed(steps: Steps, ratio: np.ndarray) -> Steps | None:
    """The steps the data place (``PLACED_FRACTION``), of the maneuvers that keep two or more."""
    keep = ratio <= PLACED_FRACTION
    for i in np.unique(steps.seg):
        mine = steps.seg == i
        if np.sum(keep & mine) < 2:
            keep &= ~mine
    if not keep.any():
        return None
    return Steps(time=steps.time[keep], height=steps.height[keep], sigma=steps.sigma[keep], seg=steps.seg[keep])
