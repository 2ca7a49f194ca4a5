"""Ensemble statistics: the paper's three problems, tested per parameter and model.

Given one row per maneuver and model (``pipeline.results.LogResult.rows``):

1. *Different values under similar conditions.* Within each flight-condition group
   (airspeed bins of ``SPEED_BIN`` m/s), Cochran's homogeneity statistic
   Q = sum (theta_i - theta_w)^2 / sigma_i^2 against chi^2(n - 1): a small p-value says the
   estimates differ by more than their own error bars allow. Groups are pooled (Q and the
   degrees of freedom add).
2. *Variances too optimistic against the ensemble.* ratio = ensemble std / mean reported
   std, with a 95 % interval from chi^2(n - 1) (the ensemble variance of n honest estimates
   is sigma^2 chi^2(n-1)/(n-1)). An interval above 1 says the error bars are too small.
   Both the conventional and the coloured-residual-corrected std are tested. The mean of
   the reported std is the quadratic mean sqrt(mean sigma_i^2): maneuvers differ in
   information (a chirp's error bar is a fraction of a doublet's), and for honest
   estimates of one value the ensemble variance is the mean of their variances.
3. *Dependence on the control input.* Weighted one-way ANOVA of the estimates by input
   type (Welch's F test for unequal variances); a small p-value says the estimate depends on
   the input flown.

Where problem 1 is found the maneuvers' error bars miss a part of their error; each fit's corrected
std widened by its group's Birge ratio where the group's scatter fails the test (``scale_factor``) is
the error bar the scatter allows: ``ensemble_std``, the results table's ``<param>_std_ensemble``, and
per group the weighted mean with its widened std (``by_condition``).

The verdict "present" uses ``ALPHA`` = 0.01 throughout unless the settings
(``EnsembleOptions``) say otherwise.

Flagged fits (on a bound, not converged, percent fit below the settings' threshold:
``results.fit_flags``) are left out of every figure unless ``keep_flagged``: an estimate
pinned to a bound carries no error bar worth testing. ``flagged_fits`` says how many were
left out and why.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Final, cast

import numpy as np
import pandas as pd
from indicial.ingest.signals.vetting import split_reasons
from scipy import stats

from . import schema
from .pooled import weighted

ALPHA: Final = 0.01
SPEED_BIN: Final = 3.0  # [m/s] flight-condition groups


def ratio_ci(ratio: float, n: int, level: float = 0.95) -> tuple[float, float]:
    """Confidence interval of std_ensemble / std_true from chi^2(n - 1)."""
    if n < 2 or not np.isfinite(ratio):
        return (float("nan"), float("nan"))
    a = (1 - level) / 2
    lo = ratio * np.sqrt((n - 1) / stats.chi2.ppf(1 - a, n - 1))
    hi = ratio * np.sqrt((n - 1) / stats.chi2.ppf(a, n - 1))
    return (float(lo), float(hi))


def homogeneity(values: np.ndarray, stds: np.ndarray, groups: np.ndarray) -> tuple[float, int, float]:
    """Pooled Cochran Q over groups: (Q, dof, p-value)."""
    Q, dof = 0.0, 0
    for g in np.unique(groups):
        sel = groups == g
        if np.count_nonzero(sel) < 2:
            continue
        Q += weighted(values[sel], stds[sel])[2]
        dof += int(np.count_nonzero(sel)) - 1
    p = float(stats.chi2.sf(Q, dof)) if dof > 0 else float("nan")
    return Q, dof, p


def scale_factor(Q: float, n: int, alpha: float = ALPHA) -> float:
    """How much n estimates' error bars are widened: the Birge ratio sqrt(Q / (n - 1)) where their scatter
    fails Cochran's test at level ``alpha`` (problem 1 in their group), else 1; NaN for fewer than 2.

    Estimates of one value that scatter beyond their error bars say the error bars miss a part of the
    error: an aircraft not linear over the maneuvers flown gives each input its own describing function,
    each fitted to the noise, which no residual test of one fit sees. Widening each error bar by the
    ratio makes the scatter what they allow (the Particle Data Group's scale factor, here only where the
    test finds the scatter, so that honest error bars are left as they are). Two or three maneuvers give
    a rough factor (its relative error about 1/sqrt(2 (n - 1))). On the JSBSim fleet's three maneuvers per
    trim over 8 noise seeds the truth lies within 2 widened std in 93.4 % of the (maneuver, parameter)
    pairs, 89.2 % within the corrected std (the J3Cub, not linear over its maneuvers: 88 % against 55 %;
    ``python -m bench.fleet_coverage``)."""
    if n < 2:
        return float("nan")
    return max(1.0, float(np.sqrt(Q / (n - 1)))) if stats.chi2.sf(Q, n - 1) < alpha else 1.0


def group_scale(values: np.ndarray, stds: np.ndarray, alpha: float = ALPHA) -> float:
    """One group's ``scale_factor`` over its finite estimates (NaN for fewer than 2)."""
    ok = np.isfinite(values) & np.isfinite(stds)
    n = int(np.count_nonzero(ok))
    return scale_factor(weighted(values[ok], stds[ok])[2], n, alpha) if n >= 2 else float("nan")


