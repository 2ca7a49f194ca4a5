"""What identification returns: frozen results at every seam, with their JSON and table forms.

The JSON records (``to_dict``) and the table rows (``LogResult.rows``) are the command-line
contract's; their keys do not change with the Python names.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from indicial.model import Estimate, ManeuverData
from indicial.model.derived import QUANTITIES
from indicial.model.fit_quality import adequacy_level, misses

from . import schema
from .history import TimeHistory
from .json_strict import strict
from .settings import TOOL_VERSION, Settings


@dataclass(frozen=True, kw_only=True)
class Rejected:
    """A maneuver that was found but not identified, and why.

    Parameters
    ----------
    index : int
        Position among the log's detected maneuvers.
    t_start_s, t_end_s : float
        Its analysis record [s, log clock].
    input : str
        Input type as classified.
    reason : str
        One line: why detection rejected it, or why it could not be identified.
    """

    index: int
    t_start_s: float
    t_end_s: float
    input: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "input": self.input,
                "reason": self.reason}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Rejected:
        return cls(index=int(doc["index"]), t_start_s=float(doc["t_start_s"]), t_end_s=float(doc["t_end_s"]),
                   input=str(doc["input"]), reason=str(doc["reason"]))


def percent(fraction: float) -> str:
    """A share [0..1] in percent: whole numbers, one significant figure below 1 %."""
    pct = 100.0 * fraction
    return f"{pct:.0f}" if pct >= 1.0 or pct == 0.0 else f"{pct:.1g}"


def filled_text(fraction: float) -> str:
    """A record's filled share as the outputs say it ("12 % of the record filled across gaps")."""
    return f"{percent(fraction)} % of the record filled across gaps"


#: The flags' kinds, as ``summary.json``'s ``flagged_fits.by_reason`` counts them (the text
#: before a flag's colon; "fit below 50%" carries its threshold).
FLAG_KINDS = ("on a bound", "not converged", "fit below", "CIFER cost", "residuals not white", "implausible sign")


#: Flags that say how far a fit's error bars can be trusted, not that the fit failed: shown wherever the
#: fit's numbers appear, but the fit stays in the ensemble's statistics, whose problem 2 (the ensemble
#: scatter against the reported error bars) is the measure of how far they are off. Leaving the steady
#: fits that the unsteady truth makes inadequate out of the ensemble would hide the paper's own problem.
CAUTIONS: tuple[str, ...] = ("model inadequate",)


def is_caution(flag: str) -> bool:
    """Whether a flag (``fit_flags``'s line) is a caution (``CAUTIONS``), not a failed fit."""
    return flag.split(":")[0] in CAUTIONS


def fit_flags(e: Estimate, min_fit_percent: float, *, max_cifer_cost: float = 100.0,
              whiteness_alpha: float = 0.001, adequacy_alpha: float = 0.01) -> tuple[str, ...]:
    """Why a fit is not to be trusted as it stands, one line per rule with its threshold; empty
    for a sound fit:

    - on a bound; not converged; a percent fit of alpha or q below ``min_fit_percent`` [%];
    - CIFER's cost J of alpha/de or q/de above ``max_cifer_cost`` ("CIFER cost: J alpha 240 >
      100 (CIFER's guideline)");
    - the residuals of alpha or q not white at level ``whiteness_alpha`` ("residuals not
      white: q p 2e-05 < 0.001 (structure the model misses)"; 0 turns the rule off);
    - the residual of an output, in one band of its frequencies, above 1.5 x the noise the data hold
      and significantly so at ``adequacy_alpha`` over the bands and outputs ("model inadequate: q
      1.14-2.45 Hz at 2.5 x the noise (p 2e-07 < 0.0011): the model misses what the data hold, so its
      error bars do not hold"; 0 turns the rule off);
    - a free parameter whose sign a conventional aircraft cannot have ("implausible sign: Cmq
      +3.6 has the wrong sign (pitch damping is negative)").
    """
    flags = [f"on a bound: {', '.join(e.on_bound)}"] if e.on_bound else []
    if not e.converged:
        flags.append("not converged")
    low = [f"{k} {v:.0f}%" for k, v in e.fit_percent.items() if not v >= min_fit_percent]  # NaN is low
    if low:
        flags.append(f"fit below {min_fit_percent:g}%: {', '.join(low)}")
    high = [f"J {k} {v:.0f} > {max_cifer_cost:g}" for k, v in e.cifer_cost_outputs.items() if v > max_cifer_cost]
    if high:
        guideline = " (CIFER's guideline)" if max_cifer_cost == 100.0 else ""
        flags.append(f"CIFER cost: {', '.join(high)}{guideline}")
    coloured = [f"{k} p {w['p']:.2g} < {whiteness_alpha:g}" for k, w in e.whiteness.items()
                if w["p"] < whiteness_alpha]  # NaN (too few lines to test) is not a flag
    if coloured:
        flags.append(f"residuals not white: {', '.join(coloured)} (structure the model misses)")
    level = adequacy_level(adequacy_alpha, len(e.adequacy))
    above = [f"{k} {a['band_lo_hz']:.2f}-{a['band_hi_hz']:.2f} Hz at {a['band_misfit']:.3g} x the noise "
             f"(p {a['p']:.2g} < {level:.2g})" for k, a in e.adequacy.items()
             if misses(a["band_misfit"], a["p"], level)]
    if above:
        flags.append(f"model inadequate: {', '.join(above)}: the model misses what the data hold, so its "
                     "error bars do not hold")
    if e.wrong_sign:
        flags.append(f"implausible sign: {'; '.join(e.wrong_sign)}")
    return tuple(flags)


