"""Estimates from the planform, for constants a user does not give.

These are estimates, and every caller that uses one records its name in
``Aircraft.estimated`` so that reports can say so.

- Lift slope: Helmbold's formula 2 pi A / (2 + sqrt(A^2 / cos^2 L + 4)) (the Polhamus form
  with sweep); for the paper's wings it reproduces every tabulated slope.
- Downwash gradient: 2 CLa / (pi A), the elliptic-loading far-field value.
- Indicial constants y, z: interpolated in aspect ratio between the four unswept rectangular
  planforms the paper tabulates (its Ref. 5 gives the general method, which the paper omits).
"""

from __future__ import annotations

import numpy as np

#: (aspect ratio, y, z) of the paper's unswept rectangular surfaces (Tables 1 and 4).
_INDICIAL_TABLE = np.array([
    (4.00, 0.379, 0.380),
    (4.21, 0.380, 0.371),
    (6.00, 0.418, 0.339),
    (7.35, 0.432, 0.322),
])


def helmbold_lift_slope(aspect_ratio: float, sweep_rad: float = 0.0) -> float:
    """Steady lift slope [per rad] of a wing of aspect ratio A and quarter-chord sweep [rad]."""
    A = aspect_ratio
    return float(2.0 * np.pi * A / (2.0 + np.sqrt(A**2 / np.cos(sweep_rad) ** 2 + 4.0)))


def downwash_gradient(cla_wing: float, aspect_ratio: float) -> float:
    """Steady downwash gradient d eps / d alpha [-] for elliptic loading, 2 CLa / (pi A)."""
    return float(2.0 * cla_wing / (np.pi * aspect_ratio))


def indicial_constants(aspect_ratio: float, taper: float = 1.0, sweep_rad: float = 0.0) -> tuple[float, float]:
    """Indicial lift constants (y, z) of Eq. (1), interpolated (linearly, clamped) in aspect ratio.

    Only unswept rectangular planforms are tabulated; taper and sweep are accepted so the
    call site stays honest, but do not change the estimate.
    """
    A, y, z = _INDICIAL_TABLE.T
    return float(np.interp(aspect_ratio, A, y)), float(np.interp(aspect_ratio, A, z))
