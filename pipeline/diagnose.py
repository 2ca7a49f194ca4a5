"""`indicial diagnose`: where the model and the logs disagree, which effect is missing, the gap shrinking.

The numerics are ``model.diagnose``; this module reads the logs (every accepted maneuver,
as `identify` finds them), runs the workflow and writes ``DIR/diagnose.json``,
``DIR/diagnose.html`` and its PNG figures.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from indicial.model import Aircraft, FlightCondition
from indicial.model.diagnose import Diagnosis, diagnose, model_response

from . import plots, report_html
from .batch import atomic_write_bytes, atomic_write_text, find_logs
from .identify import IdentifySettings, identify_log


def collect_items(paths: Sequence[Path], aircraft: Aircraft, *, base: str = "steady",
                  topic_map: tuple = ()) -> tuple[list, list[dict]]:
    """(ManeuverData, Aircraft at its flight condition) for every accepted maneuver, and their labels."""
    settings = IdentifySettings(models=(base,), topic_map=topic_map)
    items, labels = [], []
    for p in paths:
        res = identify_log(p, aircraft, settings)
        for m in res.maneuvers:
            ac = aircraft.with_flight(FlightCondition(airspeed=m.flight["airspeed_mps"], rho=m.flight["rho_kgm3"]))
            items.append((m.data, ac))
            labels.append({"log": Path(p).name, "index": m.index, "input": m.input,
                           "t_start_s": m.t_start_s, "t_end_s": m.t_end_s})
    return items, labels


def run_diagnose(inputs: Sequence[str | Path], aircraft: Aircraft, *, base: str = "steady",
                 out_dir: Path | None = None, alpha: float = 0.01,
                 topic_map: tuple = ()) -> tuple[Diagnosis, dict[str, Any]]:
    """The workflow from log files to a Diagnosis and its JSON document (and files in out_dir)."""
    paths = find_logs(inputs)
    if not paths:
        raise FileNotFoundError(f"no log files found in {', '.join(map(str, inputs))}")
    items, labels = collect_items(paths, aircraft, base=base, topic_map=topic_map)
    if len(items) < 2:
        raise ValueError(f"diagnose needs at least 2 identified maneuvers; the logs gave {len(items)}")
    dg = diagnose(items, base=base, alpha=alpha)  # type: ignore[arg-type]
    doc = dg.to_dict()
    doc["maneuvers"] = labels
    doc["logs"] = [str(p) for p in paths]
    if out_dir is not None:
        write_outputs(dg, doc, items, labels, out_dir)
    return dg, doc


def _typical(items: list, dg: Diagnosis) -> int:
    """The maneuver with the largest base-model misfit: where the missing effect shows most."""
    costs = []
    for i, (d, ac) in enumerate(items):
        H0 = model_response((d, ac), dg.base, dg.base_estimate.params)  # type: ignore[arg-type]
        costs.append(float(np.sum(np.abs(d.Y - H0) ** 2 / dg.noise[i])))
    return int(np.argmax(costs))


def write_outputs(dg: Diagnosis, doc: dict[str, Any], items: list, labels: list[dict], out: Path) -> None:
    """diagnose.json, diagnose.html and the figures, each written atomically."""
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
    for name, png in figs.items():
        atomic_write_bytes(out / name, png)
    atomic_write_text(out / "diagnose.json", json.dumps(doc, indent=2, default=float))
    atomic_write_text(out / "diagnose.html", _html(dg, doc, figs))


def _html(dg: Diagnosis, doc: dict[str, Any], figs: dict[str, bytes]) -> str:
    return report_html.diagnose_page(doc, figs=figs)
