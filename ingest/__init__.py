"""ingest: logs in. Format sniffing, one adapter per format behind one Protocol, canonical
channels with units and provenance, and signal analysis (``signals``). Reads logs, never
writes them (the writers are ``indicial.synth``'s); knows nothing about aerodynamics."""

from .adapter import LogAdapter, ReadOptions
from .channels import CANONICAL, REQUIRED
from .elevator import ElevatorSetup, ServoSetup
from .errors import DamagedLog, IngestError, MissingChannel, UnknownFormat
from .flightlog import Channel, FlightLog, LogIssue, Topic
from .registry import canonical_channels, open_log, sniff, sysid_windows

__all__ = [
    "CANONICAL",
    "REQUIRED",
    "Channel",
    "DamagedLog",
    "ElevatorSetup",
    "FlightLog",
    "IngestError",
    "LogAdapter",
    "LogIssue",
    "MissingChannel",
    "ReadOptions",
    "ServoSetup",
    "Topic",
    "UnknownFormat",
    "canonical_channels",
    "open_log",
    "sniff",
    "sysid_windows",
]
