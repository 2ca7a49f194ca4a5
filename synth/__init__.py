"""synth: synthetic flights written as real log files, and the truth that goes with them.

``model`` simulates, ``synth.flights`` turns the result into a ``SimulatedFlight``,
``synth.writers`` writes it in any format, ``synth.campaign`` does all three for a campaign
of logs (the sample logs, ``indicial simulate``). synth imports ingest and model; neither
imports synth.
"""

from .campaign import LogSpec, load_campaign, parse_effects, run_campaign, simulate_log, simulate_one
from .flights import to_flight
from .truth import SimulatedFlight, SysIdRun, TrueManeuver
from .writers import write_log

__all__ = [
    "LogSpec",
    "SimulatedFlight",
    "SysIdRun",
    "TrueManeuver",
    "load_campaign",
    "parse_effects",
    "run_campaign",
    "simulate_log",
    "simulate_one",
    "to_flight",
    "write_log",
]
