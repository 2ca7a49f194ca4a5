"""`indicial diagnose`: where the model and the logs disagree, which effect is missing, the gap shrinking.

The numerics are ``model.diagnose``; this module reads the logs (every accepted maneuver,
as `identify` finds them), runs the workflow and writes ``DIR/diagnose.json``,
``DIR/diagnose.html`` and its PNG figures.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from indicial.ingest.registry import find_logs
from indicial.model import Aircraft, FlightCondition
from indicial.model.detectability import Detectability, assess
from indicial.model.diagnose import Diagnosis, diagnose, model_response
from indicial.model.effects import CANDIDATES

from . import diagnose_text, plots, plots_detect, report_html
from .extract import ManeuverRecord, extract_log, short_period_hz
from .isolation import Reader
from .json_strict import dumps
from .outputs import hold
from .settings import Settings
from .store import atomic_write_set
from .transform import TransformedRecord, transform_record


def speed_share(record: ManeuverRecord, aircraft: Aircraft) -> float | None:
    """The share of the maneuver's lift change that its slow speed change carries: 2 (dU/U) CL0 against
    CLa dalpha, the two terms of dL/L = 2 dU/U + (CLa/CL0) dalpha [-] (None without airspeed).

    dU is the range of the airspeed averaged over one short period (the sensor's noise and the
    short period's own speed ripple are not the phugoid); dalpha the alpha's range over the record.
    """
    u, a = record.values.get("airspeed"), record.values.get("alpha")
    if u is None or a is None or u.size < 2:
        return None
    dt = float(record.time_s[1] - record.time_s[0])
    width = max(1, min(u.size, round(1.0 / (short_period_hz(aircraft) * dt))))
    slow = np.convolve(u, np.ones(width) / width, mode="valid")
    U = float(np.mean(u))
    try:  # a damaged log's mean airspeed or density is no flight condition: no share to tell (transform says why)
        cl0 = aircraft.with_flight(FlightCondition(airspeed=U, rho=record.mean("rho") or aircraft.flight.rho)).trim_CL
    except ValueError:
        return None
    cla = aircraft.wing.CLa + aircraft.tail.CLa * aircraft.tail.area / aircraft.wing.area * (1 - aircraft.deps_dalpha)
    lift_alpha = cla * float(np.ptp(a))
    return float(2.0 * np.ptp(slow) / U * cl0 / lift_alpha) if lift_alpha > 0 else None


@dataclass(frozen=True, kw_only=True)
class SlowLines:
    """Why the diagnosis reached down to the phugoid's lines: the largest speed share and where."""

    share: float
    maneuver: str
    floor_hz: float

    def sentence(self) -> str:
        return (f"The speed moved (in {self.maneuver} it carries {self.share:.0%} of the lift change): the band "
                f"reaches down to {self.floor_hz:.3g} Hz, where a missing coupling to speed shows.")


@dataclass(frozen=True, kw_only=True)
class ManeuverLabel:
    """Which maneuver of which log an item of the workflow is ([s] on the log's clock)."""

    log: str
    index: int
    input: str
    t_start_s: float
    t_end_s: float

    def to_dict(self) -> dict[str, Any]:
        return {"log": self.log, "index": self.index, "input": self.input, "t_start_s": self.t_start_s,
                "t_end_s": self.t_end_s}


@dataclass(frozen=True, kw_only=True, eq=False)
class DiagnoseResult:
    """The workflow's Diagnosis with the maneuvers and logs it used; ``to_dict`` is ``diagnose.json``."""

    diagnosis: Diagnosis
    maneuvers: tuple[ManeuverLabel, ...]
    logs: tuple[str, ...]
    items: tuple[tuple[Any, Aircraft], ...] = field(repr=False)  # (ManeuverData, Aircraft at its condition)
    #: each candidate's smallest detectable size and physics' prediction (``model.detectability``)
    detectability: Detectability | None = field(default=None, repr=False)
    #: why the band reached down to the phugoid's lines (``collect_items``); None where it did not
    slow_lines: SlowLines | None = None

    def __repr__(self) -> str:
        dg = self.diagnosis
        return (f"DiagnoseResult({len(self.maneuvers)} maneuvers from {len(self.logs)} logs, base {dg.base}, "
                f"named {', '.join(dg.named) or 'nothing'})")

    def conclusion(self) -> str:
        """The diagnosis's conclusion, with what physics predicts and these data could not have seen."""
        dg, det = self.diagnosis, self.detectability
        return diagnose_text.conclusion(dg, diagnose_text.not_seen(det, dg.named, dg.base_estimate.params)
                                        if det is not None else "", self._context())

    def _context(self) -> str:
        return "" if self.slow_lines is None else self.slow_lines.sentence()

    def to_dict(self) -> dict[str, Any]:
        doc = diagnose_text.document(self.diagnosis, self.detectability, self._context())
        if self.slow_lines is not None:
            doc["slow_lines"] = {"speed_share": self.slow_lines.share, "maneuver": self.slow_lines.maneuver,
                                 "floor_hz": self.slow_lines.floor_hz}
        doc["maneuvers"] = [m.to_dict() for m in self.maneuvers]
        doc["logs"] = list(self.logs)
        return doc


def collect_items(paths: Sequence[Path], aircraft: Aircraft, settings: Settings | None = None, *,
                  base: str = "steady") -> tuple[list[tuple[Any, Aircraft]], list[ManeuverLabel], SlowLines | None]:
    """(ManeuverData, Aircraft at its flight condition) for every accepted maneuver, their labels, and
    whether the band reached down to the phugoid (``SlowLines``: some maneuver's speed moved by
    ``[diagnose] speed_share`` of its lift change or more, and the base has no phugoid).

    The maneuvers are the ones identify finds, transformed as identify does (but for those slow
    lines); the fits are left to the workflow, which makes its own (jointly over maneuvers).
    """
    settings = settings or Settings()
    # Several logs are read in a worker with a time and a memory limit (``pipeline.isolation``); a log that
    # fails there, unreadable, crashing, hanging or over the memory limit, stops the diagnosis as one line.
    with Reader(extract_log, aircraft, settings, isolated=len(paths) > 1) as read:
        records = [(p, r) for p in paths for r in read(p).records]
    shares = [(speed_share(r, aircraft), f"{Path(p).name} #{r.index}") for p, r in records if r.accepted]
    share, where = max(((v, w) for v, w in shares if v is not None), default=(0.0, ""))
    slow = (share >= settings.diagnose.speed_share and "phugoid" not in base.split("+")
            and "k_phugoid" not in settings.estimator.fitted)
    items, labels, floors = [], [], []
    for p, record in records:
        rec = transform_record(record, aircraft, settings, slow_lines=slow)
        if not isinstance(rec, TransformedRecord):
            continue
        items.append((rec.data, rec.aircraft_at(aircraft)))
        floors.append(rec.band_hz[0])
        labels.append(ManeuverLabel(log=Path(p).name, index=record.index, input=record.input,
                                    t_start_s=record.t_start_s, t_end_s=record.t_end_s))
    return items, labels, SlowLines(share=share, maneuver=where, floor_hz=min(floors)) if slow and floors else None


def run_diagnose(inputs: Sequence[str | Path], aircraft: Aircraft, *, base: str = "steady",
                 out_dir: Path | None = None, settings: Settings | None = None) -> DiagnoseResult:
    """The workflow from log files to a Diagnosis and its JSON document (and files in out_dir, checked for
    writing before any work and held for this run: a second run into it meanwhile raises ``OutputError``)."""
    with hold(out_dir) if out_dir is not None else contextlib.nullcontext():
        return _run_diagnose(inputs, aircraft, base=base, out_dir=out_dir, settings=settings)


def _run_diagnose(inputs: Sequence[str | Path], aircraft: Aircraft, *, base: str, out_dir: Path | None,
                  settings: Settings | None) -> DiagnoseResult:
    settings = settings or Settings()
    paths = find_logs(inputs)
    if not paths:
        raise FileNotFoundError(f"no log files found in {', '.join(map(str, inputs))}")
    items, labels, slow = collect_items(paths, aircraft, settings, base=base)
    if len(items) < 2:
        raise ValueError(f"diagnose needs at least 2 identified maneuvers; the logs gave {len(items)}")
    dg = diagnose(items, base=base, free=settings.estimator.free, alpha=settings.diagnose.alpha,  # type: ignore[arg-type]
                  adequate_within=settings.diagnose.adequate_within)
    # Detectability at the base fit, against the diagnosis's noise and its naming test's level.
    det = assess(items, dg.noise, base=base, free=settings.estimator.free,  # type: ignore[arg-type]
                 point=dict(dg.base_estimate.params), alpha=dg.alpha, misfit=dg.misfit_base,
                 n_candidates=len(CANDIDATES))
    result = DiagnoseResult(diagnosis=dg, maneuvers=tuple(labels), logs=tuple(map(str, paths)), items=tuple(items),
                            detectability=det, slow_lines=slow)
    if out_dir is not None:
        write_outputs(dg, result.to_dict(), items, [m.to_dict() for m in labels], out_dir)
    return result


def _typical(items: list, dg: Diagnosis) -> int:
    """The maneuver with the largest base-model misfit: where the missing effect shows most."""
    costs = []
    for i, (d, ac) in enumerate(items):
        H0 = model_response((d, ac), dg.base, dg.base_estimate.params)  # type: ignore[arg-type]
        costs.append(float(np.sum(np.abs(d.Y - H0) ** 2 / dg.noise[i])))
    return int(np.argmax(costs))


#: Every figure a diagnosis may draw.
FIGURES = ("diagnose_overlay.png", "diagnose_residuals.png", "diagnose_bands.png", "diagnose_detectability.png")


def write_outputs(dg: Diagnosis, doc: dict[str, Any], items: list, labels: list[dict], out: Path) -> None:
    """diagnose.json, diagnose.html and the figures, swapped in together as one set."""
    out.mkdir(parents=True, exist_ok=True)
    i = _typical(items, dg)
    d, ac = items[i]
    fitted = {
        "base": model_response((d, ac), dg.base, dg.base_estimate.params),  # type: ignore[arg-type]
        "augmented": model_response((d, ac), dg.base, {**dg.final_fixed, **dg.final_estimate.params}),  # type: ignore[arg-type]
    }
    lab = labels[i]
    title = f"{lab['log']} maneuver {lab['index']} ({lab['input']})"
    names = {"base": f"base ({dg.base})", "augmented": "augmented: " + (" + ".join(dg.named) or "nothing added")}
    figs = {
        "diagnose_overlay.png": plots.frf_overlay(d.omega, d.Y / d.de, {names[k]: v / d.de for k, v in fitted.items()},
                                                  "Data, base and augmented model: " + title),
        "diagnose_residuals.png": plots.residual_spectra(d.omega, {names[k]: d.Y - v for k, v in fitted.items()},
                                                         "Residual spectra before and after, " + title,
                                                         {names[k]: dg.noise[i] for k in fitted}),
        "diagnose_bands.png": plots.band_misfit(dg.band_misfit),
    }
    if "detectability" in doc:
        figs["diagnose_detectability.png"] = plots_detect.detectability_chart(doc["detectability"])
    # One set: Ctrl-C leaves the previous diagnosis or this one, never a report beside another run's
    # figures; a figure this run does not draw is removed rather than left from an earlier run.
    files: dict[str, bytes | None] = {name: None for name in FIGURES}
    files.update(figs)
    files["diagnose.json"] = dumps(doc).encode("utf-8")  # strict: NaN as null, a numpy bool as a bool
    files["diagnose.html"] = _html(dg, doc, figs).encode("utf-8")
    atomic_write_set(out, files)


def _html(dg: Diagnosis, doc: dict[str, Any], figs: dict[str, bytes]) -> str:
    return report_html.diagnose_page(doc, figs=figs)
