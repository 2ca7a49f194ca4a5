"""The discrepancy workflow: locate where the model misses, name the missing effect, add it.

Given several maneuvers (Fourier coefficients with their flight conditions):

1. *Noise.* Each maneuver's output noise density comes from the data alone
   (``model.noise``, the local polynomial method, per frequency: turbulence colours it);
   misfit is measured against it:
   ``misfit = mean |v|^2 / S_noise`` over all frequencies, 1 for a model that explains
   everything but the noise. The *gap* is what lies above 1; ``gap_shrink`` is the fraction
   of the base model's gap that the added effects remove.
2. *Locate.* After fitting the base model to all maneuvers at once, the weighted residuals
   are split by output (alpha, q) and by frequency band (three bands, log-spaced); a band
   whose chi^2 (2 |v|^2 / S, 2 dof per line) is significant at ``alpha`` is a discrepancy,
   of kind "magnitude" or "phase" by which part of v / (H U) carries more energy.
3. *Name.* Every candidate effect (``model.effects.CANDIDATES``) is added in turn and fitted;
   each is scored by its cross-validated misfit (K folds over maneuvers: fit on the others,
   score the held-out one) and by an F test of the cost reduction against its extra
   parameters. The best by cross-validation is added if its test is significant at
   ``alpha / n_candidates`` (Bonferroni) and it lowers the cross-validated misfit by a useful
   amount (a tenth of the gap, or ``min_gain`` of the misfit);
   candidates whose cross-validated gain is within ``tie_fraction`` of the best's are
   reported as indistinguishable from it. Repeat with the remaining candidates until no
   gain is significant. Every fit is held inside the effects' physical bounds
   (``model.effects``): a candidate that ends on a bound is never named; refitted with the
   bounds opened, if it would then close a significant part of the gap it is reported as
   "fits only with an unphysical value" (the nearest surrogate of a term the library lacks,
   at an impossible value), and the remaining misfit is said to be unexplained by the library.
4. *Show the gap shrink.* Misfit before and after, per output and band.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from .aircraft import Aircraft
from .effects import CANDIDATES, EFFECTS
from .estimate import PAPER_FOUR, Estimate, ManeuverData, OutputErrorEstimator
from .noise import noise_spectrum
from .response import OUTPUTS, ModelName, ResponseBasis, StackedBasis, evaluate, full_parameters

Item = tuple[ManeuverData, Aircraft]


@dataclass(frozen=True, kw_only=True)
class Discrepancy:
    """A band of one output where the model misses by more than the noise."""

    output: str
    band_rad_s: tuple[float, float]
    kind: str  # "magnitude" or "phase"
    misfit: float  # mean |v|^2 / S_noise in the band (1 = noise)
    p_value: float


@dataclass(frozen=True, kw_only=True)
class Step:
    """One effect added to the model."""

    effect: str
    description: str
    params: Mapping[str, Mapping[str, float]]  # name -> {"value", "std"}
    misfit_before: float
    misfit_after: float
    cv_before: float
    cv_after: float
    p_value: float
    indistinguishable_from: tuple[str, ...]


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
    noise: tuple[np.ndarray, ...]  # per maneuver, (output, frequency) noise densities
    extra: Mapping[str, Any] = field(default_factory=dict)
    #: candidates that fit only beyond their physical bounds: effect, params (the value they
    #: want with the bounds opened), bounds, misfit, p_value; never named
    unphysical: tuple[Mapping[str, Any], ...] = ()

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

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of ``indicial diagnose --json``."""
        where = [{"output": d.output, "band_rad_s": list(d.band_rad_s), "kind": d.kind, "misfit": d.misfit,
                  "p_value": d.p_value} for d in self.where]
        return {
            "base": self.base, "where": where,
            "steps": [{"effect": s.effect, "description": s.description,
                       "params": {k: dict(v) for k, v in s.params.items()},
                       "misfit_before": s.misfit_before, "misfit_after": s.misfit_after,
                       "cv_misfit_before": s.cv_before, "cv_misfit_after": s.cv_after, "p_value": s.p_value,
                       "indistinguishable_from": list(s.indistinguishable_from)} for s in self.steps],
            "named": list(self.named), "gap_shrink": self.gap_shrink, "raw_shrink": self.raw_shrink,
            "misfit_base": self.misfit_base, "misfit_final": self.misfit_final,
            "candidates": [dict(c) for c in self.candidates],
            "where_after": [{"output": d.output, "band_rad_s": list(d.band_rad_s), "kind": d.kind, "misfit": d.misfit}
                            for d in self.where_after],
            "unphysical": [{**u, "params": dict(u["params"]), "bounds": list(u["bounds"])} for u in self.unphysical],
            "alpha": self.alpha, "conclusion": self.conclusion(),
        }

    def _unexplained(self) -> str:
        """What the library could not explain: the unphysical surrogates and where the misfit sits."""
        if not self.unphysical:
            return ""
        fits = "; ".join(
            f"{u['effect']} fits only with an unphysical value ("
            + ", ".join(f"{k} = {v:.3g}" for k, v in u["params"].items())
            + f", physical range [{u['bounds'][0]:g}, {u['bounds'][1]:g}]) and is not named" for u in self.unphysical)
        bands = ", ".join(f"{d.output} {d.band_rad_s[0]:.2f}-{d.band_rad_s[1]:.2f} rad/s ({d.misfit:.1f} x noise)"
                          for d in self.where_after)
        where = f"; it sits in {bands}" if bands else ""
        return (f"{fits}. The remaining misfit ({self.misfit_final:.2f} x noise) is unexplained by the "
                f"effects library{where}")

    def conclusion(self) -> str:
        rest = self._unexplained()
        if not self.steps:
            head = f"no significant missing effect at the {self.alpha:g} level (misfit {self.misfit_base:.2f} x noise)"
            return f"{head}. {rest}" if rest else head
        parts = []
        for s in self.steps:
            ties = f" (indistinguishable from {', '.join(s.indistinguishable_from)} with these data)"
            parts.append(s.effect + (ties if s.indistinguishable_from else ""))
        if self.misfit_base <= 1.0:
            shrink = "the base model was already within the noise; the effect is significant but small"
        elif self.misfit_final <= 1.05:
            shrink = "what remains is noise"
        else:
            shrink = f"{100 * self.gap_shrink:.0f} % of the gap above the noise removed"
        named = (f"missing: {'; then '.join(parts)}; misfit {self.misfit_base:.2f} -> {self.misfit_final:.2f} x noise "
                 f"({shrink})")
        return f"{named}. {rest}" if rest else named


