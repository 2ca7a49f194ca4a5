"""The 4-state model's record transients: each maneuver's state changes x(0) - x(T), solved for.

A record that ends with the phugoid still swinging (tens of seconds against its 50-200 s decay)
carries, in its finite Fourier transform, the transient A^{-1} M (x(0) - x(T))
(``model.response.evaluate``'s ``transient``). At given parameters that term is linear in the four
state changes, so they are solved for by weighted linear least squares (variable projection); the
estimator (``model.estimate``) projects its Jacobian off their directions, and ``model_output`` gives
the prediction a diagnosis scores. Apart from the estimator as the one piece both it and the
diagnosis's scores use.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .aircraft import Aircraft
from .measurements import ManeuverData
from .response import OUTPUTS, evaluate
from .response_basis import ResponseBasis
from .weighting import Whitening, whiten


class Transients(NamedTuple):
    """The records whose transients the 4-state model carries: each frequency's maneuver and its
    ``ManeuverData.end_trim``."""

    seg: np.ndarray
    ends: np.ndarray


def solve_transients(T: np.ndarray, v: np.ndarray, sw: Whitening,
                     seg: np.ndarray) -> tuple[np.ndarray, dict[int, tuple[np.ndarray, np.ndarray]]]:
    """Each maneuver's state changes x(0) - x(T) (4, n) by real least squares of the residuals v
    (output, n) on the transient's columns T (output, 4, n), weighted by sw; and per maneuver its
    frequencies and the weighted real design matrix (for the Jacobian's projection)."""
    dx = np.zeros((4, v.shape[1]))
    stacks = {}
    Tw_all, vw = whiten(sw, T), whiten(sw, v)
    for i in np.unique(seg):
        sel = seg == i
        Tw = Tw_all[:, :, sel].transpose(0, 2, 1).reshape(-1, 4)
        Ar = np.vstack([Tw.real, Tw.imag])
        b = vw[:, sel].ravel()
        dx[:, sel] = np.linalg.lstsq(Ar, np.concatenate([b.real, b.imag]), rcond=None)[0][:, None]
        stacks[int(i)] = (sel, Ar)
    return dx, stacks


def model_output(data: ManeuverData, aircraft: Aircraft, params: Mapping[str, float], *,
                 weights: npt.NDArray[np.float64], outputs: Sequence[str] = OUTPUTS,
                 transient: bool = False) -> npt.NDArray[np.complex128]:
    """The model's outputs H de on a maneuver's grid (output, frequency), with the 4-state model's
    record transient where ``transient`` (fitted to the maneuver's own data, weighted by ``weights``
    = 1 / noise density (output, frequency), as the estimator fits it): what every score of a fitted
    configuration compares with the data (``model.diagnose``)."""
    basis = ResponseBasis(omega=data.omega, aircraft=aircraft)
    if not transient:
        return evaluate(basis, params, outputs=outputs).H * data.de
    ends = np.full(data.omega.size, data.end_trim)
    r0 = evaluate(basis, params, outputs=outputs, transient=np.zeros((4, data.omega.size)), transient_ends=ends)
    assert r0.transient_basis is not None
    pred = r0.H * data.de
    dx, _ = solve_transients(r0.transient_basis, data.rows(outputs) - pred, np.sqrt(weights),
                             np.zeros(data.omega.size, dtype=int))
    return pred + np.einsum("ojn,jn->on", r0.transient_basis, dx)
