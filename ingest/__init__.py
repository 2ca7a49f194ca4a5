"""ingest: logs in and out. Knows nothing about aerodynamics."""

from .bounded import open_log_bounded
from .channels import CANONICAL, REQUIRED
from .errors import DamagedLog, IngestError, MissingChannel, UnknownFormat
from .flightlog import Channel, FlightLog, LogIssue, Topic
from .registry import canonical_channels, open_log, sniff, write_log
from .truth import ElevatorSetup, ServoSetup, SimulatedFlight, SysIdRun, TrueManeuver

__all__ = [
    "CANONICAL",
    "REQUIRED",
    "Channel",
    "DamagedLog",
    "ElevatorSetup",
    "FlightLog",
    "IngestError",
    "LogIssue",
    "MissingChannel",
    "ServoSetup",
    "SimulatedFlight",
    "SysIdRun",
    "Topic",
    "TrueManeuver",
    "UnknownFormat",
    "canonical_channels",
    "open_log",
    "open_log_bounded",
    "sniff",
    "write_log",
]
