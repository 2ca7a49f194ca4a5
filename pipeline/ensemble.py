"""`indicial ensemble`: batch identification, ensemble statistics, report.

Writes, each atomically: ``DIR/results.parquet`` (one row per maneuver and model, with the
log's content hash, the tool version and the settings hash), ``DIR/summary.json`` and
``DIR/report.html`` (self-contained, figures embedded).
"""

from __future__ import annotations

import base64
import html
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from indicial.model import Aircraft, FlightCondition, ResponseBasis, evaluate, full_parameters

from . import plots
from .batch import BatchResult, atomic_write_bytes, atomic_write_text, collect_rows, find_logs, run_batch
from .ensemble_stats import ALPHA, summarise
from .identify import TOOL_VERSION, IdentifySettings, identify_log


def manifest_truth(paths: Sequence[Path], params: Sequence[str]) -> dict[str, float] | None:
    """Truth from a sample_logs manifest.json beside the logs, when all logs share it."""
    for folder in {p.parent for p in paths}:
        m = folder / "manifest.json"
        if m.exists():
            try:
                logs = json.loads(m.read_text())["logs"]
                truths = {tuple(round(e["truth"][k], 9) for k in params) for e in logs}
            except (KeyError, ValueError, TypeError):
                return None
            if len(truths) == 1:
                return dict(zip(params, next(iter(truths))))
    return None


def run_ensemble(inputs: Sequence[str | Path], aircraft: Aircraft, out_dir: Path, *, jobs: int = 1,
                 scheduler: str | None = None, settings: IdentifySettings | None = None,
                 progress: bool = True) -> dict[str, Any]:
    """Identify every log found, then write results.parquet, summary.json and report.html."""
    settings = settings or IdentifySettings()
    paths = find_logs(inputs)
    if not paths:
        raise FileNotFoundError(f"no log files found in {', '.join(map(str, inputs))}")
    out_dir.mkdir(parents=True, exist_ok=True)
    batch = run_batch(paths, aircraft, out_dir, settings=settings, jobs=jobs, scheduler=scheduler, progress=progress)
    df = collect_rows(batch)
    if len(df):
        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        atomic_write_bytes(out_dir / "results.parquet", buf.getvalue())
    params = list(settings.free)
    stats = summarise(df, params) if len(df) else {"parameters": {}, "verdicts": {}}
    summary = {
        "n_logs": len(paths), "n_maneuvers": int(df[df["model"] == settings.models[0]].shape[0]) if len(df) else 0,
        "failed": [{"log": o.path, "reason": o.reason} for o in batch.failed],
        "parameters": stats["parameters"], "verdicts": stats["verdicts"],
        "aircraft": aircraft.name, "estimated_constants": list(aircraft.estimated),
        "tool_version": TOOL_VERSION, "settings_sha": batch.settings_sha, "alpha_level": ALPHA,
        "rejected_maneuvers": [{"log": o.path, **r} for o in batch.outcomes for r in o.rejected],
    }
    atomic_write_text(out_dir / "summary.json", json.dumps(summary, indent=2, default=_num))
    truth = manifest_truth(paths, params)
    if len(df):
        atomic_write_text(out_dir / "report.html", render_report(df, summary, batch, aircraft, settings, truth))
    return summary


