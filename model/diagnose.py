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
   misfit and the last ends at its final misfit (``MISFITS`` says what each is computed over).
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
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import numpy as np
from scipy import stats

from .aircraft import Aircraft
from .effects import CANDIDATES, EFFECTS
from .estimate import PAPER_FOUR, Estimate, ManeuverData, OutputErrorEstimator, model_output
from .noise import band_p, band_variance, noise_weights
from .response import OUTPUTS, PARAMETERS, ModelName, ResponseBasis, StackedBasis, evaluate, full_parameters

Item = tuple[ManeuverData, Aircraft]

#: What each misfit of a diagnosis is computed over (the JSON's ``misfits`` and the text's legend).
MISFITS: Mapping[str, str] = {
    "misfit_base, misfit_final": (
        "headline: mean |v|^2 / S_noise over every line of every maneuver (both outputs, all frequencies), "
        "parameters fitted to all maneuvers at once; 1 = noise only"),
    "steps misfit_before, misfit_after": (
        "the headline's quantity for the model before and after each step: the first step starts at "
        "misfit_base and the last ends at misfit_final"),
    "steps cv_misfit_before, cv_misfit_after": (
        "the same mean, each maneuver scored with the effects' parameters fitted to the other maneuvers and its "
        "own base parameters refitted to it alone (cross-validation over maneuvers that does not punish base "
        "parameters that differ from input to input): it rises when an effect only fits noise"),
    "band misfit (where, where_after, band_misfit)": (
        "the same mean over the lines of one output in one frequency band"),
    "noise": (
        "S_noise is the named model's residual noise density (local polynomial method, per maneuver and "
        "output) times c, its simulated noise-only E[|v|^2 / S_hat] (1.01-1.06), so that 1 = noise only; the "
        "search itself ranked against the base model's, which a gross model error inflates"),
}


#: Effects that fit alike on elevator-only data (docs/DIAGNOSE_PAIRS.md): the delays, and the
#: alpha-dot family (q and alpha-dot nearly collinear; a small phase lead or lag of alpha).
FAMILIES: tuple[frozenset[str], ...] = (
    frozenset({"input_delay", "q_sensor_delay", "alpha_sensor_delay"}),
    frozenset({"Cmadot", "CLq", "CLadot", "unsteady_lift", "downwash_lag", "vane_offset", "alpha_sensor_delay",
               "alpha_sensor_lag"}),
)

#: Physical support of an effect, said when it is named before an equivalent one.
SUPPORT: Mapping[str, str] = {
    "input_delay": "an input delay is what autopilot logging produces (a held servo output, the surface behind it)",
    "CLq": "CL_q has a geometric prior (the tail's 2 (S_t/S)(l_t/c) CLa_t)",
    "unsteady_lift": "indicial theory predicts it (factor 1)",
    "downwash_lag": "indicial theory predicts it (factor 1)",
}


def _family(effect: str) -> list[str]:
    """The effects that fit alike with ``effect`` on elevator-only data, supported ones first."""
    out = sorted({a for f in FAMILIES if effect in f for a in f}, key=lambda a: (a not in SUPPORT, a))
    return out


def hz(label: str) -> str:
    """A band label ``lo-hi`` [rad/s] as ``lo-hi rad/s (lo-hi Hz)``: both units, as ``--band`` is in Hz."""
    try:
        lo, hi = (float(x) for x in label.split("-"))
    except ValueError:
        return f"{label} rad/s"
    return f"{label} rad/s ({lo / (2 * np.pi):.2f}-{hi / (2 * np.pi):.2f} Hz)"


def hz_range(label: str) -> list[float]:
    """A band label ``lo-hi`` [rad/s] as [lo, hi] in Hz."""
    lo, hi = (float(x) for x in label.split("-"))
    return [lo / (2 * np.pi), hi / (2 * np.pi)]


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
    params: Mapping[str, Mapping[str, float]]  # name -> {"value", "std"[, "predicted"]} [PARAMETERS' unit]
    misfit_before: float
    misfit_after: float
    cv_before: float
    cv_after: float
    p_value: float
    indistinguishable_from: tuple[str, ...]


def _units(names: Sequence[str]) -> dict[str, str]:
    return {n: PARAMETERS[n][0] for n in names if n in PARAMETERS}


