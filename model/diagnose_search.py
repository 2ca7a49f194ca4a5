"""The diagnosis's search: joint fits of sets of effects, the F test, cross-validation, the beam.

``model.diagnose`` runs these steps in order (its docstring says why each rule is what it is):
``beam_search`` grows the explanation size by size, ``supported_first`` names a physically
supported equivalent in place of one without support, ``unphysical`` finds the surrogates that
fit only beyond their bounds, and ``locate`` scores every output and band against the noise.
Numbers and frozen results only; the words are ``pipeline.diagnose_text``'s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
from scipy import stats

from .effects import EFFECTS
from .equivalences import SUPPORTED, family
from .estimate import OutputErrorEstimator
from .estimate_result import Estimate
from .noise import band_p, band_variance
from .response import OUTPUTS, ModelName, full_parameters
from .sensitivities import Item
from .transients import model_output


@dataclass(frozen=True, kw_only=True)
class Discrepancy:
    """A band of one output where the model misses by more than the noise."""

    output: str
    band_rad_s: tuple[float, float]
    kind: str  # "magnitude" or "phase"
    misfit: float  # mean |v|^2 / S_noise in the band (1 = noise)
    p_value: float


class Fitter:
    """Joint fits over maneuvers with fixed noise weights, for one model configuration."""

    def __init__(self, items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
                 fixed: Mapping[str, float], bounds: Mapping[str, tuple[float, float]] | None = None) -> None:
        self.items, self.noise, self.base = list(items), list(noise), base
        self.free, self.fixed, self.bounds = tuple(free), dict(fixed), dict(bounds or {})

    def fit(self, idx: Sequence[int]) -> Estimate:
        est = OutputErrorEstimator(self.items[0][1], model=self.base, free=self.free, fixed=self.fixed, noise_passes=1,
                                   whiteness=False, bounds=self.bounds)
        return est.fit_many([self.items[i] for i in idx], weights=[1.0 / self.noise[i] for i in idx])

    @property
    def four(self) -> bool:
        """Whether the configuration is the 4-state model, which carries each record's transient."""
        return "k_phugoid" in self.free or self.fixed.get("k_phugoid", 0.0) != 0.0

    @property
    def nuisance(self) -> int:
        """Parameters fitted besides ``free``: the four state changes of each record's transient."""
        return 4 * len(self.items) if self.four else 0

    def predict(self, est: Estimate, i: int) -> np.ndarray:
        """The configuration's outputs on maneuver i (alpha, q), its record transient fitted to i's own data."""
        d, ac = self.items[i]
        p = full_parameters(ac, self.base, {**self.fixed, **est.params})
        return model_output(d, ac, p, weights=1.0 / self.noise[i], transient=self.four)

    def cost(self, est: Estimate, idx: Sequence[int]) -> tuple[float, int]:
        """Weighted cost sum |v|^2 / S over maneuvers idx with est's parameters, and the line count.

        A record transient fitted to a held-out maneuver's own data takes E = 2 (4 real parameters,
        each 1/2 of a line's |v|^2 / S) from noise alone: that is added back, so that held-out scores
        stay unbiased between configurations with and without it.
        """
        total, n = 0.0, 0
        for i in idx:
            v = self.items[i][0].Y - self.predict(est, i)
            total += float(np.sum(np.abs(v) ** 2 / self.noise[i])) + (2.0 if self.four else 0.0)
            n += v.size
        return total, n


def opened(effect: str) -> dict[str, tuple[float, float]]:
    """The effect's bounds opened ten widths either side: where would it go if physics allowed?"""
    return {p: (lo - 10.0 * (hi - lo), hi + 10.0 * (hi - lo)) for p, (lo, hi) in EFFECTS[effect].limits.items()}


def at_bound(effect: str, est: Estimate) -> bool:
    return any(p in est.on_bound or p in est.at_limit for p in EFFECTS[effect].params)


def fold_indices(n: int, k: int) -> list[list[int]]:
    """K folds over n maneuvers (2 <= K <= n), maneuver i in fold i mod K."""
    k = max(2, min(k, n))
    return [list(range(i, n, k)) for i in range(k)]


def cross_validated(f: Fitter, folds: list[list[int]]) -> float:
    """Cross-validated misfit: each fold scored with the parameters fitted to the others.

    (Scoring held-out maneuvers with only the effects' parameters carried over and the base
    refitted per maneuver was tried for issue 24: it lowered the power of effects the base
    parameters partly absorb below what ``model.detectability`` claims, q_sensor_delay named in
    57 % of 40 seeds at its 80 % size, and it named the indicial effects on three logs at 0.95 x
    noise; docs/DIAGNOSE_SEARCH.md.)
    """
    total, n = 0.0, 0
    all_idx = set(range(len(f.items)))
    for held in folds:
        est = f.fit(sorted(all_idx - set(held)))
        c, m = f.cost(est, held)
        total, n = total + c, n + m
    return total / n


