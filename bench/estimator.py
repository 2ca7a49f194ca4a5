"""Estimator benchmarks (issue: frequency-domain output error).

1. Cost of one fit, steady against unsteady model, same maneuver, same process.
2. Frequency-domain fit against a time-domain output-error fit of the same maneuver that
   evaluates the convolution integrals of Eqs. (10)-(17) directly, at equal accuracy.
3. Monte Carlo: 400 noisy realisations of one maneuver with the unsteady model as truth;
   bias and the ratio of ensemble scatter to the mean reported standard deviation.
"""

from __future__ import annotations

import time

import numpy as np
from indicial.model import (
    PAPER_FOUR,
    Aircraft,
    ManeuverData,
    OutputErrorEstimator,
    ResponseBasis,
    full_parameters,
    time_response,
)
from indicial.model.inputs import InputDesign, render
from indicial.model.timesim import convolution_response
from scipy import optimize

from .identify import median_time as best_of  # one timing helper for all the suites

SIGMA = (np.deg2rad(0.1), np.deg2rad(0.3))  # alpha [rad], q [rad/s] noise per sample


def maneuver(ac: Aircraft, rng: np.random.Generator, *, dt: float = 0.02, T: float = 24.0):
    t = np.arange(0, T, dt)
    de, _ = render(InputDesign(kind="3211", amplitude=np.deg2rad(2.0), pulse_s=0.35), t, 1.0)
    r = time_response(ac, full_parameters(ac, "unsteady"), de, dt)
    y = np.stack([r.alpha, r.q]) + np.array(SIGMA)[:, None] * rng.standard_normal((2, t.size))
    f = np.fft.rfftfreq(t.size, dt)
    band = (f >= 0.1) & (f <= 2.0)
    X = np.fft.rfft(np.vstack([de, y]), axis=-1)[:, band] * dt
    return t, de, y, ManeuverData(omega=2 * np.pi * f[band], de=X[0], Y=X[1:])




def time_domain_fit(ac: Aircraft, de: np.ndarray, y: np.ndarray, dt: float):
    """Output error in the time domain: simulate by direct convolution, finite-difference Jacobian."""
    base = full_parameters(ac, "unsteady")
    w = 1.0 / np.array(SIGMA)

    def resid(theta):
        p = dict(base)
        p.update(zip(PAPER_FOUR, theta))
        r = convolution_response(ac, p, de, dt)
        return np.concatenate([(y[0] - r.alpha) * w[0], (y[1] - r.q) * w[1]])

    x0 = np.array([base[k] for k in PAPER_FOUR]) * 1.1
    return optimize.least_squares(resid, x0, x_scale="jac", xtol=1e-8, ftol=1e-8)


def main() -> None:
    ac = Aircraft.preset("paper-table1")
    rng = np.random.default_rng(11)
    t, de, y, data = maneuver(ac, rng)
    basis = ResponseBasis(omega=data.omega, aircraft=ac)
    est = {m: OutputErrorEstimator(ac, model=m) for m in ("steady", "unsteady")}
    ts = {m: best_of(lambda m=m: est[m].fit(data, basis=basis), 30) for m in est}
    print("1. one fit, same maneuver (median of 30)")
    print(f"   steady {ts['steady'] * 1e3:.2f} ms, unsteady {ts['unsteady'] * 1e3:.2f} ms, "
          f"unsteady/steady = {ts['unsteady'] / ts['steady']:.2f} (target <= 1.5)")
    t0 = time.perf_counter()
    td = time_domain_fit(ac, de, y, t[1] - t[0])
    t_td = time.perf_counter() - t0
    fd = est["unsteady"].fit(data, basis=basis)
    t_fd = best_of(lambda: est["unsteady"].fit(data), 10)  # basis built inside, as a user would
    print("2. unsteady model, frequency domain against time domain (direct convolution)")
    print(f"   time domain {t_td:.2f} s ({td.nfev} simulations), frequency domain {t_fd * 1e3:.2f} ms; "
          f"ratio = {t_td / t_fd:.0f}x (target >= 100x)")
    for k, v in zip(PAPER_FOUR, td.x):
        print(f"   {k:>6}: time domain {v:9.4f}, frequency domain {fd.params[k]:9.4f} "
              f"(difference {abs(v - fd.params[k]) / fd.std[k]:.2f} CRB std)")
    n = 400
    truth = full_parameters(ac, "unsteady")
    print(f"3. Monte Carlo, {n} realisations, unsteady truth (ratio = ensemble std / mean reported std)")
    fits = {m: [] for m in est}
    for _ in range(n):
        _, _, _, d = maneuver(ac, rng)
        for m in est:
            fits[m].append(est[m].fit(d, basis=basis))
    for m in est:
        for k in PAPER_FOUR:
            v = np.array([f.params[k] for f in fits[m]])
            sd = np.mean([f.std[k] for f in fits[m]])
            sdc = np.mean([f.std_corrected[k] for f in fits[m]])
            bias = (v.mean() - truth[k]) / (v.std(ddof=1) / np.sqrt(n))
            print(f"   {m:>8} {k:>6}: mean {v.mean():9.4f} (truth {truth[k]:8.3f}, {bias:+6.1f} s.e.), "
                  f"ratio conventional {v.std(ddof=1) / sd:5.2f}, corrected {v.std(ddof=1) / sdc:5.2f}")


if __name__ == "__main__":
    main()