def _value(name: str, v: float) -> str:
    """``name = value unit`` (the unit left out for dimensionless ones)."""
    unit = PARAMETERS[name][0] if name in PARAMETERS else "-"
    return f"{name} = {v:.3g}" + ("" if unit == "-" else f" {unit}")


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
    #: was found first and the named one has physical support), misfit, misfit_other, params_other, support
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
        """The JSON document of ``indicial diagnose --json``."""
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
            "units": self.units, "misfits": dict(MISFITS),
            "alpha": self.alpha, "verdict": self.verdict(), "conclusion": self.conclusion(),
        }

    def _unexplained(self) -> str:
        """What the library could not explain: the unphysical surrogates and where the misfit sits."""
        if not self.unphysical:
            return ""
        fits = "; ".join(
            f"{u['effect']} fits only with an unphysical value ("
            + ", ".join(_value(k, v) for k, v in u["params"].items())
            + f", {_ranges(u['limits'])}) and is not named" for u in self.unphysical)
        return (f"{fits}. The remaining misfit ({self.misfit_final:.2f} x noise) is unexplained by the effects "
                f"library{self._where()}")

    def _where(self) -> str:
        bands = ", ".join(f"{d.output} {hz(f'{d.band_rad_s[0]:.2f}-{d.band_rad_s[1]:.2f}')} ({d.misfit:.1f} x noise)"
                          for d in self.where_after)
        return f"; it sits in {bands}" if bands else ""

    def _band(self, out: str, band: str, misfit: float) -> str:
        """``q 0.71-1.93 rad/s (0.11-0.31 Hz) at 2.60 x noise (p = 0.0011, residual 6.5 % of the response)``."""
        p = self.band_p_after.get(out, {}).get(band)
        rel = self.band_relative_after.get(out, {}).get(band)
        notes = ([f"p = {p:.2g}"] if p is not None else []) + (
            [f"residual {100 * rel:.2g} % of the response"] if rel is not None and np.isfinite(rel) else [])
        return f"{out} {hz(band)} at {misfit:.2f} x noise" + (f" ({', '.join(notes)})" if notes else "")

    def verdict(self) -> str:
        """The last sentence of every diagnosis: the misfit left against the noise, and adequacy with its reason
        (the bands the model misses, worst first; or, adequate, the worst band and why it does not count)."""
        out, band, worst = self.worst_band
        model = f"{self.base} + {' + '.join(self.named)}" if self.steps else self.base
        head = f"Misfit left: {self.misfit_final:.2f} x noise overall; the model {model} is"
        if not np.isfinite(worst):
            return f"{head} not adequate: no band has lines to judge it on"
        bad = sorted(self.inadequate_bands, key=lambda c: -c[2])
        if bad:
            shown = "; ".join(self._band(o, b, m) for o, b, m, _ in bad[:3])
            more = f"; and {len(bad) - 3} more bands (JSON inadequate_bands)" if len(bad) > 3 else ""
            return f"{head} not adequate: {shown}{more}"
        return (f"{head} adequate: no band both above {self.adequate_within:g} x the noise and significant at "
                f"{self.alpha:g}, the worst {self._band(out, band, worst)}")

    def _equivalent(self) -> str:
        """One line per named effect that another fits (nearly) alike, the physically supported one first."""
        lines = []
        for x in self.equivalent_named:
            other = ", ".join(_value(k, v) for k, v in x["params_other"].items())
            if x["swapped"]:
                lines.append(f"{x['named']} is named before {x['other']} ({other}), which fits alike (misfit "
                             f"{x['misfit_other']:.2f} against {x['misfit']:.2f}): {x['support']}")
            else:
                why = f"; {SUPPORT[x['other']]}" if x["other"] in SUPPORT else ""
                lines.append(f"{x['other']} ({other}) fits nearly as well as {x['named']} (misfit "
                             f"{x['misfit_other']:.2f} against {x['misfit']:.2f}): these data cannot rule it out{why}")
        return "".join(f" Equivalent: {line}." for line in lines)

    def conclusion(self, not_seen: str = "") -> str:
        """The diagnosis in words; NOT_SEEN (what physics predicts and these data could not have seen)
        goes before the verdict, which is always the last sentence."""
        rest = self._unexplained()
        tail = (f" {rest}." if rest else "") + (f" Not seen: {not_seen}." if not_seen else "")
        tail += " " + self.verdict() + "."
        if not self.steps:
            pairs = " or pair of effects" if self.extra.get("searched_pairs") else ""
            if not self.adequate and not rest and self.misfit_base > self.adequate_within:  # far above the noise
                return (f"unexplained by the effects library: misfit {self.misfit_base:.2f} x noise, and no effect"
                        f"{pairs} of the library closes a significant, useful part of it at the {self.alpha:g} level"
                        f"{self._where()}.{tail}")
            return (f"no significant missing effect at the {self.alpha:g} level (misfit {self.misfit_base:.2f} x "
                    f"noise).{tail}")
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
        alts = "".join(f" As well explained by {' + '.join(a['effects'])} (misfit {a['misfit']:.2f})."
                       for a in self.alternatives)
        eqs = "".join(f" {e['text']}." for e in self.equivalences[:3])
        if len(self.equivalences) > 3:
            eqs += f" ({len(self.equivalences) - 3} more near-equivalences in the JSON.)"
        return f"{named}.{self._equivalent()}{alts}{eqs}{tail}"


