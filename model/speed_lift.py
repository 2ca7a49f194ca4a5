"""The response to the lift's own speed term: the alpha equation forced by a known w(t) [rad/s].

At trim the lift balances the weight; at a given alpha a faster aircraft has more lift and climbs, a
slower one sinks: alpha' gains w = -((V / V0)^2 - 1) g n0 / V (``pipeline.speed_time``). The 2-state
model holds the speed constant, and the 4-state one (``--with phugoid``) predicts it; with the speed
logged the term is known and nothing is fitted for it. Forcing the alpha row by w is what a gust
angle alpha_g = integral of w does to the airframe (``model.timesim.time_response``'s ``gust_alpha``:
the alpha row driven by s alpha_g), except that the flight path follows: the accelerometer sees the
acceleration U (alpha' - q) - x_acc q' of the alpha and q it drives.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from .aircraft import Aircraft
from .timesim import time_response


def running_integral(x: npt.ArrayLike, dt: float) -> np.ndarray:
    """The trapezoidal integral of samples ``x`` every ``dt`` from the first sample, 0 there (same length)."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * dt)])


def speed_lift_response(aircraft: Aircraft, params: Mapping[str, float], w: npt.ArrayLike,
                        dt: float) -> dict[str, np.ndarray]:
    """alpha [rad], q [rad/s] and nz [m/s^2, down positive] from rest, sampled as ``w`` every ``dt`` [s]."""
    w = np.asarray(w, dtype=float)
    alpha_g = running_integral(w, dt)
    r = time_response(aircraft, params, np.zeros_like(w), dt, gust_alpha=alpha_g)
    U = aircraft.flight.airspeed
    nz = U * (np.gradient(r.alpha, dt) - r.q) - aircraft.x_acc * np.gradient(r.q, dt)
    return {"alpha": r.alpha, "q": r.q, "nz": nz}
