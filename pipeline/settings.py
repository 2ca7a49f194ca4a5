"""One settings object for everything that shapes a result, hashed whole to key stored results.

Every choice between a log and its statistics lives here, in nested frozen tables
(detection, records, band, estimator, ensemble, diagnose, topic map), with the defaults the
tool has always used. ``Settings.digest(aircraft)`` hashes all of it together with the
aircraft and the tool version: the batch runner keys its finished parts by that digest, so a
rerun after changing *any* option recomputes instead of reusing stale parts.

``Settings.from_toml(path)`` reads the same tree from a file (``--settings FILE.toml``)::

    [band]
    max_hz = 2.0

    [estimator]
    models = ["unsteady"]
    tol = 1e-9

    [estimator.bounds]
    tau_de = [0.0, 0.2]     # merged into the default table

    [detection]
    activity_k = 6.0

    [hand]
    force = true            # keep maneuvers that fail vetting, their reasons as warnings

    [topic_map.q]
    topic = "/my_robot/imu"
    field = "angular_velocity.y"
    scale = -1.0
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

from indicial.ingest.signals import DetectionOptions
from indicial.model import EFFECTS, PAPER_FOUR, Aircraft
from indicial.model.estimate import BOUNDS
from indicial.model.response import ALL_OUTPUTS, PARAMETERS, PHUGOID_OUTPUTS, PHUGOID_PARAMETERS

from indicial import __version__

from .settings_file import SettingsError, read_settings, settings_toml
from .topic_map import TopicMapItems

TOOL_VERSION = __version__

#: ``(parameter, (low, high))`` pairs in the order of ``model.estimate.BOUNDS``.
BoundsItems = tuple[tuple[str, tuple[float, float]], ...]

ModelName = Literal["steady", "unsteady"]
#: The timing parameters ``EstimatorOptions.timing`` may name (delays of the input and the sensors).
TIMING = ("tau_de", "tau_alpha", "tau_q")
#: The lift terms ``EstimatorOptions.lift_terms`` may name (those the accelerometer's nz pins).
LIFT_TERMS = ("CLq", "CLadot")
TrimMode = Literal["endpoints", "mean", "linear"]
Interpolation = Literal["linear", "pchip", "makima", "cubic"]


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        if not getattr(obj, name) > 0:
            raise SettingsError(f"{name}={getattr(obj, name)!r} must be positive")


@dataclass(frozen=True, kw_only=True)
class RecordOptions:
    """How a detected maneuver becomes an analysis record.

    Parameters
    ----------
    rate_hz : float
        Common grid the channels are resampled to [Hz].
    interpolation : {"makima", "pchip", "linear", "cubic"}
        ``ingest.signals.resample``'s interpolant.
    max_gap_s : float or None
        A record never spans a gap longer than this in alpha, q or de [s]: it is cut to the
        stretch that holds the input, or rejected with the gap in its reason. None: three
        sample intervals of the slowest of the three. Shorter gaps are bridged by a straight
        line and reported as the record's ``filled_fraction``.
    lead_s : float
        Quiet trim kept before the input [s]: the trim removal averages the first and last
        ``trim_end_s`` of the record, which must not reach into the input.
    max_record_s : float
        Longest record [s]. After the input a record keeps the log's data until the next
        maneuver, a gap or this length, whichever comes first: the quiet response after the
        input gives the low-frequency lines (1/T) a slow aircraft's short period needs, and
        on the JSBSim fleet longer records fit better (J3Cub 3211, M_q: 4.8 s +32 %, 7.8 s
        +8 %, 12.3 s -2 %). What it costs: quiet data adds lines of noise, so a weak model
        error spreads over more lines and is harder to locate in one band (diagnose).
    neighbour_margin_s : float
        A record ends this long before the next maneuver's window starts [s].
    min_samples : int
        Records with fewer samples are rejected as too short to identify [-].
    trim_mode : {"endpoints", "mean", "linear"}
        Trim removal before the Fourier transform (``ingest.signals.remove_trim``).
    trim_end_s : float
        Length of each end averaged by the ``"endpoints"`` trim removal [s].
    """

    rate_hz: float = 50.0
    interpolation: Interpolation = "makima"
    max_gap_s: float | None = None
    lead_s: float = 1.5
    max_record_s: float = 60.0
    neighbour_margin_s: float = 0.25
    min_samples: int = 20
    trim_mode: TrimMode = "endpoints"
    trim_end_s: float = 0.5

    def __post_init__(self) -> None:
        _positive(self, "rate_hz", "max_record_s", "min_samples", "trim_end_s")
        if self.max_gap_s is not None and not self.max_gap_s > 0:
            raise SettingsError(f"max_gap_s={self.max_gap_s!r} must be positive [s] (or left out for the default)")
        if self.lead_s < 0 or self.neighbour_margin_s < 0:
            raise SettingsError(f"lead_s={self.lead_s!r} and neighbour_margin_s={self.neighbour_margin_s!r} "
                                "must not be negative")


@dataclass(frozen=True, kw_only=True)
class BandOptions:
    """The frequency band of each maneuver.

    Parameters
    ----------
    fixed_hz : (float, float) or None
        A fixed band [Hz]; None picks it per maneuver from the input power.
    max_hz : float
        Upper limit of an automatic band [Hz]: above about 2.5 Hz the autopilots' alpha
        (10-20 Hz) and the short period's response carry little.
    search_min_hz : float
        Lowest frequency of the grid the band is searched on [Hz].
    search_points : int
        Points of that grid, from ``search_min_hz`` to ``max_hz`` [-].
    min_power_fraction : float
        Input power floor relative to its peak [-] (``ingest.signals.auto_band``).
    min_cycles : float
        Lowest usable frequency in cycles per record [-]: f >= min_cycles / T.
    bridge_cells : float
        Dips in the input power narrower than this many resolution cells 1/T are bridged
        (the gaps between a multisine's lines) [-].
    min_freqs_per_param : int
        A band must hold at least this many frequencies per free parameter [-].
    """

    fixed_hz: tuple[float, float] | None = None
    max_hz: float = 2.5
    search_min_hz: float = 0.02
    search_points: int = 400
    min_power_fraction: float = 0.05
    min_cycles: float = 2.0
    bridge_cells: float = 2.0
    min_freqs_per_param: int = 2

    def __post_init__(self) -> None:
        _positive(self, "max_hz", "search_min_hz", "min_cycles", "bridge_cells", "min_freqs_per_param")
        if self.search_points < 2:
            raise SettingsError(f"search_points={self.search_points!r} must be at least 2")
        if not 0 < self.min_power_fraction < 1:
            raise SettingsError(f"min_power_fraction={self.min_power_fraction!r} must lie in (0, 1)")
        if self.fixed_hz is not None:
            object.__setattr__(self, "fixed_hz", tuple(map(float, self.fixed_hz)))
            if not 0 <= self.fixed_hz[0] < self.fixed_hz[1]:
                raise SettingsError(f"fixed_hz={self.fixed_hz!r} must be (low, high) with 0 <= low < high [Hz]")


@dataclass(frozen=True, kw_only=True)
class EstimatorOptions:
    """The output-error fits (``model.OutputErrorEstimator``).

    Parameters
    ----------
    models : tuple of {"steady", "unsteady"}
        Which models to fit; the last one is the report's typical-maneuver model.
    free : tuple of str
        Parameters to estimate.
    bounds : tuple of (name, (low, high))
        Physical bounds per parameter, in its unit; those not given keep
        ``model.estimate.BOUNDS`` (the tuple always holds every parameter, in that order).
    max_iter : int
        Levenberg-Marquardt iterations [-].
    tol : float
        Relative convergence tolerance on the cost [-].
    correction_lags : int or None
        Bartlett lags of the coloured-residual correction; None: the estimator's rule.
    noise_passes : int
        Passes that re-estimate the output noise weights [-].
    fixed : tuple of (name, value)
        Parameters held at a value instead of the aircraft's nominal one (``--fix NAME=VALUE``),
        in the parameter's unit; a fixed parameter is never free.
    min_fit_percent : float
        A fit whose percent fit of alpha or q (``Estimate.fit_percent``) is below this is
        flagged, like one on a bound or not converged [%].
    timing : tuple of str
        Timing parameters estimated in every identify and ensemble fit beside ``free``: by
        default the delay of the logged elevator behind the surface, ``tau_de`` (a servo
        output held between loop ticks and followed by the surface 10-40 ms later is how
        autopilots log it; unmodelled, 10 ms costs some 9 % of a doublet's Cmq). A fixed
        parameter (``--fix tau_de=0``) is not estimated; ``timing = []`` turns it off.
        Diagnose's base model leaves it out: there a delay is a candidate effect to name.
    max_cifer_cost : float
        A fit whose CIFER cost J of alpha/de or q/de (``Estimate.cifer_cost_outputs``,
        ``model.fit_quality``) is above this is flagged; 100 is CIFER's guideline for a good
        fit [-].
    whiteness_alpha : float
        A fit whose residuals of alpha or q fail the whiteness test (``Estimate.whiteness``)
        at this level (p below it) is flagged: structure the model misses. Each output is
        tested, so a sound fit is flagged at about twice this rate [-]; 0 turns it off.
    adequacy_alpha : float
        A fit is flagged ``model inadequate`` where an output's residual, in one of three bands
        of its frequencies, lies above 1.5 x the noise the data hold (``Estimate.adequacy``, the
        discrepancy workflow's measure) and significantly so at this level (Bonferroni over the
        bands and outputs): the model misses what the data hold, so its error bars, which
        assume it does not, do not hold [-]; 0 turns it off.
    outputs : tuple of str
        The outputs identify and ensemble fit where the log has them: alpha and q always, and
        ``"nz"``, the accelerometer's normal specific force (``model.response``), where the log
        holds it at a rate the band allows (the rule of alpha and q). Each is weighted by its
        own noise density. ``["alpha", "q"]`` fits as before nz was added; diagnose and design
        stay on alpha and q. ``"airspeed"`` and ``"theta"`` are fitted only by a model with the
        phugoid coupling (``--with phugoid`` adds them).
    lift_terms : tuple of str
        Lift terms estimated beside ``fitted`` where the fit has nz: the accelerometer measures
        the lift itself, which pins them, where alpha alone leaves them to trade with CLde. By
        default CLq, the tail's lift due to pitch rate (0 in the paper's Eq. 18; a light
        aircraft's is 3-8): held at 0, it leaves CLde 40-60 % low on JSBSim's c172p (whose CLq is
        5.5; fitted: 6.2 +- 1.0 from a 3211, and CLde within its error bar). Where nz is not
        fitted they stay at the paper's 0 (alpha alone gives CLq +- 6). A term free or fixed
        already keeps that role; ``lift_terms = []`` turns it off.
    """

    models: tuple[ModelName, ...] = ("steady", "unsteady")
    free: tuple[str, ...] = PAPER_FOUR
    bounds: BoundsItems = tuple((k, v) for k, v in BOUNDS.items() if k not in PHUGOID_PARAMETERS)
    max_iter: int = 60
    tol: float = 1e-10
    correction_lags: int | None = None
    noise_passes: int = 3
    fixed: tuple[tuple[str, float], ...] = ()
    min_fit_percent: float = 50.0
    timing: tuple[str, ...] = ("tau_de",)
    max_cifer_cost: float = 100.0
    whiteness_alpha: float = 0.001
    adequacy_alpha: float = 0.01
    outputs: tuple[str, ...] = ("alpha", "q", "nz")
    lift_terms: tuple[str, ...] = ("CLq",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "models", tuple(self.models))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        if not {"alpha", "q"} <= set(self.outputs) or not set(self.outputs) <= set(ALL_OUTPUTS):
            raise SettingsError(f"outputs={list(self.outputs)!r} must hold alpha and q, and may add "
                                "nz, airspeed, theta")
        object.__setattr__(self, "free", tuple(self.free))
        object.__setattr__(self, "timing", tuple(self.timing))
        object.__setattr__(self, "lift_terms", tuple(self.lift_terms))
        if any(p not in LIFT_TERMS for p in self.lift_terms):
            raise SettingsError(f"lift_terms={list(self.lift_terms)!r}: lift terms are {', '.join(LIFT_TERMS)}")
        if any(p not in TIMING for p in self.timing):
            raise SettingsError(f"timing={list(self.timing)!r}: timing parameters are {', '.join(TIMING)}")
        if not self.models or any(m not in ("steady", "unsteady") for m in self.models):
            raise SettingsError(f"models={list(self.models)!r} must name steady and/or unsteady")
        if not self.free:
            raise SettingsError(f"free=[] must name at least one parameter to fit; parameters are "
                                f"{', '.join(PARAMETERS)}")
        unknown = [p for p in (*self.free, *dict(self.bounds)) if p not in PARAMETERS]
        if unknown:
            raise SettingsError(f"unknown parameters {unknown}; parameters are {', '.join(PARAMETERS)}")
        # Merged into the full table, so that equal behaviour gives an equal hash. The 4-state model's
        # parameters join it only where they are fitted, fixed or given: a 2-state tree hashes as before them.
        given = {k: (float(lo), float(hi)) for k, (lo, hi) in self.bounds}
        used = {*self.free, *self.timing, *(str(k) for k, _ in self.fixed), *given}
        table = {k: v for k, v in BOUNDS.items() if k not in PHUGOID_PARAMETERS or k in used}
        object.__setattr__(self, "bounds", tuple({**table, **given}.items()))
        for name, (lo, hi) in self.bounds:
            if not lo < hi:
                raise SettingsError(f"bounds of {name} ({lo}, {hi}) must have low < high")
        _positive(self, "max_iter", "tol", "noise_passes")
        if self.correction_lags is not None and self.correction_lags < 0:
            raise SettingsError(f"correction_lags={self.correction_lags!r} must not be negative")
        fixed = tuple(sorted((str(k), float(v)) for k, v in self.fixed))  # sorted: equal behaviour, equal hash
        object.__setattr__(self, "fixed", fixed)
        bounds = dict(self.bounds)
        for name, value in fixed:
            if name not in PARAMETERS:
                raise SettingsError(f"fixed {name}: unknown parameter; parameters are {', '.join(PARAMETERS)}")
            lo, hi = bounds[name]
            if not lo <= value <= hi:
                raise SettingsError(f"fixed {name}={value:g}: outside its bounds {lo:g} to {hi:g} "
                                    f"[{PARAMETERS[name][0]}]")
            if name in self.free:
                raise SettingsError(f"{name} is both free and fixed; give it one role")
        if not 0 <= self.min_fit_percent < 100:
            raise SettingsError(f"min_fit_percent={self.min_fit_percent!r} must lie in [0, 100) [%]")
        if not self.max_cifer_cost > 0:  # NaN too
            raise SettingsError(f"max_cifer_cost={self.max_cifer_cost!r} must be positive (100: CIFER's guideline)")
        if not 0 <= self.whiteness_alpha < 1:
            raise SettingsError(f"whiteness_alpha={self.whiteness_alpha!r} must lie in [0, 1) (0: no whiteness flag)")
        if not 0 <= self.adequacy_alpha < 1:
            raise SettingsError(f"adequacy_alpha={self.adequacy_alpha!r} must lie in [0, 1) (0: no adequacy flag)")

    @property
    def fitted(self) -> tuple[str, ...]:
        """What identify and ensemble estimate: ``free``, then the ``timing`` parameters that are
        neither free already nor fixed."""
        return self.free + self._beside(self.free, self.timing)

    def _beside(self, taken: tuple[str, ...], extra: tuple[str, ...]) -> tuple[str, ...]:
        """``extra``'s parameters that are neither in ``taken`` nor fixed: those estimated beside them."""
        fixed = dict(self.fixed)
        return tuple(p for p in extra if p not in taken and p not in fixed)

    def fitted_for(self, outputs: Sequence[str]) -> tuple[str, ...]:
        """What a fit to these outputs estimates: ``fitted``, and the ``lift_terms`` (neither free nor
        fixed) where nz is among them and among the settings' outputs."""
        fitted = self.fitted
        if "nz" not in outputs or "nz" not in self.outputs:
            return fitted
        return fitted + self._beside(fitted, self.lift_terms)

    @property
    def bounds_dict(self) -> dict[str, tuple[float, float]]:
        return dict(self.bounds)


@dataclass(frozen=True, kw_only=True)
class EnsembleOptions:
    """The ensemble's statistics (``pipeline.ensemble_stats``).

    Parameters
    ----------
    alpha : float
        Test level of the verdicts "present" [-].
    ratio_level : float
        Confidence level of the ensemble / reported std ratio's interval [-].
    speed_bin_mps : float
        Width of the airspeed bins that make the flight-condition groups [m/s].
    keep_flagged : bool
        Keep flagged fits (on a bound, not converged, percent fit below
        ``estimator.min_fit_percent``) in the statistics; by default they are left out and
        counted in the summary (``--keep-flagged``).
    """

    alpha: float = 0.01
    ratio_level: float = 0.95
    speed_bin_mps: float = 3.0
    keep_flagged: bool = False

    def __post_init__(self) -> None:
        _positive(self, "speed_bin_mps")
        for name in ("alpha", "ratio_level"):
            if not 0 < getattr(self, name) < 1:
                raise SettingsError(f"{name}={getattr(self, name)!r} must lie in (0, 1)")


@dataclass(frozen=True, kw_only=True)
class DiagnoseOptions:
    """The discrepancy workflow (``model.diagnose``).

    Parameters
    ----------
    alpha : float
        Significance of an added effect, before the Bonferroni correction [-].
    adequate_within : float
        The named model is adequate when its misfit is within this many times the noise in
        every output and band [-] (1 is noise only; the noise estimate is good to some 20 %).
    speed_share : float
        A maneuver whose slow airspeed change carries this share of its lift change or more
        (2 dU/U CL0 against CLa dalpha, the lift equation's two terms) brings the lines down to the
        phugoid into the diagnosis [-]; default 0.05. The 2-state model's band floor keeps them out,
        so the coupling to speed, which biases the short-period fit, would never be seen there.
    """

    alpha: float = 0.01
    adequate_within: float = 1.5
    speed_share: float = 0.05

    def __post_init__(self) -> None:
        if not 0 < self.alpha < 1:
            raise SettingsError(f"alpha={self.alpha!r} must lie in (0, 1)")
        if not 1 <= self.adequate_within < 100:  # below 1 would ask a model to beat the noise
            raise SettingsError(f"adequate_within={self.adequate_within!r} must lie in [1, 100)")
        if not self.speed_share > 0:
            raise SettingsError(f"speed_share={self.speed_share!r} must be positive")


#: A hand window as the settings keep it: (log path, start, end [s], input label or "", where it was
#: given, clock: "first" for seconds from the log's first sample, "log" for seconds on the log's own
#: clock). ``pipeline.windows.HandWindow`` is its object.
WindowItem = tuple[str, float, float, str, str, str]


@dataclass(frozen=True, kw_only=True)
class HandOptions:
    """Maneuvers by hand: windows given instead of detection, and vetting overruled.

    Parameters
    ----------
    windows : tuple of (log, t_start_s, t_end_s, label, origin, clock)
        Hand windows (``--window``, ``--windows FILE.csv``; see ``pipeline.windows``): for a
        log named here they replace detection. Times in seconds from the log's first sample,
        as inspect prints them (clock "first", the default of an item without one), or on the
        log's own clock (clock "log": TimeUS, time_boot_ms, the ULog timestamp, in seconds).
    force : bool
        Keep maneuvers that fail vetting; the reasons become warnings on their results.
    """

    windows: tuple[WindowItem, ...] = ()
    force: bool = False

    def __post_init__(self) -> None:
        items = tuple((str(w[0]), float(w[1]), float(w[2]), str(w[3]), str(w[4]), str(w[5]) if len(w) > 5 else "first")
                      for w in self.windows)
        object.__setattr__(self, "windows", tuple(sorted(items)))
        for log, a, b, _, origin, clock in items:
            if not b > a:
                raise SettingsError(f"window {a:g}:{b:g} of {log} ({origin}) must have end > start")
            if clock not in ("first", "log"):
                raise SettingsError(f"window {a:g}:{b:g} of {log} ({origin}): clock {clock!r}; allowed: first, log")


class SettingsLogError(SettingsError):
    """A setting that one log cannot honour (a hand window outside it, a band above its Nyquist
    frequency): a usage error, one line naming the log, the option and what is allowed."""


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Every option from a log to its statistics; hashed whole into every result's provenance.

    Parameters
    ----------
    detection : ingest.signals.DetectionOptions
        Maneuver detection thresholds.
    records : RecordOptions
        Resampling and analysis records.
    band : BandOptions
        Frequency band of each maneuver.
    estimator : EstimatorOptions
        Models, free parameters and the fit.
    ensemble : EnsembleOptions
        Ensemble statistics.
    diagnose : DiagnoseOptions
        The discrepancy workflow.
    hand : HandOptions
        Windows by hand and ``force``.
    topic_map : tuple
        Where an MCAP recording keeps channels the presets do not know, as sorted
        ``(canonical, ((key, value), ...))`` pairs (``pipeline.topic_map.load_topic_map``).
    """

    detection: DetectionOptions = field(default_factory=DetectionOptions)
    records: RecordOptions = field(default_factory=RecordOptions)
    band: BandOptions = field(default_factory=BandOptions)
    estimator: EstimatorOptions = field(default_factory=EstimatorOptions)
    ensemble: EnsembleOptions = field(default_factory=EnsembleOptions)
    diagnose: DiagnoseOptions = field(default_factory=DiagnoseOptions)
    hand: HandOptions = field(default_factory=HandOptions)
    topic_map: TopicMapItems = ()

    def __repr__(self) -> str:  # what differs from the defaults, not the whole tree
        changed = []
        for table in fields(self):
            if table.name == "topic_map":
                continue
            mine, default = getattr(self, table.name), getattr(Settings(), table.name)
            for f in fields(mine):
                v, d = getattr(mine, f.name), getattr(default, f.name)
                if f.name == "bounds":
                    changed += [f"{table.name}.bounds.{k}={b}" for k, b in v if dict(d)[k] != b]
                elif v != d:
                    changed.append(f"{table.name}.{f.name}={v!r}")
        if self.topic_map:
            changed.append(f"topic_map={', '.join(name for name, _ in self.topic_map)}")
        return f"Settings({', '.join(changed) or 'defaults'})"

    @property
    def topic_map_dict(self) -> dict[str, dict[str, Any]]:
        return {name: dict(items) for name, items in self.topic_map}

    @classmethod
    def from_toml(cls, path: str | Path) -> Settings:
        """Read a settings file; unknown keys and wrong types raise SettingsError naming file and key."""
        return read_settings(cls, Path(path))

    def to_toml(self) -> str:
        """This tree as TOML text that ``from_toml`` reads back to an equal object."""
        return settings_toml(self)

    def to_dict(self) -> dict[str, Any]:
        """Every option, nested (JSON-ready)."""
        return json.loads(json.dumps(asdict(self), default=str))

    def with_models(self, models: tuple[ModelName, ...]) -> Settings:
        return replace(self, estimator=replace(self.estimator, models=models))

    def with_effects(self, names: tuple[str, ...]) -> Settings:
        """The estimator's free parameters plus those of effects ``names`` (``--with EFFECT``).

        They join ``estimator.free``, so the hash, the JSON, the Parquet rows and the
        ensemble's statistics all carry them; an effect already free adds nothing.
        """
        unknown = [n for n in names if n not in EFFECTS]
        if unknown:
            raise SettingsError(f"--with {unknown[0]}: unknown effect; effects are {', '.join(EFFECTS)}")
        free = list(self.estimator.free)
        for n in names:
            free += [p for p in EFFECTS[n].params if p not in free]
        outputs = self.estimator.outputs
        if "phugoid" in names:  # the 4-state model predicts the speed and the attitude: fit them too
            outputs = (*outputs, *(o for o in PHUGOID_OUTPUTS if o not in outputs))
        return replace(self, estimator=replace(self.estimator, free=tuple(free), outputs=outputs))

    def with_free(self, names: tuple[str, ...]) -> Settings:
        """These parameters free instead of the settings' (``--free``); unknown names list the allowed."""
        unknown = [n for n in names if n not in PARAMETERS]
        if unknown or not names:
            raise SettingsError(f"--free {','.join(names)}: unknown parameter {unknown[0] if unknown else '(none)'}; "
                                f"allowed: {', '.join(PARAMETERS)}")
        return replace(self, estimator=replace(self.estimator, free=tuple(dict.fromkeys(names))))

    def with_fixed(self, values: dict[str, float]) -> Settings:
        """Parameters held at values (``--fix NAME=VALUE``): taken out of ``free`` and fixed."""
        free = tuple(p for p in self.estimator.free if p not in values)
        if not free:
            raise SettingsError(f"--fix {','.join(values)}: nothing would be left free; "
                                f"free at least one of {', '.join(self.estimator.free)}")
        fixed = {**dict(self.estimator.fixed), **values}
        return replace(self, estimator=replace(self.estimator, free=free, fixed=tuple(fixed.items())))

    def with_band(self, band_hz: tuple[float, float] | None) -> Settings:
        """A fixed band [Hz] for every maneuver (``--band LO:HI``)."""
        return replace(self, band=replace(self.band, fixed_hz=band_hz))

    def with_hand(self, windows: tuple[WindowItem, ...] | None = None, force: bool | None = None) -> Settings:
        """Hand windows and/or ``force`` on top of the settings'."""
        h = self.hand
        return replace(self, hand=HandOptions(windows=h.windows if windows is None else windows,
                                              force=h.force if force is None else force))

    def with_keep_flagged(self, keep: bool) -> Settings:
        return replace(self, ensemble=replace(self.ensemble, keep_flagged=keep))

    def with_topic_map(self, topic_map: TopicMapItems) -> Settings:
        return replace(self, topic_map=topic_map)

    def digest(self, aircraft: Aircraft) -> str:
        """Hash of all these settings, the aircraft and the tool version (provenance and resume key)."""
        doc = {"settings": self.to_dict(), "aircraft": aircraft.to_dict(), "version": TOOL_VERSION}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]
