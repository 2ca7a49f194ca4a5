"""Classifying an elevator input: doublet, 3-2-1-1, chirp, multisine or other.

Pulses are the excursions of ``de - trim`` beyond a threshold; their widths and spacing
decide the type (``classify_input``). Used by ``maneuvers.detect_maneuvers``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Final, Literal

import numpy as np
import numpy.typing as npt
from scipy import stats

from .runs import true_runs

Float1D = npt.NDArray[np.float64]
InputKind = Literal["doublet", "3211", "chirp", "multisine", "other"]

#: classify_input: pulse threshold as a fraction of the input's peak |de - trim| [-].
PULSE_LEVEL: Final = 0.25
#: classify_input: a pulse's width is measured at this fraction of its own level [-].
WIDTH_LEVEL: Final = 0.5
#: classify_input: largest width ratio of the two pulses of a doublet [-].
DOUBLET_WIDTH_RATIO: Final = 1.6
#: classify_input: nominal 3-2-1-1 widths and the relative tolerance on each [-].
RATIOS_3211: Final = (3.0, 2.0, 1.0, 1.0)
TOLERANCE_3211: Final = 0.35
#: classify_input: fewest half cycles of an oscillatory input (chirp or multisine).
MIN_HALF_CYCLES: Final = 6
#: classify_input: a chirp's half-cycle durations trend (|Spearman rho| at least this) ...
CHIRP_MIN_TREND: Final = 0.8
#: ... over at least this ratio from longest to shortest [-].
CHIRP_MIN_SPAN: Final = 1.5
#: classify_input: a multisine's half-cycle durations vary at least this much (CV) [-].
MULTISINE_MIN_CV: Final = 0.25

def _lobes(x: Float1D, threshold: float) -> list[tuple[int, int, int]]:
    """(sign, first, last) of each excursion beyond +-threshold, noise flicker merged.

    Neighbouring excursions of one sign are one lobe when the dip between them is shorter
    than half the narrower of them (or three samples): a pilot's wobble, not a new pulse.
    """
    lobes: list[tuple[int, int, int]] = []
    for sign in (1, -1):
        lobes += [(sign, a, b) for a, b in true_runs(sign * x > threshold)]
    lobes.sort(key=lambda lobe: lobe[1])
    merged: list[tuple[int, int, int]] = []
    for sign, a, b in lobes:
        if merged and merged[-1][0] == sign:
            _, pa, pb = merged[-1]
            if a - pb - 1 <= max(3, 0.5 * min(pb - pa + 1, b - a + 1)):
                merged[-1] = (sign, pa, b)
                continue
        merged.append((sign, a, b))
    return [lobe for lobe in merged if lobe[2] - lobe[1] >= 2]  # isolated 1-2 sample spikes go


def _width(x: Float1D, lobe: tuple[int, int, int], dt: float) -> float:
    """Width of a pulse at ``WIDTH_LEVEL`` of its own level (its 95th percentile) [s]."""
    sign, a, b = lobe
    part = sign * x[a:b + 1]
    return float(np.count_nonzero(part >= WIDTH_LEVEL * np.percentile(part, 95))) * dt


def _alternate(lobes: Sequence[tuple[int, int, int]]) -> bool:
    return all(p[0] != q[0] for p, q in itertools.pairwise(lobes))


def _pulse_kind(widths: Sequence[float]) -> InputKind:
    """doublet, 3211 or other, from the widths of alternating pulses."""
    w = np.asarray(widths)
    if w.size == 2 and w.max() <= DOUBLET_WIDTH_RATIO * w.min():
        return "doublet"
    if w.size == 4:
        unit = w.sum() / sum(RATIOS_3211)
        if np.all(np.abs(w / unit / np.asarray(RATIOS_3211) - 1.0) <= TOLERANCE_3211):
            return "3211"
    return "other"


def _oscillation_kind(lobes: Sequence[tuple[int, int, int]], dt: float) -> InputKind:
    """chirp, multisine or other, from the spacing of the lobes (half cycles)."""
    centres = np.array([(a + b) / 2.0 for _, a, b in lobes]) * dt
    half = np.diff(centres)
    if half.size < MIN_HALF_CYCLES - 1:
        return "other"
    if np.ptp(half) > 0:
        rho = float(stats.spearmanr(np.arange(half.size), half).statistic)
        if abs(rho) >= CHIRP_MIN_TREND and half.max() >= CHIRP_MIN_SPAN * half.min():
            return "chirp"
    if np.std(half) >= MULTISINE_MIN_CV * np.mean(half):
        return "multisine"
    return "other"  # a steady oscillation at one frequency


def classify_input(de_segment: npt.ArrayLike, dt: float, *, threshold_rad: float | None = None) -> InputKind:
    """The type of an elevator input.

    Excursions beyond the threshold are pulses (lobes). Two or four alternating pulses
    are tested as a doublet (two of about equal width, within ``DOUBLET_WIDTH_RATIO``) or a
    3-2-1-1 (widths within ``TOLERANCE_3211`` of 3:2:1:1 in proportion), widths measured at
    half of each pulse's own level so that unequal pilot amplitudes and ramped edges do not
    matter. Six or more lobes are an oscillation: a chirp when the half-cycle durations
    trend steadily (|Spearman rho| >= ``CHIRP_MIN_TREND``, longest/shortest >=
    ``CHIRP_MIN_SPAN``), a multisine when they vary without a trend (coefficient of
    variation >= ``MULTISINE_MIN_CV``). A Schroeder-phased multisine of a single period
    sweeps its band much like a chirp and may be classified as one; with repeated periods
    the sweep restarts and it is not. Anything else is "other".

    Parameters
    ----------
    de_segment : (n,) array
        Elevator deflection relative to trim over the input [rad].
    dt : float
        Sample interval [s].
    threshold_rad : float, optional
        Pulse threshold [rad]; default ``PULSE_LEVEL`` times the peak |de_segment|.

    Returns
    -------
    {"doublet", "3211", "chirp", "multisine", "other"}
    """
    x = np.asarray(de_segment, dtype=np.float64)
    if x.ndim != 1 or not dt > 0:
        raise ValueError(f"de_segment must be one-dimensional and dt positive; got shape {x.shape}, {dt=}")
    peak = float(np.max(np.abs(x), initial=0.0))
    if peak == 0.0:
        return "other"
    lobes = _lobes(x, PULSE_LEVEL * peak if threshold_rad is None else threshold_rad)
    if len(lobes) in (2, 4) and _alternate(lobes):
        kind = _pulse_kind([_width(x, lobe, dt) for lobe in lobes])
        if kind != "other":
            return kind
    return _oscillation_kind(lobes, dt)
