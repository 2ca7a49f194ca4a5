"""pipeline: the library's front door. Every command is a function here returning frozen results.

    from indicial.pipeline import Aircraft, Settings, identify_log
    res = identify_log("flight.tlog", Aircraft.preset("paper-table3"), Settings())

Open a log (``inspect_log``, ``extract_log``), identify it (``identify_log``), run an ensemble
(``run_ensemble``), diagnose (``run_diagnose``), design a flight (``design_flight``), identify
during the flight from a MAVLink stream (``LiveSession``) and send a log as one (``replay_log``), write
simulated logs (``simulate_one``, ``run_campaign``: synth's), with ``Settings``, ``Aircraft``, the
result types and the errors they raise. The names load on first use, as ``indicial.model``'s do
(issue 27): ``import indicial.pipeline`` imports nothing more, so the CLI starts as light as before.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from indicial.ingest.errors import IngestError
    from indicial.model.aircraft import Aircraft
    from indicial.synth.campaign import run_campaign, simulate_one

    from .design import Design, design_flight
    from .diagnose import DiagnoseResult, run_diagnose
    from .ensemble import EnsembleResult, Failure, run_ensemble
    from .extract import ExtractedLog, ManeuverRecord, extract_log
    from .identify import identify_log
    from .inspection import Inspection, inspect_log
    from .live import LiveOptions, LiveSession, LiveSummary
    from .outputs import OutputError
    from .replay import ReplayOptions, ReplayResult, replay_log
    from .results import LogResult, ManeuverResult, Rejected
    from .settings import Settings
    from .settings_file import SettingsError

#: The module that defines each public name.
_MODULES = {
    "indicial.ingest.errors": ("IngestError",),
    "indicial.model.aircraft": ("Aircraft",),
    "indicial.synth.campaign": ("run_campaign", "simulate_one"),
    "indicial.pipeline.design": ("Design", "design_flight"),
    "indicial.pipeline.diagnose": ("DiagnoseResult", "run_diagnose"),
    "indicial.pipeline.ensemble": ("EnsembleResult", "Failure", "run_ensemble"),
    "indicial.pipeline.extract": ("ExtractedLog", "ManeuverRecord", "extract_log"),
    "indicial.pipeline.identify": ("identify_log",),
    "indicial.pipeline.inspection": ("Inspection", "inspect_log"),
    "indicial.pipeline.live": ("LiveOptions", "LiveSession", "LiveSummary"),
    "indicial.pipeline.outputs": ("OutputError",),
    "indicial.pipeline.replay": ("ReplayOptions", "ReplayResult", "replay_log"),
    "indicial.pipeline.results": ("LogResult", "ManeuverResult", "Rejected"),
    "indicial.pipeline.settings": ("Settings",),
    "indicial.pipeline.settings_file": ("SettingsError",),
}
_WHERE = {name: module for module, names in _MODULES.items() for name in names}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next access is a plain lookup
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


__all__ = [
    # settings and the aircraft
    "Settings", "SettingsError", "Aircraft",
    # open a log
    "inspect_log", "Inspection", "extract_log", "ExtractedLog", "ManeuverRecord", "IngestError",
    # identify one log
    "identify_log", "LogResult", "ManeuverResult", "Rejected",
    # many logs
    "run_ensemble", "EnsembleResult", "Failure", "OutputError",
    # diagnose, design, simulate
    "run_diagnose", "DiagnoseResult", "design_flight", "Design", "simulate_one", "run_campaign",
    # during the flight: a MAVLink stream identified live, and a log sent as one
    "LiveSession", "LiveOptions", "LiveSummary", "replay_log", "ReplayOptions", "ReplayResult",
]