class _Fitter:
    """Joint fits over maneuvers with fixed noise weights, for one model configuration."""

    def __init__(self, items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
                 fixed: Mapping[str, float], bounds: Mapping[str, tuple[float, float]] | None = None) -> None:
        self.items, self.noise, self.base = list(items), list(noise), base
        self.free, self.fixed, self.bounds = tuple(free), dict(fixed), dict(bounds or {})

    def fit(self, idx: Sequence[int]) -> Estimate:
        est = OutputErrorEstimator(self.items[0][1], model=self.base, free=self.free, fixed=self.fixed, noise_passes=1,
                                   bounds=self.bounds)
        return est.fit_many([self.items[i] for i in idx], weights=[1.0 / self.noise[i] for i in idx])

    def cost(self, est: Estimate, idx: Sequence[int]) -> tuple[float, int]:
        """Weighted cost sum |v|^2 / S over maneuvers idx with est's parameters, and the line count."""
        total, n = 0.0, 0
        for i in idx:
            d, ac = self.items[i]
            p = full_parameters(ac, self.base, {**self.fixed, **est.params})
            v = d.Y - evaluate(ResponseBasis(omega=d.omega, aircraft=ac), p).H * d.de
            total += float(np.sum(np.abs(v) ** 2 / self.noise[i]))
            n += v.size
        return total, n


@dataclass(frozen=True, kw_only=True, eq=False)
class _Trial:
    """One candidate effect fitted on top of the current model, and its scores."""

    effect: str
    cv_misfit: float
    misfit: float
    p_value: float
    fitter: _Fitter
    estimate: Estimate
    cost: float

    def ranking(self) -> dict[str, Any]:
        """The scores as the Diagnosis's first-round ranking lists them."""
        return {"effect": self.effect, "cv_misfit": self.cv_misfit, "misfit": self.misfit, "p_value": self.p_value}


def _opened(effect: str) -> dict[str, tuple[float, float]]:
    """The effect's bounds opened ten widths either side: where would it go if physics allowed?"""
    lo, hi = EFFECTS[effect].bounds
    return {p: (lo - 10.0 * (hi - lo), hi + 10.0 * (hi - lo)) for p in EFFECTS[effect].params}


def _at_bound(effect: str, est: Estimate) -> bool:
    return any(p in est.on_bound for p in EFFECTS[effect].params)


def _folds(n: int, k: int) -> list[list[int]]:
    k = max(2, min(k, n))
    return [list(range(i, n, k)) for i in range(k)]


