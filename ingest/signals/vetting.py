"""Why a maneuver is rejected or warned about (step 5 of ``ingest.signals.maneuvers``), and its reasons read back.

``quiet_before`` (the quiet trim before the input), ``conditions`` (bank, airspeed) and ``input_faults``
(saturation, mode changes) give the reasons, each one line that says the value and the limit;
``split_reasons`` splits a ``Maneuver.reason`` back into them for the pipeline. Apart from the detection
(``activity``) as the words of the vetting, and from ``maneuvers`` so that the pipeline reads reasons
without the detection.
"""

from __future__ import annotations

import numpy as np

from ..channels import RAD_PER_DEG
from .activity import FlightSignals
from .detection_options import DetectionOptions


def split_reasons(text: str) -> list[str]:
    """The reasons of a ``Maneuver.reason`` (joined by "; "), split only outside parentheses, so that a
    reason with a "; " in its parenthesis stays one reason."""
    out, depth, start = [], 0, 0
    for i, c in enumerate(text):
        depth += (c == "(") - (c == ")")
        if depth <= 0 and text.startswith("; ", i):
            out.append(text[start:i])
            start = i + 2
    out.append(text[start:])
    return [r for r in out if r]


def seconds_short_of(x: float, need: float) -> str:
    """``x`` [s] to one decimal, or to as many as it takes to read below ``need`` (1.96 of 2 s is "1.96",
    never "2.0")."""
    for digits in (1, 2, 3):
        text = f"{x:.{digits}f}"
        if float(text) < need:
            return text
    return f"{x:.3f}"


def quiet_before(fl: FlightSignals, a: int, last: int, opts: DetectionOptions) -> tuple[list[str], list[str]]:
    """(reasons, warnings) from the quiet trim before the input starting at ``a`` (its window ends
    at ``last``).

    The quiet trim is the stretch just before ``a`` with the elevator and the pitch rate both
    in their trim bands, looked for back to ``quiet_before_s``; less than that but at least
    ``min_quiet_before_s`` is used with a warning, less still rejects. The pitch rate's band is the
    flight's (its noise), or with no input shortly before, ``q_trim_fraction`` of this maneuver's own
    peak response where that is wider.
    """
    need, least = round(opts.quiet_before_s / fl.dt), round(opts.min_quiet_before_s / fl.dt)
    look = min(a, need)
    before = slice(a - look, a)
    earlier = [b for _, b in fl.spans if b < a]
    after_input = bool(earlier) and a - earlier[-1] <= round((opts.settle_max_s + opts.quiet_before_s) / fl.dt)
    response = float(np.max(np.abs(fl.q_dev[a:last + 1])))
    q_band = fl.q_band if after_input else max(fl.q_band, opts.q_trim_fraction * response)
    de_off = np.abs(fl.x[before]) > fl.threshold
    q_off = np.abs(fl.q_dev[before]) > q_band
    off = np.flatnonzero(de_off | q_off)
    quiet = look - (int(off[-1]) + 1 if off.size else 0)  # samples of quiet trim just before a
    if quiet >= need:
        return [], []
    if quiet >= least:
        short = "record" if quiet == a else "quiet trim"
        return [], [f"only {seconds_short_of(quiet * fl.dt, opts.quiet_before_s)} s of {short} before the input, "
                    f"used as trim (normally {opts.quiet_before_s:.3g} s)"]
    if a < least:
        return [f"only {seconds_short_of(a * fl.dt, opts.min_quiet_before_s)} s of record before the input "
                f"(need {opts.min_quiet_before_s:g} s of quiet trim)"], []
    recent = slice(a - least, a)
    if np.any(np.abs(fl.x[recent]) > fl.threshold):
        return [f"elevator not at trim in the {opts.min_quiet_before_s:g} s before the input "
                f"(quiet trim only the last {seconds_short_of(quiet * fl.dt, opts.min_quiet_before_s)} s)"], []
    worst = float(np.max(np.abs(fl.q_dev[recent])))
    return [f"pitch rate not at trim before the input (|q - trim| up to {worst / RAD_PER_DEG:.1f} deg/s, "
            f"band {q_band / RAD_PER_DEG:.2g} deg/s; "
            f"quiet trim only the last {seconds_short_of(quiet * fl.dt, opts.min_quiet_before_s)} s)"], []


def conditions(fl: FlightSignals, first: int, last: int, opts: DetectionOptions) -> list[str]:
    """Reasons from bank angle and airspeed over the analysis window."""
    reasons = []
    window = slice(first, last + 1)
    phi = fl.phi[window] if fl.phi is not None else np.empty(0)
    phi = phi[np.isfinite(phi)]  # a gap in an optional channel is not a reason to reject
    if phi.size:
        bank = float(np.max(np.abs(phi)))
        if bank > opts.max_bank_rad:
            reasons.append(f"in a turn: bank up to {bank / RAD_PER_DEG:.0f} deg "
                           f"(limit {opts.max_bank_rad / RAD_PER_DEG:.0f} deg)")
    v = fl.airspeed[window] if fl.airspeed is not None else np.empty(0)
    v = v[np.isfinite(v)]
    if v.size:
        change = float(np.ptp(v) / np.median(v))
        if change > opts.max_airspeed_change:
            reasons.append(f"airspeed changed by {change:.0%} (limit {opts.max_airspeed_change:.0%})")
    return reasons


def input_faults(fl: FlightSignals, a: int, b: int, opts: DetectionOptions) -> list[str]:
    """Reasons from the input itself: surface saturation, mode changes."""
    reasons = []
    if opts.de_limits is not None:
        lo, hi = opts.de_limits
        de = fl.de[a:b + 1]
        frac = float(np.mean((de >= hi - opts.saturation_tol_rad) | (de <= lo + opts.saturation_tol_rad)))
        if frac > opts.max_saturated_fraction:
            reasons.append(f"elevator saturated at a travel limit for {frac:.0%} of the input "
                           f"(limit {opts.max_saturated_fraction:.0%})")
    for tm, mode in fl.mode_changes:
        if fl.t[a] < tm < fl.t[b]:
            reasons.append(f"flight mode changed to {mode!r} at {tm:.1f} s during the input")
    return reasons
