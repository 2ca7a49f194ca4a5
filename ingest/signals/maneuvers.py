"""Finding the elevator maneuvers of a flight, classifying them, and vetting them.

``detect_maneuvers`` works on canonical channels already on one uniform grid
(``ingest.signals.resample``). It knows nothing about aerodynamics; it looks at the elevator and
at the pitch rate only as signals, and it does not assume that the flight is mostly quiet: a
log may be one long chirp, or maneuvers flown back to back.

1. **Trim and noise.** The trim of ``de`` is its running median over ``trim_window_s`` (so a
   slowly drifting trim is followed, and a chirp or multisine about trim leaves it in place).
   Its noise is the robust standard deviation of the high-frequency residual, 1.4826 x MAD of
   the second difference / sqrt(6): an input band-limited to a few hertz adds little to a
   second difference at the grid rate, and a pulse's edges are too few to move a median, so
   the estimate holds however much of the flight is maneuver. (Where ``de`` was logged
   slower than the grid, interpolation smooths it and the estimate is low; the
   ``min_amplitude_rad`` floor then sets the threshold.) The half-width of the pitch-rate trim
   band is ``activity_k`` robust standard deviations of ``q`` about its trim, in the quietest
   quarter of the 2 s blocks the elevator leaves alone (no input in the block or the
   ``settle_max_s`` before it), so turbulence widens the band; with no such block, the
   second-difference estimate of ``q``.
2. **Activity.** A sample is active when ``|de - trim|`` exceeds both ``activity_k``
   noise levels and ``min_amplitude_rad``: a deflection must be distinguishable from
   noise *and* large enough to matter. Active stretches closer than ``merge_gap_s`` are
   one maneuver (the hangover: the pilot passes through trim between the pulses of a
   doublet, a chirp every half cycle), unless the elevator *rests* at trim between them for
   ``rest_s`` (its 0.1 s running median within ``rest_fraction`` of the threshold): then
   they are maneuvers flown back to back. Stretches shorter than ``min_input_s`` are ignored.
3. **Windows.** The *input* runs from the first to the last active sample
   (``input_start_s``, ``input_end_s``). The *analysis window* (``t_start_s``,
   ``t_end_s``) starts ``lead_s`` earlier and ends when ``q`` has returned to its trim
   band for ``settle_hold_s`` (the short-period response has decayed), but no sooner than
   ``settle_min_s`` and no later than ``settle_max_s`` after the input, nor after the
   next maneuver begins. Sysid windows given from log markers are used directly as chirp
   inputs and replace the activity found inside them.
4. **Classification** of the input (``classify_input``: pulse widths, spectral lines, sweep),
   given up to ``_CLASSIFY_MARGIN_S`` of the trim either side of it (not past halfway to the
   neighbouring inputs). A sysid window is typed a chirp (ArduPilot's system-ID mode flies chirps;
   a hand window's caller types it itself), or "other" when it holds no input.
5. **Vetting.** A maneuver is rejected, with every reason stated, when there was less than
   ``min_quiet_before_s`` of quiet trim before it, too little time to settle after it, a bank
   beyond ``max_bank_rad``, an airspeed change beyond ``max_airspeed_change``, the elevator on
   a limit for more than ``max_saturated_fraction`` of the input, or a flight-mode change
   during the input. A sysid (or hand) window whose ``|de - trim|`` never exceeds the activity
   threshold holds no input and is rejected saying so (the reason gives no times: the caller's
   clock may not be the grid's, and it prints the window's own). Quiet trim between
   ``min_quiet_before_s`` and the normal ``quiet_before_s`` (a log that starts just before the
   input) is used as it is, with a warning on the maneuver saying how much there was.

This module is the entry (``detect_maneuvers``) and the result (``Maneuver``); steps 1-3 are
``activity``'s (the signal processing), step 5's reasons ``vetting``'s, the thresholds
``detection_options``'s (a table of the settings tree) and the input types ``classify``'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from ..channels import RAD_PER_DEG
from .activity import FlightSignals, flight_signals, onset, window, with_sysid
from .classify import InputKind, classify_input
from .detection_options import DetectionOptions
from .vetting import conditions, input_faults, quiet_before

#: classify_input is given this much of the trim either side of an input [s] (within
#: ``classify.WINDOW_OUTSIDE_S`` of its pulses a multisine's period may begin or end).
_CLASSIFY_MARGIN_S: Final = 1.5


@dataclass(frozen=True, kw_only=True)
class Maneuver:
    """One maneuver found in a flight.

    Parameters
    ----------
    t_start_s, t_end_s : float
        Analysis window [s]: from ``lead_s`` before the input until the response settled.
    input : {"doublet", "3211", "chirp", "multisine", "other"}
        Input type.
    amplitude_rad : float
        Largest |de - trim| during the input [rad].
    accepted : bool
        Whether it is fit for identification.
    reason : str
        Why it was rejected (reasons joined by "; "); empty when accepted.
    input_start_s, input_end_s : float, optional
        The elevator input itself [s]; default the analysis window.
    warnings : tuple of str
        What is short of the normal but was accepted (less quiet trim before the input than
        ``quiet_before_s``); empty when nothing is.
    """

    t_start_s: float
    t_end_s: float
    input: InputKind
    amplitude_rad: float
    accepted: bool
    reason: str
    input_start_s: float | None = None
    input_end_s: float | None = None
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "warnings", tuple(self.warnings))
        if self.input_start_s is None:
            object.__setattr__(self, "input_start_s", self.t_start_s)
        if self.input_end_s is None:
            object.__setattr__(self, "input_end_s", self.t_end_s)
        if not self.t_start_s <= self.input_start_s <= self.input_end_s <= self.t_end_s:  # type: ignore[operator]
            raise ValueError(f"need t_start_s <= input_start_s <= input_end_s <= t_end_s; got {self.t_start_s}, "
                             f"{self.input_start_s}, {self.input_end_s}, {self.t_end_s}")
        if self.input not in ("doublet", "3211", "chirp", "multisine", "other"):
            raise ValueError(f"Bad value of `input`: {self.input!r}. "
                             "Valid options are doublet, 3211, chirp, multisine, other")

    @property
    def duration_s(self) -> float:
        """Length of the analysis window [s]."""
        return self.t_end_s - self.t_start_s


def _classified(fl: FlightSignals, a: int, b: int, bounds: tuple[int, int]) -> InputKind:
    """``classify_input`` of the input from ``a`` to ``b`` with the trim around it, up to
    ``_CLASSIFY_MARGIN_S`` on each side within ``bounds`` (a multisine's period may begin or end
    below the pulse level)."""
    pad = round(_CLASSIFY_MARGIN_S / fl.dt)
    lo, hi = min(a, max(bounds[0], a - pad)), max(b, min(bounds[1], b + pad))
    return classify_input(fl.x[lo:hi + 1], fl.dt, span=(a - lo, b - lo))


def _maneuver(fl: FlightSignals, a: int, b: int, sysid: bool, bounds: tuple[int, int],
              next_start: int | None, opts: DetectionOptions) -> Maneuver:
    """Classify and vet the input from index ``a`` to ``b``; ``bounds`` are the samples between the
    neighbouring maneuvers' inputs (halfway to each)."""
    a = a if sysid else onset(fl, a)  # a system-ID marker gives the start itself
    first, last = window(fl, a, b, next_start, opts)
    settle = (last - b) * fl.dt
    segment = fl.x[a:b + 1]
    amplitude = float(np.max(np.abs(segment)))
    quiet = sysid and not amplitude > fl.threshold
    # a marked window over quiet trim holds no input to type or fit; the caller prints its times
    reasons = [f"no elevator input above the noise in the marked window (largest |de - trim| "
               f"{amplitude / RAD_PER_DEG:.2f} deg, threshold {fl.threshold / RAD_PER_DEG:.2f} deg)"] if quiet else []
    quiet_reasons, warnings = quiet_before(fl, a, last, opts)
    reasons += quiet_reasons
    if settle < opts.settle_min_s - fl.dt / 2:
        reasons.append(f"only {settle:.1f} s after the input to settle (need {opts.settle_min_s:g} s)")
    reasons += conditions(fl, first, last, opts) + input_faults(fl, a, b, opts)
    kind: InputKind = ("other" if quiet else "chirp") if sysid else _classified(fl, a, b, bounds)
    return Maneuver(t_start_s=float(fl.t[first]), t_end_s=float(fl.t[last]), input=kind,
                    amplitude_rad=amplitude, accepted=not reasons, reason="; ".join(reasons),
                    input_start_s=float(fl.t[a]), input_end_s=float(fl.t[b]), warnings=tuple(warnings))


