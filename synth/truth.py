"""What the log writers are given: a simulated flight as physical time series.

The writers in ``indicial.synth.writers`` sample a ``SimulatedFlight`` at the rates, with
the jitter and the quantisation, of the real autopilot, and convert the elevator deflection
to servo outputs through ``ServoSetup``. How the flight was simulated is ``model``'s job
(``indicial.synth.flights`` wires the two together); the writers only write what they are given.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from indicial.ingest.elevator import ServoSetup
from indicial.ingest.flightlog import Float1D, frozen_array


@dataclass(frozen=True, kw_only=True)
class SysIdRun:
    """One run of ArduPilot's system-identification mode (a chirp on the pitch axis)."""

    t_start_s: float
    t_stop_s: float
    f_start_hz: float
    f_stop_hz: float
    magnitude: float  # chirp amplitude in the units of the axis (normalised for mixer axes)
    axis: int = 11  # SID_AXIS: 8 rate pitch, 11 mixer pitch
    fade_in_s: float = 2.0
    fade_out_s: float = 1.0


@dataclass(frozen=True, kw_only=True)
class TrueManeuver:
    """Where a maneuver was flown, for manifests and tests."""

    t_start_s: float
    t_end_s: float
    input: str  # doublet, 3211, chirp, multisine, other


@dataclass(frozen=True, kw_only=True)
class SimulatedFlight:
    """Physical time series of a flight, as the sensors would measure them.

    Parameters
    ----------
    time_s : (n,) array
        Uniform time grid [s] from 0, fine enough (>= 400 Hz) for every writer to sample.
    channels : mapping of str to (n,) arrays
        Canonical channels in SI: at least ``alpha, q, de, theta, airspeed, altitude, rho``;
        optionally ``nz``. These already contain sensor noise and sensor effects.
    servo : ServoSetup
        How ``de`` becomes servo outputs.
    sysid : tuple of SysIdRun
        Chirps flown in system-ID mode (written as SIDS/SIDD by DataFlash).
    modes : tuple of (time_s, mode name)
        Flight-mode changes.
    maneuvers : tuple of TrueManeuver
        Truth for tests and manifests (not written into logs).
    utc_start_us : int
        Wall-clock time of ``time_s == 0`` [us since the Unix epoch] (tlog record times).
    seed : int
        Seed for the writers' timestamp jitter, so that files are reproducible byte for byte.
    """

    time_s: Float1D
    channels: Mapping[str, Float1D]
    servo: ServoSetup = field(default_factory=ServoSetup)
    sysid: tuple[SysIdRun, ...] = ()
    modes: tuple[tuple[float, str], ...] = ((0.0, "FBWA"),)
    maneuvers: tuple[TrueManeuver, ...] = ()
    utc_start_us: int = 1_780_000_000_000_000
    seed: int = 0

    def __post_init__(self) -> None:
        t = frozen_array(self.time_s)
        missing = {"alpha", "q", "de", "theta", "airspeed", "altitude", "rho"} - set(self.channels)
        if missing:
            raise ValueError(f"SimulatedFlight needs channels {sorted(missing)}")
        chans = {k: frozen_array(v) for k, v in self.channels.items()}
        for k, v in chans.items():
            if v.shape != t.shape:
                raise ValueError(f"channel {k!r} has shape {v.shape}, time_s has {t.shape}")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "channels", MappingProxyType(chans))
        object.__setattr__(self, "sysid", tuple(self.sysid))
        object.__setattr__(self, "modes", tuple(self.modes))
        object.__setattr__(self, "maneuvers", tuple(self.maneuvers))

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    def sample(self, name: str, t: np.ndarray) -> np.ndarray:
        """Channel ``name`` linearly interpolated at times ``t`` [s]."""
        return np.interp(t, self.time_s, self.channels[name])

    def sample_times(self, rate_hz: float, *, jitter_s: float = 0.0, stream: int = 0) -> np.ndarray:
        """Reproducible sample times at ``rate_hz`` with Gaussian jitter [s], increasing."""
        rng = np.random.default_rng([self.seed, stream])
        t = np.arange(self.time_s[0], self.time_s[-1], 1.0 / rate_hz)
        if jitter_s > 0:
            t = t + np.clip(rng.normal(0.0, jitter_s, t.size), -0.4 / rate_hz, 0.4 / rate_hz)
        return np.clip(np.sort(t), self.time_s[0], self.time_s[-1])
