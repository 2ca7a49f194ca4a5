"""The settings tree's ``[estimator]`` table: the output-error fits (``model.OutputErrorEstimator``).

The largest table, with its own checks: the parameters named exist, bounds merged into the full
table so that equal behaviour hashes equally (the 4-state model's parameters only where used), a
fixed value within its bounds and never free, and what identify and ensemble fit beside ``free``
(``fitted``, ``fitted_for``). Nested in ``pipeline.settings.Settings``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Literal, get_args

from indicial.model import PAPER_FOUR
from indicial.model.estimate import BOUNDS
from indicial.model.response import ALL_OUTPUTS, PARAMETERS, PHUGOID_PARAMETERS

from .settings_file import SettingsError
from .settings_tables import positive

#: ``(parameter, (low, high))`` pairs in the order of ``model.estimate.BOUNDS``.
BoundsItems = tuple[tuple[str, tuple[float, float]], ...]

ModelName = Literal["steady", "unsteady"]
#: The timing parameters ``EstimatorOptions.timing`` may name (delays of the input and the sensors).
TIMING = ("tau_de", "tau_alpha", "tau_q")
#: The lift terms ``EstimatorOptions.lift_terms`` may name (those the accelerometer's nz pins).
LIFT_TERMS = ("CLq", "CLadot")


#: ``EstimatorOptions.noise_weighting``'s choices.
NoiseWeighting = Literal["across_outputs", "per_output"]
NOISE_WEIGHTINGS: Final = get_args(NoiseWeighting)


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
    noise_weighting : {"across_outputs", "per_output"}
        How the fit weights its residuals: by the inverse of their covariance matrix across the
        outputs per maneuver (``model.weighting``: a gust moves alpha, q and nz at once, and the
        outputs' residuals of the heavy aircraft's noisy logs are 0.8-0.95 coherent), or each
        output by its own noise density alone (``"per_output"``, the default). Across outputs the
        estimates are closer to the truth on JSBSim's fleet (84 of 108 logs within the any-aircraft
        tolerance against 71), but their narrower error bars alone covered it less often (84.2 % against
        89.2 % over 8 noise seeds, ``bench.fleet_coverage``: the 2-state model's own bias shows); so each
        fit is made per output too and its shift from that fit joins the error bars
        (``OutputErrorEstimator.with_shift``: C + d d^T), which then cover the truth in 92.9 % of the
        sound fits' pairs (90.7-94.7 %), at twice the fitting time and with more fits found model
        inadequate (36 of 199 against 10: the whitened residuals show the model's misfit sooner).
        Not the default: where the model holds, the shift is the per-output fit's noise and the
        error bars come out as wide as that fit's, wider than the estimates' own scatter (the sample
        logs, made by the unsteady model: its ensemble ratio of Cmq and CLa_t 0.48 against 1.22 and
        0.82), and the steady model's problem 2 there, the paper's, goes unfound. ``weighting_shift =
        false`` leaves the shift out: one fit, error bars that hold where the model does (the sample
        logs' unsteady ratios 0.92-1.24), and where it does not the ensemble widens them
        (``<param>_std_ensemble``).
    weighting_shift : bool
        With ``noise_weighting = "across_outputs"``, whether each fit is made per output too and its
        shift from that fit joins its error bars (above); without effect per output.
    refine_steps : bool
        Whether each step of a held elevator (a doublet's, a 3211's edges), which the log places
        only to within half its sample interval, has its time refined from the response in the
        2-state fits (``model.input_steps``), the shifts' uncertainty carried into the error bars.
    speed_lift : bool
        Whether identify takes the lift's own speed term as known from the logged airspeed
        (``model.speed_lift``: at a given alpha a slower aircraft has less lift and sinks): each
        model is fitted, the term's response at the first 2-state model's parameters taken off the
        record's alpha, q and nz, and every 2-state model fitted again to those data; not where the
        phugoid is fitted, which predicts the speed instead. The speed is the speed equation's fit to
        the logged airspeed (``pipeline.speed_time.speed_estimate``), so the sensor's noise stays out
        of the forcing; the second fit is skipped where the term could move no parameter by a tenth of
        its std (``pipeline.identify.SPEED_LIFT_GATE``). The report's time history draws the model's
        response to the elevator alone, beside the record as logged (the speed term's share not in
        it). Measured (``python -m bench.speed_lift``, the
        fleet's clean tlogs): CLde of the B747's 3211, doublet and chirp -18.9, -22.8, -18.6 -> -0.1, -3.4,
        -5.3 %, the global5000's -17, -15, -21 -> +2, +5, -9 %, the c172p's -3, -9, -4 -> +4, +4, +2 %,
        Cmq within 1.5 % either way. On the noisy logs CLde moves by about the same amounts inside
        error bars of 15-80 % of its value, and over 8 noise seeds (``bench.fleet_coverage``) the truth
        lies within two corrected std in 88.5 % (86.1-90.6) of the sound fits' pairs against 89.2 %
        without (93.2 against 93.3 % at half the input): no gain in coverage where the noise rules. (The
        speed as a running mean of the logged airspeed, as before, gave 89.9 %: its sensor noise, fed
        into the forcing, widened the error bars, and with it the ensemble no longer saw the JSBSim
        J3Cub's three maneuvers disagree.) Off by default: it adds a fit wherever the log has an
        airspeed, and the fleet's noisy logs gain nothing; on logs as clean as a flight-test
        installation's it takes the heavy aircraft's CLde from -15..-23 % to within 5-9 %.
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
    refine_steps: bool = True
    noise_weighting: NoiseWeighting = "per_output"
    speed_lift: bool = False
    weighting_shift: bool = True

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
        positive(self, "max_iter", "tol", "noise_passes")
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
        if self.noise_weighting not in NOISE_WEIGHTINGS:
            raise SettingsError(f"noise_weighting={self.noise_weighting!r} must be one of "
                                f"{', '.join(NOISE_WEIGHTINGS)}")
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