def bands_of(items: Sequence[Item], n_bands: int = 3) -> tuple[tuple[float, float], ...]:
    """``n_bands`` log-spaced bands [rad/s] over every maneuver's frequencies."""
    w = np.concatenate([d.omega for d, _ in items])
    edges = np.geomspace(w.min(), w.max() * (1 + 1e-9), n_bands + 1)
    return tuple((float(a), float(b)) for a, b in zip(edges[:-1], edges[1:]))


def locate(f: Fitter, est: Estimate, bands: Sequence[tuple[float, float]], alpha: float,
           pvalues: dict[str, dict[str, float]] | None = None, relative: dict[str, dict[str, float]] | None = None,
           ) -> tuple[list[Discrepancy], dict[str, dict[str, float]]]:
    """Per output and band: misfit against the noise, its significance, and its kind.

    ``pvalues``, when given, is filled with each band's chi-square p-value under "noise only";
    ``relative`` with its RMS residual over the RMS model response, sqrt(sum |v|^2 / sum |H U|^2).
    """
    found: list[Discrepancy] = []
    table: dict[str, dict[str, float]] = {}
    predicted = [f.predict(est, i) for i in range(len(f.items))]
    for j, out in enumerate(OUTPUTS):
        table[out] = {}
        for lo, hi in bands:
            chi2, dof, mag, ph, cnt, v2, p2, var = 0.0, 0, 0.0, 0.0, 0, 0.0, 0.0, 0.0
            for i, (d, _) in enumerate(f.items):
                sel = (d.omega >= lo) & (d.omega < hi)
                if not sel.any():
                    continue
                var += 4.0 * band_variance(d.de, np.flatnonzero(sel))  # of chi2's part from here
                P = predicted[i][j, sel]
                v = d.Y[j, sel] - P
                u = v * np.conj(P) / np.maximum(np.abs(P), 1e-300)
                chi2 += float(np.sum(2 * np.abs(v) ** 2 / f.noise[i][j, sel]))
                mag += float(np.sum(u.real**2))
                ph += float(np.sum(u.imag**2))
                dof += 2 * int(sel.sum())
                cnt += int(sel.sum())
                v2 += float(np.sum(np.abs(v) ** 2))
                p2 += float(np.sum(np.abs(P) ** 2))
            if dof == 0:
                continue
            misfit = chi2 / dof
            pval = band_p(chi2, dof, var)
            table[out][f"{lo:.2f}-{hi:.2f}"] = misfit
            if pvalues is not None:
                pvalues.setdefault(out, {})[f"{lo:.2f}-{hi:.2f}"] = pval
            if relative is not None:
                relative.setdefault(out, {})[f"{lo:.2f}-{hi:.2f}"] = float(np.sqrt(v2 / p2)) if p2 > 0 else float("inf")
            if pval < alpha and misfit > 2.0:  # the noise estimate itself is good to some 20 %
                found.append(Discrepancy(output=out, band_rad_s=(lo, hi), kind="magnitude" if mag >= ph else "phase",
                                         misfit=misfit, p_value=pval))
    return found, table


@dataclass(frozen=True, kw_only=True, eq=False)
class Fit:
    """One set of effects fitted on top of the base model, with every fit held in its bounds."""

    effects: tuple[str, ...]  # in the order they were added
    fitter: Fitter
    estimate: Estimate
    cost: float  # sum |v|^2 / S over all maneuvers
    admissible: bool  # no effect's parameter on its physical bound

    @property
    def key(self) -> frozenset[str]:
        return frozenset(self.effects)

    @property
    def n_params(self) -> int:
        return len(self.fitter.free) + self.fitter.nuisance


