"""The parameters' bounds: the optimiser's guard rails and the physical limits, and which a fit sits on."""

from __future__ import annotations

from collections.abc import Sequence
from types import MappingProxyType
from typing import Final

import numpy as np

from .effects import PARAM_BOUNDS
from .response import PARAMETERS

#: Physical bounds that keep an iteration out of nonsense; an estimate on a bound is flagged.
#: The parameters an effect frees take the effect's physical bounds (``model.effects``):
#: delays and lags cannot be negative (a "lead" would only stand in for some other effect),
#: indicial factors lie in [0, 2], CLq and CLadot are not negative.
_BASE_BOUNDS: Final = {
    "CLa_w": (0.05, 12.0), "CLa_t": (0.05, 12.0), "deps_dalpha": (0.0, 0.95),
    "Cmq": (-200.0, 20.0), "Cmde": (-20.0, 20.0), "CLde": (-10.0, 10.0),
    "X_alpha": (-30.0, 30.0),  # [m/s^2]: +-3 g, where g (1 - CD_alpha / CL0) lies well inside
}
BOUNDS: Final = MappingProxyType({p: {**_BASE_BOUNDS, **PARAM_BOUNDS}[p] for p in PARAMETERS})
#: Bounds that are physical limits rather than the optimiser's guard rails, (low, high) with None
#: where the side is a guard rail: a delay or a lag, the pitch-rate and alpha-dot lift, the
#: indicial fractions and the downwash gradient cannot be negative; the alpha-dot moment cannot
#: be positive. An estimate there is an answer (``Estimate.at_limit``: "no delay in these data"),
#: reported and kept; one on any other bound, or on a bound the user moved, is flagged.
PHYSICAL_LIMITS: Final = MappingProxyType({
    "deps_dalpha": (0.0, None), "Cmadot": (None, 0.0), "CLq": (0.0, None), "CLadot": (0.0, None),
    "k_lift": (0.0, None), "k_downwash": (0.0, None), "tau_de": (0.0, None), "tau_alpha": (0.0, None),
    "tau_q": (0.0, None), "T_alpha": (0.0, None),
})


def on_bounds(free: Sequence[str], theta: np.ndarray, lo: np.ndarray,
               hi: np.ndarray) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(on a guard-rail bound, at a physical limit) among the free parameters (``PHYSICAL_LIMITS``)."""
    on: list[str] = []
    at: list[str] = []
    for f, t, a, b in zip(free, theta, lo, hi):
        limit = PHYSICAL_LIMITS.get(f, (None, None))
        for side, bound in ((0, a), (1, b)):
            if np.isclose(t, bound):
                (at if limit[side] is not None and bound == limit[side] else on).append(f)
    return tuple(dict.fromkeys(on)), tuple(dict.fromkeys(at))