def _cv(f: _Fitter, folds: list[list[int]]) -> float:
    """Cross-validated misfit: each fold scored with the parameters fitted to the others."""
    total, n = 0.0, 0
    all_idx = set(range(len(f.items)))
    for held in folds:
        est = f.fit(sorted(all_idx - set(held)))
        c, m = f.cost(est, held)
        total, n = total + c, n + m
    return total / n


def _bands(items: Sequence[Item], n_bands: int = 3) -> tuple[tuple[float, float], ...]:
    w = np.concatenate([d.omega for d, _ in items])
    edges = np.geomspace(w.min(), w.max() * (1 + 1e-9), n_bands + 1)
    return tuple((float(a), float(b)) for a, b in zip(edges[:-1], edges[1:]))


def locate(f: _Fitter, est: Estimate, bands: Sequence[tuple[float, float]],
           alpha: float) -> tuple[list[Discrepancy], dict[str, dict[str, float]]]:
    """Per output and band: misfit against the noise, its significance, and its kind."""
    found: list[Discrepancy] = []
    table: dict[str, dict[str, float]] = {}
    for j, out in enumerate(OUTPUTS):
        table[out] = {}
        for lo, hi in bands:
            chi2, dof, mag, ph, cnt = 0.0, 0, 0.0, 0.0, 0
            for i, (d, ac) in enumerate(f.items):
                sel = (d.omega >= lo) & (d.omega < hi)
                if not sel.any():
                    continue
                p = full_parameters(ac, f.base, {**f.fixed, **est.params})
                P = evaluate(ResponseBasis(omega=d.omega[sel], aircraft=ac), p).H[j] * d.de[sel]
                v = d.Y[j, sel] - P
                u = v * np.conj(P) / np.maximum(np.abs(P), 1e-300)
                chi2 += float(np.sum(2 * np.abs(v) ** 2 / f.noise[i][j, sel]))
                mag += float(np.sum(u.real**2))
                ph += float(np.sum(u.imag**2))
                dof += 2 * int(sel.sum())
                cnt += int(sel.sum())
            if dof == 0:
                continue
            misfit = chi2 / dof
            pval = float(stats.chi2.sf(chi2, dof))
            table[out][f"{lo:.2f}-{hi:.2f}"] = misfit
            if pval < alpha and misfit > 2.0:  # the noise estimate itself is good to some 20 %
                found.append(Discrepancy(output=out, band_rad_s=(lo, hi), kind="magnitude" if mag >= ph else "phase",
                                         misfit=misfit, p_value=pval))
    return found, table


