"""Steps of a held input: where a logged servo output jumped between two of its samples.

An autopilot's servo output is held between its loop ticks and logged at the log's own, often
slower, rate: a step (an edge of a doublet or a 3211) is seen at the first sample after it, and
nothing in the log says where inside the interval before that sample it happened. The resampler
and the finite Fourier transform draw the step across that interval (a straight line, or a filter
symmetric about its middle), so the step stands at the interval's middle, right to within half the
interval, and each edge's error is its own: the logged input's spectrum is off by more than one
delay can take up (a T37 doublet logged at 100 Hz: 1-2 % in magnitude across its band,
docs/FLEET.md), and the fitted delay trades against M_q and M_de. ``model.estimate`` refines each
step's time from the aircraft's response (``ManeuverData.steps``); this finds the steps.

A step is a jump between consecutive samples of at least ``min_fraction`` of the input's half
range that stands ``isolation`` times above the jumps on either side of it: a held output's edge,
not a fast sweep sampled coarsely (whose neighbouring jumps are as large) nor a one-sample spike
(two large jumps back to back). A jump across a gap in the samples is no step: its interval says
nothing of when it happened.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

#: Smallest step, as a fraction of the input's half range (max - min) / 2 [-].
MIN_FRACTION: Final = 0.25
#: How far a step must stand above the jumps next to it [-].
ISOLATION: Final = 3.0
#: An interval longer than this many median intervals is a gap, not a sample interval [-].
GAP_INTERVALS: Final = 3.0


@dataclass(frozen=True)
class Step:
    """One step of a held input.

    time_s : the middle of the interval it happened in [s, the samples' clock]
    height : the jump [the input's unit]
    half_width_s : half that interval [s]: the step lies within ``time_s`` +- this
    """

    time_s: float
    height: float
    half_width_s: float


def find_steps(time_s: npt.ArrayLike, values: npt.ArrayLike, *, min_fraction: float = MIN_FRACTION,
               isolation: float = ISOLATION) -> tuple[Step, ...]:
    """The steps of a held input's samples (``time_s`` increasing), in time order."""
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(values, dtype=float)
    if t.shape != v.shape or t.ndim != 1:
        raise ValueError(f"time_s and values must be equal 1-D arrays; got {t.shape}, {v.shape}")
    ok = np.isfinite(t) & np.isfinite(v)
    t, v = t[ok], v[ok]
    if t.size < 3:
        return ()
    half_range = 0.5 * float(np.ptp(v))
    if half_range <= 0:
        return ()
    d, dt = np.diff(v), np.diff(t)
    gap = dt > GAP_INTERVALS * float(np.median(dt))
    a = np.abs(d)
    left = np.concatenate([[0.0], a[:-1]])
    right = np.concatenate([a[1:], [0.0]])
    is_step = (a >= min_fraction * half_range) & (a >= isolation * np.maximum(left, right)) & ~gap & (dt > 0)
    return tuple(Step(time_s=float(t[k] + 0.5 * dt[k]), height=float(d[k]), half_width_s=float(0.5 * dt[k]))
                 for k in np.flatnonzero(is_step))