class Search:
    """Fits of sets of effects over all maneuvers, cached by set, and their cross-validated misfits."""

    def __init__(self, items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
                 fixed: Mapping[str, float], *, folds: list[list[int]]) -> None:
        self.items, self.noise, self.base, self.free, self.fixed = items, noise, base, tuple(free), fixed
        self.folds = folds
        self.everything = list(range(len(items)))
        self.cache: dict[frozenset[str], Fit] = {}
        self._cv: dict[frozenset[str], float] = {}

    def fit(self, effects: Sequence[str]) -> Fit:
        key = frozenset(effects)
        if key not in self.cache:
            free = list(self.free)
            for e in effects:
                free += [p for p in EFFECTS[e].params if p not in free]
            f = Fitter(self.items, self.noise, self.base, free, self.fixed)
            est = f.fit(self.everything)
            self.cache[key] = Fit(effects=tuple(effects), fitter=f, estimate=est, cost=f.cost(est, self.everything)[0],
                                  admissible=not any(at_bound(e, est) for e in effects))
        return self.cache[key]

    def cv(self, f: Fit) -> float:
        """The fit's cross-validated misfit (folds over maneuvers), computed once per set."""
        if f.key not in self._cv:
            self._cv[f.key] = cross_validated(f.fitter, self.folds)
        return self._cv[f.key]


def f_test(c_before: float, c_after: float, k: int, n_free: int, n_lines: int) -> float:
    """p of the cost reduction c_before -> c_after for k extra parameters (2 n_lines real residuals)."""
    dof2 = 2 * n_lines - n_free
    F = max((c_before - c_after) / max(k, 1), 0.0) / max(c_after / dof2, 1e-300)
    return float(stats.f.sf(F, max(k, 1), dof2))


def ordered(search: Search, chosen: Sequence[str]) -> list[Fit]:
    """The nested path to ``chosen``: each prefix adds the effect of ``chosen`` that lowers the cost most."""
    path: list[Fit] = [search.fit(())]
    left = list(chosen)
    while left:
        # The effect added is tracked by name: the cache is keyed by set, so a fit made earlier in
        # another order (the pair search) lists its effects in that order.
        added = min(left, key=lambda e: search.fit((*path[-1].effects, e)).cost)
        path.append(search.fit((*path[-1].effects, added)))
        left.remove(added)
    return path


@dataclass(frozen=True, kw_only=True)
class Rule:
    """When a larger set is worth its extra parameters (``model.diagnose``'s settings)."""

    n_lines: int  # lines over all maneuvers (each 2 real residuals)
    level: float  # the F test's level for one more effect: alpha / n_candidates
    alpha: float  # split over the pairs when every pair is searched
    min_gain: float  # the cross-validated gain asked, as a fraction of the misfit
    beam: int  # sets of each size kept and extended
    max_steps: int

    def passes(self, search: Search, f: Fit, against: Fit, cv_against: float, level: float) -> bool:
        # Significant is not enough with thousands of lines: the set must also close a useful
        # part of the gap (a tenth of it) or one per cent of the misfit, on held-out maneuvers.
        p = f_test(against.cost, f.cost, f.n_params - against.n_params, f.n_params, self.n_lines)
        if p >= level:
            return False
        return cv_against - search.cv(f) >= max(self.min_gain * cv_against, 0.1 * max(cv_against - 1.0, 0.0))


@dataclass(frozen=True, kw_only=True, eq=False)
class Found:
    """What the beam search named: the set, the first round's ranking, the fits of the chosen size."""

    chosen: Fit
    first_round: tuple[Mapping[str, Any], ...]  # effect, cv_misfit, misfit, p_value; best cross-validated first
    best_level: tuple[Fit, ...]  # the admissible fits of the chosen size, best first
    searched_pairs: bool  # no single effect passed and every pair was tried


def beam_search(search: Search, pool: Sequence[str], rule: Rule) -> Found:
    """Size by size: the explanation grows only while the F test and the cross-validated gain both say
    the larger set is worth its extra parameters."""
    root = search.fit(())
    chosen, cv_chosen = root, search.cv(root)
    level = [root]
    first_round: list[dict[str, Any]] = []
    best_level: list[Fit] = []
    searched_pairs = False
    while len(chosen.effects) < rule.max_steps:
        tried = {search.fit((*f.effects, c)) for f in level for c in pool if c not in f.effects}
        fits = sorted((f for f in tried if f.admissible), key=lambda f: f.cost)
        if not first_round and fits:
            first_round = [{"effect": f.effects[0], "cv_misfit": search.cv(f), "misfit": f.cost / rule.n_lines,
                            "p_value": f_test(root.cost, f.cost, f.n_params - root.n_params, f.n_params,
                                              rule.n_lines)}
                           for f in fits]
            first_round.sort(key=lambda r: r["cv_misfit"])
        # The best-fitting few of this size, in order of fit: the first that passes is taken.
        ok = next((f for f in fits[:rule.beam] if rule.passes(search, f, chosen, cv_chosen, rule.level)), None)
        if ok is None and not chosen.effects and rule.max_steps >= 2:
            # No single effect passes. Two effects can hide each other (an input delay that
            # alone fits only as a lead, with a CL_q that alone is too small to see): every
            # pair of the library, not only those built on the best singles, at alpha over
            # the number of pairs.
            pairs = list(combinations(pool, 2))
            fits = sorted((f for f in (search.fit(q) for q in pairs) if f.admissible), key=lambda f: f.cost)
            searched_pairs = True
            pair_level = rule.alpha / max(len(pairs), 1)
            ok = next((f for f in fits[:rule.beam] if rule.passes(search, f, root, cv_chosen, pair_level)), None)
        if ok is None:
            break
        chosen, cv_chosen, best_level = ok, search.cv(ok), fits
        level = fits[:rule.beam]
    return Found(chosen=chosen, first_round=tuple(first_round), best_level=tuple(best_level),
                 searched_pairs=searched_pairs)


