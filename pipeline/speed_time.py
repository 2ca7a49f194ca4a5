"""A record on the airspeed's own time: the 2-state model's constant coefficients where the speed drifts.

The short-period derivatives scale with the airspeed V (at a density that holds): Z_alpha, Z_de and
M_q with V, M_alpha and M_de with V^2. Over a long maneuver the speed drifts (a heavy aircraft's
chirp excites its phugoid: the JSBSim B747's 75 s chirp swings 166.7-172.9 m/s), and a fit with
constant coefficients then averages a response whose gain falls as the aircraft slows. On that
chirp the stiff terms barely notice, but the weak ones take it up: a 2-state twin whose derivatives
follow JSBSim's logged speed gives Cmq -6.6 % and an input delay of 12 ms where the lag is 20 ms, as
JSBSim's own flight does (-5.8 %, 12 ms), and CLde -16 % of JSBSim's -38 % (the rest is the lift's
own speed term), against +0.2 %, 23 ms and +1 % at constant speed.

On the time tau with d tau / dt = r = V / V_ref (V_ref the record's mean airspeed) the equations
are those of V_ref: alpha' = Z_alpha alpha + q~ + Z_de de and q~' = M_alpha alpha + M_q q~ + M_de de,
with q~ = q / r the pitch rate per unit of tau, and the accelerometer's U (alpha-dot - q) / g per
unit of tau is its perturbation over r^2. What it leaves: the density's change with altitude, the
r-dot q term (r changes slowly against the short period), and the lift's own speed term (the
phugoid's coupling, ``--with phugoid``, which this map leaves on the clock: ``BAND_OVER_PHUGOID``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from indicial.ingest.signals.steps import Step
from indicial.model.aircraft import G0, lanchester_rad_s
from indicial.model.speed_lift import running_integral

#: A record goes on the airspeed's time only where its band's lowest line is this many times the
#: phugoid's frequency (Lanchester's sqrt(2) g / U) or more, and the fit has no phugoid: the map holds
#: while the coefficients change slowly against every line fitted. Where the band reaches the phugoid
#: the speed's change is the record's own motion, whose gravity terms do not scale with V: on the
#: JSBSim global5000's 15 s elevator pulse (its band from 0.018 Hz, the phugoid at 0.014 Hz, the
#: speed 8 % off) the map takes the 2-state fit's M_alpha, M_q, M_de from +3.8, +3.6, +6.3 % to +11,
#: +9, +14 %, and with ``--with phugoid`` from +3.0, +0.2, +2.9 % to +10, +4.5, +9.6 %.
BAND_OVER_PHUGOID = 2.0
#: The speed's smoothing window in phugoid periods: the drift that matters is the phugoid's
#: (period about pi sqrt(2) U / g) and slower; what is faster is the gust and the sensor's noise.
SMOOTHING_PERIODS = 0.125


def _smoothed(v: np.ndarray, dt: float, airspeed: float) -> np.ndarray:
    period = 2.0 * np.pi / lanchester_rad_s(airspeed)
    return _mean_over(v, max(1, int(round(SMOOTHING_PERIODS * period / dt))))


def _mean_over(v: np.ndarray, n: int) -> np.ndarray:
    """The centred running mean over ``n`` samples, the ends held."""
    if n < 2 or v.size < 2 * n:
        return v
    kernel = np.ones(n) / n
    pad = np.concatenate([np.full(n, v[0]), v, np.full(n, v[-1])])
    return np.convolve(pad, kernel, mode="same")[n:-n]


def _usable_airspeed(values: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """The record's airspeed where every sample is finite and positive: NaN is a gap left unfilled, zero or
    below a damaged sensor, and neither is a time of its own or a lift."""
    v = values.get("airspeed")
    if v is None:
        return None
    v = np.asarray(v, dtype=np.float64)
    return v if np.all(np.isfinite(v)) and np.all(v > 0) else None


def speed_estimate(values: Mapping[str, np.ndarray], v: np.ndarray, dt: float) -> np.ndarray | None:
    """The record's airspeed [m/s] as the linearised speed equation explains it, free of the sensor's noise.

    Along the flight path V' = X_u u + X_alpha alpha + X_de de - g gamma (drag's changes and gravity's
    component; gamma = theta - alpha, theta the integral of q). Integrated once, V(t) - V(0) is linear in
    the integrals of gamma, alpha, de and of the logged speed change itself, plus a trim imbalance t
    (thrust, a bias of q): those five and a constant fitted to the logged airspeed by least squares, whose
    fitted values are the estimate. Every regressor is an integral, so the sensor's noise, white on the
    log's samples, enters only through six coefficients fitted to thousands of samples; the gust too
    (it moves the measured alpha, not gamma's) stays out but for its small share of gamma. The
    coefficients are not reported: they are the speed's smoother, not its derivatives. None where the
    record lacks alpha, q or de, or is too short to fit six coefficients."""
    alpha, q, de = (values.get(k) for k in ("alpha", "q", "de"))
    if alpha is None or q is None or de is None or v.size < 20:
        return None
    a = np.asarray(alpha, float) - float(alpha[0])
    gamma = running_integral(np.asarray(q, float), dt) - a
    dv = v - float(v[0])
    t = dt * np.arange(v.size)
    X = np.column_stack([running_integral(x, dt) for x in (gamma, a, np.asarray(de, float) - float(de[0]), dv)]
                        + [t, np.ones(v.size)])
    if not np.all(np.isfinite(X)):
        return None
    scale = np.maximum(np.max(np.abs(X), axis=0), 1e-300)  # columns of like size for the solve's rank
    coef = np.linalg.lstsq(X / scale, v, rcond=None)[0]
    return (X / scale) @ coef


def on_speed_time(time_s: np.ndarray, values: Mapping[str, np.ndarray], steps: tuple[Step, ...],
                  airspeed_ref: float) -> tuple[np.ndarray, dict[str, np.ndarray], tuple[Step, ...], float]:
    """The record's channels on a uniform grid of tau (the time's spacing), q over r, nz's
    perturbation from its mean over r^2, the steps at their tau, and the largest |r - 1| [-].

    Without an airspeed channel (or a finite, positive one) the record comes back as it is, with NaN."""
    v = _usable_airspeed(values)
    if v is None or not airspeed_ref > 0:
        return time_s, dict(values), steps, float("nan")
    dt = float(time_s[1] - time_s[0])
    r = _smoothed(v, dt, airspeed_ref) / airspeed_ref
    tau = time_s[0] + running_integral(r, dt)
    grid = time_s[0] + dt * np.arange(int(np.floor((tau[-1] - tau[0]) / dt + 1e-9)) + 1)
    out: dict[str, np.ndarray] = {}
    r_grid = np.interp(grid, tau, r)
    for k, x in values.items():
        y = np.interp(grid, tau, x)
        if k == "q":
            y = y / r_grid
        elif k == "nz":
            n0 = float(np.mean(x))
            y = n0 + (y - n0) / r_grid**2
        out[k] = y
    moved = tuple(Step(time_s=float(np.interp(s.time_s, time_s, tau)), height=s.height,
                       half_width_s=s.half_width_s * float(np.interp(s.time_s, time_s, r))) for s in steps)
    return grid, out, moved, float(np.max(np.abs(r - 1.0)))


def speed_lift_forcing(values: Mapping[str, np.ndarray], dt: float, airspeed_ref: float, on_airspeed_time: bool,
                       trim_s: float, band_hi_hz: float) -> np.ndarray | None:
    """The lift's own speed term as a forcing of the alpha equation [rad/s] on the record's samples.

    At trim the lift is the weight times the load factor n0; at a given alpha a speed V makes it
    (V / V0)^2 times that, so alpha' gains -((V / V0)^2 - 1) g n0 / V (a slower aircraft sinks), V0 the
    mean speed over the record's first ``trim_s`` (its quiet trim, as the trim removal takes it), n0
    from the accelerometer where the record has it (1 otherwise); on the airspeed's own time the same
    over r = V / V_ref (d tau = r dt). The speed V is ``speed_estimate``'s, the speed equation fitted to the
    logged airspeed, which carries none of the sensor's noise into the forcing (a running mean did: its
    noise widened every error bar, and the ensemble no longer saw the JSBSim J3Cub's maneuvers disagree);
    where the record lacks what that needs, the logged speed averaged over one period of the band's top
    ``band_hi_hz``, not over the phugoid's: the short period moves it too (on the project's own 4-state
    truth, averaged over an eighth of the phugoid, the 3211s' CLde came out -18 to -20 % against -26 to
    -33 % without the term). None without a finite, positive airspeed."""
    v = _usable_airspeed(values)
    if v is None or not airspeed_ref > 0:
        return None
    vs = speed_estimate(values, v, dt)
    if vs is None or not np.all(vs > 0):
        vs = _mean_over(v, max(1, int(round(1.0 / (band_hi_hz * dt)))))
    v0 = float(np.mean(vs[: max(1, int(round(trim_s / dt)))]))
    nz = values.get("nz")
    # the accelerometer's specific force is down positive: -g at 1 g
    n0 = -float(np.mean(nz)) / G0 if nz is not None and np.all(np.isfinite(nz)) else 1.0
    w = -((vs / v0) ** 2 - 1.0) * G0 * n0 / vs
    return w / (vs / airspeed_ref) if on_airspeed_time else w
