"""The discrepancy workflow: locate where the model misses, name the missing effects, add them.

Given several maneuvers (Fourier coefficients with their flight conditions):

1. *Noise.* Each maneuver's output noise density comes from the data alone
   (``model.noise``, the local polynomial method, per frequency: turbulence colours it);
   misfit is measured against it:
   ``misfit = mean |v|^2 / S_noise`` over the lines (maneuvers x outputs x frequencies) it
   names, 1 for a model that explains everything but the noise. S_noise is the local estimate
   S_hat times c (``noise_only``): S_hat comes from the same residuals it divides, so even an
   unbiased one gives E[|v|^2 / S_hat] = c > 1 (Jensen, E[1/S_hat] > 1/E[S_hat], and S_hat shares
   lines with v). c is simulated once per maneuver (its own input spectrum, fixed seed, cached):
   for white inputs its mean over the grid is 1.06 on 20 lines, 1.037 on 60, 1.025 on 400 (1.10-1.16
   at the clamped ends, 0.96-1.03 inside); a doublet's smooth spectrum gives 1.037, 1.021, 1.012.
   Weighting by 1 / (c S_hat) -- in the misfit and in every fit -- makes the exact model's
   misfit on pure noise 1 in expectation (tests/model/test_diagnose_noise_only.py). The *gap* is what lies above
   1; ``gap_shrink`` is the fraction of the base model's gap that the added effects remove.
   The search ranks against the noise of the base model's residuals (which a gross model
   error inflates); everything reported -- the headline, each step, the cross-validated
   misfits and the bands -- is then recomputed against the noise of the named model's
   residuals, so that the numbers chain: the first step starts at the headline's base
   misfit and the last ends at its final misfit (``pipeline.diagnose_text.MISFITS`` says what each is computed over).
2. *Locate.* After fitting the base model to all maneuvers at once, the weighted residuals
   are split by output (alpha, q) and by frequency band (three bands, log-spaced); a band
   whose chi^2 (2 |v|^2 / S, 2 dof per line, mean 2 per line by c) is significant at ``alpha``
   is a discrepancy (its p-value from g chi^2(h) matched to the simulated noise-only mean and
   variance, which S_hat's sharing lines with v makes 0.5-1.2 x chi^2's),
   of kind "magnitude" or "phase" by which part of v / (H U) carries more energy.
3. *Name, with parsimony.* Sets of candidate effects (``model.effects.CANDIDATES``) are
   searched size by size: a beam search keeps the ``beam`` best-fitting admissible sets of
   each size and extends each by every other candidate, so that two effects hidden together
   are found even when a single surrogate fits best alone (an input delay and a vane offset
   together look, one at a time, most like a q-sensor delay). The explanation grows from
   size k to size k + 1 only if the best set of size k + 1 passes an F test of its cost
   reduction against the extra parameters at ``alpha / n_candidates`` (Bonferroni) *and*
   lowers the cross-validated misfit (K folds over maneuvers) by a useful amount (a tenth of
   the gap, or ``min_gain`` of the misfit). Why an F test and not AIC/BIC: the noise density
   is estimated (good to some 20 %) and model error dominates the residuals, so a criterion
   that takes the chi^2 at face value (BIC's log N per parameter on thousands of lines is a
   few units of a cost of thousands) would add effects for a 20 % error in the noise level;
   the F ratio divides by the larger model's own residual level and is immune to it, and the
   cross-validated gain refuses what only fits the noise. So an explanation with fewer
   parameters wins whenever a larger one fits as well: equal alpha and q sensor delays
   (exactly an input delay) add a parameter without lowering the cost and are never chosen
   over the input delay. Sets of the chosen size whose misfit is within ``tie_fraction`` of
   the best's remaining gap are reported as indistinguishable alternatives.
   Every fit is held inside the effects' physical bounds (``model.effects``): a set with an
   effect on a bound is never named; a candidate that, added to the named model, ends on a
   bound is refitted with the bounds opened, and if it would then close a significant part
   of the gap it is reported as "fits only with an unphysical value" (the nearest surrogate
   of a term the library lacks, at an impossible value), and the remaining misfit is said to
   be unexplained by the library.
4. *Equivalences.* From the Fisher information at the named model (the noise-weighted
   sensitivity columns of every candidate's parameter on these maneuvers' frequencies, the
   base model's free parameters projected out): two candidates whose estimates would be
   correlated beyond ``collinear`` are "nearly collinear", and a candidate whose column two
   others reproduce all but exactly (R^2 >= 0.999) is "equivalent to their sum" (the library's
   exact one: tau_de = tau_alpha = tau_q, an input delay is both sensor delays). Those that
   involve a named effect are reported: what these data cannot tell apart.
5. *Adequacy.* The named model is adequate when no output and band has a misfit both above
   ``adequate_within`` times the noise and significant (chi-square at ``alpha`` over the
   bands: a band of a few lines sits at 1.7 x noise by chance); the conclusion always ends
   with the misfit left and that verdict. Each band's RMS residual as a fraction of the
   model's response there (``band_relative_after``) is reported beside it, not used to
   decide: a clean q record shows a 0.5 % input-sampling error at 2-3 x noise, but the
   paper's unsteady effect at full strength is only 1.6 % of the alpha response at 8 x noise,
   so no fraction of the response separates an artefact from a missing effect.

Where each part lives: the search, the F test, cross-validation and ``locate`` in
``model.diagnose_search``; the families and the Fisher equivalences in ``model.equivalences``;
the sensitivities it shares with ``model.detectability`` in ``model.sensitivities``. This module
is the entry ``diagnose`` and its result ``Diagnosis``: numbers only. The sentences, the verdict
and the units of the text are ``pipeline.diagnose_text``'s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .diagnose_search import (
    Discrepancy,
    Fit,
    Fitter,
    Named,
    Rule,
    Search,
    bands_of,
    beam_search,
    cross_validated,
    f_test,
    fold_indices,
    locate,
    ordered,
    supported_first,
    unphysical,
)
from .effects import CANDIDATES, EFFECTS
from .equivalences import equivalences
from .estimate import PAPER_FOUR, OutputErrorEstimator
from .estimate_result import Estimate
from .noise import noise_weights
from .response import PARAMETERS, ModelName, full_parameters
from .response_basis import StackedBasis
from .sensitivities import Item
from .transients import model_output


def hz_range(label: str) -> list[float]:
    """A band label ``lo-hi`` [rad/s] as [lo, hi] in Hz."""
    lo, hi = (float(x) for x in label.split("-"))
    return [lo / (2 * np.pi), hi / (2 * np.pi)]


@dataclass(frozen=True, kw_only=True)
class Step:
    """One effect added to the model."""

    effect: str
    description: str
    params: Mapping[str, Mapping[str, float]]  # name -> {"value", "std"[, "predicted"]} [PARAMETERS' unit]
    misfit_before: float
    misfit_after: float
    cv_before: float
    cv_after: float
    p_value: float
    indistinguishable_from: tuple[str, ...]


def _units(names: Sequence[str]) -> dict[str, str]:
    return {n: PARAMETERS[n][0] for n in names if n in PARAMETERS}


@dataclass(frozen=True, kw_only=True, eq=False)
class Diagnosis:
    """The whole workflow's result."""

    base: str
    where: tuple[Discrepancy, ...]
    where_after: tuple[Discrepancy, ...]
    steps: tuple[Step, ...]
    candidates: tuple[Mapping[str, Any], ...]  # first round's ranking: effect, cv misfit, p (none at a bound)
    misfit_base: float
    misfit_final: float
    band_misfit: Mapping[str, Mapping[str, tuple[float, float]]]  # output -> band label -> (before, after)
    base_estimate: Estimate
    final_estimate: Estimate
    final_fixed: Mapping[str, float]
    alpha: float
    bands_rad_s: tuple[tuple[float, float], ...]
    noise: tuple[np.ndarray, ...]  # per maneuver, (output, frequency) c S_hat: what the misfits divide by
    extra: Mapping[str, Any] = field(default_factory=dict)
    #: candidates that fit only beyond their physical bounds: effect, params (the value they
    #: want with the bounds opened), bounds, misfit, p_value; never named
    unphysical: tuple[Mapping[str, Any], ...] = ()
    #: other sets of effects that fit as well as the named one (same size, misfit within the tie)
    alternatives: tuple[Mapping[str, Any], ...] = ()
    #: near or exact equivalences among candidates on these data (see ``equivalences``)
    equivalences: tuple[Mapping[str, Any], ...] = ()
    #: the named model is adequate if every output and band is within this many times the noise
    adequate_within: float = 1.5
    #: output -> band label -> chi-square p-value of the named model's band misfit under "noise only"
    band_p_after: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    #: output -> band label -> the named model's RMS residual / RMS response, sqrt(sum |v|^2 / sum |H U|^2)
    band_relative_after: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    #: named effects with an alternative that fits (nearly) alike: named, other, swapped (the other
    #: was found first and the named one has physical support), misfit, misfit_other, params_other
    equivalent_named: tuple[Mapping[str, Any], ...] = ()

    @property
    def named(self) -> tuple[str, ...]:
        return tuple(s.effect for s in self.steps)

    @property
    def gap_shrink(self) -> float:
        """Fraction of the base model's gap removed: the gap is the misfit above the noise (1).

        Capped at 1: a final misfit below 1 only says the noise estimate (good to some 20 %)
        ran a little high; the gap is closed.
        """
        ex = self.misfit_base - 1.0
        return float(min((self.misfit_base - self.misfit_final) / ex, 1.0)) if ex > 0 else 0.0

    @property
    def raw_shrink(self) -> float:
        """Fraction of the base model's whole misfit (noise included) removed."""
        return float((self.misfit_base - self.misfit_final) / self.misfit_base) if self.misfit_base > 0 else 0.0

    @property
    def worst_band(self) -> tuple[str, str, float]:
        """(output, band label [rad/s], misfit) of the named model's worst band."""
        cells = [(o, b, after) for o, row in self.band_misfit.items() for b, (_, after) in row.items()
                 if np.isfinite(after)]
        return max(cells, key=lambda c: c[2]) if cells else ("", "", float("nan"))

    @property
    def inadequate_bands(self) -> tuple[tuple[str, str, float, float], ...]:
        """(output, band, misfit, p) of every band the named model misses: above ``adequate_within`` x the
        noise *and* significant at ``alpha`` (Bonferroni over the bands). A band of a few lines can sit at
        1.7 x noise by chance (its chi-square has few degrees of freedom); that alone is not a missed effect."""
        n = max(1, sum(len(row) for row in self.band_misfit.values()))
        out = []
        for o, row in self.band_misfit.items():
            for b, (_, after) in row.items():
                p = self.band_p_after.get(o, {}).get(b, 0.0)  # no p-value recorded: the size alone decides
                if not (np.isfinite(after) and after <= self.adequate_within) and p < self.alpha / n:
                    out.append((o, b, float(after), float(p)))
        return tuple(out)

    @property
    def adequate(self) -> bool:
        """No output and band where the named model's misfit is both above ``adequate_within`` x the noise
        and significant (``inadequate_bands``)."""
        return bool(np.isfinite(self.worst_band[2])) and not self.inadequate_bands

    @property
    def units(self) -> dict[str, str]:
        """Unit of every parameter the diagnosis shows (named effects, unphysical ones, the fits)."""
        return _units(list(PARAMETERS))  # every parameter: detectability and equivalences name the unfitted ones too

    def to_dict(self) -> dict[str, Any]:
        """The numbers of ``indicial diagnose --json``'s document, in its key order; the words (``misfits``,
        ``verdict``, ``conclusion``, each equivalence's ``text``) are put in by ``pipeline.diagnose_text``."""
        where = [{"output": d.output, "band_rad_s": list(d.band_rad_s),
                  "band_hz": [d.band_rad_s[0] / (2 * np.pi), d.band_rad_s[1] / (2 * np.pi)], "kind": d.kind,
                  "misfit": d.misfit, "p_value": d.p_value} for d in self.where]
        out, band, worst = self.worst_band
        return {
            "base": self.base, "where": where,
            "steps": [{"effect": s.effect, "description": s.description,
                       "params": {k: dict(v) for k, v in s.params.items()},
                       "misfit_before": s.misfit_before, "misfit_after": s.misfit_after,
                       "cv_misfit_before": s.cv_before, "cv_misfit_after": s.cv_after, "p_value": s.p_value,
                       "indistinguishable_from": list(s.indistinguishable_from)} for s in self.steps],
            "named": list(self.named), "gap_shrink": self.gap_shrink, "raw_shrink": self.raw_shrink,
            "misfit_base": self.misfit_base, "misfit_final": self.misfit_final,
            "adequate": self.adequate, "adequate_within": self.adequate_within,
            "inadequate_bands": [{"output": o, "band_rad_s": b, "band_hz": hz_range(b), "misfit": m, "p_value": p,
                                  "relative": self.band_relative_after.get(o, {}).get(b, float("nan"))}
                                 for o, b, m, p in self.inadequate_bands],
            "worst_band": {"output": out, "band_rad_s": band, "band_hz": hz_range(band) if band else [],
                           "misfit": worst},
            "band_misfit": {o: {b: {"before": v[0], "after": v[1],
                                    "p_after": self.band_p_after.get(o, {}).get(b, float("nan")),
                                    "relative_after": self.band_relative_after.get(o, {}).get(b, float("nan"))}
                                for b, v in row.items()} for o, row in self.band_misfit.items()},
            "candidates": [dict(c) for c in self.candidates],
            "where_after": [{"output": d.output, "band_rad_s": list(d.band_rad_s), "kind": d.kind, "misfit": d.misfit}
                            for d in self.where_after],
            "unphysical": [{**u, "params": dict(u["params"]), "bounds": list(u["bounds"]),
                            "limits": {k: list(v) for k, v in u["limits"].items()}} for u in self.unphysical],
            "alternatives": [{**a, "effects": list(a["effects"])} for a in self.alternatives],
            "equivalences": [{**e, "effects": list(e["effects"]), "coefficients": dict(e["coefficients"])}
                             for e in self.equivalences],
            "equivalent_named": [{**x, "params_other": dict(x["params_other"])} for x in self.equivalent_named],
            "searched_pairs": bool(self.extra.get("searched_pairs", False)),
            "bands_hz": {b: hz_range(b) for row in self.band_misfit.values() for b in row},
            "units": self.units, "alpha": self.alpha,
        }