@dataclass(frozen=True, kw_only=True, eq=False)
class Named:
    """The named set after supported equivalents were put first, what fits alike, and the ties."""

    chosen: Fit
    #: named, other, fit_other, swapped: a family member that fits (nearly) alike with a named effect
    alike: tuple[Mapping[str, Any], ...]
    ties: tuple[Fit, ...]  # other admissible sets of the chosen size that leave about the same gap


def supported_first(search: Search, found: Found, pool: Sequence[str], *, n_lines: int,
                    tie_fraction: float) -> Named:
    """Equivalent explanations, the physically supported one named first.

    A family member that, swapped for a named effect, fits alike (within the tie) is named in its
    place when it has physical support and the named one has none; one that closes most of what
    the named effect closes is kept beside it.
    """
    chosen = found.chosen
    m_best = chosen.cost / n_lines
    tie_gap = tie_fraction * max(m_best - 1.0, 0.0) + 0.02 * m_best
    alike: list[dict[str, Any]] = []
    for e in list(chosen.effects):
        rest = tuple(x for x in chosen.effects if x != e)
        without = search.fit(rest).cost
        closes = without - chosen.cost
        for a in family(e):
            if a == e or a not in pool or a in chosen.effects:
                continue
            swap = search.fit((*rest, a))
            if not swap.admissible or closes <= 0:
                continue
            share = (without - swap.cost) / closes
            tied = swap.cost / n_lines - m_best <= tie_gap
            if tied and a in SUPPORTED and e not in SUPPORTED:
                alike.append({"named": a, "other": e, "fit_other": chosen, "swapped": True})
                chosen = swap
                m_best = chosen.cost / n_lines
                break
            if share >= 0.9 and swap.cost / n_lines - m_best <= 0.1 * m_best:  # nearly alike: within 10 % of it
                alike.append({"named": e, "other": a, "fit_other": swap, "swapped": False})
    if any(x["swapped"] for x in alike):
        alike = [x for x in alike if x["named"] in chosen.effects and x["other"] not in chosen.effects]
    ties = ([f for f in found.best_level if f.key != chosen.key and f.cost / n_lines - m_best <= tie_gap]
            if chosen.effects else [])
    return Named(chosen=chosen, alike=tuple(alike), ties=tuple(ties))


def unphysical(search: Search, chosen: Fit, pool: Sequence[str], *, n_lines: int, level: float
               ) -> list[dict[str, Any]]:
    """Candidates that, added to the named model, end on a bound and, refitted with the bounds opened,
    would close a significant, useful part of the gap: effect, params (the values they want),
    bounds, limits, misfit, p_value. Never named."""
    found: list[dict[str, Any]] = []
    everything = search.everything
    for name in pool:
        if name in chosen.effects:
            continue
        trial = search.fit((*chosen.effects, name))
        if not at_bound(name, trial.estimate):
            continue
        wide = Fitter(search.items, search.noise, search.base, trial.fitter.free, {}, bounds=opened(name))
        est_w = wide.fit(everything)
        c_w, _ = wide.cost(est_w, everything)
        p_w = f_test(chosen.cost, c_w, trial.n_params - chosen.n_params, trial.n_params, n_lines)
        if p_w < level and chosen.cost - c_w >= 0.1 * max(chosen.cost - n_lines, 0.0):
            found.append({"effect": name, "params": {q: est_w.params[q] for q in EFFECTS[name].params},
                          "bounds": EFFECTS[name].bounds, "limits": EFFECTS[name].limits,
                          "misfit": c_w / n_lines, "p_value": p_w})
    return found


__all__ = ["Discrepancy", "Fit", "Fitter", "Found", "Named", "Rule", "Search", "at_bound", "bands_of",
           "beam_search", "cross_validated", "f_test", "fold_indices", "locate", "opened", "ordered",
           "supported_first", "unphysical"]