def condition_groups(df: pd.DataFrame, speed_bin_mps: float = SPEED_BIN) -> np.ndarray:
    """Each row's flight-condition group: its airspeed bin ``speed_bin_mps`` wide [m/s]."""
    return np.round(df[schema.AIRSPEED_MPS].to_numpy(float) / speed_bin_mps).astype(int)


def ensemble_std(df: pd.DataFrame, param: str, speed_bin_mps: float = SPEED_BIN, alpha: float = ALPHA) -> np.ndarray:
    """Per row (one model's fits), the corrected std of ``param`` widened by its condition group's
    ``scale_factor`` at test level ``alpha``; NaN where the group holds one estimate (nothing to check it
    against)."""
    v = df[schema.value_col(param)].to_numpy(float)
    sc = df[schema.std_corrected_col(param)].to_numpy(float)
    groups = condition_groups(df, speed_bin_mps)
    out = np.full(v.size, np.nan)
    for g in np.unique(groups):
        sel = (groups == g) & np.isfinite(v) & np.isfinite(sc)
        out[sel] = sc[sel] * group_scale(v[sel], sc[sel], alpha)  # NaN where it holds fewer than 2
    return out


def welch_anova(values: np.ndarray, stds: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """Welch's heteroscedastic one-way ANOVA of values by label: (F, p-value)."""
    groups = [values[labels == g] for g in np.unique(labels)]
    groups = [g for g in groups if g.size >= 2]
    k = len(groups)
    if k < 2:
        return float("nan"), float("nan")
    n = np.array([g.size for g in groups], float)
    m = np.array([g.mean() for g in groups])
    var = np.array([g.var(ddof=1) for g in groups])
    w = n / np.maximum(var, 1e-300)
    mw = np.sum(w * m) / np.sum(w)
    A = np.sum(w * (m - mw) ** 2) / (k - 1)
    tmp = np.sum((1 - w / np.sum(w)) ** 2 / (n - 1))
    B = 1 + 2 * (k - 2) / (k**2 - 1) * tmp
    F = A / B
    df2 = (k**2 - 1) / (3 * tmp)
    return float(F), float(stats.f.sf(F, k - 1, df2))


def parameter_stats(df: pd.DataFrame, param: str, *, ratio_level: float = 0.95,
                    speed_bin_mps: float = SPEED_BIN, alpha: float = ALPHA) -> dict[str, Any]:
    """All figures for one parameter and one model's rows (airspeed groups ``speed_bin_mps`` wide [m/s];
    each group's error bars widened where its scatter fails the test at level ``alpha``)."""
    v = df[schema.value_col(param)].to_numpy(float)
    s = df[schema.std_col(param)].to_numpy(float)
    sc = df[schema.std_corrected_col(param)].to_numpy(float)
    n = v.size
    sd = float(np.std(v, ddof=1)) if n > 1 else float("nan")
    rep, rep_c = float(np.sqrt(np.mean(s**2))), float(np.sqrt(np.mean(sc**2)))
    ratio, ratio_c = sd / rep, sd / rep_c
    groups = condition_groups(df, speed_bin_mps)
    Q, dof, p_hom = homogeneity(v, sc, groups)
    F, p_in = welch_anova(v, sc, df[schema.INPUT].to_numpy(str))
    by_input = {k: {"n": int(g.size), "mean": float(g.mean()),
                    "std": float(g.std(ddof=1)) if g.size > 1 else float("nan")}
                for k, g in df.groupby(schema.INPUT)[schema.value_col(param)]}
    by_condition = {f"{cast(int, b) * speed_bin_mps:.0f} m/s": _condition(v[groups == b], sc[groups == b], alpha)
                    for b in np.unique(groups)}
    return {
        "n": n, "mean": float(np.mean(v)), "std": sd,
        "not_tested": _untested(n, sc, by_condition, by_input, p_hom, ratio_c, p_in),
        "mean_reported_std": rep, "mean_reported_std_corrected": rep_c,
        "ratio": ratio, "ratio_ci": list(ratio_ci(ratio, n, ratio_level)),
        "ratio_corrected": ratio_c, "ratio_corrected_ci": list(ratio_ci(ratio_c, n, ratio_level)),
        "homogeneity_Q": Q, "homogeneity_dof": dof, "homogeneity_p": p_hom,
        "input_dependence_F": F, "input_dependence_p": p_in,
        "by_input": by_input, "by_condition": by_condition,
    }


def with_ensemble_std(df: pd.DataFrame, params: Sequence[str], *, alpha: float = ALPHA,
                      speed_bin_mps: float = SPEED_BIN, keep_flagged: bool = False) -> pd.DataFrame:
    """The results table with each parameter's ``std_ensemble_col`` after its corrected std, per model
    over the fits the statistics use (``summarise``); NaN for the fits they leave out."""
    used = ~flagged_mask(df) if not keep_flagged else pd.Series(True, index=df.index)
    cols: dict[str, pd.Series] = {}
    for p in params:
        if schema.value_col(p) not in df or schema.std_corrected_col(p) not in df:
            continue
        col = pd.Series(np.nan, index=df.index)
        for _, g in df[used].groupby(schema.MODEL):
            col.loc[g.index] = ensemble_std(g, p, speed_bin_mps, alpha)
        cols[schema.std_ensemble_col(p)] = col
    order: list[str] = []
    for c in df.columns:  # each beside the std it widens
        order.append(c)
        wide = schema.std_ensemble_col(str(c).removesuffix("_std_corrected"))
        if str(c).endswith("_std_corrected") and wide in cols:
            order.append(wide)
    return df.assign(**cols)[order]


def _condition(v: np.ndarray, sc: np.ndarray, alpha: float) -> dict[str, Any]:
    """One flight-condition group's figures: the plain mean and std of its estimates, their weighted mean
    with its std from the corrected error bars, the group's ``scale_factor`` and that std widened by it
    (the group's estimate and the error bar its scatter allows; NaN where it holds one estimate)."""
    n = int(v.size)
    mean_w, std_w, _ = weighted(v, sc) if n else (float("nan"),) * 3
    S = group_scale(v, sc, alpha)
    return {"n": n, "mean": float(v.mean()), "std": float(v.std(ddof=1)) if n > 1 else float("nan"),
            "weighted_mean": mean_w, "weighted_mean_std": std_w, "scale_factor": S,
            "weighted_mean_std_scaled": std_w * S}


def _untested(n: int, stds: np.ndarray, by_condition: Mapping[Any, Any], by_input: Mapping[Any, Any], p_hom: float,
              ratio: float, p_in: float) -> dict[str, str]:
    """Why each problem that could not be tested was not (problem key -> reason); tested ones are absent."""
    def counts(groups: Mapping[Any, Any]) -> str:
        return ", ".join(f"{k} n = {g['n']}" for k, g in groups.items())

    few = f"{n} estimate{'s' * (n != 1)}, a test needs 2 or more"
    no_std = "no finite error bars" if not np.isfinite(stds).any() else ""
    out: dict[str, str] = {}
    if not np.isfinite(p_hom):
        out["1_scatter_under_similar_conditions"] = (
            few if n < 2 else no_std or f"no airspeed group holds 2 or more estimates ({counts(by_condition)})")
    if not np.isfinite(ratio):
        out["2_variances_too_optimistic"] = few if n < 2 else no_std or "no finite error bars"
    if not np.isfinite(p_in):
        out["3_input_dependence"] = (
            few if n < 2 else f"one input type ({counts(by_input)})" if len(by_input) == 1
            else f"fewer than 2 input types with 2 or more estimates each ({counts(by_input)})")
    return out


def flagged_mask(df: pd.DataFrame) -> pd.Series:
    """Which rows are flagged fits; rows from before the ``flagged`` column: not converged or on a bound."""
    if schema.FLAGGED in df:
        return df[schema.FLAGGED].astype(bool)
    bound = df[schema.ON_BOUND].fillna("").astype(str) != "" if schema.ON_BOUND in df else False
    return ~df[schema.CONVERGED].astype(bool) | bound


def flagged_fits(df: pd.DataFrame, *, keep: bool, min_fit_percent: float, max_cifer_cost: float = 100.0,
                 whiteness_alpha: float = 0.001, adequacy_alpha: float = 0.0) -> dict[str, Any]:
    """How many fits are flagged, per model and per reason (the text before a flag's colon: "on a
    bound", "CIFER cost", "residuals not white", "implausible sign", ...), and which; ``excluded``
    says whether the statistics left them out; the thresholds the rules used beside them.

    ``inadequate`` counts the fits flagged "model inadequate" per model (``results.CAUTIONS``): they
    stay in the statistics (a caution, not a failed fit) and are counted apart."""
    mask = flagged_mask(df) if len(df) else pd.Series(dtype=bool)
    bad = df[mask] if len(df) else df
    reasons: dict[str, int] = {}
    fits = []
    for _, r in bad.iterrows():
        flags = split_reasons(str(r.get(schema.FLAGS, "") or "")) or ["not converged or on a bound"]
        for f in flags:
            kind = f.split(":")[0]  # "on a bound", "not converged", "fit below 50%"
            reasons[kind] = reasons.get(kind, 0) + 1
        fits.append({"log": str(r[schema.LOG]), "index": int(r[schema.INDEX]), "model": str(r[schema.MODEL]),
                     "flags": flags})
    by_model = {str(m): int(n) for m, n in bad.groupby(schema.MODEL).size().items()} if len(bad) else {}
    used = (df if keep else df[~mask]) if len(df) else df  # the fits the statistics use
    by_used = used.groupby(schema.MODEL) if len(used) else ()
    inadequate = ({str(m): int(g[schema.MODEL_INADEQUATE].astype(bool).sum()) for m, g in by_used}
                  if schema.MODEL_INADEQUATE in used else {})
    return {"excluded": not keep, "min_fit_percent": min_fit_percent, "max_cifer_cost": max_cifer_cost,
            "whiteness_alpha": whiteness_alpha, "adequacy_alpha": adequacy_alpha, "n": len(fits),
            "by_model": by_model, "by_reason": reasons, "fits": fits,
            "inadequate": {m: n for m, n in inadequate.items() if n},
            "used": {str(m): len(g) for m, g in by_used}}


def inadequate_counts(flagged: Mapping[str, Any]) -> str:
    """"steady 11 of 24" per model: the model-inadequate fits among those the statistics use
    (``flagged_fits``'s ``inadequate`` and ``used``); empty when there is none."""
    used = flagged.get("used") or {}
    return ", ".join(f"{m} {n} of {used.get(m, n)}" for m, n in (flagged.get("inadequate") or {}).items())


def summarise(df: pd.DataFrame, params: Sequence[str], *, alpha: float = ALPHA, ratio_level: float = 0.95,
              speed_bin_mps: float = SPEED_BIN, keep_flagged: bool = False) -> dict[str, Any]:
    """{param: {model: stats}} and the verdicts on the paper's three problems at test level ``alpha``;
    flagged fits are left out unless ``keep_flagged``."""
    out: dict[str, Any] = {}
    used = df if keep_flagged else df[~flagged_mask(df)]
    for p in params:
        out[p] = {m: parameter_stats(g, p, ratio_level=ratio_level, speed_bin_mps=speed_bin_mps, alpha=alpha)
                  for m, g in used.groupby(schema.MODEL) if len(g) >= 2}
    n_used = used.groupby(schema.MODEL).size()
    too_few = {str(m): (int(n_used.get(m, 0)), int(n)) for m, n in df.groupby(schema.MODEL).size().items()
               if n_used.get(m, 0) < 2}
    return {"parameters": out, "verdicts": verdicts(out, alpha=alpha, too_few=too_few)}


def maneuvers_disagree(df: pd.DataFrame, params: Sequence[str], *, alpha: float = ALPHA,
                       speed_bin_mps: float = SPEED_BIN) -> tuple[dict[str, list[str]], dict[str, dict[str, float]]]:
    """Problem 1 on one log's fits (``identify``): per model, the parameters whose maneuvers at similar
    conditions scatter beyond their corrected error bars (models where none does, or that could not be
    tested, left out); and per model and parameter the largest ``scale_factor`` that widens their error bars
    to that scatter (where one does). An aircraft not linear over its maneuvers fits each input's own
    describing function to the noise, which no residual test of one fit sees; their disagreement shows it."""
    v = summarise(df, params, alpha=alpha, speed_bin_mps=speed_bin_mps)["verdicts"]
    disagree = {str(m): list(r["parameters"]) for m, r in v.get("1_scatter_under_similar_conditions", {}).items()
                if r.get("present")}
    widened = {str(m): {p: max(groups.values()) for p, groups in per.items() if groups}
               for m, per in v.get("scale_factors", {}).items()}
    return disagree, {m: w for m, w in widened.items() if w}


def verdicts(per_param: dict[str, Any], *, alpha: float = ALPHA,
             too_few: dict[str, tuple[int, int]] | None = None) -> dict[str, Any]:
    """Per problem and model: which parameters show it (at test level ``alpha``), which could not be
    tested and why (``not_tested``: param -> reason), and a one-line reading. ``too_few``: the models with
    fewer than 2 usable fits, as (usable, all): none of their problems can be tested."""
    too_few = too_few or {}
    models = sorted({m for v in per_param.values() for m in v} | set(too_few))
    res: dict[str, Any] = {}
    tests = {
        "1_scatter_under_similar_conditions": lambda s: s["homogeneity_p"] < alpha,
        "2_variances_too_optimistic": lambda s: s["ratio_corrected_ci"][0] > 1.0,
        "3_input_dependence": lambda s: s["input_dependence_p"] < alpha,
    }
    for problem, test in tests.items():
        res[problem] = {}
        for m in models:
            if m in too_few:
                usable, total = too_few[m]
                why = (f"{usable} usable fit{'s' * (usable != 1)} of {total}"
                       + (" (the others flagged; --keep-flagged keeps them)" if usable < total else "")
                       + ", a test needs 2 or more")
                res[problem][m] = {"present": False, "parameters": [], "tested": [],
                                   "not_tested": dict.fromkeys(per_param, why)}
                continue
            stats_m = {p: v[m] for p, v in per_param.items() if m in v}
            untested = {p: st["not_tested"][problem] for p, st in stats_m.items()
                        if problem in st.get("not_tested", {})}
            tested = [p for p in stats_m if p not in untested]
            hits = [p for p in tested if bool(test(stats_m[p]))]
            res[problem][m] = {"present": bool(hits), "parameters": hits, "tested": tested, "not_tested": untested}
    conventional = {m: [p for p, v in per_param.items() if m in v and v[m]["ratio_ci"][0] > 1.0] for m in models}
    res["2_variances_too_optimistic"]["conventional_std"] = conventional
    # Per model and parameter, the groups whose scatter widens their error bars (scale_factor above 1).
    res["scale_factors"] = {m: {p: {c: g["scale_factor"] for c, g in v[m]["by_condition"].items()
                                    if g["scale_factor"] > 1.0}
                                for p, v in per_param.items() if m in v}
                            for m in models if m not in too_few}
    res["reading"] = [*_reading(res, models), *_widened(res["scale_factors"])]
    return res


def _widened(scales: Mapping[str, Mapping[str, Mapping[str, float]]]) -> list[str]:
    """One line: the error bars the ensemble widens, by how much and where (none: no line)."""
    parts = []
    for m, per in scales.items():
        each = [f"{p} x{S:.2g} ({c})" for p, groups in per.items() for c, S in groups.items()]
        if each:
            parts.append(f"{m}: {', '.join(each)}")
    if not parts:
        return []
    return ["Error bars widened to the maneuvers' scatter at their conditions (Birge ratio; results.parquet's "
            "<param>_std_ensemble) - " + "; ".join(parts)]


def _reading(res: dict[str, Any], models: list[str]) -> list[str]:
    lines = []
    names = {"1_scatter_under_similar_conditions": "scatter beyond the error bars under similar conditions",
             "2_variances_too_optimistic": "reported variances (corrected for coloured residuals) too optimistic",
             "3_input_dependence": "estimates that depend on the control input"}
    for key, label in names.items():
        parts = []
        for m in models:
            r = res[key][m]
            untested = r.get("not_tested", {})
            if not r.get("tested", True):  # nothing could be tested: say why, never "not found"
                reasons = list(dict.fromkeys(untested.values()))
                parts.append(f"{m}: not tested: {'; '.join(reasons) if reasons else 'no estimates'}")
                continue
            text = f"{m}: {'present in ' + ', '.join(r['parameters']) if r['present'] else 'not found'}"
            if untested:
                text += "; not tested for " + "; ".join(f"{p} ({why})" for p, why in untested.items())
            conv = res[key].get("conventional_std", {}).get(m)
            if conv is not None and conv != r["parameters"]:
                text += f" (with the conventional std: {'present in ' + ', '.join(conv) if conv else 'not found'})"
            parts.append(text)
        lines.append(f"Problem {key[0]} ({label}) - " + "; ".join(parts))
    return lines