def flags_for(e: Estimate, settings: Settings) -> tuple[str, ...]:
    """``fit_flags`` with the settings' thresholds (``[estimator]`` min_fit_percent, max_cifer_cost,
    whiteness_alpha, adequacy_alpha)."""
    o = settings.estimator
    return fit_flags(e, o.min_fit_percent, max_cifer_cost=o.max_cifer_cost, whiteness_alpha=o.whiteness_alpha,
                     adequacy_alpha=o.adequacy_alpha)


def quality_columns(e: Estimate) -> dict[str, float]:
    """The fit-quality numbers of one fit as flat columns (``schema.QUALITY``): CIFER's cost and the
    whiteness p of alpha and q, and the worst band's residual over the noise of alpha, q and nz
    (``Estimate.adequacy``) with its p (NaN where not computed)."""
    out: dict[str, float] = {}
    for k in schema.QUALITY_OUTPUTS:
        out[schema.cifer_cost_col(k)] = float(e.cifer_cost_outputs.get(k, float("nan")))
        out[schema.whiteness_p_col(k)] = float(e.whiteness.get(k, {}).get("p", float("nan")))
    for k in schema.ADEQUACY_OUTPUTS:
        out[schema.noise_misfit_col(k)] = float(e.adequacy.get(k, {}).get("band_misfit", float("nan")))
        out[schema.adequacy_p_col(k)] = float(e.adequacy.get(k, {}).get("p", float("nan")))
    return out


