"""A small analytic SimulatedFlight for ingest tests (no aerodynamics: ingest must not need any)."""

from __future__ import annotations

import numpy as np
from indicial.ingest import ElevatorSetup, ServoSetup
from indicial.synth import SimulatedFlight, SysIdRun, TrueManeuver


def doublet(t: np.ndarray, t0: float, width: float, amp: float) -> np.ndarray:
    return amp * (((t >= t0) & (t < t0 + width)).astype(float) - ((t >= t0 + width) & (t < t0 + 2 * width)))


def small_flight(*, duration_s: float = 40.0, rate_hz: float = 500.0, seed: int = 1) -> SimulatedFlight:
    """Trim, two doublets and a chirp, with a damped second-order q response."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    de = doublet(t, 5.0, 0.5, np.deg2rad(3.0)) + doublet(t, 15.0, 0.7, np.deg2rad(-2.0))
    chirp_on = (t >= 25.0) & (t < 35.0)
    tc = t - 25.0
    de = de + chirp_on * np.deg2rad(2.0) * np.sin(2 * np.pi * (0.2 * tc + 0.5 * (2.0 - 0.2) / 10.0 * tc**2))
    # q from a second-order filter of de (wn 4 rad/s, zeta 0.5), alpha its integral-ish
    from scipy import signal

    sys_q = signal.lti([-8.0, 0.0], [1.0, 4.0, 16.0])
    _, q, _ = signal.lsim(sys_q, de, t)
    sys_a = signal.lti([-1.0], [1.0, 4.0, 16.0])
    _, a, _ = signal.lsim(sys_a, de, t)
    alpha = np.deg2rad(3.0) + a
    theta = np.deg2rad(3.0) + np.cumsum(q) / rate_hz
    return SimulatedFlight(
        time_s=t,
        channels={
            "alpha": alpha,
            "q": q,
            "de": np.deg2rad(-1.5) + de,
            "theta": theta,
            "phi": np.deg2rad(1.0) * np.sin(0.05 * t),
            "airspeed": 47.5 + 0.1 * np.sin(0.3 * t),
            "altitude": 1200.0 + 0.5 * np.sin(0.1 * t),
            "rho": np.full_like(t, 1.076),
            "nz": -9.81 + 2.0 * q,
        },
        servo=ServoSetup(channel=2, elevator=ElevatorSetup(throw_rad=np.deg2rad(20.0), sign=1)),
        sysid=(SysIdRun(t_start_s=25.0, t_stop_s=35.0, f_start_hz=0.2, f_stop_hz=2.0, magnitude=0.1),),
        modes=((0.0, "FBWA"), (24.5, "SYSTEMID"), (35.5, "FBWA")),
        maneuvers=(
            TrueManeuver(t_start_s=5.0, t_end_s=6.0, input="doublet"),
            TrueManeuver(t_start_s=15.0, t_end_s=16.4, input="doublet"),
            TrueManeuver(t_start_s=25.0, t_end_s=35.0, input="chirp"),
        ),
        seed=seed,
    )


def minimal_flight() -> SimulatedFlight:
    """Only the required channels, no system-ID run, one mode."""
    t = np.arange(0.0, 5.0, 0.002)
    chans = {"alpha": 0.05 + 0.01 * np.sin(t), "q": 0.02 * np.cos(t), "de": -0.02 + 0.01 * np.sin(2 * t),
             "theta": 0.04 + 0.0 * t, "airspeed": 30.0 + 0.0 * t, "altitude": 300.0 + t, "rho": 1.19 + 0.0 * t}
    return SimulatedFlight(time_s=t, channels=chans, modes=((0.0, "MANUAL"),), seed=7)