def diagnose(items: Sequence[Item], *, base: ModelName = "steady", free: Sequence[str] = PAPER_FOUR,
             candidates: Sequence[str] = CANDIDATES, alpha: float = 0.01, folds: int = 4,
             tie_fraction: float = 0.1, max_steps: int = 3, min_gain: float = 0.01) -> Diagnosis:
    """Run the workflow on maneuvers ``items`` = [(ManeuverData, Aircraft at its flight condition), ...]."""
    if len(items) < 2:
        raise ValueError(f"diagnose needs at least 2 maneuvers for cross-validation; got {len(items)}")
    unknown = [c for c in candidates if c not in EFFECTS]
    if unknown:
        raise ValueError(f"unknown candidates {unknown}; effects are {', '.join(EFFECTS)}")
    # Noise from each maneuver's own base-model residuals (see model.noise for why residuals).
    noise = [np.maximum(noise_spectrum(d.de, OutputErrorEstimator(ac, model=base, free=free).fit(d).residuals), 1e-300)
             for d, ac in items]
    fold_idx = _folds(len(items), folds)
    everything = list(range(len(items)))
    cur = _Fitter(items, noise, base, free, {})
    est0 = cur.fit(everything)
    c0, n_lines = cur.cost(est0, everything)
    bands = _bands(items)
    where, table0 = locate(cur, est0, bands, alpha)
    cv_cur, est_cur, c_cur = _cv(cur, fold_idx), est0, c0
    steps: list[Step] = []
    remaining = list(candidates)
    first_round: list[dict[str, Any]] = []
    unphysical: dict[str, dict[str, Any]] = {}

    def f_test(c_before: float, c_after: float, k: int, n_free: int) -> float:
        dof2 = 2 * n_lines - n_free
        F = max((c_before - c_after) / k, 0.0) / max(c_after / dof2, 1e-300)
        return float(stats.f.sf(F, k, dof2))

    for _ in range(max_steps):
        scored: list[_Trial] = []
        for name in remaining:
            eff = EFFECTS[name]
            if all(q in cur.free for q in eff.params):
                continue  # already in the model (``--with``)
            trial = _Fitter(items, noise, base, (*cur.free, *eff.params), cur.fixed)
            est = trial.fit(everything)
            c1, _ = trial.cost(est, everything)
            unphysical.pop(name, None)  # judged again on top of the current model
            if _at_bound(name, est):
                # Held at its physical bound: not a candidate. Would it fit with the bound opened?
                wide = _Fitter(items, noise, base, trial.free, cur.fixed, bounds=_opened(name))
                est_w = wide.fit(everything)
                c_w, _ = wide.cost(est_w, everything)
                p_w = f_test(c_cur, c_w, len(eff.params), len(trial.free))
                if p_w < alpha / len(candidates) and c_cur - c_w >= 0.1 * max(c_cur - n_lines, 0.0):
                    unphysical[name] = {"effect": name, "params": {q: est_w.params[q] for q in eff.params},
                                        "bounds": eff.bounds, "misfit": c_w / n_lines, "p_value": p_w}
                continue
            scored.append(_Trial(effect=name, cv_misfit=_cv(trial, fold_idx), misfit=c1 / n_lines,
                                 p_value=f_test(c_cur, c1, len(eff.params), len(trial.free)), fitter=trial,
                                 estimate=est, cost=c1))
        if not scored:
            break
        scored.sort(key=lambda s: s.cv_misfit)
        if not first_round:
            first_round = [s.ranking() for s in scored]
        best = scored[0]
        # Statistically significant is not enough with thousands of lines: the effect must also
        # close a useful part of the gap (a tenth of it) or one per cent of the misfit.
        useful = cv_cur - best.cv_misfit >= max(min_gain * cv_cur, 0.1 * max(cv_cur - 1.0, 0.0))
        if not (best.p_value < alpha / len(candidates) and useful):
            break
        # Tied: another effect leaves a cross-validated misfit within tie_fraction of the best's
        # remaining excess over the noise (both leave about the same gap).
        tie_gap = tie_fraction * max(best.cv_misfit - 1.0, 0.0) + 0.02 * best.cv_misfit
        ties = tuple(s.effect for s in scored[1:] if s.p_value < alpha / len(candidates)
                     and s.cv_misfit - best.cv_misfit <= tie_gap)
        est_b = best.estimate
        eff = EFFECTS[best.effect]
        steps.append(Step(effect=best.effect, description=eff.description,
                          params={p: {"value": est_b.params[p], "std": est_b.std_corrected[p],
                                      **({"predicted": est_b.predicted[p]} if p in est_b.predicted else {})}
                                  for p in eff.params},
                          misfit_before=c_cur / n_lines, misfit_after=best.cost / n_lines, cv_before=cv_cur,
                          cv_after=best.cv_misfit, p_value=best.p_value, indistinguishable_from=ties))
        cur, est_cur, c_cur, cv_cur = best.fitter, est_b, best.cost, best.cv_misfit
        remaining = [r for r in remaining if r != best.effect and r not in ties]
        # What the named effect explains no longer speaks for an unphysical surrogate.
        unphysical.pop(best.effect, None)
    if steps:
        # The first noise estimate came from base-model residuals, which a gross model error
        # inflates; the named model's residuals give the better one. Report against it.
        noise = [np.maximum(noise_spectrum(d.de, d.Y - model_response((d, ac), base, {**cur.fixed, **est_cur.params})),
                            1e-300) for d, ac in items]
        cur = _Fitter(items, noise, base, cur.free, cur.fixed)
        first = _Fitter(items, noise, base, free, {})
        c0, c_cur = first.cost(est0, everything)[0], cur.cost(est_cur, everything)[0]
        where, table0 = locate(first, est0, bands, alpha)
    where_after, table1 = locate(cur, est_cur, bands, alpha)
    band_misfit = {o: {b: (table0[o][b], table1[o].get(b, float("nan"))) for b in table0[o]} for o in table0}
    return Diagnosis(base=base, where=tuple(where), where_after=tuple(where_after), steps=tuple(steps),
                     candidates=tuple(first_round), misfit_base=c0 / n_lines, misfit_final=c_cur / n_lines,
                     band_misfit=band_misfit, base_estimate=est0, final_estimate=est_cur, final_fixed=dict(cur.fixed),
                     alpha=alpha, bands_rad_s=bands, noise=tuple(noise), unphysical=tuple(unphysical.values()))


def model_response(item: Item, base: ModelName, params: Mapping[str, float]) -> np.ndarray:
    """H U of a fitted configuration on a maneuver's grid (for overlays)."""
    d, ac = item
    p = full_parameters(ac, base, params)
    return evaluate(ResponseBasis(omega=d.omega, aircraft=ac), p).H * d.de


__all__ = ["Diagnosis", "Discrepancy", "Step", "diagnose", "locate", "model_response", "StackedBasis"]
