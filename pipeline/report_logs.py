"""The report's per-log table and per-maneuver figures, drawn from a batch's own results.

Nothing here identifies a log again: the rows come from the results table and the figures
from the fit traces stored with the batch's parts (``store.load_trace``). The per-maneuver
figures are drawn where each log was identified (``log_figures``, called by ``batch``'s workers)
and kept beside its part; the report draws here only those it does not find. A maneuver whose
trace holds no time history (parts of an older run) gets no figure, and the report says so.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import plots, schema
from .results import FitTrace, filled_text, percent
from .settings import Settings
from .store import BatchResult, load_trace, read_results, stored_figure

#: Per-maneuver figures drawn at most; beyond it the report names how many it left out.
MAX_MANEUVER_FIGURES = 60


@dataclass(frozen=True, kw_only=True)
class LogRow:
    """One log of the batch as the report's per-log table shows it."""

    log: str
    format: str
    identified: int
    rejected: int
    airspeed_mps: float
    fit_alpha_pct: float
    fit_q_pct: float
    notes: str
    #: The largest share of a maneuver's record filled across gaps in alpha, q or de [0..1];
    #: NaN where the rows do not say (no maneuvers, or parts stored by an older run).
    filled_fraction: float = float("nan")

    def cells(self) -> tuple[str, ...]:
        speed = "-" if not np.isfinite(self.airspeed_mps) else f"{self.airspeed_mps:.1f}"
        fits = "-" if not np.isfinite(self.fit_alpha_pct) else f"{self.fit_alpha_pct:.0f} / {self.fit_q_pct:.0f}"
        filled = "-" if not np.isfinite(self.filled_fraction) else percent(self.filled_fraction)
        return (self.log, self.format, str(self.identified), str(self.rejected), speed, fits, filled,
                self.notes or "-")


def log_rows(df: Any, batch: BatchResult, settings: Settings) -> list[LogRow]:
    """Every log of the batch, failed ones included, in the batch's order."""
    last = settings.estimator.models[-1]
    dup_of = {Path(p).name: Path(first).name for p, first in batch.duplicates}
    # Each log's rows, split once: two filters of the whole table per log (a take of every column each) were
    # 15 of the report's 18 s at 1,000 logs (cProfile), 4 s split so.
    by_log = {str(k): g for k, g in df.groupby(schema.LOG, sort=False)} if len(df) else {}
    out = []
    for o in batch.outcomes:
        name = Path(o.path).name
        logs_rows = by_log.get(name, df.iloc[0:0])
        mine = logs_rows[logs_rows[schema.MODEL] == last] if len(logs_rows) else logs_rows
        notes = []
        if not o.ok:
            notes.append(f"failed: {o.reason}")
        if o.partial:
            notes.append("partial (read up to the damage)")
        every = logs_rows if len(df) and schema.FLAGGED in df else df.iloc[0:0]
        flagged = every[every[schema.FLAGGED].astype(bool)] if len(every) else every
        if len(flagged):  # every model's, not only the table's
            by_model = ", ".join(f"{m} {n}" for m, n in flagged.groupby(schema.MODEL, sort=False).size().items())
            notes.append(f"{len(flagged)} flagged fit{'s' * (len(flagged) != 1)} ({by_model})")
        if len(every) and schema.MODEL_INADEQUATE in every:  # a caution, counted apart: kept in the statistics
            bad = every[every[schema.MODEL_INADEQUATE].astype(bool) & ~every[schema.FLAGGED].astype(bool)]
            if len(bad):
                by_model = ", ".join(f"{m} {n}" for m, n in bad.groupby(schema.MODEL, sort=False).size().items())
                notes.append(f"{len(bad)} model-inadequate fit{'s' * (len(bad) != 1)} ({by_model}; kept in the "
                             "statistics)")
        notes += [f"warning: {w}" for w in o.warnings]  # said, not only counted
        out.append(LogRow(
            log=name, format=str(mine[schema.FORMAT].iloc[0]) if len(mine) else "-", identified=int(len(mine)),
            rejected=len(o.rejected),
            airspeed_mps=float(mine[schema.AIRSPEED_MPS].mean()) if len(mine) else float("nan"),
            fit_alpha_pct=float(mine[schema.FIT_ALPHA_PCT].median()) if len(mine) else float("nan"),
            fit_q_pct=float(mine[schema.FIT_Q_PCT].median()) if len(mine) else float("nan"),
            filled_fraction=float(mine[schema.FILLED_FRACTION].max()) if len(mine) and schema.FILLED_FRACTION in mine
            else float("nan"),
            notes="; ".join(notes)))
    out += [LogRow(log=d, format="-", identified=0, rejected=0, airspeed_mps=float("nan"),
                   fit_alpha_pct=float("nan"), fit_q_pct=float("nan"),
                   notes=f"duplicate of {first} (same content; counted once)") for d, first in dup_of.items()]
    return out


