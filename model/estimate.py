"""Frequency-domain output-error estimation with honest uncertainty.

Data are ``Y(w) ~ H(w, theta) U(w)`` with Y the measured outputs (alpha, q) and U the input:

- ``ManeuverData``: Fourier coefficients of alpha, q and de of one maneuver (U = de(w)).
  The output noise spectral densities S_jj are estimated from the residuals, and the fit is
  repeated until they settle (Morelli's frequency-domain output error).
- a frequency response (``ingest.signals.FrequencyResponse``, or anything shaped like it:
  ``measurements.FrequencyResponseLike``) of alpha and q to de (U = 1), the paper's route
  through its Fig. 5, weighted by coherence when it is given.

The cost is J = sum_k v_k^H W v_k with v = Y - H U and W = diag(1/S_jj), or, ``across_outputs``, the
inverse of the residuals' covariance matrix across the outputs (``model.weighting``). Minimised by
Levenberg-Marquardt with the analytic Jacobian of ``model.response`` from an equation-error
(linear regression) start, so no hand-tuned initial guess is needed.

Uncertainty: the conventional Cramer-Rao covariance M^{-1} and the sandwich M^{-1} B M^{-1} corrected
for coloured residuals (``model.covariance``). The 4-state model's record transients are solved for at
every step by variable projection (``model.transients``). The result is an ``Estimate``
(``model.estimate_result``). This module is the fit: the estimator, its start, its steps, its bounds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from types import MappingProxyType
from typing import Any, Final, NamedTuple

import numpy as np
import numpy.typing as npt

from .aircraft import Aircraft
from .bounds import BOUNDS, on_bounds
from .covariance import covariances
from .derived import derive
from .equation_error import equation_error_start, segment_mean
from .estimate_result import Estimate
from .fit_quality import adequacy, cifer_cost, maneuver_cifer_cost, sign_problems, whiteness
from .input_steps import PLACED_FRACTION, Steps, placed, placement, prior_precision, project, solve_shifts, steps_of
from .measurements import FrequencyResponseLike, ManeuverData, response_pair
from .response import (
    ALL_OUTPUTS,
    OUTPUTS,
    PARAMETERS,
    PHUGOID_OUTPUTS,
    PHUGOID_PARAMETERS,
    ModelName,
    evaluate,
    full_parameters,
)
from .response_basis import ResponseBasis, StackedBasis
from .transients import Transients, solve_transients
from .weighting import Weighting, residual_weighting

PAPER_FOUR: Final = ("CLa_t", "Cmq", "Cmde", "CLde")

class Predicted(NamedTuple):
    """The model's outputs (output, frequency), their derivative (output, parameter, frequency), and,
    where the input's steps are moved, the residual and derivative rows of their prior."""

    pred: np.ndarray
    jac: Any
    prior_r: np.ndarray | None = None
    prior_jac: np.ndarray | None = None


class StepFit(NamedTuple):
    """The held input's steps a fit moves (``model.input_steps``) and each frequency's maneuver."""

    steps: Steps
    seg: np.ndarray


class NotConverged(RuntimeError):
    """Raised only with ``strict=True``; otherwise the Estimate carries converged=False."""