def diagnose(items: Sequence[Item], *, base: ModelName = "steady", free: Sequence[str] = PAPER_FOUR,
             candidates: Sequence[str] = CANDIDATES, alpha: float = 0.01, folds: int = 4,
             tie_fraction: float = 0.1, max_steps: int = 3, min_gain: float = 0.01, beam: int = 4,
             adequate_within: float = 1.5, collinear: float = 0.97) -> Diagnosis:
    """Run the workflow on maneuvers ``items`` = [(ManeuverData, Aircraft at its flight condition), ...]."""
    if len(items) < 2:
        raise ValueError(f"diagnose needs at least 2 maneuvers for cross-validation; got {len(items)}")
    unknown = [c for c in candidates if c not in EFFECTS]
    if unknown:
        raise ValueError(f"unknown candidates {unknown}; effects are {', '.join(EFFECTS)}")
    search = Search(items, _base_noise(items, base, free), base, free, {}, folds=fold_indices(len(items), folds))
    root = search.fit(())
    n_lines = root.fitter.cost(root.estimate, search.everything)[1]
    # --with effects are already in the model: not candidates.
    pool = [c for c in candidates if not all(q in free for q in EFFECTS[c].params)]
    rule = Rule(n_lines=n_lines, level=alpha / max(len(candidates), 1), alpha=alpha, min_gain=min_gain, beam=beam,
                max_steps=max_steps)
    found = beam_search(search, pool, rule)
    named = supported_first(search, found, pool, n_lines=n_lines, tie_fraction=tie_fraction)
    surrogates = unphysical(search, named.chosen, pool, n_lines=n_lines, level=rule.level)
    report = _report(search, named, n_lines, cv_root=search.cv(root))
    bands = bands_of(items)
    where, table0 = locate(report.fitters[0], root.estimate, bands, alpha)
    p_after: dict[str, dict[str, float]] = {}
    rel_after: dict[str, dict[str, float]] = {}
    est_fin = report.path[-1].estimate
    where_after, table1 = locate(report.fitters[-1], est_fin, bands, alpha, p_after, rel_after)
    band_misfit = {o: {b: (table0[o][b], table1[o].get(b, float("nan"))) for b in table0[o]} for o in table0}
    eqs = equivalences(items, report.noise, base, free, {**est_fin.params}, pool, named.chosen.effects,
                       collinear=collinear)
    return Diagnosis(base=base, where=tuple(where), where_after=tuple(where_after), steps=report.steps,
                     candidates=found.first_round, misfit_base=report.costs[0], misfit_final=report.costs[-1],
                     band_misfit=band_misfit, base_estimate=root.estimate, final_estimate=est_fin, final_fixed={},
                     alpha=alpha, bands_rad_s=bands, noise=report.noise, unphysical=tuple(surrogates),
                     alternatives=report.alternatives, equivalences=tuple(eqs), adequate_within=adequate_within,
                     band_p_after=p_after, band_relative_after=rel_after, equivalent_named=report.equivalent_named,
                     extra={"searched_pairs": found.searched_pairs})