@dataclass(frozen=True, kw_only=True, eq=False)
class ManeuverResult:
    """One maneuver's identification with every model.

    ``flight`` holds ``airspeed_mps`` [m/s], ``rho_kgm3`` [kg/m^3], ``altitude_m`` [m] and
    ``airspeed_time_drift`` [-] (``pipeline.transform.TransformedRecord``);
    ``band_hz`` the first and last frequency of the fit [Hz]; ``data`` the transforms fitted;
    ``flags`` each model's ``fit_flags`` (empty: a sound fit); ``warnings`` what the maneuver
    carries from its record (vetting reasons overruled by ``force``); ``by_hand`` whether it
    is a hand window; ``filled_fraction`` the share of the record's samples (0..1) that the
    resampler filled across gaps in alpha, q or de.
    """

    index: int
    t_start_s: float
    t_end_s: float
    input: str
    amplitude_rad: float
    flight: Mapping[str, float]
    band_hz: tuple[float, float]
    estimates: Mapping[str, Estimate] = field(repr=False)
    data: ManeuverData = field(repr=False)
    flags: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    by_hand: bool = False
    filled_fraction: float = 0.0
    #: The record in the time domain beside each model's response, for the report's figures.
    history: TimeHistory | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        return (f"ManeuverResult(#{self.index} {self.input}, {self.t_start_s:.2f}-{self.t_end_s:.2f} s, band "
                f"{self.band_hz[0]:.2f}-{self.band_hz[1]:.2f} Hz, models {', '.join(self.estimates)})")

    def __post_init__(self) -> None:
        object.__setattr__(self, "flight", MappingProxyType(dict(self.flight)))
        object.__setattr__(self, "estimates", MappingProxyType(dict(self.estimates)))
        object.__setattr__(self, "flags", MappingProxyType({m: tuple(self.flags.get(m, ())) for m in self.estimates}))

    def to_dict(self, log: str) -> dict[str, Any]:
        """The JSON record of the CLI contract."""
        return {
            "log": log, "index": self.index, "t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
            "input": self.input, "amplitude_rad": self.amplitude_rad, "flight": dict(self.flight),
            "band_hz": list(self.band_hz), "by_hand": self.by_hand, "filled_fraction": self.filled_fraction,
            "warnings": list(self.warnings),
            "models": {m: {"params": {k: e.param_dict(k) for k in e.params},
                           "derived": e.derived.to_dict() if e.derived is not None else None,
                           "cost": e.cost, "converged": e.converged, "outputs": list(e.outputs),
                           "fit_percent": dict(e.fit_percent),
                           "noise_psd": dict(zip(e.outputs, map(float, e.noise_psd))),
                           "cifer_cost": e.cifer_cost, "cifer_cost_outputs": dict(e.cifer_cost_outputs),
                           "whiteness": {k: dict(w) for k, w in e.whiteness.items()},
                           "adequacy": {k: {**a, "adequate": bool(a["adequate"])} for k, a in e.adequacy.items()},
                           "wrong_sign": list(e.wrong_sign), "message": e.message, "on_bound": list(e.on_bound),
                           "at_limit": list(e.at_limit), "input_steps": e.settings.get("input_steps"),
                           # weighted across outputs: each parameter's shift from the per-output fit (in its ±)
                           "weighting_shift": e.settings.get("weighting_shift"),
                           "flagged": any(not is_caution(f) for f in self.flags[m]),
                           "model_inadequate": any(is_caution(f) for f in self.flags[m]), "flags": list(self.flags[m])}
                       for m, e in self.estimates.items()},
        }

    def trace(self) -> FitTrace:
        """The arrays a report draws this maneuver's fits from."""
        return FitTrace(index=self.index, omega=self.data.omega, de=self.data.de, Y=self.data.Y,
                        residuals={m: e.residuals for m, e in self.estimates.items()},
                        noise_psd={m: tuple(map(float, e.noise_psd[:2])) for m, e in self.estimates.items()},
                        history=self.history)


@dataclass(frozen=True, kw_only=True, eq=False)
class FitTrace:
    """One maneuver's transforms and each model's residuals, kept with a batch's parts so
    that the report draws its typical maneuver without identifying it again.

    Parameters
    ----------
    index : int
        The maneuver's index in its log.
    omega : (n,) array
        Angular frequencies [rad/s].
    de : (n,) complex array
        Elevator transform [rad s].
    Y : (2, n) complex array
        Transforms of alpha [rad s] and q [rad].
    residuals : mapping of model to (2, n) complex arrays
        Output residuals of each fit [as Y].
    noise_psd : mapping of model to (float, float)
        Each fit's noise density of alpha and q.
    """

    index: int
    omega: np.ndarray = field(repr=False)
    de: np.ndarray = field(repr=False)
    Y: np.ndarray = field(repr=False)
    residuals: Mapping[str, np.ndarray] = field(repr=False)
    noise_psd: Mapping[str, tuple[float, ...]] = field(repr=False)
    history: TimeHistory | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        return f"FitTrace(#{self.index}, {self.omega.size} frequencies, models {', '.join(self.residuals)})"

    @property
    def data(self) -> ManeuverData:
        return ManeuverData(omega=self.omega, de=self.de, Y=self.Y)

    def arrays(self) -> dict[str, np.ndarray]:
        """Flat named arrays for ``numpy.savez`` (``from_arrays`` reads them back)."""
        out = {f"{self.index}/omega": self.omega, f"{self.index}/de": self.de, f"{self.index}/Y": self.Y}
        for m, r in self.residuals.items():
            out[f"{self.index}/residuals/{m}"] = r
            out[f"{self.index}/noise_psd/{m}"] = np.asarray(self.noise_psd[m], float)
        if self.history is not None:
            out.update(self.history.arrays(f"{self.index}/history/"))
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], index: int) -> FitTrace:
        p = f"{index}/"
        models = [k.removeprefix(f"{p}residuals/") for k in arrays if k.startswith(f"{p}residuals/")]
        return cls(index=index, omega=arrays[f"{p}omega"], de=arrays[f"{p}de"], Y=arrays[f"{p}Y"],
                   residuals={m: arrays[f"{p}residuals/{m}"] for m in models},
                   noise_psd={m: tuple(map(float, arrays[f"{p}noise_psd/{m}"])) for m in models},
                   history=TimeHistory.from_arrays(arrays, f"{p}history/"))


