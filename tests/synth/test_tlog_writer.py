"""The tlog writer: pymavlink reads every packet it writes, and the bytes are reproducible."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from indicial.ingest.formats.tlog import ADAPTER as tlog
from indicial.synth import SimulatedFlight
from indicial.synth.writers.tlog import write

from testbed.flights import small_flight
from testbed.reference import TLOG_MESSAGES, tlog_records


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module")
def path(flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("tlog") / "small.tlog"
    write(flight, p)
    return p


@pytest.fixture(scope="module")
def fast(path: Path) -> Any:
    return tlog.read(path)


def test_pymavlink_reads_every_packet(path: Path, fast: Any, flight: SimulatedFlight) -> None:
    from indicial.ingest.ardupilot import import_mavutil

    log = import_mavutil().mavlogfile(str(path))
    counts: Counter[str] = Counter()
    seqs, stamps = [], []
    try:
        while (m := log.recv_msg()) is not None:
            counts[m.get_type()] += 1
            seqs.append(m.get_seq())
            stamps.append(m._timestamp)
        assert log.flightmode == "FBWA" and log.param("SERVO2_FUNCTION") == 19
    finally:
        log.close()
    assert not any(k == "BAD_DATA" or k.startswith("UNKNOWN") for k in counts), counts
    assert sum(counts.values()) == len(tlog_records(path.read_bytes()))
    for name in TLOG_MESSAGES:
        assert counts[name] == len(fast.topics[name]), name
    assert counts["PARAM_VALUE"] == len(fast.params) and counts["STATUSTEXT"] == len(fast.messages)
    assert seqs == [i % 256 for i in range(len(seqs))]
    assert np.all(np.diff(stamps) >= 0) and stamps[0] >= flight.utc_start_us * 1e-6


def test_write_is_reproducible(flight: SimulatedFlight, path: Path, tmp_path: Path) -> None:
    write(flight, tmp_path / "again.tlog")
    assert (tmp_path / "again.tlog").read_bytes() == path.read_bytes()
    write(dataclasses.replace(flight, seed=flight.seed + 1), tmp_path / "other.tlog")
    assert (tmp_path / "other.tlog").read_bytes() != path.read_bytes()
