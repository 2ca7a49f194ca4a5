"""The HTML reports: page templates (``templates/``) filled from the JSON documents.

`ensemble_page` renders ``report.html`` from what ``summary.json`` holds, `diagnose_page`
renders ``diagnose.html`` from ``diagnose.json``; both take the figures as PNG bytes and
embed them. The markup lives in the templates, filled with `string.Template.substitute`,
so a missing field fails loudly. Every value that reaches a page goes through `esc`
(log and file names are anyone's text): the helpers here escape what they are given, and
the only markup they pass through is markup that they built themselves.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Iterable, Mapping, Sequence
from functools import cache
from importlib.resources import files
from pathlib import PurePath
from string import Template
from typing import Any

from indicial.model.response import PARAMETERS

from . import diagnose_text
from .glossary import GLOSSARY

_TEMPLATES = files(f"{__package__}.templates")


@cache
def template(name: str) -> Template:
    """The template ``templates/NAME``, read from the installed package (``indicial.pipeline.templates``)."""
    return Template((_TEMPLATES / name).read_text(encoding="utf-8"))


def render(name: str, **fields: str) -> str:
    """Template NAME with every placeholder filled; `stylesheet` is the shared report.css.

    Raises KeyError for a placeholder without a field and ValueError for a field without a
    placeholder (a misspelt name would otherwise vanish silently).
    """
    t = template(name)
    fields = {"stylesheet": template("report.css").template.strip(), **fields}
    unused = set(fields) - set(t.get_identifiers())
    if unused:
        raise ValueError(f"template {name} has no placeholder for {', '.join(sorted(unused))}")
    return t.substitute(fields)


def esc(value: object) -> str:
    """VALUE as HTML text, quotes included."""
    return html.escape(str(value))


def img(png: bytes, alt: str) -> str:
    """A PNG embedded as a base64 data URL."""
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def row(*cells: object) -> str:
    """One table row, each cell escaped."""
    return "<tr>" + "".join(f"<td>{esc(c)}</td>" for c in cells) + "</tr>"


def bullets(lines: Iterable[object], empty: str | None = None) -> str:
    """List items, each escaped; EMPTY as the single item when there are none."""
    items = [f"<li>{esc(line)}</li>" for line in lines]
    if not items and empty is not None:
        items = [f"<li>{esc(empty)}</li>"]
    return "".join(items)


def figures(figs: Iterable[tuple[str, bytes]]) -> str:
    """(alt, PNG) pairs as one embedded image per paragraph."""
    return "".join(f"<p>{img(png, alt)}</p>" for alt, png in figs)


def _ci(ratio: float, ci: Sequence[float]) -> str:
    if not all(math.isfinite(x) for x in (ratio, *ci)):
        return "not tested"
    return f"{ratio:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]"


def _p(p: float) -> str:
    """A p-value, or "not tested" where the test could not be made (the verdicts say why)."""
    return f"{p:.2g}" if math.isfinite(p) else "not tested"


def _group(k: str, g: Mapping[str, Any]) -> str:
    spread = f" ± {g['std']:.2g}" if math.isfinite(g["std"]) else ""
    return f"{k}: {g['mean']:.4g}{spread} (n={g['n']})"


def ensemble_page(summary: Mapping[str, Any], *, params: Sequence[str], truth: Mapping[str, float] | None,
                  figs: Sequence[tuple[str, bytes]],
                  log_table: tuple[Sequence[str], Sequence[Sequence[str]]] = ((), ()),
                  maneuver_figs: Sequence[tuple[str, bytes]] = (), maneuvers_left: int = 0,
                  last_model: str = "") -> str:
    """The ensemble report from a summary document (as in summary.json) and its figures.

    ``log_table`` is (column heads, rows of cells); ``maneuver_figs`` one figure per maneuver,
    ``maneuvers_left`` how many maneuvers have none (over the cap, or parts of an older run).
    """
    P = summary["parameters"]
    stats = [(p, m, s) for p in params for m, s in P.get(p, {}).items()]
    heads, cells = log_table
    left = (f"{maneuvers_left} maneuver{'s' * (maneuvers_left != 1)} not drawn (over the cap, or stored by an "
            "older run); every maneuver is in results.parquet." if maneuvers_left else "")
    rows = [row(p, m, s["n"], f"{s['mean']:.4g}", f"{s['std']:.3g}", f"{s['mean_reported_std']:.3g}",
                _ci(s["ratio"], s["ratio_ci"]), f"{s['mean_reported_std_corrected']:.3g}",
                _ci(s["ratio_corrected"], s["ratio_corrected_ci"]), _p(s["homogeneity_p"]),
                _p(s["input_dependence_p"]), "" if not truth else f"{truth[p]:.4g}")
            for p, m, s in stats]
    groups = [row(p, m, ", ".join(_group(k, g) for k, g in s["by_input"].items()),
                  ", ".join(_condition(k, g) for k, g in s["by_condition"].items()))
              for p, m, s in stats]
    rejected = (f"{PurePath(r['log']).name} {r['t_start_s']:.1f}-{r['t_end_s']:.1f} s ({r['input']}): {r['reason']}"
                for r in summary["rejected_maneuvers"])
    return render(
        "ensemble.html", n_logs=esc(summary["n_logs"]), n_maneuvers=esc(summary["n_maneuvers"]),
        n_failed=esc(len(summary["failed"])), aircraft=esc(summary["aircraft"]),
        estimated=esc(", ".join(summary["estimated_constants"]) or "none"),
        tool_version=esc(summary["tool_version"]), settings_sha=esc(summary["settings_sha"]),
        alpha=esc(f"{summary['alpha_level']:g}"), verdicts=bullets(summary["verdicts"].get("reading", [])),
        parameter_rows="".join(rows), group_rows="".join(groups), figures=figures(figs),
        failed=bullets((f"{f['log']}: {f['reason']}" for f in summary["failed"]), "none"),
        rejected=bullets(rejected, "none"), log_notes=_log_notes(summary),
        log_section=_log_section(heads, cells, last_model),
        units=esc("; ".join(f"{p} {PARAMETERS[p][0]}" for p in params if p in PARAMETERS)),
        glossary=bullets(f"{p} [{GLOSSARY[p][0]}]: {GLOSSARY[p][1]}" for p in params if p in GLOSSARY),
        maneuver_figures=figures(maneuver_figs), maneuvers_left=esc(left),
        flagged_intro=esc(_flagged_intro(summary.get("flagged_fits", {}))),
        flagged=_flagged_list(summary.get("flagged_fits", {})))


def _condition(key: str, g: Mapping[str, Any]) -> str:
    """A flight-condition group: its mean, and where it holds two or more estimates their weighted mean with
    the std its scatter allows and the Birge ratio that widened it (summaries of older runs: the mean only)."""
    text = f"{key}: {g['mean']:.4g} (n={g['n']})"
    S = g.get("scale_factor", float("nan"))
    if g["n"] >= 2 and math.isfinite(S):
        text += f"; weighted {g['weighted_mean']:.4g} ± {g['weighted_mean_std_scaled']:.2g} (×{S:.2g})"
    return text


def _log_section(heads: Sequence[str], cells: Sequence[Sequence[str]], last_model: str) -> str:
    """The per-log table with its explanation; empty when there is no table."""
    if not heads:
        return ""
    return ("<h2>Per log</h2><p>Fit [%] is 100 (1 - |v| / |Y|) per output over the band fitted (v: the residual, "
            f"Y: the measured transform), the median over the log's maneuvers, for the {esc(last_model)} model. "
            "Most filled across gaps [%]: the largest share of a maneuver's record that the resampler filled "
            "across gaps in alpha, q or de (- where the stored results do not say).</p>"
            "<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in heads) + "</tr>"
            + "".join(row(*c) for c in cells) + "</table>")


def _flagged_list(flagged: Mapping[str, Any]) -> str:
    """Each flagged fit as a list item; empty when there is none (the sentence above says so)."""
    items = [f"{PurePath(f['log']).name} maneuver {f['index']} ({f['model']}): {'; '.join(f['flags'])}"
             for f in flagged.get("fits", ())]
    return f"<ul>{bullets(items)}</ul>" if items else ""


def _flagged_intro(flagged: Mapping[str, Any]) -> str:
    """One sentence: the rule, how many fits it flagged, and whether the statistics left them out."""
    if "min_fit_percent" not in flagged:
        return "Not recorded by the run that made this summary."
    rule = (f"A fit is flagged when it ends on a parameter bound, did not converge, or fits alpha or q below "
            f"{flagged.get('min_fit_percent', float('nan')):g} % ([estimator] min_fit_percent)")
    if "max_cifer_cost" in flagged:  # runs from before the fit-quality rules do not say them
        white = float(flagged.get("whiteness_alpha", 0.0))
        rule += (f"; when CIFER's cost J of alpha/de or q/de, the coherence-weighted dB and phase error "
                 f"of the fitted response, is above {float(flagged['max_cifer_cost']):g} ([estimator] "
                 "max_cifer_cost; 100 is CIFER's guideline)"
                 + (f"; when the residuals of alpha or q fail the whiteness test at p < {white:g} "
                    "([estimator] whiteness_alpha): structure across frequency the model misses" if white > 0 else "")
                 + "; or when a fitted Cmq is positive, a lift slope not positive or Cmde of the other sign "
                   "than the aircraft file's")
    rule += "."
    from .ensemble_stats import inadequate_counts  # pandas and scipy.stats: the ensemble report's only

    each = inadequate_counts(flagged)
    if each:
        rule += (" Model inadequate (kept in the statistics, not a failed fit): " + each
                 + " fits used have a residual above the noise the data hold ([estimator] adequacy_alpha), so their"
                 " own error bars do not hold; problem 2 above measures by how much.")
    n = int(flagged.get("n", 0))
    if not n:
        return rule + " No fit was flagged."
    use = ("They are left out of every statistic and verdict above and below (--keep-flagged keeps them)"
           if flagged.get("excluded", True) else "They are kept in the statistics (--keep-flagged)")
    why = ", ".join(f"{k}: {v}" for k, v in flagged.get("by_reason", {}).items())
    return f"{rule} {n} fit{'s' * (n != 1)} flagged ({why}). {use}; the figures draw them as open markers."


def _log_notes(summary: Mapping[str, Any]) -> str:
    """A section listing duplicates (counted once) and partial logs (never the typical maneuver); empty if none."""
    notes = [f"{d['log']}: duplicate of {d['duplicate_of']} (same content; identified and counted once)"
             for d in summary.get("duplicates", ())]
    notes += [f"{log}: partial (truncated or damaged; used up to the damage, never the typical maneuver)"
              for log in summary.get("partial_logs", ())]
    return f"<h2>Duplicate and partial logs</h2><ul>{bullets(notes)}</ul>" if notes else ""


def diagnose_page(doc: Mapping[str, Any], *, figs: Mapping[str, bytes]) -> str:
    """The diagnose report from a Diagnosis document (as in diagnose.json) and its figures by file name."""
    units = doc.get("units", {})
    steps = [row(st["effect"], st["description"],
                 ", ".join(diagnose_text.estimate_text(k, v, units, predicted=True) for k, v in st["params"].items()),
                 f"{st['misfit_before']:.2f} → {st['misfit_after']:.2f}", f"{st['p_value']:.2g}",
                 ", ".join(st["indistinguishable_from"]) or "-")
             for st in doc["steps"]]
    cands = [row(c["effect"], f"{c['cv_misfit']:.3f}", f"{c['misfit']:.3f}", f"{c['p_value']:.2g}")
             for c in doc["candidates"]]
    where = (diagnose_text.html_where(w) for w in doc["where"])
    adequacy = diagnose_text.adequacy_text(doc)
    return render(
        "diagnose.html", conclusion=esc(doc["conclusion"]), adequacy=esc(adequacy),
        equivalences=bullets((e["text"] for e in doc.get("equivalences", ())), "none found"),
        misfits=bullets(f"{k}: {v}" for k, v in doc.get("misfits", {}).items()), n_maneuvers=esc(len(doc["maneuvers"])),
        n_logs=esc(len(doc["logs"])),
        base=esc(doc["base"]), alpha=esc(f"{doc['alpha']:g}"), where=bullets(where, "nowhere above the noise"),
        step_rows="".join(steps), candidate_rows="".join(cands), figures=figures(figs.items()))