def _base_noise(items: Sequence[Item], base: ModelName, free: Sequence[str]) -> list[np.ndarray]:
    """Each maneuver's noise density from its own base-model residuals (see model.noise for why residuals)."""
    return [noise_weights(d.de, OutputErrorEstimator(ac, model=base, free=free, whiteness=False).fit(d).residuals)
            for d, ac in items]


@dataclass(frozen=True, kw_only=True, eq=False)
class _Report:
    """The named model's path and what the diagnosis reports of it, against the named model's noise."""

    path: list[Fit]  # the base model, then one effect more per step
    fitters: list[Fitter]  # the path's configurations weighted by ``noise``
    noise: tuple[np.ndarray, ...]  # per maneuver, (output, frequency) c S_hat
    costs: list[float]  # the path's misfits
    steps: tuple[Step, ...]
    alternatives: tuple[Mapping[str, Any], ...]
    equivalent_named: tuple[Mapping[str, Any], ...]


def _report(search: Search, named: Named, n_lines: int, *, cv_root: float) -> _Report:
    """Every number reported, recomputed against the noise of the named model's residuals so that they
    chain: the first step starts at the base misfit and the last ends at the final one."""
    chosen, items, base, everything = named.chosen, search.items, search.base, search.everything
    path = ordered(search, chosen.effects)
    noise = list(search.noise)
    if chosen.effects:
        # The first noise estimate came from base-model residuals, which a gross model error
        # inflates; the named model's residuals give the better one. Report against it.
        est_fin = path[-1].estimate
        noise = [noise_weights(d.de, d.Y - model_response((d, ac), base, est_fin.params)) for d, ac in items]
    fitters = [Fitter(items, noise, base, f.fitter.free, {}) for f in path]
    costs = [r.cost(f.estimate, everything)[0] / n_lines for r, f in zip(fitters, path)]
    cvs = [cross_validated(r, search.folds) for r in fitters] if chosen.effects else [cv_root]

    def misfit(f: Fit) -> float:
        return Fitter(items, noise, base, f.fitter.free, {}).cost(f.estimate, everything)[0] / n_lines

    equivalent_named = tuple(
        {"named": x["named"], "other": x["other"], "swapped": x["swapped"], "misfit": costs[-1],
         "misfit_other": misfit(x["fit_other"]),
         "params_other": {q: x["fit_other"].estimate.params[q] for q in EFFECTS[x["other"]].params}}
        for x in named.alike)
    alternatives = tuple({"effects": t.effects, "misfit": misfit(t)} for t in named.ties if len(t.key ^ chosen.key) > 2)
    return _Report(path=path, fitters=fitters, noise=tuple(noise), costs=costs,
                   steps=_steps(path, costs, cvs, named, n_lines), alternatives=alternatives,
                   equivalent_named=equivalent_named)