def maneuver_figures(df: Any, batch: BatchResult, settings: Settings,
                     limit: int = MAX_MANEUVER_FIGURES) -> tuple[list[tuple[str, bytes]], int]:
    """(alt, PNG) per identified maneuver, in log order, at most LIMIT; and how many were not drawn.

    A figure drawn where its log was identified (``log_figures``, in a worker: this run's or kept
    beside the part by an earlier one) is used as it is; the others are drawn here, alike.
    """
    if not len(df):
        return [], 0
    last = settings.estimator.models[-1]
    rows = df[df[schema.MODEL] == last]
    by_name = {Path(o.path).name: o for o in batch.outcomes if o.ok}
    figs: list[tuple[str, bytes]] = []
    left = 0
    for _, r in rows.iterrows():
        outcome = by_name.get(str(r[schema.LOG]))
        if outcome is None:
            continue
        if len(figs) >= limit:
            left += 1
            continue
        index = int(r[schema.INDEX])
        png = stored_figure(batch, outcome, index)
        if png is None:
            trace = load_trace(batch, outcome, index)
            if trace.history is None:
                left += 1
                continue
            png = maneuver_png(df, r, trace)
        figs.append((f"maneuver {r[schema.LOG]} #{index}", png))
    return figs, left


def log_figures(table: bytes, traces: Sequence[FitTrace], settings: Settings,
                limit: int = MAX_MANEUVER_FIGURES) -> tuple[tuple[int, bytes], ...]:
    """(maneuver index, PNG) of each identified maneuver of one log, at most LIMIT, drawn from its part's
    rows (``table``, the Parquet part, read as the report reads it) and its fit traces: where the log was
    identified, so that a batch's workers draw the report's figures rather than the parent, one by one."""
    df = read_results(io.BytesIO(table))
    if not len(df):
        return ()
    rows = df[df[schema.MODEL] == settings.estimator.models[-1]]
    by_index = {t.index: t for t in traces}
    out: list[tuple[int, bytes]] = []
    for _, r in rows.iterrows():
        if len(out) >= limit:
            break
        trace = by_index.get(int(r[schema.INDEX]))
        if trace is not None and trace.history is not None:
            out.append((int(r[schema.INDEX]), maneuver_png(df, r, trace)))
    return tuple(out)


def maneuver_png(df: Any, r: Any, trace: FitTrace) -> bytes:
    """The report's figure of the maneuver of results row R (its last model's), from its fit trace.

    The fitted frequency responses are the measured ones less each fit's residuals, so the
    curves drawn are the fits themselves (fixed and free parameters alike), not a rebuild. Only
    the rows of R's own log are read (``_flags``, ``_pct``): a worker holding that log alone draws
    what the report would.
    """
    fitted = {m: (trace.Y - v) / trace.de for m, v in trace.residuals.items()}
    fits = ", ".join(f"{m}: fit alpha {_pct(df, r, m, 'alpha')} q {_pct(df, r, m, 'q')}" for m in fitted)
    title = (f"{r[schema.LOG]} maneuver {int(r[schema.INDEX])} ({r[schema.INPUT]}, "
             f"{r[schema.T_START_S]:.1f}-{r[schema.T_END_S]:.1f} s into the log) — {fits}")
    # Said where the numbers are shown, not only in the table; one line for models flagged alike.
    by_flags: dict[tuple[str, str], list[str]] = {}
    for m, (f, excluded) in _flags(df, r).items():
        by_flags.setdefault(("FLAGGED" if excluded else "caution", f), []).append(m)
    marks = [f"{head} ({', '.join(ms)}): {f}" for (head, f), ms in by_flags.items()]
    if schema.WARNINGS in r and str(r[schema.WARNINGS] or ""):
        marks.append(f"warnings: {r[schema.WARNINGS]}")
    filled = float(r[schema.FILLED_FRACTION]) if schema.FILLED_FRACTION in r else 0.0
    if filled > 0:  # NaN (an older run's parts) says nothing
        marks.append(filled_text(filled))
    if trace.history is None:
        raise ValueError(f"maneuver {int(r[schema.INDEX])}'s trace holds no time history to draw")
    return plots.maneuver_figure(trace.history, trace.omega, trace.Y / trace.de, fitted, title,
                                 (float(r[schema.BAND_LO_HZ]), float(r[schema.BAND_HI_HZ])), flags="; ".join(marks))


def _flags(df: Any, r: Any) -> dict[str, tuple[str, bool]]:
    """model -> (its fit's flags, whether the statistics leave it out) for the maneuver of row R, for the
    models whose fit is flagged or carries a caution (model inadequate)."""
    if schema.FLAGGED not in df:
        return {}
    marked = df[schema.FLAGGED].astype(bool)
    if schema.MODEL_INADEQUATE in df:
        marked = marked | df[schema.MODEL_INADEQUATE].astype(bool)
    m = df[(df[schema.LOG] == r[schema.LOG]) & (df[schema.INDEX] == r[schema.INDEX]) & marked]
    return {str(x[schema.MODEL]): (str(x.get(schema.FLAGS, "") or "flagged"), bool(x[schema.FLAGGED]))
            for _, x in m.iterrows()}


def _pct(df: Any, r: Any, model: str, out: str) -> str:
    m = df[(df[schema.LOG] == r[schema.LOG]) & (df[schema.INDEX] == r[schema.INDEX]) & (df[schema.MODEL] == model)]
    return f"{float(m[schema.fit_pct_col(out)].iloc[0]):.0f} %" if len(m) else "-"


def columns() -> Sequence[str]:
    """The per-log table's column heads, with units."""
    return ("log", "format", "maneuvers identified", "rejected", "mean airspeed [m/s]",
            "median fit alpha / q [%]", "most filled across gaps [%]", "notes")
