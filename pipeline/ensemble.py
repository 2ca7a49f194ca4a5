"""`indicial ensemble`: batch identification, ensemble statistics, report.

Writes, each atomically: ``DIR/results.parquet`` (one row per maneuver and model, with the
log's content hash, the tool version and the settings hash), ``DIR/summary.json`` and
``DIR/report.html`` (self-contained, figures embedded).
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from indicial.model import Aircraft, FlightCondition, ResponseBasis, evaluate, full_parameters

from . import plots, report_html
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


def typical_maneuver_figures(df: Any, batch: BatchResult, aircraft: Aircraft,
                             settings: IdentifySettings) -> list[tuple[str, bytes]]:
    """(alt, PNG): measured against fitted responses, and residual spectra, for the median-cost maneuver."""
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
    figs = [("frf", plots.frf_overlay(m.data.omega, m.data.Y / m.data.de, fitted, "Typical maneuver: " + title)),
            ("residuals", plots.residual_spectra(m.data.omega, {k: e.residuals for k, e in m.estimates.items()},
                                                 "Residual spectra, " + title,
                                                 {k: e.noise_psd for k, e in m.estimates.items()}))]
    return figs


def render_report(df: Any, summary: Mapping[str, Any], batch: BatchResult, aircraft: Aircraft,
                  settings: IdentifySettings, truth: Mapping[str, float] | None) -> str:
    """The self-contained HTML report."""
    params = list(settings.free)
    figs = [("estimates", plots.estimates_by_input(df, params, truth)),
            ("ratios", plots.ratio_chart(summary["parameters"]))]
    figs += typical_maneuver_figures(df, batch, aircraft, settings)
    return report_html.ensemble_page(summary, params=params, truth=truth, figs=figs)