class _Fitter:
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



def _ranges(limits: Mapping[str, tuple[float, float]]) -> str:
    """'physical range [lo, hi]' for one parameter, each parameter's own range for several."""
    if len({tuple(v) for v in limits.values()}) == 1:
        lo, hi = next(iter(limits.values()))
        return f"physical range [{lo:g}, {hi:g}]"
    return "physical ranges " + ", ".join(f"{k} [{lo:g}, {hi:g}]" for k, (lo, hi) in limits.items())


def _opened(effect: str) -> dict[str, tuple[float, float]]:
    """The effect's bounds opened ten widths either side: where would it go if physics allowed?"""
    return {p: (lo - 10.0 * (hi - lo), hi + 10.0 * (hi - lo)) for p, (lo, hi) in EFFECTS[effect].limits.items()}


def _at_bound(effect: str, est: Estimate) -> bool:
    return any(p in est.on_bound or p in est.at_limit for p in EFFECTS[effect].params)


def _folds(n: int, k: int) -> list[list[int]]:
    k = max(2, min(k, n))
    return [list(range(i, n, k)) for i in range(k)]


def _cv(f: _Fitter, folds: list[list[int]]) -> float:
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


def _bands(items: Sequence[Item], n_bands: int = 3) -> tuple[tuple[float, float], ...]:
    w = np.concatenate([d.omega for d, _ in items])
    edges = np.geomspace(w.min(), w.max() * (1 + 1e-9), n_bands + 1)
    return tuple((float(a), float(b)) for a, b in zip(edges[:-1], edges[1:]))


