"""The ULog writer: pyulog reads what it writes cleanly, in PX4's layout, reproducibly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from indicial.synth import SimulatedFlight
from indicial.synth.px4 import DEFAULT_WRITE
from indicial.synth.writers.ulog import write

from testbed.flights import small_flight
from testbed.reference import pyulog

pytest.importorskip("pyulog")


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module")
def ulg(flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ulog") / "flight.ulg"
    write(flight, path)
    return path


def test_pyulog_reads_the_written_file_cleanly(ulg: Path, flight: SimulatedFlight,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    u = pyulog(ulg)
    assert not u.file_corruption
    assert capsys.readouterr().out == ""  # pyulog prints on any damage
    names = {d.name for d in u.data_list}
    assert names == set(DEFAULT_WRITE)
    rates = {d.name: (len(d.data["timestamp"]) - 1) / flight.duration_s for d in u.data_list}
    assert rates["vehicle_angular_velocity"] == pytest.approx(200, rel=0.01)
    assert rates["vehicle_attitude"] == pytest.approx(50, rel=0.01)
    assert u.msg_info_dict["sys_name"] == "PX4"
    assert u.initial_parameters["CA_SV_CS1_TYPE"] == 3  # servo.channel 2 -> control surface 1
    assert sorted(v for k, v in u.initial_parameters.items() if k.endswith("_TYPE")) == [1, 2, 3, 4]
    assert [m.message for m in u.logged_messages][1] == "[commander] mode: SYSTEMID"


def test_formats_follow_px4_layout(ulg: Path) -> None:
    u = pyulog(ulg)
    att = u.message_formats["vehicle_attitude"].fields
    assert att[0] == ("uint64_t", 0, "timestamp")
    assert att[-2:] == [("uint8_t", 0, "quat_reset_counter"), ("uint8_t", 7, "_padding0")]
    aoa = u.get_dataset("airflow_aoa")
    assert "valid" in aoa.data and not any(k.startswith("_padding") for k in aoa.data)
    for d in u.data_list:
        assert np.all(np.diff(d.data["timestamp"].astype(np.int64)) > 0), d.name


def test_write_is_reproducible(flight: SimulatedFlight, ulg: Path, tmp_path: Path) -> None:
    again = tmp_path / "again.ulg"
    write(flight, again)
    assert again.read_bytes() == ulg.read_bytes()
    other = tmp_path / "other.ulg"
    write(small_flight(seed=2), other)
    assert other.read_bytes() != ulg.read_bytes()  # the seed drives the jitter
