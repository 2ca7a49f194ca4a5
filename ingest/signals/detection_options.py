"""The thresholds of maneuver detection (``ingest.signals.detect_maneuvers``), each documented in its unit.

Apart from the detection itself (``maneuvers``, ``activity``, ``vetting``) because it is a table of the
settings tree (``pipeline.settings.Settings.detection``, hashed whole): what is tuned, read on its own.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Final

from ..channels import RAD_PER_DEG


@dataclass(frozen=True, kw_only=True)
class DetectionOptions:
    """Thresholds of maneuver detection; every default is documented in its unit.

    Parameters
    ----------
    activity_k : float
        Activity threshold in robust noise standard deviations of ``de`` (and of ``q`` for
        the trim band) [-]; default 5.
    min_amplitude_rad : float
        Smallest deflection from trim that counts as an input [rad]; default 0.5 deg.
    q_floor_rad_s : float
        Smallest half-width of the pitch-rate trim band [rad/s]; default 0.5 deg/s.
    q_trim_fraction : float
        Before an input with no other input in the ``settle_max_s + quiet_before_s`` before it,
        pitch motion within this fraction of the maneuver's own peak |q - trim| (input and
        settling) counts as trim [-]; default 0.2. That motion is the air's (turbulence), not a
        transient of an input, and that small it is noise to the fit; a fixed band alone rejects
        every maneuver of a lightly damped transport in light turbulence (its response is a few
        deg/s). After a recent input its ringing is what the check is for: the flight's band holds.
    trim_window_s : float
        Length of the running median that follows the trim [s]; default 10.
    merge_gap_s : float
        Active stretches closer than this are one maneuver [s]; default 1.5.
    min_input_s : float
        Shorter active stretches are ignored [s]; default 0.3.
    lead_s : float
        Analysis window starts this long before the input [s]; default 0.25.
    settle_min_s, settle_max_s : float
        Bounds on the time after the input for the response to settle [s]; default 1.5, 4.
    settle_hold_s : float
        ``q`` must stay in its trim band this long to count as settled [s]; default 0.5.
    quiet_before_s : float
        Quiet trim normally wanted before the input [s]; default 2. Less is used, with a
        warning on the maneuver, down to ``min_quiet_before_s``.
    min_quiet_before_s : float
        Least quiet trim before the input [s]; default 1. Less rejects the maneuver.
    rest_s : float
        A rest at trim this long ends a maneuver even within ``merge_gap_s`` [s]; default 0.4.
    rest_fraction : float
        At rest, the 0.1 s running median of ``|de - trim|`` stays within this fraction of the
        activity threshold [-]; default 0.4.
    max_bank_rad : float
        Largest |phi| in the analysis window [rad]; default 15 deg.
    max_airspeed_change : float
        Largest (max - min) / median airspeed in the analysis window [-]; default 0.10.
    de_limits : (float, float), optional
        Elevator travel limits (low, high) [rad]; saturation is checked only when given.
    saturation_tol_rad : float
        ``de`` this close to a limit is on it [rad]; default 0.2 deg.
    max_saturated_fraction : float
        Largest fraction of the input spent on a limit [-]; default 0.05.
    scale_to_aircraft : bool
        Whether the pipeline stretches the durations above for an aircraft whose short period
        is slower than the one they were set on (``slowed``); default True.
    """

    activity_k: float = 5.0
    min_amplitude_rad: float = 0.5 * RAD_PER_DEG
    q_floor_rad_s: float = 0.5 * RAD_PER_DEG
    q_trim_fraction: float = 0.2
    trim_window_s: float = 10.0
    merge_gap_s: float = 1.5
    min_input_s: float = 0.3
    lead_s: float = 0.25
    settle_min_s: float = 1.5
    settle_max_s: float = 4.0
    settle_hold_s: float = 0.5
    quiet_before_s: float = 2.0
    min_quiet_before_s: float = 1.0
    rest_s: float = 0.4
    rest_fraction: float = 0.4
    max_bank_rad: float = 15.0 * RAD_PER_DEG
    max_airspeed_change: float = 0.10
    de_limits: tuple[float, float] | None = None
    saturation_tol_rad: float = 0.2 * RAD_PER_DEG
    max_saturated_fraction: float = 0.05
    scale_to_aircraft: bool = True

    def __post_init__(self) -> None:
        for name in ("activity_k", "trim_window_s", "merge_gap_s", "settle_max_s", "settle_hold_s",
                     "max_bank_rad", "max_airspeed_change", "max_saturated_fraction", "rest_s", "rest_fraction"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be positive")
        for name in ("min_amplitude_rad", "q_floor_rad_s", "min_input_s", "lead_s", "settle_min_s",
                     "quiet_before_s", "min_quiet_before_s", "saturation_tol_rad"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be non-negative")
        if self.settle_min_s > self.settle_max_s:
            raise ValueError(f"{self.settle_min_s=} must not exceed {self.settle_max_s=}")
        if self.min_quiet_before_s > self.quiet_before_s:
            raise ValueError(f"{self.min_quiet_before_s=} must not exceed {self.quiet_before_s=}")
        if not 0 <= self.q_trim_fraction < 1:
            raise ValueError(f"{self.q_trim_fraction=} must be in [0, 1) (a fraction of the maneuver's response)")
        if self.rest_fraction >= 1:
            raise ValueError(f"{self.rest_fraction=} must be below 1 (a rest lies inside the threshold)")
        if self.de_limits is not None and not self.de_limits[0] < self.de_limits[1]:
            raise ValueError(f"{self.de_limits=} must be (low, high) with low < high [rad]")

    def slowed(self, factor: float) -> DetectionOptions:
        """These options for an aircraft whose dynamics are ``factor`` times slower: every duration
        (``DURATIONS``) stretched by it, thresholds on amplitude, bank and speed unchanged. A 3-2-1-1
        flown with 2 s units, a chirp down to 0.04 Hz or a response that settles in 20 s must not be
        split by a 10 s running median trim, a 0.4 s rest at a slow zero crossing or a 4 s settle."""
        if not factor > 0:
            raise ValueError(f"{factor=} must be positive")
        return replace(self, **{name: getattr(self, name) * factor for name in DURATIONS})


#: DetectionOptions' durations [s]: what ``DetectionOptions.slowed`` stretches.
DURATIONS: Final = ("trim_window_s", "merge_gap_s", "min_input_s", "lead_s", "settle_min_s", "settle_max_s",
                    "settle_hold_s", "quiet_before_s", "min_quiet_before_s", "rest_s")