def detect_maneuvers(time_s: npt.ArrayLike, de: npt.ArrayLike, q: npt.ArrayLike, *,
                     airspeed: npt.ArrayLike | None = None, phi: npt.ArrayLike | None = None,
                     sysid_windows: Sequence[tuple[float, float]] = (),
                     mode_changes: Sequence[tuple[float, str]] = (),
                     options: DetectionOptions | None = None) -> tuple[Maneuver, ...]:
    """Every elevator maneuver of a flight, classified and vetted (see the module notes).

    Parameters
    ----------
    time_s : (n,) array
        Uniform time grid [s].
    de : (n,) array
        Elevator deflection [rad, trailing edge down positive].
    q : (n,) array
        Pitch rate [rad/s].
    airspeed : (n,) array, optional
        True airspeed [m/s]; when given, maneuvers with a large speed change are rejected.
    phi : (n,) array, optional
        Bank angle [rad]; when given, maneuvers flown in a turn are rejected.
    sysid_windows : sequence of (start, stop)
        Times [s] of system-identification chirps from log markers; used as chirp inputs.
    mode_changes : sequence of (time_s, mode name)
        Flight-mode changes; one during an input rejects the maneuver.
    options : DetectionOptions, optional
        Thresholds; default ``DetectionOptions()``.

    Returns
    -------
    tuple of Maneuver
        In time order, rejected ones included with their reasons.
    """
    opts = DetectionOptions() if options is None else options
    fl = flight_signals(time_s, de, q, airspeed, phi, mode_changes, opts)
    candidates = with_sysid(list(fl.spans), fl.t, sysid_windows, opts.merge_gap_s)
    nexts = [c[0] if c[2] else onset(fl, c[0]) for c in candidates[1:]]  # where the next window starts
    ends = [(p[1] + 1 + c[0]) // 2 for p, c in zip(candidates, candidates[1:])]  # halfway between inputs
    lows, highs = [0, *ends], [e - 1 for e in ends] + [fl.t.size - 1]
    return tuple(_maneuver(fl, a, b, sysid, (lows[k], highs[k]), nexts[k] if k < len(nexts) else None, opts)
                 for k, (a, b, sysid) in enumerate(candidates))
