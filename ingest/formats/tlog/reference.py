"""tlogs through pymavlink's plain ``mavlogfile.recv_match`` loop: the reference the fast
path is tested and benchmarked against."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from ...ardupilot import import_mavutil
from ...errors import DamagedLog
from ...flightlog import FlightLog
from ..records import read_bytes
from .layout import WANTED, message_layout
from .read import assemble
from .walk import index_records


def _reference_columns(log: Any) -> dict[str, dict[str, Any]]:
    """Drain ``mavlogfile.recv_match`` over the wanted types into numpy columns."""
    rows: dict[str, list[Any]] = {name: [] for name in WANTED}
    order: dict[str, list[int]] = {name: [] for name in WANTED}  # file order across types, as ``_order``
    count = 0
    while (m := log.recv_match(type=list(WANTED))) is not None:
        rows[m.get_type()].append(m)
        order[m.get_type()].append(count)
        count += 1
    raw: dict[str, dict[str, Any]] = {}
    for name, msgs in rows.items():
        layout = message_layout(name)
        cols: dict[str, Any] = {}
        for fname in layout.dtype.names or ():
            values = [getattr(m, fname) for m in msgs]
            cols[fname] = [str(v) for v in values] if fname in layout.text_fields else np.array(
                values, dtype=layout.dtype[fname]).reshape(len(msgs), *layout.dtype[fname].shape)
        cols["_rx_s"] = np.array([m._timestamp for m in msgs], dtype=np.float64)
        cols["_order"] = np.array(order[name], dtype=np.int64)
        cols["_sysid"] = np.array([m.get_srcSystem() for m in msgs], dtype=np.int64)
        cols["_compid"] = np.array([m.get_srcComponent() for m in msgs], dtype=np.int64)
        raw[name] = cols
    return raw


def read_reference(path: str | Path) -> FlightLog:
    """Read a tlog with pymavlink's plain ``mavlogfile.recv_match`` loop (the baseline for ``read``).

    Same parameters, returns and errors as ``read``. The records are walked once first,
    for the same structural issues ``read`` reports; packets pymavlink rejects (bad CRC)
    are dropped without an issue, as pymavlink drops them.
    """
    path = str(path)
    _, issues = index_records(read_bytes(path), path)  # the same structural check as ``read``; values from pymavlink
    mavutil = import_mavutil()
    log = mavutil.mavlogfile(path, robust_parsing=True)
    try:
        raw = _reference_columns(log)
    except (struct.error, IndexError, ValueError) as err:  # truncation crashes some pymavlink versions
        raise DamagedLog(path, f"pymavlink could not parse it: {err}") from None
    finally:
        log.close()
    return assemble(path, raw, issues)
