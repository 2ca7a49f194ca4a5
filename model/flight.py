"""Synthetic flights: trimmed cruise, maneuvers separated by quiet trim, turbulence, noise.

The truth is the linear model of ``model.response`` about trim (either model, with any
effects), driven by the elevator inputs and by Dryden vertical turbulence; the sensors add
white noise. Everything is reproducible from the seed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from .aircraft import G0, Aircraft
from .inputs import InputDesign, render
from .timesim import time_response
from .turbulence import gust_alpha


@dataclass(frozen=True, kw_only=True)
class SensorNoise:
    """White measurement noise, one standard deviation per sample."""

    alpha_rad: float = float(np.deg2rad(0.05))
    q_rads: float = float(np.deg2rad(0.1))
    theta_rad: float = float(np.deg2rad(0.05))
    airspeed_mps: float = 0.1
    altitude_m: float = 0.3


@dataclass(frozen=True, kw_only=True)
class FlightPlan:
    """What to fly.

    Parameters
    ----------
    designs : sequence of InputDesign
        The maneuvers, in order.
    quiet_s : float
        Quiet trim after each maneuver [s] (the response must settle in it).
    lead_s : float
        Trim before the first maneuver [s].
    pilot : bool
        Pilot-like variation of pulse inputs (timing jitter, unequal pulses).
    rate_hz : float
        Simulation rate [Hz]; the log writers sample from it.
    sigma_w : float
        RMS vertical turbulence [m/s]; 0 for still air.
    L_w : float
        Dryden scale length [m].
    noise : SensorNoise
        Sensor noise.
    de_trim_rad : float
        Trim elevator [rad].
    """

    designs: tuple[InputDesign, ...]
    quiet_s: float = 6.0
    lead_s: float = 4.0
    pilot: bool = True
    rate_hz: float = 400.0
    sigma_w: float = 0.5
    L_w: float = 300.0
    noise: SensorNoise = field(default_factory=SensorNoise)
    de_trim_rad: float = float(np.deg2rad(-2.0))

    def __post_init__(self) -> None:
        object.__setattr__(self, "designs", tuple(self.designs))
        if not self.designs:
            raise ValueError("a FlightPlan needs at least one InputDesign")
        if self.quiet_s < 2.0 or self.rate_hz < 50.0:
            raise ValueError(f"need {self.quiet_s=} >= 2 s of settling and {self.rate_hz=} >= 50 Hz")


@dataclass(frozen=True, kw_only=True, eq=False)
class SimulatedSeries:
    """A simulated flight: sensor time series in SI and where each maneuver was flown."""

    time_s: npt.NDArray[np.float64]
    channels: Mapping[str, npt.NDArray[np.float64]]
    maneuvers: tuple[tuple[float, float, str], ...]
    truth: Mapping[str, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", MappingProxyType(dict(self.channels)))
        object.__setattr__(self, "truth", MappingProxyType(dict(self.truth)))


def isa_altitude(rho: float) -> float:
    """Geopotential altitude [m] at which the ISA troposphere has density rho [kg/m^3]."""
    return float(288.15 / 0.0065 * (1.0 - (rho / 1.225) ** (1.0 / 4.2559)))


def simulate_flight(aircraft: Aircraft, plan: FlightPlan, params: Mapping[str, float], *, seed: int = 0,
                    actuator: Callable[[np.ndarray], np.ndarray] | None = None) -> SimulatedSeries:
    """Fly ``plan`` with the truth ``params`` (see ``model.response.full_parameters``).

    ``actuator`` maps the commanded deflection [rad] (trim included) to what the surface
    does, e.g. the servo's PWM resolution; the aircraft responds to, and the log records,
    its output.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / plan.rate_hz
    t_cursor, pieces = plan.lead_s, []
    for d in plan.designs:
        pieces.append((t_cursor, d))
        t_cursor += d.length_s * (1.1 if plan.pilot else 1.0) + plan.quiet_s
    t = np.arange(0.0, t_cursor, dt)
    de = np.zeros_like(t)
    maneuvers = []
    for t0, d in pieces:
        x, t1 = render(d, t, t0, rng=rng, pilot=plan.pilot)
        de += x
        maneuvers.append((float(t0), float(t1), d.kind))
    if actuator is not None:
        de = np.asarray(actuator(plan.de_trim_rad + de), dtype=float) - plan.de_trim_rad
    U = aircraft.flight.airspeed
    ag = gust_alpha(t.size, dt, sigma_w=plan.sigma_w, L_w=plan.L_w, U=U, rng=rng)
    resp = time_response(aircraft, params, de, dt, gust_alpha=ag)
    qbar = 0.5 * aircraft.flight.rho * U**2
    cl_trim = aircraft.mass * G0 / (qbar * aircraft.wing.area)
    alpha_trim = cl_trim / (aircraft.wing.CLa + aircraft.tail.area / aircraft.wing.area * aircraft.tail.CLa
                            * (1 - aircraft.deps_dalpha)) + np.deg2rad(1.0)
    # The inertial angle (what the flight path sees) is the aerodynamic one less the gust.
    alpha_i = resp.alpha - ag
    # The 4-state truth (k_phugoid != 0) gives the attitude and the speed change; the 2-state one
    # holds the speed and integrates q.
    theta = alpha_trim + (np.cumsum(resp.q) * dt if resp.theta is None else resp.theta)
    du = np.zeros(t.size) if resp.airspeed is None else resp.airspeed
    gamma = theta - alpha_trim - alpha_i
    h0 = isa_altitude(aircraft.flight.rho)
    n = plan.noise
    channels = {
        "alpha": alpha_trim + resp.alpha + n.alpha_rad * rng.standard_normal(t.size),
        "q": resp.q + n.q_rads * rng.standard_normal(t.size),
        "de": plan.de_trim_rad + de,
        "theta": theta + n.theta_rad * rng.standard_normal(t.size),
        "phi": np.deg2rad(1.0) * np.sin(2 * np.pi * t / 97.0 + rng.uniform(0, 2 * np.pi)),
        "airspeed": U + du + n.airspeed_mps * rng.standard_normal(t.size),
        "altitude": h0 + np.cumsum((U + du) * np.sin(gamma)) * dt + n.altitude_m * rng.standard_normal(t.size),
        "rho": np.full(t.size, aircraft.flight.rho),
        "nz": -(G0 + U * (resp.q - np.gradient(alpha_i, dt))),
        # Inertial body velocities (what a navigation filter estimates; no gust in them).
        "u": (U + du) * np.cos(alpha_trim + alpha_i),
        "w": (U + du) * np.sin(alpha_trim + alpha_i),
    }
    return SimulatedSeries(time_s=t, channels=channels, maneuvers=tuple(maneuvers), truth=dict(params))