def _steps(path: list[Fit], costs: list[float], cvs: list[float], named: Named, n_lines: int) -> tuple[Step, ...]:
    """One Step per effect on the path, with its parameters, misfits and F test."""
    chosen = named.chosen
    steps: list[Step] = []
    for k in range(1, len(path)):
        f = path[k]
        eff = EFFECTS[next(iter(set(f.effects) - set(path[k - 1].effects)))]  # the one this step added
        est_k = f.estimate
        # A tie that swaps this one effect for another: the step's effect is indistinguishable from it.
        swaps = tuple(next(iter(t.key - chosen.key)) for t in named.ties
                      if len(t.key - chosen.key) == 1 and chosen.key - t.key == {eff.name})
        steps.append(Step(effect=eff.name, description=eff.description,
                          params={p: {"value": est_k.params[p], "std": est_k.std_corrected[p],
                                      **({"predicted": est_k.predicted[p]} if p in est_k.predicted else {})}
                                  for p in eff.params},
                          misfit_before=costs[k - 1], misfit_after=costs[k], cv_before=cvs[k - 1], cv_after=cvs[k],
                          p_value=f_test(costs[k - 1], costs[k], f.n_params - path[k - 1].n_params, f.n_params,
                                         n_lines),
                          indistinguishable_from=swaps))
    return tuple(steps)


def model_response(item: Item, base: ModelName, params: Mapping[str, float]) -> np.ndarray:
    """H U of a fitted configuration on a maneuver's grid (for overlays); with the phugoid fitted,
    plus the record's transient (each output weighted by its own power, for want of its noise)."""
    d, ac = item
    p = full_parameters(ac, base, params)
    power = np.mean(np.abs(d.Y) ** 2, axis=1, keepdims=True)
    return model_output(d, ac, p, weights=np.broadcast_to(1.0 / np.maximum(power, 1e-300), d.Y.shape),
                        transient="k_phugoid" in params)


__all__ = ["Diagnosis", "Discrepancy", "Step", "diagnose", "equivalences", "hz_range", "locate", "model_response",
           "noise_weights", "StackedBasis"]
