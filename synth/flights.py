"""Simulated flights for the writers: a ``model.SimulatedSeries`` becomes a ``SimulatedFlight``
with the aircraft's elevator setup, flown with inputs sized for its short period.

The glue between ``model`` (which simulates) and the writers (``synth.writers``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from indicial.ingest import ElevatorSetup, ServoSetup
from indicial.model import Aircraft, InputDesign, full_parameters
from indicial.model.aircraft import G0
from indicial.model.inputs import INPUT_KINDS

from .truth import SimulatedFlight, SysIdRun, TrueManeuver


def designs_for(aircraft: Aircraft, kind: str, rng: np.random.Generator) -> InputDesign:
    """An input of ``kind`` sized for the aircraft's short period, with pilot-like spread.

    Pulse widths follow the short-period frequency (a doublet half-width of about 1.6/w_sp
    puts its spectral peak there); amplitudes 1.5-3 deg.
    """
    if kind not in INPUT_KINDS:
        raise ValueError(f"maneuver={kind!r}; allowed: {', '.join(INPUT_KINDS)}")
    w_sp = short_period_estimate(aircraft)
    amp = float(np.deg2rad(rng.uniform(1.5, 3.0)))
    if kind == "doublet":
        return InputDesign(kind="doublet", amplitude=amp, pulse_s=1.6 / w_sp * rng.uniform(0.8, 1.2))
    if kind == "3211":
        return InputDesign(kind="3211", amplitude=amp, pulse_s=0.9 / w_sp * rng.uniform(0.8, 1.2))
    if kind == "pulse":  # held half a (Lanchester) phugoid period, sqrt(2) g / U: it swings the speed
        w_ph = phugoid_estimate(aircraft)
        # Sized for a static speed change of 8 % of U (the swing after it about three times
        # that): a linear model's range, as a pilot's pulse on a real aircraft is.
        gain = abs(_static_speed_gain(aircraft))
        return InputDesign(kind="pulse", amplitude=float(min(amp, 0.08 * aircraft.flight.airspeed / gain)),
                           pulse_s=np.pi / w_ph * rng.uniform(0.8, 1.2))
    if kind == "chirp":
        return InputDesign(kind="chirp", amplitude=amp, duration_s=float(rng.uniform(14, 18)),
                           band_hz=(0.1, 2.0), chirp_law="exponential", fade_s=1.5)
    return InputDesign(kind="multisine", amplitude=amp, duration_s=12.0, band_hz=(0.15, 2.0), fade_s=0.5, periods=2)


def short_period_estimate(aircraft: Aircraft) -> float:
    """Undamped short-period frequency of the quasi-steady model [rad/s]."""
    from indicial.model.timesim import steady_state_space

    A = steady_state_space(aircraft, full_parameters(aircraft, "steady")).A
    return float(np.sqrt(abs(np.linalg.det(A))))


def _static_speed_gain(aircraft: Aircraft) -> float:
    """The 4-state model's steady airspeed change per radian of elevator [m/s per rad]."""
    from indicial.model import ResponseBasis, evaluate

    p = full_parameters(aircraft, "steady", {"k_phugoid": 1.0})
    H = evaluate(ResponseBasis(omega=np.array([0.0]), aircraft=aircraft), p, outputs=("airspeed",)).H
    return float(H[0, 0].real)


def phugoid_estimate(aircraft: Aircraft) -> float:
    """Lanchester's phugoid frequency sqrt(2) g / U [rad/s] (lift = weight, constant alpha)."""
    return float(np.sqrt(2.0) * G0 / aircraft.flight.airspeed)


def servo_for(aircraft: Aircraft) -> ServoSetup:
    """The elevator servo of ``aircraft``: output 2, its throw and sign."""
    elevator = ElevatorSetup(throw_rad=aircraft.elevator_throw_rad, sign=aircraft.elevator_sign)
    return ServoSetup(channel=2, elevator=elevator)


def pwm_quantised(servo: ServoSetup, de: np.ndarray) -> np.ndarray:
    """The deflection [rad] a PWM servo executes for commanded de: whole us, truncated towards trim.

    A millionth of a microsecond away from trim keeps the writers' own truncation of these
    values on the same integer.
    """
    pwm = servo.pwm_from_command(servo.command_from_de(de))
    q = servo.pwm_trim + np.trunc(pwm - servo.pwm_trim)
    q = q + 1e-6 * np.sign(q - servo.pwm_trim)
    return servo.de_from_command(servo.command_from_pwm(q))


def to_flight(aircraft: Aircraft, series: Any, *, seed: int, sysid_chirps: bool,
              band_hz: tuple[float, float] = (0.1, 2.0)) -> SimulatedFlight:
    """A SimulatedFlight from a model.SimulatedSeries, with the aircraft's elevator (chirps over ``band_hz``)."""
    servo = servo_for(aircraft)
    runs = tuple(SysIdRun(t_start_s=t0, t_stop_s=t1, f_start_hz=band_hz[0], f_stop_hz=band_hz[1],
                          magnitude=float(np.max(np.abs(series.channels["de"])) / servo.elevator.throw_rad))
                 for t0, t1, kind in series.maneuvers if kind == "chirp" and sysid_chirps)
    return SimulatedFlight(
        time_s=series.time_s, channels=series.channels,
        servo=servo, sysid=runs, modes=((0.0, "FBWA"),),
        maneuvers=tuple(TrueManeuver(t_start_s=t0, t_end_s=t1, input=k) for t0, t1, k in series.maneuvers),
        seed=seed)
