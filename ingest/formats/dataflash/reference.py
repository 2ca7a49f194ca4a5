"""DataFlash through pymavlink's plain ``DFReader_binary.recv_match`` loop: the reference
the fast path is tested and benchmarked against."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from ...ardupilot import import_mavutil
from ...errors import DamagedLog
from ...flightlog import FlightLog
from ..records import read_bytes
from .layout import CHAR_MULT, WANTED, Columns, Format
from .read import assemble, default_instance
from .walk import index_records


def _reference_columns(reader: Any) -> tuple[dict[str, Columns], dict[str, str | None]]:
    """Drain ``reader.recv_match`` over the wanted types into numpy columns."""
    rows: dict[str, list[list[object]]] = {}
    formats: dict[str, Any] = {}  # pymavlink DFFormat
    while (m := reader.recv_match(type=list(WANTED))) is not None:
        name = m.get_type()
        formats.setdefault(name, m.fmt)
        rows.setdefault(name, []).append([getattr(m, c) for c in m.fmt.columns])
    raw: dict[str, Columns] = {}
    instances: dict[str, str | None] = {}
    for name, table in rows.items():
        pfmt = formats[name]
        fmt = Format(type=pfmt.type, name=name, length=pfmt.len, format=pfmt.format, columns=tuple(pfmt.columns))
        cols: Columns = {}
        for i, (col, ch) in enumerate(zip(fmt.columns, fmt.format)):
            values = [row[i] for row in table]
            if ch in "nNZ":
                cols[col] = [str(v) for v in values]
            elif ch != "a":
                cols[col] = np.array(values, dtype=np.float64 if ch in CHAR_MULT else fmt.dtype[col])
        raw[name] = cols
        instances[name] = pfmt.instance_field or default_instance(fmt)
    return raw, instances


def read_reference(path: str | Path) -> FlightLog:
    """Read a DataFlash log with pymavlink's plain ``DFReader_binary.recv_match`` loop.

    The baseline for ``read``: same parameters, returns and errors. The file is walked
    once first, only to reject the FMT records that make pymavlink's indexers loop or
    stop silently; the values all come from pymavlink.
    """
    path = str(path)
    walk = index_records(read_bytes(path), path)
    import_mavutil()
    from pymavlink import DFReader

    try:
        reader = DFReader.DFReader_binary(path, zero_time_base=True)
    except (struct.error, ValueError, IndexError, KeyError) as err:
        raise DamagedLog(path, f"pymavlink cannot open it: {err}") from None
    try:
        raw, instances = _reference_columns(reader)
    except (struct.error, ValueError, IndexError, KeyError) as err:
        raise DamagedLog(path, f"pymavlink cannot parse it: {err}") from None
    finally:
        reader.close()
    return assemble(path, raw, instances, walk.issues, walk.partial)
