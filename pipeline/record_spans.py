"""Where a maneuver's record may start and end: the gaps of the core channels it may not span, the
grid samples the resampler bridged, and each record's span (``extract_log``'s records)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Final, NamedTuple

import numpy as np
from indicial.ingest import REQUIRED, Channel
from indicial.ingest.signals import Maneuver
from indicial.ingest.signals.resample import Gap, Resampled
from indicial.ingest.signals.runs import true_runs

from .settings_tables import RecordOptions

#: A grid point this close to a gap's last or next sample is that sample, not a bridged one [s].
_ON_SAMPLE_S: Final = 1e-6


class RecordSpan(NamedTuple):
    """A maneuver's record [s, log clock] and, where a gap leaves it without the data it needs, why."""

    start: float
    end: float
    reason: str = ""


def filled_masks(grid: Resampled) -> dict[str, np.ndarray]:
    """Per channel, the grid samples inside one of its gaps: bridged by the resampler, not measured."""
    t = grid.time_s
    masks = {k: np.zeros(t.size, dtype=bool) for k in grid.values}
    for g in grid.gaps:
        if g.channel in masks:
            masks[g.channel] |= (t > g.t0_s + _ON_SAMPLE_S) & (t < g.t1_s - _ON_SAMPLE_S)
    return masks


def record_cuts(grid: Resampled, channels: Mapping[str, Channel], opts: RecordOptions) -> tuple[Gap, ...]:
    """The gaps of alpha, q and de that no record may span: longer than ``max_gap_s``, by default three
    sample intervals of the slowest of the three (what interpolation still bridges honestly)."""
    if opts.max_gap_s is not None:
        limit = opts.max_gap_s
    else:
        rates = [channels[k].rate_hz for k in REQUIRED if k in channels and channels[k].rate_hz > 0]
        limit = 3.0 / min(rates) if rates else float("inf")
    return tuple(g for g in grid.gaps if g.channel in REQUIRED and g.t1_s - g.t0_s > limit)


def filled_warning(filled: Mapping[str, np.ndarray], rate: float) -> tuple[str, ...]:
    """The record's bridged samples, said where the numbers appear (identify, ensemble, report)."""
    core = {k: v for k, v in filled.items() if k in REQUIRED and v.any()}
    if not core:
        return ()
    share = float(np.mean(np.logical_or.reduce(list(core.values()))))
    longest = max(max((b - a + 1 for a, b in true_runs(v)), default=0) for v in core.values()) / rate
    return (f"{100 * share:.1f} % of the record bridged across gaps in {', '.join(core)} "
            f"(longest {longest:.2f} s; straight lines, not data)",)


def _gap_text(g: Gap, t0: float) -> str:
    return f"gap in {g.channel} from {g.t0_s - t0:.2f} s to {g.t1_s - t0:.2f} s ({g.t1_s - g.t0_s:.2f} s)"


def record_spans(found: Sequence[Maneuver], t_first: float, t_last: float, opts: RecordOptions, *,
                 cuts: Sequence[Gap] = (), t0: float = 0.0, min_lead_s: float = 0.0,
                 others: Sequence[Maneuver] = ()) -> list[RecordSpan]:
    """Each maneuver's record [s, log clock], sized by the log rather than by a constant.

    ``lead_s`` of quiet trim before the input (less where the previous maneuver or a gap leaves
    less); after it, the log's data until the next maneuver's window, a gap in ``cuts`` or
    ``max_record_s``, whichever comes first, and never shorter than the detected response. A
    record never spans a gap of ``cuts``: one inside the input, one that leaves less than
    ``min_lead_s`` of trim before it or one that comes before the response settled rejects the
    maneuver, the gap in the reason (``t0``: the clock the reason prints, the log's first sample).
    ``others``: activity that is not a record (outside hand windows), a neighbour all the same.
    """
    out = []
    everyone = sorted([*found, *others], key=lambda k: k.t_start_s)
    for m in found:
        a, b = m.input_start_s, m.input_end_s
        assert a is not None and b is not None  # Maneuver fills them in
        prev_end = max([t_first] + [k.t_end_s for k in everyone if k is not m and k.t_start_s < m.t_start_s])
        nxt = min([t_last] + [k.t_start_s - opts.neighbour_margin_s for k in everyone
                              if k is not m and k.t_start_s > m.t_start_s])
        during = [g for g in cuts if g.t1_s > a and g.t0_s < b]
        before = [g for g in cuts if g.t1_s <= a]
        after = [g for g in cuts if g.t0_s >= b]
        floor = max([prev_end, t_first] + [g.t1_s for g in before])
        gap_at = min((g.t0_s for g in after), default=float("inf"))
        start = max(min(m.t_start_s, a - opts.lead_s), floor)
        # never shorter than the detected response (the input and its settling), whatever max_record_s
        end = min(nxt, gap_at, start + max(opts.max_record_s, m.t_end_s - start))
        reasons = []
        if during:
            reasons.append(f"{_gap_text(during[0], t0)} during the input")
        if before and a - before[-1].t1_s < min_lead_s:
            reasons.append(f"only {a - before[-1].t1_s:.1f} s of data before the input after a "
                           f"{_gap_text(before[-1], t0)} (need {min_lead_s:g} s of quiet trim)")
        if gap_at < m.t_end_s:
            reasons.append(f"{_gap_text(after[0], t0)} before the response settled")
        else:
            end = max(end, m.t_end_s)  # the neighbours' rule as before: detection already stopped short of them
        out.append(RecordSpan(float(start), float(max(end, start)), "; ".join(reasons)))
    return out
