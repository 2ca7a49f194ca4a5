"""The record on the airspeed's own time (pipeline.speed_time) against a system whose derivatives
follow its speed, integrated finely here: on tau the data obey the equations of the reference speed,
on the clock they do not."""

from __future__ import annotations

import numpy as np
import pytest
from indicial.ingest.signals.steps import Step
from indicial.pipeline.speed_time import on_speed_time

G = 9.80665
V_REF = 170.0
# A heavy aircraft's short period at V_REF (the JSBSim B747's linearisation, rounded)
ZA, MA, MQ, ZD, MD = -0.51, -1.21, -0.56, -0.023, -0.98
HZ, SUB = 50, 40


def _flight(drift: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A chirp through the 2-state model whose Z terms and M_q scale with V / V_REF and M_alpha, M_de
    with its square, V drifting by ``drift`` (a slow swing and a trend, as a phugoid and a trim change)."""
    dt = 1.0 / (HZ * SUB)
    n = 60 * HZ * SUB
    t = np.arange(n + 1) * dt
    v = V_REF * (1.0 + drift * (np.sin(2 * np.pi * t / 70.0) - 0.5 * t / 60.0))
    de = np.radians(1.5) * np.sin(2 * np.pi * (0.05 * t + 0.5 * (0.5 - 0.05) / 60.0 * t**2))

    def f(x: np.ndarray, r: float, u: float) -> np.ndarray:
        return np.array([ZA * r * x[0] + x[1] + ZD * r * u, MA * r * r * x[0] + MQ * r * x[1] + MD * r * r * u])

    x = np.zeros(2)
    xs = np.empty((n + 1, 2))
    xdot = np.empty((n + 1, 2))
    xs[0], xdot[0] = x, f(x, 1.0, 0.0)
    for i in range(n):  # RK4 with the speed and input at their midpoints
        r0, rm, r1 = v[i] / V_REF, 0.5 * (v[i] + v[i + 1]) / V_REF, v[i + 1] / V_REF
        um = 0.5 * (de[i] + de[i + 1])
        k1 = f(x, r0, de[i])
        k2 = f(x + 0.5 * dt * k1, rm, um)
        k3 = f(x + 0.5 * dt * k2, rm, um)
        k4 = f(x + dt * k3, r1, de[i + 1])
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs[i + 1], xdot[i + 1] = x, f(x, r1, de[i + 1])
    k = slice(None, None, SUB)
    nz = 1.0 + v[k] / G * (xdot[k, 0] - xs[k, 1])  # the accelerometer's U (alpha-dot - q) / g, 1 g trim
    return t[k], {"de": de[k], "alpha": xs[k, 0], "q": xs[k, 1], "nz": nz, "airspeed": v[k]}


def _lti_residual(time_s: np.ndarray, ch: dict[str, np.ndarray]) -> tuple[float, float, float]:
    """The equations of V_REF's residual on these samples (central differences), over the size of
    their terms: alpha row, q row, and nz against U (alpha' - q) / g."""
    dt = float(time_s[1] - time_s[0])
    a, q, de = ch["alpha"], ch["q"], ch["de"]
    da, dq = np.gradient(a, dt), np.gradient(q, dt)
    inner = slice(5, -5)
    ra = (da - (ZA * a + q + ZD * de))[inner]
    rq = (dq - (MA * a + MQ * q + MD * de))[inner]
    rn = (ch["nz"] - np.mean(ch["nz"]) - V_REF / G * (da - q))[inner]
    rn = rn - np.mean(rn)
    return (float(np.std(ra) / np.std(da[inner])), float(np.std(rq) / np.std(dq[inner])),
            float(np.std(rn) / np.std(ch["nz"][inner])))


def test_on_speed_time_the_data_obey_the_reference_speeds_equations() -> None:
    t, ch = _flight(0.03)
    grid, out, _, drift = on_speed_time(t, ch, (), V_REF)
    on_clock = _lti_residual(t, ch)
    on_tau = _lti_residual(grid, out)
    assert 0.03 < np.max(np.abs(ch["airspeed"] / V_REF - 1.0)) < 0.06  # the speed swings and trends by 3-6 %
    assert drift == pytest.approx(np.max(np.abs(ch["airspeed"] / V_REF - 1.0)), rel=0.05)  # as smoothed
    assert np.allclose(np.diff(grid), np.diff(t)[0])
    # what is left on tau: the smoothing's and the central differences'; on the clock the q row misses by
    # the speed's 3-6 % of M_alpha and M_de
    for clock, tau in zip(on_clock, on_tau, strict=True):
        assert tau < 0.2 * clock, (on_clock, on_tau)
    assert on_tau[1] < 0.005, on_tau  # measured: 0.2 % on tau, 5.5 % on the clock


def test_on_speed_time_at_constant_speed_changes_nothing() -> None:
    t, ch = _flight(0.0)
    grid, out, steps, drift = on_speed_time(t, ch, (Step(time_s=3.0, height=0.01, half_width_s=0.01),), V_REF)
    assert drift == pytest.approx(0.0, abs=1e-12)
    assert grid.size == t.size or grid.size == t.size - 1
    for k in ch:
        np.testing.assert_allclose(out[k], ch[k][:grid.size], rtol=1e-9, atol=1e-12)
    assert steps[0].time_s == pytest.approx(3.0, abs=1e-9)


def test_on_speed_time_moves_the_steps_to_their_tau() -> None:
    t = np.arange(0, 20.0, 0.02)
    v = np.where(t < 10.0, V_REF, 1.05 * V_REF)  # 5 % faster after 10 s (the smoothing rounds the corner)
    ch = {"de": np.zeros_like(t), "alpha": np.zeros_like(t), "q": np.zeros_like(t), "airspeed": v}
    _, _, steps, _ = on_speed_time(t, ch, (Step(time_s=5.0, height=0.01, half_width_s=0.01),
                                           Step(time_s=18.0, height=-0.01, half_width_s=0.01)), V_REF)
    assert steps[0].time_s == pytest.approx(5.0, abs=1e-6)
    assert steps[1].time_s == pytest.approx(10.0 + 1.05 * 8.0, abs=0.02)
    assert steps[1].half_width_s == pytest.approx(0.0105, rel=1e-3)


def test_on_speed_time_without_an_airspeed_keeps_the_record() -> None:
    t = np.arange(0, 5.0, 0.02)
    ch = {"de": np.sin(t), "alpha": np.cos(t), "q": t * 0.0}
    grid, out, steps, drift = on_speed_time(t, ch, (), 0.0)
    assert grid is t and steps == () and np.isnan(drift)
    assert all(out[k] is ch[k] for k in ch)


def test_on_speed_time_leaves_a_damaged_airspeed_on_the_clock() -> None:
    """A log whose airspeed drops to zero or below for a while (a blocked pitot, a sign error) has no time of
    its own: the record stays as it is rather than be mapped through a time that runs backwards."""
    t = np.arange(0, 20.0, 0.02)
    v = np.full_like(t, V_REF)
    v[400:460] = -5.0
    ch = {"de": np.sin(t), "alpha": np.cos(t), "q": np.sin(2 * t), "airspeed": v}
    grid, out, steps, drift = on_speed_time(t, ch, (), float(np.mean(v)))
    assert grid is t and np.isnan(drift)
    assert all(out[k] is ch[k] for k in ch)
