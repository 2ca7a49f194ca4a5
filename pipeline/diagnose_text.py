"""The words of a diagnosis: every sentence, verdict and unit that `indicial diagnose` shows.

``model.diagnose`` holds the numbers (``Diagnosis``, its ``to_dict``); this module is the one
renderer of them, for the JSON's prose keys (``verdict``, ``conclusion``, ``misfits``, each
equivalence's ``text``, each equivalent's ``support``), the text the CLI prints and the lines the
HTML report shows, so that the three say the same thing in the same words.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from indicial.model.detectability import INDICIAL, Detectability
from indicial.model.diagnose import Diagnosis
from indicial.model.effects import EFFECTS
from indicial.model.equivalences import SUPPORTED
from indicial.model.response import PARAMETERS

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

#: Physical support of an effect (``model.equivalences.SUPPORTED``), said when it is named before an
#: equivalent one.
SUPPORT: Mapping[str, str] = {
    "input_delay": "an input delay is what autopilot logging produces (a held servo output, the surface behind it)",
    "CLq": "CL_q has a geometric prior (the tail's 2 (S_t/S)(l_t/c) CLa_t)",
    "unsteady_lift": "indicial theory predicts it (factor 1)",
    "downwash_lag": "indicial theory predicts it (factor 1)",
}
assert set(SUPPORT) == SUPPORTED, "every supported effect says why"

#: The legend the text output prints under the steps.
LEGEND = ("  (misfit: mean |residual|^2 / noise density over every maneuver, output and frequency, 1 = noise only; "
          "the steps run from the headline's base misfit to its final one; cross-validated: each maneuver scored "
          "with the effects' parameters fitted to the others and its own base parameters; ± is the standard "
          "deviation corrected for coloured residuals)")


# --- units -------------------------------------------------------------------------------------------

def hz(label: str) -> str:
    """A band label ``lo-hi`` [rad/s] as ``lo-hi rad/s (lo-hi Hz)``: both units, as ``--band`` is in Hz."""
    try:
        lo, hi = (float(x) for x in label.split("-"))
    except ValueError:
        return f"{label} rad/s"
    return f"{label} rad/s ({lo / (2 * np.pi):.2f}-{hi / (2 * np.pi):.2f} Hz)"


def unit_suffix(units: Mapping[str, str], name: str) -> str:
    """" UNIT" for a parameter with a unit, "" for a dimensionless one."""
    u = units.get(name, "-")
    return "" if u in ("", "-") else f" {u}"


def value_text(name: str, v: float) -> str:
    """``name = value unit`` (the unit left out for dimensionless ones)."""
    unit = PARAMETERS[name][0] if name in PARAMETERS else "-"
    return f"{name} = {v:.3g}" + ("" if unit == "-" else f" {unit}")


def estimate_text(name: str, v: Mapping[str, float], units: Mapping[str, str], *, predicted: bool = False) -> str:
    """``name = value ± std unit``: one fitted parameter of a step, as the text and the HTML show it
    (the HTML with the geometry's prediction where there is one)."""
    said = f"{name} = {v['value']:.4g} ± {v['std']:.2g}{unit_suffix(units, name)}"
    return said + (f" (geometry predicts {v['predicted']:.3g})" if predicted and "predicted" in v else "")


def _ranges(limits: Mapping[str, Sequence[float]]) -> str:
    """'physical range [lo, hi]' for one parameter, each parameter's own range for several."""
    if len({tuple(v) for v in limits.values()}) == 1:
        lo, hi = next(iter(limits.values()))
        return f"physical range [{lo:g}, {hi:g}]"
    return "physical ranges " + ", ".join(f"{k} [{lo:g}, {hi:g}]" for k, (lo, hi) in limits.items())


# --- the conclusion and the verdict --------------------------------------------------------------------

def equivalence_text(e: Mapping[str, Any]) -> str:
    """One equivalence of ``model.equivalences`` in words."""
    coef = e["coefficients"]
    if e["kind"] == "collinear":
        a, b = e["effects"]
        (pb, ratio), = coef.items()
        return (f"{a} and {b} are nearly collinear on these data (fitted together their estimates would be "
                f"correlated {e['correlation']:+.3f}; a change d in {EFFECTS[a].params[0]} looks like a change of "
                f"{ratio:.3g} d in {pb})")
    a, b, c = e["effects"]
    (pa, ca), (pb, cb) = coef.items()
    sign = "+" if cb > 0 else "-"
    return (f"{a} {sign} {b} ≈ {c} on these data (a change d in {EFFECTS[c].params[0]} looks like changes of "
            f"{ca:.3g} d in {pa} and {cb:.3g} d in {pb} together; R² = {e['r2']:.4f})")


def _where(dg: Diagnosis) -> str:
    bands = ", ".join(f"{d.output} {hz(f'{d.band_rad_s[0]:.2f}-{d.band_rad_s[1]:.2f}')} ({d.misfit:.1f} x noise)"
                      for d in dg.where_after)
    return f"; it sits in {bands}" if bands else ""


def _unexplained(dg: Diagnosis) -> str:
    """What the library could not explain: the unphysical surrogates and where the misfit sits."""
    if not dg.unphysical:
        return ""
    fits = "; ".join(
        f"{u['effect']} fits only with an unphysical value ("
        + ", ".join(value_text(k, v) for k, v in u["params"].items())
        + f", {_ranges(u['limits'])}) and is not named" for u in dg.unphysical)
    return (f"{fits}. The remaining misfit ({dg.misfit_final:.2f} x noise) is unexplained by the effects "
            f"library{_where(dg)}")


def _band(dg: Diagnosis, out: str, band: str, misfit: float) -> str:
    """``q 0.71-1.93 rad/s (0.11-0.31 Hz) at 2.60 x noise (p = 0.0011, residual 6.5 % of the response)``."""
    p = dg.band_p_after.get(out, {}).get(band)
    rel = dg.band_relative_after.get(out, {}).get(band)
    notes = ([f"p = {p:.2g}"] if p is not None else []) + (
        [f"residual {100 * rel:.2g} % of the response"] if rel is not None and np.isfinite(rel) else [])
    return f"{out} {hz(band)} at {misfit:.2f} x noise" + (f" ({', '.join(notes)})" if notes else "")


def verdict(dg: Diagnosis) -> str:
    """The last sentence of every diagnosis: the misfit left against the noise, and adequacy with its reason
    (the bands the model misses, worst first; or, adequate, the worst band and why it does not count)."""
    out, band, worst = dg.worst_band
    model = f"{dg.base} + {' + '.join(dg.named)}" if dg.steps else dg.base
    head = f"Misfit left: {dg.misfit_final:.2f} x noise overall; the model {model} is"
    if not np.isfinite(worst):
        return f"{head} not adequate: no band has lines to judge it on"
    bad = sorted(dg.inadequate_bands, key=lambda c: -c[2])
    if bad:
        shown = "; ".join(_band(dg, o, b, m) for o, b, m, _ in bad[:3])
        more = f"; and {len(bad) - 3} more bands (JSON inadequate_bands)" if len(bad) > 3 else ""
        return f"{head} not adequate: {shown}{more}"
    return (f"{head} adequate: no band both above {dg.adequate_within:g} x the noise and significant at "
            f"{dg.alpha:g}, the worst {_band(dg, out, band, worst)}")


def _equivalent(dg: Diagnosis) -> str:
    """One line per named effect that another fits (nearly) alike, the physically supported one first."""
    lines = []
    for x in dg.equivalent_named:
        other = ", ".join(value_text(k, v) for k, v in x["params_other"].items())
        if x["swapped"]:
            lines.append(f"{x['named']} is named before {x['other']} ({other}), which fits alike (misfit "
                         f"{x['misfit_other']:.2f} against {x['misfit']:.2f}): {SUPPORT.get(x['named'], '')}")
        else:
            why = f"; {SUPPORT[x['other']]}" if x["other"] in SUPPORT else ""
            lines.append(f"{x['other']} ({other}) fits nearly as well as {x['named']} (misfit "
                         f"{x['misfit_other']:.2f} against {x['misfit']:.2f}): these data cannot rule it out{why}")
    return "".join(f" Equivalent: {line}." for line in lines)


def _nothing_named(dg: Diagnosis, rest: str, tail: str) -> str:
    """The conclusion when no effect is named: within the noise, or unexplained by the library."""
    pairs = " or pair of effects" if dg.extra.get("searched_pairs") else ""
    if not dg.adequate and not rest and dg.misfit_base > dg.adequate_within:  # far above the noise
        return (f"unexplained by the effects library: misfit {dg.misfit_base:.2f} x noise, and no effect"
                f"{pairs} of the library closes a significant, useful part of it at the {dg.alpha:g} level"
                f"{_where(dg)}.{tail}")
    return f"no significant missing effect at the {dg.alpha:g} level (misfit {dg.misfit_base:.2f} x noise).{tail}"


def conclusion(dg: Diagnosis, not_seen: str = "", context: str = "") -> str:
    """The diagnosis in words; CONTEXT (a sentence on the lines it was judged on), then NOT_SEEN (what
    physics predicts and these data could not have seen) go before the verdict, which is always the
    last sentence."""
    rest = _unexplained(dg)
    tail = (f" {context}" if context else "") + (f" {rest}." if rest else "")
    tail += f" Not seen: {not_seen}." if not_seen else ""
    tail += " " + verdict(dg) + "."
    if not dg.steps:
        return _nothing_named(dg, rest, tail)
    parts = []
    for s in dg.steps:
        ties = f" (indistinguishable from {', '.join(s.indistinguishable_from)} with these data)"
        parts.append(s.effect + (ties if s.indistinguishable_from else ""))
    if dg.misfit_base <= 1.0:
        shrink = "the base model was already within the noise; the effect is significant but small"
    elif dg.misfit_final <= 1.05:
        shrink = "what remains is noise"
    else:
        shrink = f"{100 * dg.gap_shrink:.0f} % of the gap above the noise removed"
    named = (f"missing: {'; then '.join(parts)}; misfit {dg.misfit_base:.2f} -> {dg.misfit_final:.2f} x noise "
             f"({shrink})")
    alts = "".join(f" As well explained by {' + '.join(a['effects'])} (misfit {a['misfit']:.2f})."
                   for a in dg.alternatives)
    eqs = "".join(f" {equivalence_text(e)}." for e in dg.equivalences[:3])
    if len(dg.equivalences) > 3:
        eqs += f" ({len(dg.equivalences) - 3} more near-equivalences in the JSON.)"
    return f"{named}.{_equivalent(dg)}{alts}{eqs}{tail}"


def not_seen(det: Detectability, named: Sequence[str], base_values: Mapping[str, float]) -> str:
    """What the conclusion says of predicted effects these data could not have seen ("" if none).

    The indicial effects are said together ("unsteady aerodynamics"), with the bias their
    union would cause in each base parameter; ``named`` effects are left out.
    """
    parts = []
    indicial_named = any(n in named for n in INDICIAL)
    hidden = {e.effect: e for e in det.predicted_hidden() if e.effect not in named}
    u = det.effects.get("unsteady")
    if not indicial_named and u is not None and u.detectable is False:
        parts.append("unsteady aerodynamics predicted, not detectable with these data (smallest detectable "
                     f"indicial factor {u.min_detectable:.2g}, predicted {u.predicted:g}): the quasi-steady "
                     f"estimates may be biased by {_biases(u.bias, base_values)}")
    for e in hidden.values():
        if e.effect in (*INDICIAL, "unsteady"):
            continue
        parts.append(f"{EFFECTS[e.effect].description} predicted ({e.param} = {e.predicted:.3g}), not detectable "
                     f"with these data (smallest detectable {e.min_detectable:.3g}): the estimates may be biased "
                     f"by {_biases(e.bias, base_values)}")
    return "; ".join(parts)


def _biases(bias: Mapping[str, float], base_values: Mapping[str, float]) -> str:
    out = []
    for k, v in bias.items():
        ref = base_values.get(k)
        rel = f" ({100 * v / (ref - v):+.0f} %)" if ref is not None and abs(ref - v) > 1e-12 else ""
        out.append(f"{k} {v:+.3g}{rel}")
    return ", ".join(out)


# --- the documents ---------------------------------------------------------------------------------------

def document(dg: Diagnosis, det: Detectability | None = None, context: str = "") -> dict[str, Any]:
    """The diagnosis's JSON document: ``Diagnosis.to_dict``'s numbers with the words put in their places
    (``misfits`` after ``units``, each equivalence's ``text`` and each equivalent's ``support`` last in
    it, then ``verdict``, ``conclusion`` and, with ``det``, ``detectability``)."""
    doc: dict[str, Any] = {}
    for key, value in dg.to_dict().items():
        doc[key] = value
        if key == "units":
            doc["misfits"] = dict(MISFITS)
    doc["equivalences"] = [{**e, "text": equivalence_text(e)} for e in doc["equivalences"]]
    doc["equivalent_named"] = [{**x, "support": SUPPORT.get(x["named"], "")} for x in doc["equivalent_named"]]
    doc["verdict"] = verdict(dg)
    doc["conclusion"] = conclusion(dg, not_seen(det, dg.named, dg.base_estimate.params)
                                                if det is not None else "", context)
    if det is not None:
        doc["detectability"] = det.to_dict()
    return doc


def where_text(w: Mapping[str, Any]) -> str:
    """``alpha 1.42-3.16 rad/s (0.23-0.50 Hz; phase, 4.45 x noise)``: one band the base model misses."""
    return (f"{w['output']} {w['band_rad_s'][0]:.2f}-{w['band_rad_s'][1]:.2f} rad/s "
            f"({w['band_hz'][0]:.2f}-{w['band_hz'][1]:.2f} Hz; {w['kind']}, {w['misfit']:.2f} x noise)")


def text_lines(doc: Mapping[str, Any]) -> list[str]:
    """What `indicial diagnose` prints: the conclusion, the bands missed, the steps with their units, the
    legend, each candidate's detectability, and the verdict last."""
    units = doc["units"]
    lines = [doc["conclusion"]]
    lines += [f"  misses: {where_text(w)}" for w in doc["where"]]
    for s in doc["steps"]:
        vals = ", ".join(estimate_text(k, v, units) for k, v in s["params"].items())
        lines.append(f"  added {s['effect']}: {vals}; misfit {s['misfit_before']:.2f} -> {s['misfit_after']:.2f} "
                     f"x noise, cross-validated {s['cv_misfit_before']:.2f} -> {s['cv_misfit_after']:.2f} "
                     f"(p = {s['p_value']:.2g})")
    lines.append(LEGEND)
    for name, e in doc.get("detectability", {}).items():  # smallest size named with 80 % power
        pred = "no prediction" if e["predicted"] is None else f"predicted {e['predicted']:.3g}"
        seen = {True: "detectable", False: "NOT detectable", None: ""}[e["detectable"]]
        lines.append(f"  detectability {name}: {e['param']} >= {e['min_detectable']:.3g}"
                     f"{unit_suffix(units, e['param'])} ({pred}{', ' + seen if seen else ''})")
    # The verdict with its reason: the bands the model misses, worst first, in rad/s and Hz.
    lines.append(doc["verdict"][:1].lower() + doc["verdict"][1:])
    return lines


def html_where(w: Mapping[str, Any]) -> str:
    """One band the base model misses, as the HTML report lists it (with its p-value)."""
    return (f"{w['output']}: {w['band_rad_s'][0]:.2f}-{w['band_rad_s'][1]:.2f} rad/s"
            + (f" ({w['band_hz'][0]:.2f}-{w['band_hz'][1]:.2f} Hz)" if "band_hz" in w else "") + f", {w['kind']} "
            f"(misfit {w['misfit']:.2f} x noise, p = {w['p_value']:.1g})")


def adequacy_text(doc: Mapping[str, Any]) -> str:
    """The HTML report's adequacy paragraph: the verdict with its reason, and the test ("" without a fit)."""
    if "misfit_final" not in doc:
        return ""
    # The verdict with its reason (the bands missed, worst first, rad/s and Hz), as the conclusion ends.
    reason = str(doc.get("verdict", "")).split(" is ", 1)[-1]
    return (f"Misfit left {doc['misfit_final']:.2f} x noise (base model {doc['misfit_base']:.2f}); the named "
            f"model is {reason}. The test: no output and band has a misfit both above "
            f"{doc['adequate_within']:g} x the noise and significant (chi-square over the bands).")


__all__ = ["LEGEND", "MISFITS", "SUPPORT", "adequacy_text", "conclusion", "document", "equivalence_text",
           "estimate_text", "html_where", "hz", "not_seen", "text_lines", "unit_suffix", "value_text", "verdict",
           "where_text"]
