"""A maneuver's time history beside each fitted model's response to the same elevator.

The fit is made in the frequency domain over a band; a flight-test engineer checks it in
the time domain, where a missed transient, a drift or a delay shows at a glance. The
measured record is taken with the trim removed exactly as the transforms remove it
(``ingest.signals.windows.remove_trim`` with the record settings), and each model's alpha
and q are its time response (``model.timesim.time_response``, through the fitted frequency
response with zero padding) to that measured elevator. The response covers every frequency,
not only the band the fit saw, so a difference outside the band is shown, not hidden.

For storage beside a batch's parts the history is thinned to at most ``MAX_SAMPLES``
points by taking every k-th sample of the full-rate simulation (a figure needs no more;
no filter is applied, so a sample shown is a sample measured).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from indicial.ingest.signals.windows import remove_trim
from indicial.model import Aircraft
from indicial.model.timesim import UnstableModelError, time_response

#: Points kept per channel for the report (a figure's width in pixels is about this).
MAX_SAMPLES = 600


@dataclass(frozen=True, kw_only=True, eq=False)
class TimeHistory:
    """Deviations from trim over a maneuver record, measured and fitted.

    Parameters
    ----------
    time_s : (n,) array
        Seconds from the log start (the clock ``inspect`` prints).
    de, alpha, q : (n,) arrays
        Measured elevator [rad], angle of attack [rad] and pitch rate [rad/s], trim removed.
    fitted : mapping of model to (2, n) array
        Each model's alpha [rad] and q [rad/s] in response to the measured elevator.
    """

    time_s: np.ndarray = field(repr=False)
    de: np.ndarray = field(repr=False)
    alpha: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    fitted: Mapping[str, np.ndarray] = field(repr=False)

    def __repr__(self) -> str:
        return (f"TimeHistory({self.time_s.size} samples, {self.time_s[0]:.2f}-{self.time_s[-1]:.2f} s, "
                f"models {', '.join(self.fitted)})")

    def __post_init__(self) -> None:  # a copy, kept a dict: the batch's workers pickle it to the parent
        object.__setattr__(self, "fitted", dict(self.fitted))

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Flat named arrays for ``numpy.savez`` under PREFIX (``from_arrays`` reads them back)."""
        out = {f"{prefix}t": self.time_s, f"{prefix}de": self.de, f"{prefix}alpha": self.alpha,
               f"{prefix}q": self.q}
        out.update({f"{prefix}fit/{m}": y for m, y in self.fitted.items()})
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str) -> TimeHistory | None:
        """The history stored under PREFIX, or None where none was stored (parts of older runs)."""
        if f"{prefix}t" not in arrays:
            return None
        fits = {k.removeprefix(f"{prefix}fit/"): arrays[k] for k in arrays if k.startswith(f"{prefix}fit/")}
        return cls(time_s=arrays[f"{prefix}t"], de=arrays[f"{prefix}de"], alpha=arrays[f"{prefix}alpha"],
                   q=arrays[f"{prefix}q"], fitted=fits)

    def fit_rms(self, model: str) -> tuple[float, float]:
        """RMS of measured minus fitted alpha [rad] and q [rad/s] over the stored points."""
        y = self.fitted[model]
        return (float(np.sqrt(np.mean((self.alpha - y[0]) ** 2))), float(np.sqrt(np.mean((self.q - y[1]) ** 2))))


def fitted_history(time_s: np.ndarray, values: Mapping[str, np.ndarray], aircraft: Aircraft,
                   params: Mapping[str, Mapping[str, float]], *, trim_mode: str, trim_end_s: float,
                   max_samples: int = MAX_SAMPLES) -> TimeHistory:
    """The record with its trim removed and each model's response (full PARAMS per model) to its elevator.

    ``aircraft`` must be at the maneuver's flight condition (the one the fit used).
    """
    t = np.asarray(time_s, dtype=float)
    dt = float(np.median(np.diff(t)))
    x = remove_trim(np.stack([np.asarray(values[k], dtype=float) for k in ("de", "alpha", "q")]), t,
                    mode=trim_mode, end_s=trim_end_s)  # type: ignore[arg-type]
    fits = {}
    for model, p in params.items():
        try:
            r = time_response(aircraft, p, x[0], dt)
        except UnstableModelError:  # a fit with an unstable mode (a 4-state one's phugoid) has no settled
            fits[model] = np.full((2, t.size), np.nan)  # response to draw: no curve, not a crash
            continue
        fits[model] = np.stack([r.alpha, r.q])
    step = max(1, int(np.ceil(t.size / max_samples)))
    keep = slice(None, None, step)
    return TimeHistory(time_s=t[keep], de=x[0][keep], alpha=x[1][keep], q=x[2][keep],
                       fitted={m: y[:, keep] for m, y in fits.items()})
