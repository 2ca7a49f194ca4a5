"""A record's frequency band and the lines 1/T inside it: shared by the record sizing (``extract``)
and the transforms (``transform``), so that the length chosen for a record is judged by the band
its fit will use."""

from __future__ import annotations

import numpy as np
from indicial.ingest.signals import auto_band, maneuver_spectra

from .settings import Settings


def maneuver_grid(duration_s: float, band_hz: tuple[float, float]) -> np.ndarray:
    """Multiples of 1/T inside the band [Hz]: the grid on which the transforms are independent."""
    df = 1.0 / duration_s
    k = np.arange(np.ceil(band_hz[0] / df), np.floor(band_hz[1] / df) + 1)
    return k * df


def record_band(time_s: np.ndarray, de: np.ndarray, settings: Settings, *,
                phugoid_hz: float | None = None, lanchester_hz: float | None = None) -> tuple[float, float]:
    """The band [Hz] of a record: the fixed one, or where its input has power (``auto_band``), from
    ``min_cycles`` / T up to ``max_hz``.

    ``phugoid_hz``: the aircraft's phugoid frequency when the model has it (``--with phugoid``). The
    floor then reaches down to half of it, or one cycle per record: the 4-state model explains the
    slow lines and carries the record's own transient, which the 2-state model's ``min_cycles``
    keeps out. ``lanchester_hz``: the phugoid's frequency for a 2-state fit, whose floor is then also
    ``[band] over_phugoid`` times it (where that is set).
    """
    opts, trim = settings.band, settings.records
    if opts.fixed_hz is not None:
        return opts.fixed_hz
    duration = float(time_s[-1] - time_s[0])
    search = np.linspace(opts.search_min_hz, opts.max_hz, opts.search_points)
    spec = maneuver_spectra(time_s, {"de": de}, search, detrend=trim.trim_mode, trim_end_s=trim.trim_end_s)
    lo, hi = auto_band(spec.freq_hz, spec["de"], duration_s=duration, min_power_fraction=opts.min_power_fraction,
                       min_cycles=opts.min_cycles, bridge_cells=opts.bridge_cells)
    floor = opts.min_cycles / duration
    if phugoid_hz is not None:
        lo, floor = min(lo, 0.5 * phugoid_hz), 1.0 / duration
    elif lanchester_hz is not None and opts.over_phugoid > 0:
        floor = max(floor, opts.over_phugoid * lanchester_hz)
    return max(lo, floor), min(hi, opts.max_hz)


def lines_needed(settings: Settings) -> int:
    """Fewest frequencies a band must hold: ``min_freqs_per_param`` per free parameter."""
    return settings.band.min_freqs_per_param * len(settings.estimator.fitted)
