"""The maneuvers a diagnosis works on and their noise-weighted sensitivities.

One home for what ``model.diagnose`` (the equivalences) and ``model.detectability`` (the Fisher
information) both read: they used to hold a copy each.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .aircraft import Aircraft
from .measurements import ManeuverData
from .response import ModelName, evaluate, full_parameters
from .response_basis import ResponseBasis

#: One maneuver of a diagnosis: its Fourier coefficients and the aircraft at its flight condition.
Item = tuple[ManeuverData, Aircraft]


def sensitivities(items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, point: Mapping[str, float],
                  names: Sequence[str]) -> np.ndarray:
    """Noise-weighted d(model output)/d(parameter) columns, real and imaginary parts of every line stacked.

    Columns of 2 ``rows.T @ rows`` is the Fisher information 2 Re sum J^H W J.
    """
    rows = []
    for (d, ac), S in zip(items, noise):
        r = evaluate(ResponseBasis(omega=d.omega, aircraft=ac), full_parameters(ac, base, point), list(names))
        assert r.jacobian is not None
        J = r.jacobian * d.de[None, None, :] / np.sqrt(S)[:, None, :]  # (output, parameter, frequency)
        J = J.transpose(0, 2, 1).reshape(-1, len(names))
        rows += [J.real, J.imag]
    return np.concatenate(rows)


__all__ = ["Item", "sensitivities"]