class OutputErrorEstimator:
    """Frequency-domain output-error estimator for the steady or unsteady model.

    Parameters
    ----------
    aircraft : Aircraft
        Geometry, mass, flight condition and the nominal values of fixed parameters.
    model : {"steady", "unsteady"}
        Which aerodynamics the fitted model has.
    free : sequence of str
        Parameters to estimate (default the paper's four). Any name of
        ``model.response.PARAMETERS`` can be freed; the rest stay at ``fixed`` or nominal.
    fixed : mapping, optional
        Values for parameters that are not estimated (overrides the aircraft's nominal).
    max_iter : int
        Levenberg-Marquardt iterations per noise-density pass.
    tol : float
        Relative cost change and relative step below which the fit has converged.
    correction_lags : int, optional
        Bartlett lags of the coloured-residual correction; None picks
        floor(4 (n/100)^(2/9)) (Newey and West).
    noise_passes : int
        Passes of (fit, re-estimate S_jj) for Fourier-coefficient data.
    outputs : sequence of str
        The outputs to fit where the data carry them (``ManeuverData.outputs``): alpha and q
        always, and ``"nz"`` (the accelerometer) if listed and given, and ``"airspeed"`` and
        ``"theta"`` when the model has the phugoid coupling (``k_phugoid`` free or not 0); each
        output is weighted by its own noise density. Default alpha and q.
    strict : bool
        Raise ``NotConverged`` instead of returning a flagged estimate.
    bounds : mapping of str to (float, float), optional
        Physical bounds per parameter [its unit]; default ``BOUNDS``. Parameters left out
        keep the default bounds.
    whiteness : bool
        Whether each fit carries the whiteness test of its residuals (``Estimate.whiteness``) and
        the residual against the noise (``Estimate.adequacy``; default True). Their reference draws
        cost some 0.2 s a fit: a search that refits a model a hundred times for its parameters alone
        (diagnose, detectability, design) turns them off.
    across_outputs : bool
        Whether the residuals are weighted by the inverse of their covariance matrix across the outputs
        per maneuver (``model.weighting``), instead of each output by its own noise density (default).
    """

    def __init__(self, aircraft: Aircraft, *, model: ModelName = "steady", free: Sequence[str] = PAPER_FOUR,
                 fixed: Mapping[str, float] | None = None, max_iter: int = 60, tol: float = 1e-10,
                 correction_lags: int | None = None, noise_passes: int = 3, strict: bool = False,
                 bounds: Mapping[str, tuple[float, float]] | None = None,
                 outputs: Sequence[str] = OUTPUTS, whiteness: bool = True,
                 across_outputs: bool = False) -> None:
        unknown = [f for f in free if f not in PARAMETERS]
        if unknown:
            raise ValueError(f"free={unknown!r} unknown; parameters are {', '.join(PARAMETERS)}")
        if len(set(free)) != len(free) or not free:
            raise ValueError(f"{free=} must be a non-empty list of distinct names")
        if max_iter < 1 or tol <= 0 or noise_passes < 1:
            raise ValueError(f"need {max_iter=} >= 1, {tol=} > 0, {noise_passes=} >= 1")
        self.aircraft = aircraft
        self.model: ModelName = model
        self.free = tuple(free)
        self.fixed = dict(fixed or {})
        self.base = full_parameters(aircraft, model, self.fixed)
        self.max_iter, self.tol = max_iter, tol
        self.correction_lags, self.noise_passes, self.strict = correction_lags, noise_passes, strict
        self.test_whiteness = whiteness
        self.across_outputs = across_outputs
        self.bounds = MappingProxyType({**BOUNDS, **(bounds or {})})
        if any(o not in ALL_OUTPUTS for o in outputs) or not set(OUTPUTS) <= set(outputs):
            raise ValueError(f"outputs={list(outputs)!r} must hold alpha and q, and may add "
                             f"{', '.join(o for o in ALL_OUTPUTS if o not in OUTPUTS)}")
        # Airspeed and attitude are fitted only by the 4-state model: the 2-state one assumes the
        # speed constant, and its theta = q / s has no static value to fit.
        self.four = "k_phugoid" in self.free or self.base["k_phugoid"] != 0.0
        self.outputs = tuple(o for o in ALL_OUTPUTS if o in outputs and (self.four or o not in PHUGOID_OUTPUTS))

    # -- public --------------------------------------------------------------------
    def fit(self, data: ManeuverData | FrequencyResponseLike, *, basis: ResponseBasis | None = None) -> Estimate:
        """Fit the model to one maneuver's transforms or to a measured frequency response."""
        scale, coherence = None, None
        outputs: tuple[str, ...] = OUTPUTS
        if isinstance(data, ManeuverData):
            outputs = tuple(o for o in self.outputs if o in data.outputs)
            omega, Y, U = data.omega, data.rows(outputs), data.de
        else:
            pair = response_pair(data)
            omega, Y, U, coherence = pair.omega, pair.H, np.ones(pair.omega.size, complex), pair.coherence
            if coherence is not None:  # each point weighted by 1 / var(H) (Bendat and Piersol)
                var = (1.0 - coherence) / (2.0 * pair.n_segments * coherence) * np.abs(Y) ** 2
                scale = 1.0 / np.maximum(var, 1e-30)
        if basis is None or basis.omega.shape != omega.shape or not np.array_equal(basis.omega, omega):
            basis = ResponseBasis(omega=omega, aircraft=self.aircraft)
        ends = np.full(omega.size, data.end_trim if isinstance(data, ManeuverData) else 0.0)
        steps = steps_of([data]) if isinstance(data, ManeuverData) else None
        return self._fit_arrays(basis, Y, U, np.zeros(omega.size, dtype=int), scale, coherence, outputs=outputs,
                                ends=ends, steps=steps)

    def fit_many(self, items: Sequence[tuple[ManeuverData, Aircraft]], *,
                 weights: Sequence[npt.ArrayLike] | None = None) -> Estimate:
        """One set of parameters fitted to several maneuvers, each at its own flight condition.

        Each maneuver keeps its own output noise densities (the Fourier coefficients of
        records of different lengths have different noise levels): estimated from the
        residuals, or given as ``weights`` (1 / noise density per output, one (n_outputs,) or
        (n_outputs, n) array per maneuver), which are then held fixed. The outputs fitted are
        those of the estimator's ``outputs`` that every maneuver carries.
        """
        if not items:
            raise ValueError("fit_many needs at least one (ManeuverData, Aircraft) pair")
        bases = [ResponseBasis(omega=d.omega, aircraft=ac) for d, ac in items]
        basis = StackedBasis.of(bases)
        outputs = tuple(o for o in self.outputs if all(o in d.outputs for d, _ in items))
        Y = np.concatenate([d.rows(outputs) for d, _ in items], axis=1)
        U = np.concatenate([d.de for d, _ in items])
        seg = np.concatenate([np.full(d.omega.size, i) for i, (d, _) in enumerate(items)])
        scale = None
        if weights is not None:
            if len(weights) != len(items):
                raise ValueError(f"{len(weights)} weights for {len(items)} maneuvers")
            no = len(outputs)
            scale = np.concatenate([np.broadcast_to(np.asarray(w, float).reshape(no, -1), (no, d.omega.size))
                                    for w, (d, _) in zip(weights, items)], axis=1)
        ends = np.concatenate([np.full(d.omega.size, d.end_trim) for d, _ in items])
        return self._fit_arrays(basis, Y, U, seg, scale, None, fixed_weights=scale is not None, outputs=outputs,
                                ends=ends, steps=steps_of([d for d, _ in items]))

    def _fit_arrays(self, basis: Any, Y: np.ndarray, U: np.ndarray, seg: np.ndarray, scale: np.ndarray | None,
                    coherence: np.ndarray | None, *, fixed_weights: bool = False,
                    outputs: tuple[str, ...] = OUTPUTS, ends: np.ndarray | None = None,
                    steps: Steps | None = None, placed_only: bool = False) -> Estimate:
        # The equation-error start is the alpha and q equations' (Y's first two rows); the outputs
        # after them enter from the first Levenberg-Marquardt step, each weighted by its own noise.
        theta = self._start(basis, Y[:2], U, seg)
        # The 4-state model fitted to records' Fourier coefficients carries each record's transient
        # (``_model``); a measured frequency response (U = 1) has none.
        tseg = None
        if self.four and coherence is None and not np.all(U == 1.0):
            tseg = Transients(seg=seg, ends=np.zeros(seg.size) if ends is None else ends)
        # The held input's steps, their times refined (``model.input_steps``): the 2-state model's records.
        sf = StepFit(steps, seg) if steps is not None and tseg is None and coherence is None else None
        passes = 1 if scale is not None else self.noise_passes
        # The first pass weights each output by its own power; later passes by the residuals' noise.
        wt = Weighting.diagonal(1.0 / np.maximum(segment_mean(np.abs(Y) ** 2, seg), 1e-300)
                                if scale is None else scale)
        total_iter, converged, message = 0, False, ""
        for k in range(passes):
            theta, it, converged, message = self._levenberg_marquardt(basis, Y, U, wt, theta, outputs, tseg, sf)
            total_iter += it
            if passes > 1:
                v = Y - self._model(basis, theta, Y, U, wt, outputs, tseg, jac=False, steps=sf)[0]
                new = self._weighting(v, seg, tseg)[1]
                if k > 0 and new.close_to(wt):
                    break
                wt = new
        if sf is not None and not placed_only:  # refit with the steps the data place, if not all
            sub = self._placed(basis, theta, Y, U, wt, outputs, sf)
            if sub is not sf.steps:
                return self._fit_arrays(basis, Y, U, seg, None if not fixed_weights else scale, coherence,
                                        fixed_weights=fixed_weights, outputs=outputs, ends=ends, steps=sub,
                                        placed_only=True)
        return self._result(basis, Y, U, seg, wt, theta, total_iter, converged, message, coherence,
                            fixed_weights or coherence is not None, outputs, tseg, sf)

    # -- pieces --------------------------------------------------------------------
    def _params(self, theta: np.ndarray) -> dict[str, float]:
        p = dict(self.base)
        p.update(zip(self.free, map(float, theta)))
        return p

    def _model(self, basis: Any, theta: np.ndarray, Y: np.ndarray, U: np.ndarray, wt: Weighting,
               outputs: tuple[str, ...], tseg: Transients | None, *, jac: bool = True,
               steps: StepFit | None = None) -> Predicted:
        """The model's outputs (output, frequency) and their derivative (output, parameter, frequency).

        With ``tseg`` (the 4-state model on records) each maneuver's transient, its four state changes
        x(0) - x(T) (``evaluate(..., transient=)``), is solved for by weighted linear least squares at
        these parameters (variable projection), and the derivative is projected off the transient's
        directions (Kaufman's), so that the fit, its steps and its covariance all count them as four
        nuisance parameters per maneuver: a phugoid still swinging at the record's end is the rule.
        With ``steps`` the held input's steps are moved where the response puts them, likewise solved
        for and projected off (``model.input_steps``).
        """
        p = self._params(theta)
        free = self.free if jac else ()
        if tseg is None:
            r = evaluate(basis, p, free, outputs=outputs)
            if steps is not None:
                sh = solve_shifts(r.H, U, Y, wt, basis.omega, steps.seg, steps.steps)
                root_p = np.sqrt(prior_precision(steps.steps))
                if r.jacobian is None:
                    return Predicted(r.H * sh.U, None, root_p * sh.shift)
                Jm, C = project(r.jacobian * sh.U[None, None, :], sh, wt, steps.steps)
                # The prior's rows of the reduced problem (its residual sqrt(P) d and their derivative
                # -sqrt(P) d(d)/d(theta)): with them the steps' gradient is the exact one and the
                # Gauss-Newton information the parameters' marginal one.
                return Predicted(r.H * sh.U, Jm, root_p * sh.shift, -root_p[:, None] * C)
            return Predicted(r.H * U, None if r.jacobian is None else r.jacobian * U[None, None, :])
        r0 = evaluate(basis, p, (), outputs=outputs, transient=np.zeros((4, U.size)), transient_ends=tseg.ends)
        assert r0.transient_basis is not None
        T = r0.transient_basis
        dx, stacks = solve_transients(T, Y - r0.H * U, wt, tseg.seg)
        r = evaluate(basis, p, free, outputs=outputs, transient=dx, transient_ends=tseg.ends)
        assert r.transient is not None
        pred = r.H * U + r.transient
        if not jac:
            return Predicted(pred, None)
        assert r.jacobian is not None and r.transient_jacobian is not None
        Jm = r.jacobian * U[None, None, :] + r.transient_jacobian
        Jmw = wt.apply(Jm)
        for sel, Ar in stacks.values():
            Jw = Jmw[:, :, sel].transpose(0, 2, 1).reshape(-1, len(self.free))
            C = np.linalg.lstsq(Ar, np.vstack([Jw.real, Jw.imag]), rcond=None)[0]  # (4, parameters), real
            Jm[:, :, sel] -= np.einsum("ojk,jp->opk", T[:, :, sel], C)
        return Predicted(pred, Jm)

    def _weighting(self, v: np.ndarray, seg: np.ndarray,
                   tseg: Transients | None = None) -> tuple[np.ndarray, Weighting]:
        """S_jj per segment and the weighting of the residuals ``v`` (``model.weighting.residual_weighting``),
        with the degrees of freedom the fit used given back (the transients' four per maneuver among them)."""
        used = len(self.free) + (0 if tseg is None else 4 * np.unique(tseg.seg).size)
        return residual_weighting(v, seg, used, self.across_outputs)

    def _start(self, basis: Any, Y: np.ndarray, U: np.ndarray, seg: np.ndarray) -> np.ndarray:
        """Equation-error start (``model.equation_error``): no hand-tuned initial guess."""
        return equation_error_start(basis, Y, U, seg, self.free, self.base, self.bounds)

    def _residual_and_jacobian(self, basis: Any, Y: np.ndarray, U: np.ndarray, wt: Weighting,
                               theta: np.ndarray, outputs: tuple[str, ...] = OUTPUTS,
                               tseg: Transients | None = None,
                               steps: StepFit | None = None) -> tuple[np.ndarray, np.ndarray]:
        m = self._model(basis, theta, Y, U, wt, outputs, tseg, steps=steps)
        v = wt.apply(Y - m.pred)
        Jv = -wt.apply(m.jac)
        Jr = np.concatenate([Jv.real.transpose(0, 2, 1).reshape(-1, theta.size),
                             Jv.imag.transpose(0, 2, 1).reshape(-1, theta.size)])
        r = np.concatenate([v.real.ravel(), v.imag.ravel()])
        if m.prior_r is not None and m.prior_jac is not None:  # the steps' prior: part of the cost
            r, Jr = np.concatenate([r, m.prior_r]), np.vstack([Jr, m.prior_jac])
        return r, Jr

    def _levenberg_marquardt(self, basis: Any, Y: np.ndarray, U: np.ndarray, wt: Weighting,
                             theta: np.ndarray, outputs: tuple[str, ...] = OUTPUTS,
                             tseg: Transients | None = None,
                             steps: StepFit | None = None) -> tuple[np.ndarray, int, bool, str]:
        lo = np.array([self.bounds[f][0] for f in self.free])
        hi = np.array([self.bounds[f][1] for f in self.free])
        theta = np.clip(theta, lo, hi)
        r, J = self._residual_and_jacobian(basis, Y, U, wt, theta, outputs, tseg, steps)
        cost, lam = float(r @ r), 1e-3
        for it in range(1, self.max_iter + 1):
            JtJ, g = J.T @ J, J.T @ r
            d = np.diag(JtJ).copy()
            d[d <= 0] = 1.0
            # A parameter on a bound that the descent pushes outward is held there and the step
            # solved for the others (an active set): clipping a joint step instead moves the others
            # as if it had gone through the bound, and the fit creeps instead of converging (a
            # delay at its physical limit 0 did this).
            held = ((theta <= lo) & (g > 0)) | ((theta >= hi) & (g < 0))
            move = ~held
            while True:
                step = np.zeros_like(theta)
                try:
                    step[move] = -np.linalg.solve((JtJ + lam * np.diag(d))[np.ix_(move, move)], g[move])
                except np.linalg.LinAlgError:
                    pass
                trial = np.clip(theta + step, lo, hi)
                r_t, J_t = self._residual_and_jacobian(basis, Y, U, wt, trial, outputs, tseg, steps)
                cost_t = float(r_t @ r_t)
                if cost_t <= cost or lam > 1e12:
                    break
                lam *= 4.0
            if cost_t > cost:
                return theta, it, False, "no descent direction (the fit is stuck; check the data and bounds)"
            small_step = np.all(np.abs(trial - theta) <= self.tol ** 0.5 * (np.abs(theta) + 1e-3))
            small_cost = cost - cost_t <= self.tol * max(cost, 1e-300)
            theta, r, J, cost, lam = trial, r_t, J_t, cost_t, max(lam / 3.0, 1e-12)
            if (small_step and small_cost) or cost <= 1e-28:
                return theta, it, True, "converged"
        return theta, self.max_iter, False, f"not converged in {self.max_iter} iterations"

    def _result(self, basis: Any, Y: np.ndarray, U: np.ndarray, seg: np.ndarray, scale: Weighting,
                theta: np.ndarray, iterations: int, converged: bool, message: str,
                coherence: np.ndarray | None, fixed_weights: bool, outputs: tuple[str, ...] = OUTPUTS,
                tseg: Transients | None = None, steps: StepFit | None = None) -> Estimate:
        pm = self._model(basis, theta, Y, U, scale, outputs, tseg, steps=steps)  # jac: d(model output)/d theta
        pred, Jm, prior_jac = pm.pred, pm.jac, pm.prior_jac
        v = Y - pred
        S, wt = self._weighting(v, seg, tseg)
        wt = scale if fixed_weights else wt
        if (tseg is not None or steps is not None) and not fixed_weights:  # projections in the information's metric
            pm = self._model(basis, theta, Y, U, wt, outputs, tseg, steps=steps)
            Jm, prior_jac = pm.jac, pm.prior_jac
        U, moved = self._moved_steps(basis, theta, Y, U, scale, outputs, steps)
        # the response the fit-quality measures compare with the data: with a transient, the prediction per input
        H_model = (pred / np.where(U == 0, 1.0, U) if tseg is not None
                   else evaluate(basis, self._params(theta), outputs=outputs).H)
        lo = np.array([self.bounds[f][0] for f in self.free])
        hi = np.array([self.bounds[f][1] for f in self.free])
        on_bound, at_limit = on_bounds(self.free, theta, lo, hi)
        # A parameter at its physical limit is held there, as the fit held it (``model.covariance``).
        held = np.array([f in at_limit for f in self.free])
        # In the weighted coordinates (``model.weighting``) the covariances' weights are 1.
        vw = wt.apply(v)
        cv = covariances(wt.apply(Jm), np.ones(v.shape), vw, seg, held, self.correction_lags, prior_jac)
        # The residual tests see the residuals as the fit weighs them (with the weighting across outputs: alpha,
        # q less what alpha explains of it, nz less what both do), the held parameters' columns zeroed.
        Jq = Jm * (~held)[None, :, None]
        if on_bound:
            message += f"; on a bound: {', '.join(on_bound)}"
        if at_limit:
            message += f"; at a physical limit: {', '.join(at_limit)}"
        fitp = {o: float(100.0 * (1.0 - np.linalg.norm(v[j]) / max(float(np.linalg.norm(Y[j])), 1e-300)))
                for j, o in enumerate(outputs)}
        J_out, white, adequate = self._quality(basis, Y, U, vw, seg, H_model, coherence, outputs,
                                               wt.apply(Jq), np.ones(v.shape))
        est = Estimate(
            model=self.model, params=dict(zip(self.free, map(float, theta))), covariance=cv.cov,
            covariance_corrected=cv.cov_corrected, std=dict(zip(self.free, map(float, cv.std))),
            std_corrected=dict(zip(self.free, map(float, cv.std_corrected))), cost=float(np.sum(np.abs(vw) ** 2)),
            residuals=v[:2], omega=basis.omega, noise_psd=tuple(float(x) for x in S[:, 0]), fit_percent=fitp,
            outputs=outputs, nz_residuals=v[outputs.index("nz")] if "nz" in outputs else None,
            cifer_cost=float(np.mean(list(J_out.values()))), cifer_cost_outputs=J_out, whiteness=white,
            adequacy=adequate,
            wrong_sign=sign_problems(dict(zip(self.free, map(float, theta))), self.aircraft.nominal()),
            iterations=iterations, converged=converged,
            message=message, on_bound=on_bound, at_limit=at_limit, predicted=predicted_values(self.aircraft, self.free),
            settings={"model": self.model, "free": list(self.free),
                      # the 4-state model's parameters only where it is fitted: a 2-state fit's JSON as before it
                      "fixed": {k: v for k, v in self.base.items()
                                if k not in self.free and (self.four or k not in PHUGOID_PARAMETERS)},
                      "omega_min": float(np.min(basis.omega)), "omega_max": float(np.max(basis.omega)),
                      "n_freq": int(basis.omega.size), "correction_lags": cv.lags,
                      "residual_lag1_correlation": cv.rho1,
                      "weighting": ("coherence" if coherence is not None else
                                    "residual noise covariance across outputs" if wt.across
                                    else "residual noise density"),
                      "n_maneuvers": int(seg.max()) + 1, "outputs": list(outputs),
                      **({"record_transients": True} if tseg is not None else {}), **moved,
                      "estimated_constants": list(self.aircraft.estimated)},
            # Here, not in the pipeline: the estimator alone holds the aircraft at the flight
            # condition, the base values of what is not free and both covariances.
            derived=derive(self.aircraft, self.model, self._params(theta), self.free, cv.cov, cv.cov_corrected,
                           pooled=int(seg.max()) + 1))
        if self.strict and not converged:
            raise NotConverged(f"{self.model} fit did not converge: {message}")
        return est

    def with_shift(self, est: Estimate, other: Estimate) -> Estimate:
        """``est`` (this estimator's fit) with its corrected covariance widened by the shift d from
        ``other``, a fit of the same data weighted otherwise: C + d d^T, the derived quantities' error bars
        from it (their own shifts, to first order), ``settings["weighting_shift"]`` d per parameter.

        Under a model that holds, both weightings estimate the same values and d is noise, of covariance
        C_other - C: the widened error bar is on average no wider than the less efficient fit's. Where the
        model misses something the data hold (an aircraft not linear over its maneuver, a term left out),
        each weighting settles on its own compromise, and d measures what the narrow error bar leaves out:
        weighted across outputs on JSBSim's fleet, the truth within 2 corrected std in 84 % of (maneuver,
        parameter) pairs, with the shift from the per-output fit 93 % (``bench.fleet_coverage``)."""
        d = np.array([est.params[k] - other.params.get(k, est.params[k]) for k in est.free])
        cov = np.asarray(est.covariance_corrected) + np.outer(d, d)
        # from each reported std, not the covariance's diagonal: a parameter held at its physical limit has
        # a zero row there and its own std from the data (``model.covariance``)
        std = {k: float(np.hypot(est.std_corrected[k], d[i])) for i, k in enumerate(est.free)}
        derived = est.derived
        if derived is not None:
            derived = derive(self.aircraft, self.model, {**self.base, **est.params}, est.free, est.covariance, cov,
                             pooled=int(est.settings.get("n_maneuvers", 1)))
        shift = {k: float(v) for k, v in zip(est.free, d)}
        return replace(est, covariance_corrected=cov, std_corrected=std, derived=derived,
                       settings={**est.settings, "weighting_shift": shift})

    def _placed(self, basis: Any, theta: np.ndarray, Y: np.ndarray, U: np.ndarray, wt: Weighting,
                outputs: tuple[str, ...], sf: StepFit) -> Steps | None:
        """``sf``'s steps if the data place them all at the fit (``model.input_steps.placement``), else
        those they place (None: none)."""
        r = evaluate(basis, self._params(theta), self.free, outputs=outputs)
        sh = solve_shifts(r.H, U, Y, wt, basis.omega, sf.seg, sf.steps)
        ratio = placement(r.jacobian * sh.U[None, None, :], sh.G, wt, sf.steps)
        return sf.steps if np.all(ratio <= PLACED_FRACTION) else placed(sf.steps, ratio)

    def _moved_steps(self, basis: Any, theta: np.ndarray, Y: np.ndarray, U: np.ndarray, wt: Weighting,
                     outputs: tuple[str, ...], steps: StepFit | None) -> tuple[np.ndarray, dict[str, Any]]:
        """The input as the fit took it (its steps moved, ``model.input_steps``) and the settings' record
        of the moves: each step's shift from where the log put it [s], and the half width it lay within."""
        if steps is None:
            return U, {}
        H = evaluate(basis, self._params(theta), outputs=outputs).H
        sh = solve_shifts(H, U, Y, wt, basis.omega, steps.seg, steps.steps)
        st = steps.steps
        return sh.U, {"input_steps": {"time_s": st.time.tolist(), "shift_s": sh.shift.tolist(),
                                    "half_width_s": (st.sigma * np.sqrt(3.0)).tolist(),
                                    "maneuver": st.seg.tolist()}}

    def _quality(self, basis: Any, Y: np.ndarray, U: np.ndarray, vw: np.ndarray, seg: np.ndarray,
                 H_model: np.ndarray, coherence: np.ndarray | None, outputs: tuple[str, ...], Jm: np.ndarray,
                 Wk: np.ndarray) -> tuple[dict[str, float], dict[str, Any], dict[str, Any]]:
        """Fit quality (model.fit_quality): CIFER's J per output, against the record's own smoothed
        response and coherence for Fourier coefficients, against the measured response and its
        coherence otherwise; the whiteness test and the adequacy of the weighted residuals ``vw`` through the
        fit's own weighted projection ``Jm`` (``Wk`` ones: the weighting is in them).
        A measured frequency response comes as U = 1 (``fit``): its lines are not a record's."""
        if coherence is None and not np.all(U == 1.0):
            J_out = maneuver_cifer_cost(Y, U, H_model, seg)
            white = whiteness(vw, U, seg, jacobian=Jm, weights=Wk) if self.test_whiteness else {}
            adequate = (adequacy(vw, U, basis.omega, seg, outputs=outputs, jacobian=Jm, weights=Wk)
                        if self.test_whiteness else {})
            return J_out, white, adequate
        return dict(zip(OUTPUTS, map(float, cifer_cost(Y / U, H_model, coherence)))), {}, {}


def predicted_values(aircraft: Aircraft, free: Sequence[str]) -> dict[str, float]:
    """The geometric priors of the free parameters that have one (docs/model_terms.md)."""
    return {"CLq": aircraft.predicted_CLq} if "CLq" in free else {}
