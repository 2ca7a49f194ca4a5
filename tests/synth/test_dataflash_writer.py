"""The DataFlash writer: pymavlink reads every record it writes, and the bytes are reproducible."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from indicial.ingest.formats.dataflash import ADAPTER as dataflash
from indicial.synth import SimulatedFlight
from indicial.synth.writers.dataflash import write

from testbed.flights import small_flight


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module")
def path(flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("dataflash") / "small.bin"
    write(flight, p)
    return p


@pytest.fixture(scope="module")
def fast(path: Path) -> Any:
    return dataflash.read(path)


def test_pymavlink_reads_every_record_without_complaint(path: Path, fast: Any,
                                                        capfd: pytest.CaptureFixture[str]) -> None:
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path))
    counts: Counter[str] = Counter()
    try:
        while (m := reader.recv_msg()) is not None:
            counts[m.get_type()] += 1
        assert reader.offset == reader.data_len  # read to the last byte
    finally:
        reader.close()
    assert capfd.readouterr().err == ""  # pymavlink prints its complaints to stderr
    assert counts["IMU"] == len(fast.topics["IMU[0]"]) + len(fast.topics["IMU[1]"])
    for name in ("ATT", "AOA", "RCOU", "AETR", "MODE", "SIDS", "SIDD"):
        assert counts[name] == len(fast.topics[name]), name
    assert counts["ARSP"] == len(fast.topics["ARSP[0]"]) and counts["BARO"] == len(fast.topics["BARO[0]"])
    assert counts["PARM"] == len(fast.params) and counts["MSG"] == len(fast.messages)
    assert {"FMT", "UNIT", "MULT", "FMTU"} <= set(counts)


def test_pymavlink_sees_the_instances_and_parameters(path: Path, flight: SimulatedFlight) -> None:
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path))
    try:
        assert reader.formats[reader.name_to_id["IMU"]].instance_field == "I"  # from FMTU '#'
        assert reader.params[f"SERVO{flight.servo.channel}_FUNCTION"] == 19
        assert reader.params["SID_AXIS"] == flight.sysid[0].axis
        assert [mode for mode, _, _ in reader.flightmode_list()] == ["UNKNOWN", "FBWA"]  # PARM precede MODE
    finally:
        reader.close()


def test_write_is_reproducible(flight: SimulatedFlight, path: Path, tmp_path: Path) -> None:
    write(flight, tmp_path / "again.bin")
    assert (tmp_path / "again.bin").read_bytes() == path.read_bytes()
    write(dataclasses.replace(flight, seed=flight.seed + 1), tmp_path / "other.bin")
    assert (tmp_path / "other.bin").read_bytes() != path.read_bytes()