def _num(x: Any) -> Any:
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    raise TypeError(type(x).__name__)


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def typical_maneuver_figures(df: Any, batch: BatchResult, aircraft: Aircraft, settings: IdentifySettings) -> list[str]:
    """Measured against fitted responses, and residual spectra, for the median-cost maneuver."""
    uns = df[df["model"] == settings.models[-1]].sort_values("cost")
    if not len(uns):
        return []
    row = uns.iloc[len(uns) // 2]
    path = next(o.path for o in batch.outcomes if o.ok and Path(o.path).name == row["log"])
    res = identify_log(path, aircraft, settings)
    m = next(x for x in res.maneuvers if x.index == row["index"])
    ac = aircraft.with_flight(FlightCondition(airspeed=m.flight["airspeed_mps"], rho=m.flight["rho_kgm3"]))
    basis = ResponseBasis(omega=m.data.omega, aircraft=ac)
    fitted = {k: evaluate(basis, full_parameters(ac, k, e.params)).H for k, e in m.estimates.items()}  # type: ignore[arg-type]
    title = f"{row['log']} maneuver {m.index} ({m.input}, {m.t_start_s:.1f}-{m.t_end_s:.1f} s)"
    figs = [_img(plots.frf_overlay(m.data.omega, m.data.Y / m.data.de, fitted, "Typical maneuver: " + title), "frf"),
            _img(plots.residual_spectra(m.data.omega, {k: e.residuals for k, e in m.estimates.items()},
                                        "Residual spectra, " + title,
                                        {k: e.noise_psd for k, e in m.estimates.items()}), "residuals")]
    return figs


def render_report(df: Any, summary: Mapping[str, Any], batch: BatchResult, aircraft: Aircraft,
                  settings: IdentifySettings, truth: Mapping[str, float] | None) -> str:
    """The self-contained HTML report."""
    params = list(settings.free)
    P = summary["parameters"]
    rows = []
    for p in params:
        for m, s in P.get(p, {}).items():
            rows.append(
                f"<tr><td>{p}</td><td>{m}</td><td>{s['n']}</td><td>{s['mean']:.4g}</td><td>{s['std']:.3g}</td>"
                f"<td>{s['mean_reported_std']:.3g}</td><td>{s['ratio']:.2f} [{s['ratio_ci'][0]:.2f}, {s['ratio_ci'][1]:.2f}]</td>"
                f"<td>{s['mean_reported_std_corrected']:.3g}</td>"
                f"<td>{s['ratio_corrected']:.2f} [{s['ratio_corrected_ci'][0]:.2f}, {s['ratio_corrected_ci'][1]:.2f}]</td>"
                f"<td>{s['homogeneity_p']:.2g}</td><td>{s['input_dependence_p']:.2g}</td>"
                f"<td>{'' if not truth else f'{truth[p]:.4g}'}</td></tr>")
    by_input = []
    for p in params:
        for m, s in P.get(p, {}).items():
            cells = ", ".join(f"{k}: {v['mean']:.4g} &plusmn; {v['std']:.2g} (n={v['n']})" for k, v in s["by_input"].items())
            conds = ", ".join(f"{k}: {v['mean']:.4g} (n={v['n']})" for k, v in s["by_condition"].items())
            by_input.append(f"<tr><td>{p}</td><td>{m}</td><td>{cells}</td><td>{conds}</td></tr>")
    failed = "".join(f"<li>{html.escape(f['log'])}: {html.escape(f['reason'])}</li>" for f in summary["failed"]) or "<li>none</li>"
    rejected = "".join(f"<li>{html.escape(Path(r['log']).name)} {r['t_start_s']:.1f}-{r['t_end_s']:.1f} s "
                       f"({html.escape(r['input'])}): {html.escape(r['reason'])}</li>" for r in summary["rejected_maneuvers"]) or "<li>none</li>"
    reading = "".join(f"<li>{html.escape(line)}</li>" for line in summary["verdicts"].get("reading", []))
    figs = [_img(plots.estimates_by_input(df, params, truth), "estimates"), _img(plots.ratio_chart(P), "ratios")]
    figs += typical_maneuver_figures(df, batch, aircraft, settings)
    est = ", ".join(aircraft.estimated) or "none"
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>indicial ensemble report</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}}table{{border-collapse:collapse;font-size:13px}}
td,th{{border:1px solid #ccc;padding:3px 6px;text-align:right}}th{{background:#eee}}img{{max-width:100%}}</style></head><body>
<h1>Ensemble-consistency report</h1>
<p>{summary['n_logs']} logs, {summary['n_maneuvers']} maneuvers identified, {len(summary['failed'])} logs failed.
Aircraft <b>{html.escape(aircraft.name)}</b> (constants estimated from the planform: {html.escape(est)}).
Tool {TOOL_VERSION}, settings {summary['settings_sha']}. Tests at the {ALPHA:g} level.</p>
<h2>Verdicts on the paper's three problems</h2><ul>{reading}</ul>
<p>Problem 1: Cochran's homogeneity test of the estimates within flight-condition groups against their corrected
error bars. Problem 2: the 95 % interval of ensemble std / mean reported (corrected) std lies above 1.
Problem 3: Welch's ANOVA of the estimates by input type.</p>
<h2>Per parameter and model</h2>
<table><tr><th>param</th><th>model</th><th>n</th><th>mean</th><th>ensemble std</th><th>mean reported std</th>
<th>ratio [95 %]</th><th>mean corrected std</th><th>ratio corrected [95 %]</th><th>homogeneity p</th><th>input dependence p</th><th>truth</th></tr>
{''.join(rows)}</table>
<h2>By input type and by flight condition</h2><table><tr><th>param</th><th>model</th><th>by input</th><th>by airspeed</th></tr>{''.join(by_input)}</table>
<h2>Figures</h2>{''.join(f'<p>{f}</p>' for f in figs)}
<h2>Logs that failed</h2><ul>{failed}</ul><h2>Maneuvers rejected</h2><ul>{rejected}</ul>
</body></html>"""