def locate(f: _Fitter, est: Estimate, bands: Sequence[tuple[float, float]], alpha: float,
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
class _Fit:
    """One set of effects fitted on top of the base model, with every fit held in its bounds."""

    effects: tuple[str, ...]  # in the order they were added
    fitter: _Fitter
    estimate: Estimate
    cost: float  # sum |v|^2 / S over all maneuvers
    admissible: bool  # no effect's parameter on its physical bound

    @property
    def key(self) -> frozenset[str]:
        return frozenset(self.effects)

    @property
    def n_params(self) -> int:
        return len(self.fitter.free) + self.fitter.nuisance


class _Search:
    """Fits of sets of effects over all maneuvers, cached by set."""

    def __init__(self, items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
                 fixed: Mapping[str, float]) -> None:
        self.items, self.noise, self.base, self.free, self.fixed = items, noise, base, tuple(free), fixed
        self.everything = list(range(len(items)))
        self.cache: dict[frozenset[str], _Fit] = {}

    def fit(self, effects: Sequence[str]) -> _Fit:
        key = frozenset(effects)
        if key not in self.cache:
            free = list(self.free)
            for e in effects:
                free += [p for p in EFFECTS[e].params if p not in free]
            f = _Fitter(self.items, self.noise, self.base, free, self.fixed)
            est = f.fit(self.everything)
            self.cache[key] = _Fit(effects=tuple(effects), fitter=f, estimate=est, cost=f.cost(est, self.everything)[0],
                                   admissible=not any(_at_bound(e, est) for e in effects))
        return self.cache[key]


def _f_test(c_before: float, c_after: float, k: int, n_free: int, n_lines: int) -> float:
    """p of the cost reduction c_before -> c_after for k extra parameters (2 n_lines real residuals)."""
    dof2 = 2 * n_lines - n_free
    F = max((c_before - c_after) / max(k, 1), 0.0) / max(c_after / dof2, 1e-300)
    return float(stats.f.sf(F, max(k, 1), dof2))


def _ordered(search: _Search, chosen: Sequence[str]) -> list[_Fit]:
    """The nested path to ``chosen``: each prefix adds the effect of ``chosen`` that lowers the cost most."""
    path: list[_Fit] = [search.fit(())]
    left = list(chosen)
    while left:
        # The effect added is tracked by name: the cache is keyed by set, so a fit made earlier in
        # another order (the pair search) lists its effects in that order.
        added = min(left, key=lambda e: search.fit((*path[-1].effects, e)).cost)
        path.append(search.fit((*path[-1].effects, added)))
        left.remove(added)
    return path


def _sensitivities(items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, point: Mapping[str, float],
                   names: Sequence[str]) -> np.ndarray:
    """Noise-weighted d(residual)/d(parameter) columns over all maneuvers, real and imaginary parts stacked."""
    rows = []
    for (d, ac), S in zip(items, noise):
        r = evaluate(ResponseBasis(omega=d.omega, aircraft=ac), full_parameters(ac, base, point), list(names))
        assert r.jacobian is not None
        J = r.jacobian * d.de[None, None, :] / np.sqrt(S)[:, None, :]  # (output, parameter, frequency)
        J = J.transpose(0, 2, 1).reshape(-1, len(names))
        rows += [J.real, J.imag]
    return np.concatenate(rows)


def equivalences(items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
                 point: Mapping[str, float], candidates: Sequence[str], named: Sequence[str], *,
                 collinear: float = 0.97) -> list[dict[str, Any]]:
    """Candidates these data cannot tell apart, from the Fisher information at ``point``.

    Each candidate with one parameter gives a sensitivity column; the base model's free
    parameters (always fitted) are projected out. Two candidates fitted together would have
    estimates correlated by -cos(angle) between their columns: ``|corr| >= collinear`` is
    "nearly collinear". A candidate whose column two others reproduce with
    ``R^2 >= 1 - (1 - collinear) / 30`` (0.999) is their sum in disguise (tau_de's column is exactly tau_alpha's plus
    tau_q's). Only relations with a named effect in them are returned.
    """
    cands = [c for c in candidates if len(EFFECTS[c].params) == 1 and EFFECTS[c].params[0] not in free]
    if len(cands) < 2:
        return []
    pars = [EFFECTS[c].params[0] for c in cands]
    Jb = _sensitivities(items, noise, base, point, list(free))
    Jc = _sensitivities(items, noise, base, point, pars)
    Jc = Jc - Jb @ np.linalg.lstsq(Jb, Jc, rcond=None)[0]
    norm = np.linalg.norm(Jc, axis=0)
    ok = norm > 1e-12 * max(norm.max(), 1e-300)
    found: list[dict[str, Any]] = []
    involved = set(named)
    collinear_pairs: set[frozenset[str]] = set()
    for i, j in combinations(range(len(cands)), 2):
        if not (ok[i] and ok[j]):
            continue
        corr = -float(Jc[:, i] @ Jc[:, j] / (norm[i] * norm[j]))
        if abs(corr) < collinear:
            continue
        collinear_pairs.add(frozenset((cands[i], cands[j])))
        if {cands[i], cands[j]} & involved:
            ratio = float(Jc[:, i] @ Jc[:, j] / norm[j] ** 2)
            found.append({"kind": "collinear", "effects": (cands[i], cands[j]), "correlation": corr,
                          "coefficients": {pars[j]: ratio},
                          "text": (f"{cands[i]} and {cands[j]} are nearly collinear on these data (fitted together "
                                   f"their estimates would be correlated {corr:+.3f}; a change d in {pars[i]} "
                                   f"looks like a change of {ratio:.3g} d in {pars[j]})")})
    # Collinear candidates stand for each other (a first-order lag is a delay to first order):
    # the sums are sought among one representative of each group, the named one if any.
    rep = list(range(len(cands)))
    for pair in collinear_pairs:
        i, j = sorted(cands.index(e) for e in pair)
        ri, rj = rep[i], rep[j]
        keep = rj if cands[rj] in involved and cands[ri] not in involved else ri
        rep = [keep if r in (ri, rj) else r for r in rep]
    reps = sorted({r for k, r in enumerate(rep) if ok[k]})
    r2_min = 1.0 - (1.0 - collinear) / 30.0  # a sum must be all but exact (0.999 at the default)
    for trio in combinations(reps, 3):
        if not {cands[k] for k in trio} & involved:
            continue
        forms = []
        for c in trio:
            a, b = (k for k in trio if k != c)
            A = Jc[:, [a, b]]
            beta, *_ = np.linalg.lstsq(A, Jc[:, c], rcond=None)
            r2 = 1.0 - float(np.sum((Jc[:, c] - A @ beta) ** 2)) / norm[c] ** 2
            # Said once per trio, in the form with the most positive terms ("a + b ≈ c").
            forms.append((-int(np.sum(beta > 0)), cands[c] not in involved, a, b, c, beta, r2))
        _, _, a, b, c, beta, r2 = min(forms, key=lambda f: f[:2])
        if r2 >= r2_min:
            sign = "+" if beta[1] > 0 else "-"
            found.append({"kind": "sum", "effects": (cands[a], cands[b], cands[c]), "r2": r2,
                          "coefficients": {pars[a]: float(beta[0]), pars[b]: float(beta[1])},
                          "text": (f"{cands[a]} {sign} {cands[b]} ≈ {cands[c]} on these data (a change d in "
                                   f"{pars[c]} looks like changes of {beta[0]:.3g} d in {pars[a]} and "
                                   f"{beta[1]:.3g} d in {pars[b]} together; R² = {r2:.4f})")})
    # Exact ones first (the delays' identity), then by strength.
    found.sort(key=lambda e: -(e.get("r2") or abs(e.get("correlation", 0.0))))
    return found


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
    # Noise from each maneuver's own base-model residuals (see model.noise for why residuals).
    noise = [noise_weights(d.de, OutputErrorEstimator(ac, model=base, free=free, whiteness=False).fit(d).residuals)
             for d, ac in items]
    fold_idx = _folds(len(items), folds)
    everything = list(range(len(items)))
    search = _Search(items, noise, base, free, {})
    root = search.fit(())
    est0 = root.estimate
    n_lines = root.fitter.cost(est0, everything)[1]
    bands = _bands(items)
    # --with effects are already in the model: not candidates.
    pool = [c for c in candidates if not all(q in free for q in EFFECTS[c].params)]
    crit = alpha / max(len(candidates), 1)

    # Beam search, size by size; the explanation grows only while the F test and the
    # cross-validated gain both say the larger set is worth its extra parameters.
    cv_memo: dict[frozenset[str], float] = {}

    def cv_of(f: _Fit) -> float:
        if f.key not in cv_memo:
            cv_memo[f.key] = _cv(f.fitter, fold_idx)
        return cv_memo[f.key]

    def passes(f: _Fit, against: _Fit, cv_against: float, level: float) -> bool:
        # Significant is not enough with thousands of lines: the set must also close a useful
        # part of the gap (a tenth of it) or one per cent of the misfit, on held-out maneuvers.
        p = _f_test(against.cost, f.cost, f.n_params - against.n_params, f.n_params, n_lines)
        if p >= level:
            return False
        return cv_against - cv_of(f) >= max(min_gain * cv_against, 0.1 * max(cv_against - 1.0, 0.0))

    chosen, cv_chosen = root, cv_of(root)
    level = [root]
    first_round: list[dict[str, Any]] = []
    best_level: list[_Fit] = []
    searched_pairs = False
    while len(chosen.effects) < max_steps:
        tried = {search.fit((*f.effects, c)) for f in level for c in pool if c not in f.effects}
        fits = sorted((f for f in tried if f.admissible), key=lambda f: f.cost)
        if not first_round and fits:
            first_round = [{"effect": f.effects[0], "cv_misfit": cv_of(f), "misfit": f.cost / n_lines,
                            "p_value": _f_test(root.cost, f.cost, f.n_params - root.n_params, f.n_params, n_lines)}
                           for f in fits]
            first_round.sort(key=lambda r: r["cv_misfit"])
        # The best-fitting few of this size, in order of fit: the first that passes is taken.
        ok = next((f for f in fits[:beam] if passes(f, chosen, cv_chosen, crit)), None)
        if ok is None and not chosen.effects and max_steps >= 2:
            # No single effect passes. Two effects can hide each other (an input delay that
            # alone fits only as a lead, with a CL_q that alone is too small to see): every
            # pair of the library, not only those built on the best singles, at alpha over
            # the number of pairs.
            pairs = list(combinations(pool, 2))
            fits = sorted((f for f in (search.fit(q) for q in pairs) if f.admissible), key=lambda f: f.cost)
            searched_pairs = True
            ok = next((f for f in fits[:beam] if passes(f, root, cv_chosen, alpha / max(len(pairs), 1))), None)
        if ok is None:
            break
        chosen, cv_chosen, best_level = ok, cv_of(ok), fits
        level = fits[:beam]

    # Ties: other admissible sets of the chosen size that leave about the same gap.
    m_best = chosen.cost / n_lines
    tie_gap = tie_fraction * max(m_best - 1.0, 0.0) + 0.02 * m_best

    # Equivalent explanations said, the physically supported one named first: a family member
    # that, swapped for a named effect, fits alike (within the tie) is named in its place when it
    # has physical support and the named one has none; one that closes most of what the named
    # effect closes is said beside it.
    alike: list[dict[str, Any]] = []
    for e in list(chosen.effects):
        rest = tuple(x for x in chosen.effects if x != e)
        without = search.fit(rest).cost
        closes = without - chosen.cost
        for a in _family(e):
            if a == e or a not in pool or a in chosen.effects:
                continue
            swap = search.fit((*rest, a))
            if not swap.admissible or closes <= 0:
                continue
            share = (without - swap.cost) / closes
            tied = swap.cost / n_lines - m_best <= tie_gap
            if tied and a in SUPPORT and e not in SUPPORT:
                alike.append({"named": a, "other": e, "fit_other": chosen, "swapped": True})
                chosen = swap
                m_best = chosen.cost / n_lines
                break
            if share >= 0.9 and swap.cost / n_lines - m_best <= 0.1 * m_best:  # nearly alike: within 10 % of it
                alike.append({"named": e, "other": a, "fit_other": swap, "swapped": False})
    if any(x["swapped"] for x in alike):
        cv_chosen = cv_of(chosen)
        alike = [x for x in alike if x["named"] in chosen.effects and x["other"] not in chosen.effects]
    ties = ([f for f in best_level if f.key != chosen.key and f.cost / n_lines - m_best <= tie_gap]
            if chosen.effects else [])

    # Unphysical surrogates, judged on top of the named model.
    unphysical: list[dict[str, Any]] = []
    for name in pool:
        if name in chosen.effects:
            continue
        trial = search.fit((*chosen.effects, name))
        if not _at_bound(name, trial.estimate):
            continue
        wide = _Fitter(items, noise, base, trial.fitter.free, {}, bounds=_opened(name))
        est_w = wide.fit(everything)
        c_w, _ = wide.cost(est_w, everything)
        p_w = _f_test(chosen.cost, c_w, trial.n_params - chosen.n_params, trial.n_params, n_lines)
        if p_w < crit and chosen.cost - c_w >= 0.1 * max(chosen.cost - n_lines, 0.0):
            unphysical.append({"effect": name, "params": {q: est_w.params[q] for q in EFFECTS[name].params},
                               "bounds": EFFECTS[name].bounds, "limits": EFFECTS[name].limits,
                               "misfit": c_w / n_lines, "p_value": p_w})

    path = _ordered(search, chosen.effects)
    est_fin = path[-1].estimate
    if chosen.effects:
        # The first noise estimate came from base-model residuals, which a gross model error
        # inflates; the named model's residuals give the better one. Report against it.
        noise = [noise_weights(d.de, d.Y - model_response((d, ac), base, est_fin.params)) for d, ac in items]
    report = [_Fitter(items, noise, base, f.fitter.free, {}) for f in path]
    costs = [r.cost(f.estimate, everything)[0] / n_lines for r, f in zip(report, path)]
    cvs = [_cv(r, fold_idx) for r in report] if chosen.effects else [cv_chosen]
    steps: list[Step] = []
    for k in range(1, len(path)):
        f = path[k]
        eff = EFFECTS[next(iter(set(f.effects) - set(path[k - 1].effects)))]  # the one this step added
        est_k = f.estimate
        # A tie that swaps this one effect for another: the step's effect is indistinguishable from it.
        swaps = tuple(next(iter(t.key - chosen.key)) for t in ties
                      if len(t.key - chosen.key) == 1 and chosen.key - t.key == {eff.name})
        steps.append(Step(effect=eff.name, description=eff.description,
                          params={p: {"value": est_k.params[p], "std": est_k.std_corrected[p],
                                      **({"predicted": est_k.predicted[p]} if p in est_k.predicted else {})}
                                  for p in eff.params},
                          misfit_before=costs[k - 1], misfit_after=costs[k], cv_before=cvs[k - 1], cv_after=cvs[k],
                          p_value=_f_test(costs[k - 1], costs[k], f.n_params - path[k - 1].n_params, f.n_params,
                                          n_lines),
                          indistinguishable_from=swaps))
    equivalent_named = []
    for x in alike:
        fo = x["fit_other"]
        m_other = _Fitter(items, noise, base, fo.fitter.free, {}).cost(fo.estimate, everything)[0] / n_lines
        equivalent_named.append({"named": x["named"], "other": x["other"], "swapped": x["swapped"],
                                 "misfit": costs[-1], "misfit_other": m_other,
                                 "params_other": {q: fo.estimate.params[q] for q in EFFECTS[x["other"]].params},
                                 "support": SUPPORT.get(x["named"], "")})
    alternatives = [{"effects": t.effects,
                     "misfit": _Fitter(items, noise, base, t.fitter.free, {}).cost(t.estimate, everything)[0] / n_lines}
                    for t in ties if len(t.key ^ chosen.key) > 2]
    where, table0 = locate(report[0], est0, bands, alpha)
    p_after: dict[str, dict[str, float]] = {}
    rel_after: dict[str, dict[str, float]] = {}
    where_after, table1 = locate(report[-1], est_fin, bands, alpha, p_after, rel_after)
    band_misfit = {o: {b: (table0[o][b], table1[o].get(b, float("nan"))) for b in table0[o]} for o in table0}
    point = {**est_fin.params}
    eqs = equivalences(items, noise, base, free, point, pool, chosen.effects, collinear=collinear)
    return Diagnosis(base=base, where=tuple(where), where_after=tuple(where_after), steps=tuple(steps),
                     candidates=tuple(first_round), misfit_base=costs[0], misfit_final=costs[-1],
                     band_misfit=band_misfit, base_estimate=est0, final_estimate=est_fin, final_fixed={},
                     alpha=alpha, bands_rad_s=bands, noise=tuple(noise), unphysical=tuple(unphysical),
                     alternatives=tuple(alternatives), equivalences=tuple(eqs), adequate_within=adequate_within,
                     band_p_after=p_after, band_relative_after=rel_after, equivalent_named=tuple(equivalent_named),
                     extra={"searched_pairs": searched_pairs})


def model_response(item: Item, base: ModelName, params: Mapping[str, float]) -> np.ndarray:
    """H U of a fitted configuration on a maneuver's grid (for overlays); with the phugoid fitted,
    plus the record's transient (each output weighted by its own power, for want of its noise)."""
    d, ac = item
    p = full_parameters(ac, base, params)
    power = np.mean(np.abs(d.Y) ** 2, axis=1, keepdims=True)
    return model_output(d, ac, p, weights=np.broadcast_to(1.0 / np.maximum(power, 1e-300), d.Y.shape),
                        transient="k_phugoid" in params)


__all__ = ["Diagnosis", "Discrepancy", "MISFITS", "Step", "diagnose", "equivalences", "locate", "model_response",
           "StackedBasis"]
