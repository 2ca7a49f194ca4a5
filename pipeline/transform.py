"""A maneuver record's Fourier coefficients on its own grid: what both identify and diagnose fit.

The band is chosen from the input power (``ingest.signals.auto_band``) on a fine search
grid, then the transforms are taken on the multiples of 1/T inside it, where the
coefficients of a record of length T are independent.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from indicial.ingest.signals import maneuver_spectra
from indicial.ingest.signals.steps import Step
from indicial.model import Aircraft, FlightCondition, ManeuverData
from indicial.model.aircraft import lanchester_rad_s
from indicial.model.speed_lift import speed_lift_response

from .band import lines_needed, maneuver_grid, record_band
from .extract import ManeuverRecord
from .results import Rejected
from .settings import Settings
from .speed_time import BAND_OVER_PHUGOID, on_speed_time, speed_lift_forcing


@dataclass(frozen=True, kw_only=True, eq=False)
class TransformedRecord:
    """One record ready to fit.

    Parameters
    ----------
    record : ManeuverRecord
        Where it came from.
    band_hz : (float, float)
        First and last frequency of the grid [Hz].
    flight : mapping
        ``airspeed_mps`` [m/s], ``rho_kgm3`` [kg/m^3] and ``altitude_m`` [m] over the record
        (the aircraft file's condition where the log lacks a channel; altitude NaN), and
        ``airspeed_time_drift``: the largest |V / V_mean - 1| of a record transformed on the
        airspeed's own time (``pipeline.speed_time``), NaN where it stayed on the clock.
    data : model.ManeuverData
        The transforms of de, alpha and q, and of nz where the record has it and the settings'
        ``[estimator] outputs`` list it.
    """

    record: ManeuverRecord = field(repr=False)
    band_hz: tuple[float, float]
    flight: Mapping[str, float]
    data: ManeuverData

    def __repr__(self) -> str:
        return (f"TransformedRecord(#{self.record.index} {self.record.input}, band {self.band_hz[0]:.2f}-"
                f"{self.band_hz[1]:.2f} Hz, {self.data.omega.size} frequencies)")

    def aircraft_at(self, aircraft: Aircraft) -> Aircraft:
        """The aircraft at this record's airspeed and density."""
        return aircraft.with_flight(FlightCondition(airspeed=self.flight["airspeed_mps"], rho=self.flight["rho_kgm3"]))


#: The flight conditions ``model.FlightCondition`` accepts (open intervals) [m/s], [kg/m^3].
AIRSPEED_MPS = (1.0, 400.0)
RHO_KGM3 = (0.01, 2.0)


def _too_few_lines(band: tuple[float, float], found: int, need: int, duration: float, n_free: int) -> str:
    """Why a band cannot be fitted, and what would help: lines come every 1/T, so a record of about
    need / (band width) seconds would hold enough, or a wider band."""
    width = max(band[1] - band[0], 1e-9)
    return (f"band {band[0]:.2f}-{band[1]:.2f} Hz holds only {found} frequencies (a {duration:.1f} s record has "
            f"a line every {1 / duration:.3g} Hz; {need} needed for {n_free} free parameters): a record of about "
            f"{need / width:.0f} s (more quiet data after the input in the log, up to [records] max_record_s), "
            "a wider --band or fewer free parameters (--free) would help")


def end_trim(time_s: np.ndarray, mode: str, end_s: float) -> float:
    """``ManeuverData.end_trim``: T / T' for the ``endpoints`` trim (T' between the mean times of the
    ends it averages, as ``ingest.signals.windows.remove_trim`` takes them), 0 for the others (the
    mean moves no line of the 1/T grid; the least-squares line of ``linear`` is left out)."""
    span = float(time_s[-1] - time_s[0])
    e = min(end_s, span / 4.0)
    head, tail = time_s <= time_s[0] + e, time_s >= time_s[-1] - e
    between = float(time_s[tail].mean() - time_s[head].mean())
    return span / between if mode == "endpoints" and between > 0 else 0.0


def rejected(record: ManeuverRecord, reason: str) -> Rejected:
    return Rejected(index=record.index, t_start_s=record.t_start_s, t_end_s=record.t_end_s, input=record.input,
                    reason=reason)


def transform_record(record: ManeuverRecord, aircraft: Aircraft, settings: Settings, *,
                     slow_lines: bool = False, speed_lift: Mapping[str, float] | None = None
                     ) -> TransformedRecord | Rejected:
    """The record's band, flight condition and transforms, or why it cannot be identified.

    ``slow_lines``: the band reaches down to the phugoid, and the trim removed is the mean, as when the
    model fits it (diagnose, where the speed moved: the lines on which a missing coupling to speed shows).
    ``speed_lift``: a model's parameters, at which the response to the lift's own speed term
    (``model.speed_lift``) comes off alpha, q and nz before the transform (a 2-state fit's second pass)."""
    if not record.accepted:
        return rejected(record, record.reason)
    if record.time_s.size < settings.records.min_samples:
        return rejected(record, "too short to identify")
    ts, values, trim, steps = record.time_s, record.values, settings.records, record.steps
    airspeed, rho, altitude = record.mean("airspeed"), record.mean("rho"), record.mean("altitude")
    flight = {"airspeed_mps": aircraft.flight.airspeed if airspeed is None else airspeed,
              "rho_kgm3": aircraft.flight.rho if rho is None else rho,
              "altitude_m": float("nan") if altitude is None else altitude}
    phugoid = "k_phugoid" in settings.estimator.fitted or slow_lines
    # Lanchester's sqrt(2) g / U at the aircraft file's speed: the band's floor only needs its size.
    lanchester_hz = lanchester_rad_s(aircraft.flight.airspeed) / (2 * np.pi)
    # [band] over_phugoid's floor at the record's own speed (the phugoid's frequency goes as 1 / U)
    floor_hz = lanchester_rad_s(flight["airspeed_mps"]) / (2 * np.pi)
    band = record_band(ts, values["de"], settings, phugoid_hz=lanchester_hz if phugoid else None,
                       lanchester_hz=floor_hz)
    drift = float("nan")
    if trim.airspeed_time and not phugoid and band[0] > BAND_OVER_PHUGOID * lanchester_hz:
        ts, values, steps, drift = on_speed_time(ts, values, steps, airspeed or 0.0)
        band = record_band(ts, values["de"], settings, lanchester_hz=floor_hz)
    if speed_lift is not None and not phugoid and airspeed is not None:
        values = _less_speed_lift(ts, values, aircraft, flight, speed_lift, np.isfinite(drift), trim.trim_end_s,
                                  band[1])
    duration = float(ts[-1] - ts[0])
    f = maneuver_grid(duration, band)
    need = lines_needed(settings)
    if f.size < need:
        return rejected(record, _too_few_lines(band, f.size, need, duration, len(settings.estimator.fitted)))
    # nz's trim (the 1 g, with the accelerometer's bias) goes with the same trim removal as alpha's and q's.
    # So do the phugoid's airspeed and attitude (their trims the record's, as alpha's).
    extra = tuple(k for k in ("nz", "airspeed", "theta") if k in values and k in settings.estimator.outputs)
    names = ("de", "alpha", "q", *extra)
    # With the phugoid fitted the record's own transient is a model term (``model.estimate``): its trim
    # is the mean, which moves no line of the 1/T grid, not a line through the ends that would bend
    # a speed still swinging when the record ends.
    detrend = "mean" if phugoid else trim.trim_mode
    spec = maneuver_spectra(ts, {k: values[k] for k in names}, f, detrend=detrend, trim_end_s=trim.trim_end_s)
    data = ManeuverData(omega=2 * np.pi * f, de=spec["de"], Y=np.stack([spec["alpha"], spec["q"]]),
                        end_trim=end_trim(ts, detrend, trim.trim_end_s), steps=_steps(ts, steps, settings),
                        **{k: spec[k] for k in extra})
    flight["airspeed_time_drift"] = drift
    # A damaged log can hold any number here; the model takes only a flight condition.
    if not AIRSPEED_MPS[0] < flight["airspeed_mps"] < AIRSPEED_MPS[1]:
        return rejected(record, f"mean airspeed {flight['airspeed_mps']:.4g} m/s is not a flight condition "
                        f"({AIRSPEED_MPS[0]:g}-{AIRSPEED_MPS[1]:g} m/s)")
    if not RHO_KGM3[0] < flight["rho_kgm3"] < RHO_KGM3[1]:
        return rejected(record, f"mean air density {flight['rho_kgm3']:.4g} kg/m^3 is not a flight condition "
                        f"({RHO_KGM3[0]:g}-{RHO_KGM3[1]:g} kg/m^3)")
    return TransformedRecord(record=record, band_hz=(float(f[0]), float(f[-1])), flight=flight, data=data)


def _steps(time_s: np.ndarray, steps: tuple[Step, ...], settings: Settings) -> np.ndarray | None:
    """``ManeuverData.steps``: the held elevator's steps from the record's first sample, or None
    (none found, or ``[estimator] refine_steps`` off)."""
    if not settings.estimator.refine_steps or not steps:
        return None
    t0 = float(time_s[0])
    return np.array([(s.time_s - t0, s.height, s.half_width_s) for s in steps
                     if s.time_s - s.half_width_s >= t0 and s.time_s + s.half_width_s <= float(time_s[-1])])


def _less_speed_lift(ts: np.ndarray, values: Mapping[str, np.ndarray], aircraft: Aircraft, flight: Mapping[str, float],
                     params: Mapping[str, float], on_airspeed_time: bool, trim_s: float,
                     band_hi_hz: float) -> dict[str, np.ndarray]:
    """alpha, q and nz less their response to the lift's own speed term at ``params`` (as they were
    without a usable airspeed)."""
    dt = float(ts[1] - ts[0])
    airspeed, rho = flight["airspeed_mps"], flight["rho_kgm3"]
    w = speed_lift_forcing(values, dt, airspeed, on_airspeed_time, trim_s, band_hi_hz)
    # no flight condition (a damaged log): left as it is for the check below to reject
    if w is None or not (AIRSPEED_MPS[0] < airspeed < AIRSPEED_MPS[1] and RHO_KGM3[0] < rho < RHO_KGM3[1]):
        return dict(values)
    y = speed_lift_response(aircraft.with_flight(FlightCondition(airspeed=airspeed, rho=rho)), params, w, dt)
    return {k: x - y[k] if k in y else x for k, x in values.items()}