@dataclass(frozen=True, kw_only=True, eq=False)
class LogResult:
    """Everything identified in one log, with provenance."""

    path: str
    sha256: str
    format: str
    maneuvers: tuple[ManeuverResult, ...]
    rejected: tuple[Rejected, ...] = ()
    warnings: tuple[str, ...] = ()
    channel_sources: Mapping[str, str] = field(default_factory=dict)
    partial: bool = False  # truncated or damaged: read up to the damage

    def __repr__(self) -> str:
        return (f"LogResult({Path(self.path).name!r}, {self.format}, {len(self.maneuvers)} maneuvers, "
                f"{len(self.rejected)} rejected)")

    def rows(self, settings_digest: str) -> list[dict[str, Any]]:
        """One row per maneuver and model, flat, for Parquet (the columns of ``schema``)."""
        return [self._row(m, model, e, settings_digest) for m in self.maneuvers for model, e in m.estimates.items()]

    def _row(self, m: ManeuverResult, model: str, e: Estimate, settings_digest: str) -> dict[str, Any]:
        c = schema
        flags = m.flags[model]
        row: dict[str, Any] = {
            c.LOG: Path(self.path).name, c.LOG_SHA256: self.sha256, c.FORMAT: self.format, c.INDEX: m.index,
            c.T_START_S: m.t_start_s, c.T_END_S: m.t_end_s, c.INPUT: m.input, c.AMPLITUDE_RAD: m.amplitude_rad,
            c.AIRSPEED_MPS: m.flight["airspeed_mps"], c.RHO_KGM3: m.flight["rho_kgm3"],
            c.ALTITUDE_M: m.flight["altitude_m"],
            c.AIRSPEED_TIME_DRIFT: strict(m.flight.get("airspeed_time_drift")),
            c.BAND_LO_HZ: m.band_hz[0], c.BAND_HI_HZ: m.band_hz[1],
            c.PARTIAL: self.partial, c.BY_HAND: m.by_hand, c.FILLED_FRACTION: m.filled_fraction,
            c.WARNINGS: "; ".join(m.warnings),
            c.MODEL: model, c.CONVERGED: e.converged, c.ON_BOUND: ",".join(e.on_bound),
            c.AT_LIMIT: ",".join(e.at_limit),
            c.FLAGGED: any(not is_caution(f) for f in flags), c.FLAGS: "; ".join(flags),
            c.MODEL_INADEQUATE: any(is_caution(f) for f in flags),
            c.COST: e.cost, c.CIFER_COST: e.cifer_cost, **quality_columns(e),
            c.FIT_ALPHA_PCT: e.fit_percent["alpha"], c.FIT_Q_PCT: e.fit_percent["q"],
            c.FIT_NZ_PCT: e.fit_percent.get("nz", float("nan")), c.OUTPUTS: ",".join(e.outputs),
            c.TOOL_VERSION: TOOL_VERSION, c.SETTINGS_SHA: settings_digest,
        }
        for k in e.params:
            row.update(c.estimate_columns(k, e.params[k], e.std[k], e.std_corrected[k]))
            if k in e.predicted:  # the geometry's value beside the fitted one (CLq)
                row[c.predicted_col(k)] = e.predicted[k]
        d = e.derived
        if d is not None:  # Z_alpha_value ... zeta_sp_std_corrected, derived_notes
            for q in QUANTITIES:
                row.update(c.estimate_columns(q, d.values[q], d.std[q], d.std_corrected[q]))
            row[c.DERIVED_NOTES] = "; ".join([*d.notes, *d.alerts])
        return row

