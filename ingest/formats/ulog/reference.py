"""PX4 ULog through pyulog as it is: the reference the guarded reader is tested against."""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import Literal

from ...flightlog import FlightLog, LogIssue
from .read import flightlog, parse


def read_reference(path: str | Path, *, topics: Collection[str] | Literal["all"] | None = None) -> FlightLog:
    """pyulog as it is, without pre-checks or truncation detection: the reference for ``read``."""
    ulog, _ = parse(str(path), topics)
    issues = [LogIssue(kind="corrupt", message="pyulog found corrupt data")] if ulog.file_corruption else []
    return flightlog(ulog, Path(path), issues, partial=False)
