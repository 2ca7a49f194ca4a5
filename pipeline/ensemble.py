"""`indicial ensemble`: batch identification, ensemble statistics, report.

Writes, as one set swapped in together (``store.atomic_write_set``):
``DIR/results.parquet`` (one row per maneuver and model, with the log's content hash, the
tool version and the settings hash), ``DIR/summary.json`` and ``DIR/report.html``
(self-contained, figures embedded).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from indicial.ingest.registry import Skipped, find_logs, skipped_by_folder
from indicial.model import Aircraft, FlightCondition, ResponseBasis, evaluate, full_parameters
from indicial.model.derived import QUANTITIES

from . import plots, report_html, report_logs, schema
from .batch import DEFAULT_MEMORY_LIMIT_GIB, OnProgress, run_batch
from .ensemble_stats import flagged_fits, flagged_mask, summarise, with_ensemble_std
from .json_strict import dumps
from .outputs import hold
from .results import Rejected
from .settings import TOOL_VERSION, Settings, SettingsLogError
from .store import BatchResult, atomic_write_set, collect_rows, load_trace, results_parquet


@dataclass(frozen=True, kw_only=True)
class Failure:
    """A log that gave no result, and why (one line)."""

    log: str
    reason: str

    def to_dict(self) -> dict[str, str]:
        return {"log": self.log, "reason": self.reason}


@dataclass(frozen=True, kw_only=True, eq=False)
class EnsembleResult:
    """An ensemble run: its statistics and verdicts (``to_dict`` is ``summary.json``) and the batch behind them.

    ``parameters`` is {param: {model: figures}} (``ensemble_stats.parameter_stats``);
    ``verdicts`` the paper's three problems per model with a one-line ``reading`` each;
    ``rejected_maneuvers`` pairs each log path with a maneuver it could not identify.
    """

    n_logs: int
    n_maneuvers: int
    failed: tuple[Failure, ...]
    parameters: Mapping[str, Any] = field(repr=False)
    verdicts: Mapping[str, Any] = field(repr=False)
    aircraft: str
    estimated_constants: tuple[str, ...]
    tool_version: str
    settings_sha: str
    alpha_level: float
    rejected_maneuvers: tuple[tuple[str, Rejected], ...] = field(repr=False)
    batch: BatchResult = field(repr=False)
    #: (path, first path with the same content): not identified or counted again.
    duplicates: tuple[tuple[str, str], ...] = ()
    #: Logs read only up to damage or truncation; their maneuvers are used, never as the typical one.
    partial_logs: tuple[str, ...] = ()
    #: {"log": name, "index": i} of the report's typical maneuver (median cost, whole logs only); None if none.
    typical_maneuver: Mapping[str, Any] | None = None
    #: ``ensemble_stats.flagged_fits``: how many fits were flagged, why, and whether the statistics left them out.
    flagged: Mapping[str, Any] = field(default_factory=dict, repr=False)
    #: the files in the folders given that were not read, per folder and reason (``ingest.registry.skipped_by_folder``)
    skipped: tuple[Mapping[str, Any], ...] = ()

    def __repr__(self) -> str:
        return (f"EnsembleResult({self.n_logs} logs, {self.n_maneuvers} maneuvers, {len(self.failed)} failed, "
                f"aircraft {self.aircraft}, settings {self.settings_sha})")

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        object.__setattr__(self, "verdicts", MappingProxyType(dict(self.verdicts)))

    def to_dict(self) -> dict[str, Any]:
        """The ``summary.json`` document."""
        return {
            "n_logs": self.n_logs, "n_maneuvers": self.n_maneuvers, "failed": [f.to_dict() for f in self.failed],
            "parameters": dict(self.parameters), "verdicts": dict(self.verdicts),
            "aircraft": self.aircraft, "estimated_constants": list(self.estimated_constants),
            "tool_version": self.tool_version, "settings_sha": self.settings_sha, "alpha_level": self.alpha_level,
            "rejected_maneuvers": [{"log": log, **r.to_dict()} for log, r in self.rejected_maneuvers],
            "duplicates": [{"log": log, "duplicate_of": first} for log, first in self.duplicates],
            "partial_logs": list(self.partial_logs),
            "typical_maneuver": None if self.typical_maneuver is None else dict(self.typical_maneuver),
            "flagged_fits": dict(self.flagged),
            "skipped": [dict(g) for g in self.skipped],
        }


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
                 scheduler: str | None = None, settings: Settings | None = None,
                 progress: OnProgress | None = None, skipped: Sequence[Mapping[str, Any]] = (),
                 memory_limit_gib: float = DEFAULT_MEMORY_LIMIT_GIB) -> EnsembleResult:
    """Identify every log found, then write results.parquet, summary.json and report.html.

    Each log is read and fitted in a local worker that may map ``memory_limit_gib`` [GiB] beyond what
    it starts with (``batch.run_batch``): a log that needs more fails alone and the rest go on.

    ``out_dir`` is checked for writing before any work and held for this run (``outputs.hold``):
    a second run into it meanwhile raises ``OutputError``. The files the folders in ``inputs`` hold
    that are not logs are in ``skipped`` (with those a caller found, ``skipped``, in front).
    """
    with hold(Path(out_dir)):
        return _run_ensemble(inputs, aircraft, Path(out_dir), jobs=jobs, scheduler=scheduler, settings=settings,
                             progress=progress, skipped=skipped, memory_limit_gib=memory_limit_gib)


def _run_ensemble(inputs: Sequence[str | Path], aircraft: Aircraft, out_dir: Path, *, jobs: int,
                  scheduler: str | None, settings: Settings | None, progress: OnProgress | None,
                  skipped: Sequence[Mapping[str, Any]], memory_limit_gib: float) -> EnsembleResult:
    settings = settings or Settings()
    found: list[Skipped] = []
    paths = find_logs(inputs, found)
    if not paths:
        raise FileNotFoundError(f"no log files found in {', '.join(map(str, inputs))}")
    skipped = [*skipped, *skipped_by_folder(found)]
    out_dir.mkdir(parents=True, exist_ok=True)
    batch = run_batch(paths, aircraft, out_dir, settings=settings, jobs=jobs, scheduler=scheduler, progress=progress,
                      memory_limit_gib=memory_limit_gib, figures=report_logs.MAX_MANEUVER_FIGURES)
    wrong = [o for o in batch.outcomes if o.usage_error]
    if wrong:  # a hand window outside its log, a band above its Nyquist frequency: the command's usage
        raise SettingsLogError(wrong[0].reason)
    params = list(settings.estimator.free)
    ens = settings.ensemble
    df = collect_rows(batch)
    if len(df):  # each fit's error bar as its maneuvers' scatter at its conditions allows (derived ones too)
        df = with_ensemble_std(df, [*params, *QUANTITIES], alpha=ens.alpha, speed_bin_mps=ens.speed_bin_mps,
                               keep_flagged=ens.keep_flagged)
    results = results_parquet(df) if len(df) else None
    stats = (summarise(df, params, alpha=ens.alpha, ratio_level=ens.ratio_level, speed_bin_mps=ens.speed_bin_mps,
                       keep_flagged=ens.keep_flagged)
             if len(df) else {"parameters": {}, "verdicts": {}})
    est = settings.estimator
    flagged = flagged_fits(df, keep=ens.keep_flagged, min_fit_percent=est.min_fit_percent,
                           max_cifer_cost=est.max_cifer_cost, whiteness_alpha=est.whiteness_alpha,
                           adequacy_alpha=est.adequacy_alpha)
    first_model = settings.estimator.models[0]
    typ = typical_row(df, settings)
    result = EnsembleResult(
        n_logs=len(paths) - len(batch.duplicates),  # distinct contents
        n_maneuvers=int(df[df[schema.MODEL] == first_model].shape[0]) if len(df) else 0,
        failed=tuple(Failure(log=o.path, reason=o.reason) for o in batch.failed),
        parameters=stats["parameters"], verdicts=stats["verdicts"],
        aircraft=aircraft.name, estimated_constants=tuple(aircraft.estimated),
        tool_version=TOOL_VERSION, settings_sha=batch.settings_sha, alpha_level=ens.alpha,
        rejected_maneuvers=tuple((o.path, r) for o in batch.outcomes for r in o.rejected), batch=batch,
        duplicates=batch.duplicates, partial_logs=tuple(o.path for o in batch.outcomes if o.ok and o.partial),
        typical_maneuver=None if typ is None else {"log": str(typ[schema.LOG]), "index": int(typ[schema.INDEX])},
        flagged=flagged, skipped=tuple(skipped))
    summary = result.to_dict()
    truth = manifest_truth(paths, params)
    report = render_report(df, summary, batch, aircraft, settings, truth).encode("utf-8") if len(df) else None
    # One set: a run without rows removes the previous run's table and report rather than leave them beside
    # its own summary.
    atomic_write_set(out_dir, {"results.parquet": results, "report.html": report,
                               "summary.json": dumps(summary).encode("utf-8")})
    return result


def typical_row(df: Any, settings: Settings) -> Any:
    """The results row of the median-cost maneuver (last model) among whole logs; None if there is none."""
    if not len(df):
        return None
    uns = df[df[schema.MODEL] == settings.estimator.models[-1]]
    if schema.PARTIAL in uns:  # a truncated or damaged log is never the typical one
        uns = uns[~uns[schema.PARTIAL].astype(bool)]
    if len(uns):  # nor a flagged fit
        uns = uns[~flagged_mask(uns)]
    uns = uns.sort_values(schema.COST)
    return uns.iloc[len(uns) // 2] if len(uns) else None


def typical_maneuver_figures(df: Any, batch: BatchResult, aircraft: Aircraft,
                             settings: Settings) -> list[tuple[str, bytes]]:
    """(alt, PNG): measured against fitted responses, and residual spectra, for the median-cost maneuver.

    Drawn from the batch's own fits (their traces and rows), never by identifying the log again;
    a maneuver of a partial (truncated or damaged) log is never the typical one.
    """
    row = typical_row(df, settings)
    if row is None:
        return []
    outcome = next(o for o in batch.outcomes if o.ok and Path(o.path).name == row[schema.LOG])
    m = load_trace(batch, outcome, int(row[schema.INDEX]))
    rows = df[(df[schema.LOG] == row[schema.LOG]) & (df[schema.INDEX] == row[schema.INDEX])]
    ac = aircraft.with_flight(FlightCondition(airspeed=float(row[schema.AIRSPEED_MPS]),
                                              rho=float(row[schema.RHO_KGM3])))
    basis = ResponseBasis(omega=m.omega, aircraft=ac)
    fixed = dict(settings.estimator.fixed)  # the values --fix held, as the fit used them
    est = settings.estimator
    estimated = (*est.fitted, *est.lift_terms)  # the lift terms where the fit had nz (their columns)
    params = {r[schema.MODEL]: {**fixed, **{k: float(r[schema.value_col(k)]) for k in estimated
                                       if schema.value_col(k) in r and math.isfinite(float(r[schema.value_col(k)]))}}
              for _, r in rows.iterrows()}
    fitted = {k: evaluate(basis, full_parameters(ac, k, params[k])).H for k in m.residuals}  # type: ignore[arg-type]
    title = (f"{row[schema.LOG]} maneuver {m.index} ({row[schema.INPUT]}, "
             f"{row[schema.T_START_S]:.1f}-{row[schema.T_END_S]:.1f} s)")
    figs = [("frf", plots.frf_overlay(m.omega, m.Y / m.de, fitted, "Typical maneuver: " + title)),
            ("residuals", plots.residual_spectra(m.omega, dict(m.residuals), "Residual spectra, " + title,
                                                 dict(m.noise_psd)))]
    return figs


def render_report(df: Any, summary: Mapping[str, Any], batch: BatchResult, aircraft: Aircraft,
                  settings: Settings, truth: Mapping[str, float] | None) -> str:
    """The self-contained HTML report."""
    params = list(settings.estimator.free)
    figs = [("estimates", plots.estimates_by_input(df, params, truth, keep_flagged=settings.ensemble.keep_flagged)),
            ("ratios", plots.ratio_chart(summary["parameters"]))]
    figs += typical_maneuver_figures(df, batch, aircraft, settings)
    each, left = report_logs.maneuver_figures(df, batch, settings)
    table = (report_logs.columns(), [r.cells() for r in report_logs.log_rows(df, batch, settings)])
    return report_html.ensemble_page(summary, params=params, truth=truth, figs=figs, log_table=table,
                                     maneuver_figs=each, maneuvers_left=left,
                                     last_model=settings.estimator.models[-1])
