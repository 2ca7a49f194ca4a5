"""Identify every maneuver of a log with each model.

log file -> maneuver records (``extract``) -> Fourier transforms on each record's own grid
(``transform``) -> output-error fits at the maneuver's flight condition.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Final

import numpy as np
from indicial.ingest.channels import REQUIRED
from indicial.ingest.errors import IngestError
from indicial.model import Aircraft, Estimate, ManeuverData, OutputErrorEstimator
from indicial.model.aircraft import lanchester_rad_s

from .extract import extract_log
from .history import fitted_history
from .results import LogResult, ManeuverResult, Rejected, flags_for
from .settings import Settings
from .settings_estimator import ModelName
from .transform import TransformedRecord, transform_record


def estimator(aircraft: Aircraft, model: ModelName, settings: Settings,
              outputs: Sequence[str] = ("alpha", "q"), *, across: bool | None = None) -> OutputErrorEstimator:
    """The output-error estimator the settings describe, for one model at one flight condition and data
    carrying ``outputs`` (nz frees the settings' lift terms: ``EstimatorOptions.fitted_for``); ``across``
    overrides the settings' noise weighting (True: across outputs)."""
    opts = settings.estimator
    if across is None:
        across = opts.noise_weighting == "across_outputs"
    return OutputErrorEstimator(aircraft, model=model, free=opts.fitted_for(outputs), fixed=dict(opts.fixed),
                                bounds=opts.bounds_dict, outputs=opts.outputs,
                                max_iter=opts.max_iter, tol=opts.tol, correction_lags=opts.correction_lags,
                                noise_passes=opts.noise_passes, across_outputs=across)


#: The lift's speed term is fitted again only where taking it off could move some free parameter by a
#: tenth of its standard deviation or more (``speed_lift_reach``): below that the second fit would
#: return the first's numbers within their own noise, at twice the time (a short maneuver of a fast
#: aircraft, whose speed barely moves).
SPEED_LIFT_GATE: Final = 0.1


def speed_lift_reach(est: Estimate, before: ManeuverData, after: ManeuverData) -> float:
    """The most that fitting ``after`` instead of ``before`` (the same record less the lift's speed term)
    can move any of ``est``'s free parameters, in units of its conventional std, to first order.

    The Gauss-Newton step to the changed data dY is dtheta = F^-1 J^T W dY, and its Mahalanobis length
    dtheta^T F dtheta = dY^T W J F^-1 J^T W dY is a projection of dY, so no longer than dY^T W dY; each
    |dtheta_i| / sigma_i is at most that length (Cauchy-Schwarz). With each complex line's real and
    imaginary parts of variance S / 2 (S the output's ``noise_psd``), dY^T W dY = 2 sum |dY|^2 / S over the
    fitted outputs' lines: a bound that needs no Jacobian."""
    S = np.asarray(est.noise_psd, dtype=float)
    if not np.all(S > 0):
        return float("inf")  # cannot bound it: fit again
    dY = after.rows(est.outputs) - before.rows(est.outputs)
    return float(np.sqrt(2.0 * np.sum(np.abs(dY) ** 2 / S[:, None])))


def fit_record(rec: TransformedRecord, aircraft: Aircraft, settings: Settings) -> ManeuverResult:
    """Every model of the settings fitted to one transformed record."""
    ac = rec.aircraft_at(aircraft)
    estimators = {mod: estimator(ac, mod, settings, rec.data.outputs) for mod in settings.estimator.models}
    estimates: dict[str, Estimate] = {mod: est.fit(rec.data) for mod, est in estimators.items()}
    r = rec.record
    # Each model's whole parameter set as its fit used it: the estimator's base (nominal and fixed
    # values) with the estimates in place, so the time history shows exactly the fitted model.
    params: dict[str, dict[str, float]] = {mod: {**est.base, **estimates[mod].params}
                                           for mod, est in estimators.items()}
    data = rec.data
    # Once more with the lift's speed term taken off, at the first 2-state model's parameters: one record
    # less one response, so that every model's residuals and the stored transforms are of the same data.
    opts = settings.estimator
    two = [mod for mod, est in estimators.items() if not est.four]  # the 4-state model predicts the speed
    if opts.speed_lift and two:
        again = transform_record(r, aircraft, settings, speed_lift=params[two[0]])
        if not isinstance(again, Rejected) and max(speed_lift_reach(estimates[m], rec.data, again.data)
                                                   for m in two) >= SPEED_LIFT_GATE:
            data = again.data
            for mod in two:
                estimates[mod] = estimators[mod].fit(data)
                params[mod] = {**estimators[mod].base, **estimates[mod].params}
    if opts.noise_weighting == "across_outputs" and opts.weighting_shift:
        # The narrower error bars of the weighting across outputs hold only where the model does; the
        # same data weighted per output measure what they leave out (``OutputErrorEstimator.with_shift``).
        for mod, est in estimators.items():
            per_output = estimator(ac, mod, settings, data.outputs, across=False).fit(data)
            estimates[mod] = est.with_shift(estimates[mod], per_output)
    # What the numbers are conditional on, said with them (the record's own warnings first).
    warnings = r.warnings + _lift_held(rec, estimates, params) + _phugoid_near(rec, estimates)
    # The history on the clock the outputs use (seconds from the log's first sample).
    history = fitted_history(r.time_s - r.time_s[0] + r.t_start_s, r.values, ac, params,
                             trim_mode=settings.records.trim_mode,
                             trim_end_s=settings.records.trim_end_s)
    return ManeuverResult(index=r.index, t_start_s=r.t_start_s, t_end_s=r.t_end_s, input=r.input,
                          amplitude_rad=r.amplitude_rad, flight=rec.flight, band_hz=rec.band_hz,
                          estimates=estimates, data=data,
                          flags={m: flags_for(e, settings) for m, e in estimates.items()},
                          warnings=warnings, by_hand=r.by_hand, history=history,
                          filled_fraction=r.filled_fraction)


#: Said on a fit that holds CLq at 0 without the accelerometer: the number CLde is then conditional on.
LIFT_HELD = ("CLq held at 0 (no accelerometer nz in the fit): alpha alone hardly tells the pitch rate's lift "
             "from the elevator's, so CLde takes up both (on JSBSim's c172p, whose CLq is 5.5, it came out 55 % low); "
             "a log with the IMU's z acceleration, or --with CLq, separates them")


def _lift_held(rec: TransformedRecord, estimates: dict[str, Estimate], params: dict[str, dict[str, float]]
               ) -> tuple[str, ...]:
    """``LIFT_HELD`` where a model's fit has no nz and holds CLq at 0 (the paper's Eq. 18): alpha alone
    hardly tells the lift of q from that of the elevator, so CLde is the sum's share."""
    if "nz" in rec.data.outputs:
        return ()
    held = any("CLq" not in e.params and params[m].get("CLq", 0.0) == 0.0 for m, e in estimates.items())
    return (LIFT_HELD,) if held else ()


#: The 2-state model's truncation of the phugoid over 0.5-2 omega_sp is about this times
#: (omega_ph / omega_sp)^2 on JSBSim's fleet (testbed.jsbsim_fleet.truncation against the whole
#: longitudinal linearisation, omega_ph Lanchester's: the MD11 5.9 % at a ratio omega_sp / omega_ph of
#: 7.4 (3 / 7.4^2 = 5.5 %), the B747 1.1 % at 15 (1.3 %), the c172p 0.9 % at 18 (0.9 %), the J3Cub 0.7 %
#: at 17 (1.0 %); docs/FLEET.md) [-].
TRUNCATION_PER_RATIO2: Final = 3.0
#: Said where that estimate reaches this share of the response [-]: a bias of the derivatives beyond
#: their error bars on a log that holds the data to see it (the MD11's clean 3211: M_q +9 %).
TRUNCATION_SAID: Final = 0.025
#: The words of that note that say what it is (``testbed.jsbsim_fleet`` reads them).
PHUGOID_NEAR: Final = "times the phugoid's frequency"


def _phugoid_near(rec: TransformedRecord, estimates: dict[str, Estimate]) -> tuple[str, ...]:
    """Where a 2-state fit's short period lies close to the phugoid (Lanchester's sqrt(2) g / U at the
    record's airspeed), the share of the response the 2-state model leaves out, as the fleet measured it."""
    omega_ph = lanchester_rad_s(rec.flight["airspeed_mps"])
    out = []
    for model, e in estimates.items():
        if e.derived is None or "k_phugoid" in e.params:  # the 4-state model fits the coupling
            continue
        w = e.derived.values.get("omega_sp_rad_s", float("nan"))
        share = TRUNCATION_PER_RATIO2 * (omega_ph / w) ** 2 if w > 0 else float("nan")
        if share >= TRUNCATION_SAID:
            out.append(f"{model}: the short period ({w:.3g} rad/s) is only {w / omega_ph:.1f} {PHUGOID_NEAR} "
                       f"(Lanchester, sqrt(2) g / U = {omega_ph:.3g} rad/s): the 2-state model leaves out "
                       f"about {100 * share:.0f} % of the response near the short period (3 (omega_ph / omega_sp)^2 "
                       "on JSBSim's fleet), a bias its error bars do not hold; --with phugoid puts the coupling in "
                       "the model")
    return tuple(out)


def identify_log(path: str | Path, aircraft: Aircraft, settings: Settings | None = None) -> LogResult:
    """Identify every accepted maneuver of one log with the settings' models."""
    settings = settings or Settings()
    ext = extract_log(path, aircraft, settings)
    # Every fit needs alpha, q and de on the grid: one resolved but unusable (alpha all NaN) is said.
    for name in REQUIRED:
        if name not in ext.grid.values:
            said = next((c for c in ext.checks if c.startswith(name)), "no usable samples")
            raise IngestError(path, f"cannot be identified: {said}")
    results: list[ManeuverResult] = []
    rejected: list[Rejected] = []
    for record in ext.records:
        rec = transform_record(record, aircraft, settings)
        if isinstance(rec, Rejected):
            rejected.append(rec)
        else:
            results.append(fit_record(rec, aircraft, settings))
    return LogResult(path=str(path), sha256=ext.sha256, format=ext.format, maneuvers=tuple(results),
                     rejected=tuple(rejected), warnings=ext.warnings,
                     channel_sources={k: c.source for k, c in ext.channels.items()}, partial=ext.partial)

