"""What the estimators fit: one maneuver's Fourier coefficients, or a frequency response.

The frequency response is the one type of ``ingest.signals.FrequencyResponse``: frequencies
in Hz, ``H`` and ``coherence`` ordered (output, input, frequency), named outputs and inputs.
``model`` never imports ``ingest``, so it states here, as a Protocol, the part of that type
it reads; anything shaped like it (a response computed from another tool) fits as well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from .response import OUTPUTS


def _frozen(a: npt.ArrayLike, dtype: Any = float) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


#: The optional outputs a ManeuverData may carry beside alpha and q, in ``ALL_OUTPUTS``' order.
_EXTRA = ("nz", "airspeed", "theta")


@dataclass(frozen=True, kw_only=True, eq=False)
class ManeuverData:
    """Fourier coefficients of one maneuver on a frequency grid.

    Parameters
    ----------
    omega : (n,) array
        Angular frequencies [rad/s].
    de : (n,) complex array
        Elevator transform [rad s].
    Y : (2, n) complex array
        Transforms of alpha [rad s] and q [rad].
    nz : (n,) complex array, optional
        Transform of the accelerometer's normal specific force (trim removed) [m/s], when the
        log has it: a third output an estimator may fit (``OutputErrorEstimator(outputs=...)``).
        ``Y`` stays alpha and q, so whatever reads the first two outputs reads them unchanged.
    airspeed, theta : (n,) complex arrays, optional
        Transforms of the airspeed change u [m s] and the pitch attitude [rad s] (trims removed as
        alpha's), when the log has them: outputs only the 4-state model (``phugoid``) predicts.
    steps : (m, 3) array, optional
        The held input's steps (``ingest.signals.steps``): per row the time from the record's first
        sample [s], the height [rad] and the half width of the log's sample interval it happened in
        [s] (the step lies within the time +- that). The estimator refines each time from the
        response (``model.input_steps``); None or no rows: the input is taken as logged.
    end_trim : float
        How the outputs' trim was removed, for the 4-state model's record transient
        (``model.response.evaluate``'s ``transient_ends``): T / T' where it was the line through
        the means of the record's ends (T' the time between their mean times), 0 where it was the
        mean (which moves no line of the 1/T grid) or nothing [-].
    """

    omega: npt.NDArray[np.float64]
    de: npt.NDArray[np.complex128]
    Y: npt.NDArray[np.complex128]
    nz: npt.NDArray[np.complex128] | None = None
    airspeed: npt.NDArray[np.complex128] | None = None
    theta: npt.NDArray[np.complex128] | None = None
    end_trim: float = 0.0
    steps: npt.NDArray[np.float64] | None = None

    def __repr__(self) -> str:
        w = self.omega
        band = f"{w.min():.3g}-{w.max():.3g} rad/s" if w.size else "no frequencies"
        return f"ManeuverData({w.size} frequencies, {band})"

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", _frozen(self.omega))
        object.__setattr__(self, "de", _frozen(self.de, complex))
        object.__setattr__(self, "Y", _frozen(self.Y, complex))
        n = self.omega.size
        if not (np.isfinite(self.end_trim) and (self.end_trim == 0.0 or self.end_trim >= 1.0)):
            raise ValueError(f"end_trim={self.end_trim!r} must be 0 (mean trim) or T / T' >= 1 (the ends' line)")
        if self.de.shape != (n,) or self.Y.shape != (2, n):
            raise ValueError(f"need de (n,) and Y (2, n) for n={n}; got {self.de.shape}, {self.Y.shape}")
        if self.steps is not None:
            object.__setattr__(self, "steps", _frozen(np.asarray(self.steps, dtype=float).reshape(-1, 3)))
            st = self.steps
            if not (np.all(np.isfinite(st)) and np.all(st[:, 2] > 0) and np.all(st[:, 0] >= 0)):
                raise ValueError("steps need finite (time >= 0 [s], height [rad], half width > 0 [s]) rows")
        for name in _EXTRA:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _frozen(value, complex))
                if getattr(self, name).shape != (n,):
                    raise ValueError(f"need {name} (n,) for n={n}; got {getattr(self, name).shape}")

    @property
    def outputs(self) -> tuple[str, ...]:
        """The outputs the data carry: alpha and q, and nz, airspeed, theta when given."""
        return (*OUTPUTS, *(k for k in _EXTRA if getattr(self, k) is not None))

    def rows(self, outputs: Sequence[str]) -> npt.NDArray[np.complex128]:
        """The transforms of ``outputs`` (those of ``self.outputs``), (len(outputs), n)."""
        have = {"alpha": self.Y[0], "q": self.Y[1], **{k: getattr(self, k) for k in _EXTRA}}
        missing = [o for o in outputs if have.get(o) is None]
        if missing:
            raise ValueError(f"the data carry outputs {self.outputs}; not {missing}")
        return np.stack([have[o] for o in outputs])


@runtime_checkable
class FrequencyResponseLike(Protocol):
    """A frequency response as ``ingest.signals.FrequencyResponse`` holds it.

    ``freq_hz`` (n,) [Hz]; ``H`` (n_outputs, n_inputs, n) with ``outputs`` naming the first
    axis (it must hold "alpha" [rad/rad] and "q" [1/s]) and ``inputs`` the second ("de");
    ``coherence`` the same shape [-] or None for a response not estimated from data;
    ``n_segments`` (n,) the segments averaged behind the coherence.
    """

    @property
    def freq_hz(self) -> npt.NDArray[np.float64]: ...
    @property
    def H(self) -> npt.NDArray[np.complex128]: ...  # noqa: N802 - the field's name in the type it mirrors
    @property
    def coherence(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def outputs(self) -> tuple[str, ...]: ...
    @property
    def inputs(self) -> tuple[str, ...]: ...
    @property
    def n_segments(self) -> npt.NDArray[np.int64]: ...


@dataclass(frozen=True, kw_only=True, eq=False)
class ResponsePair:
    """alpha/de and q/de taken out of a frequency response, on angular frequency."""

    omega: npt.NDArray[np.float64]  # [rad/s]
    H: npt.NDArray[np.complex128]  # (2, n): alpha/de [-], q/de [1/s]
    coherence: npt.NDArray[np.float64] | None  # (2, n) [-], clipped away from 0 and 1
    n_segments: npt.NDArray[np.float64]  # (n,)


def response_pair(fr: FrequencyResponseLike) -> ResponsePair:
    """The model's outputs over de from any frequency response shaped like ingest's."""
    missing = [name for name in OUTPUTS if name not in fr.outputs]
    if missing or "de" not in fr.inputs:
        raise ValueError(f"the frequency response has outputs {fr.outputs} and inputs {fr.inputs}; "
                         f"need outputs {OUTPUTS} over input 'de'")
    rows = [fr.outputs.index(name) for name in OUTPUTS]
    col = fr.inputs.index("de")
    H = np.asarray(fr.H)[rows, col, :]
    coh = None if fr.coherence is None else np.clip(np.asarray(fr.coherence)[rows, col, :], 1e-6, 1 - 1e-9)
    return ResponsePair(omega=_frozen(2 * np.pi * np.asarray(fr.freq_hz)), H=_frozen(H, complex),
                        coherence=None if coh is None else _frozen(coh),
                        n_segments=_frozen(np.broadcast_to(np.asarray(fr.n_segments, float), H.shape[-1:])))
