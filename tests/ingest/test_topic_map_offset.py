"""The MCAP topic map's ``offset``: ``value = (field - offset) * scale``, e.g. a PWM elevator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import ReadOptions
from indicial.ingest.formats.mcap import ADAPTER as mcap_file
from indicial.ingest.formats.mcap.topics import parse_mapping
from indicial.pipeline.cli import main
from indicial.pipeline.topic_map import load_topic_map

from testbed.flights import small_flight

ROOT = Path(__file__).resolve().parents[2]
THROW = np.deg2rad(20.0)  # [rad] at 500 us from trim
TRIM_US = 1500


def _pwm_mcap(path: Path) -> tuple[Path, np.ndarray, np.ndarray]:
    """A JSON MCAP whose elevator is whole-microsecond PWM around 1500 us; returns (path, t, de)."""
    from mcap.writer import Writer

    flight = small_flight(duration_s=10.0)
    t = np.arange(0.0, flight.duration_s, 0.02)
    de = flight.sample("de", t)
    pwm = np.round(TRIM_US + 500.0 * de / THROW).astype(int)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel(topic="/servo/out", message_encoding="json",
                                 schema_id=w.register_schema(name="Servo", encoding="jsonschema", data=b"{}"))
        for ti, p in zip(t, pwm):
            us = int(round(ti * 1e6))
            w.add_message(cid, log_time=us * 1000, publish_time=us * 1000,
                          data=json.dumps({"timestamp": us, "pwm": int(p)}).encode())
        w.finish()
    return path, t, de


def test_pwm_elevator_with_offset_round_trips_to_the_deflection(tmp_path: Path) -> None:
    path, t, de = _pwm_mcap(tmp_path / "pwm.mcap")
    toml = tmp_path / "map.toml"
    scale = float(THROW) / 500.0
    toml.write_text(f'[de]\ntopic = "/servo/out"\nfield = "pwm"\noffset = {TRIM_US}\nscale = {scale!r}\n')
    mapping = {name: dict(items) for name, items in load_topic_map(toml)}
    assert mapping["de"]["offset"] == TRIM_US
    log = mcap_file.read(path, options=ReadOptions(topic_map=mapping))
    ch = mcap_file.canonical(log, small_flight().servo.elevator,
                             options=ReadOptions(topic_map=mapping, required=("de",)))["de"]
    np.testing.assert_allclose(ch.time_s, t, atol=1e-6)
    half_us = 0.5 * THROW / 500.0  # PWM is whole microseconds
    np.testing.assert_allclose(ch.values, de, atol=half_us * 1.001)
    assert np.abs(ch.values - de).max() > 0.1 * half_us  # the quantisation is there: values from the PWM
    assert ch.source.startswith("(/servo/out.pwm - 1500) * ") and "user mapping" in ch.source
    # without the offset the same field is ~1500 us * scale: plainly wrong
    plain = mcap_file.canonical(log, small_flight().servo.elevator, options=ReadOptions(
        topic_map={"de": {**mapping["de"], "offset": 0}}, required=("de",)))["de"]
    assert np.abs(plain.values - de).min() > 1.0


@pytest.mark.parametrize(("value", "needle"), [('"1500"', "is not a number"), ("true", "is not a number"),
                                               ("nan", "must be a finite number"), ("inf", "must be a finite number"),
                                               ("[1500]", "is not a number")])
def test_offset_must_be_a_finite_number(value: str, needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    toml = tmp_path / "bad.toml"
    toml.write_text(f'[de]\ntopic = "/servo/out"\nfield = "pwm"\noffset = {value}\n')
    with pytest.raises(ValueError, match=needle) as info:
        load_topic_map(toml)
    assert str(toml) in str(info.value) and "offset" in str(info.value)
    assert main(["inspect", str(ROOT / "sample_logs" / "cruise_d.mcap"), "--topic-map", str(toml)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(toml) in err and "offset" in err and needle in err


def test_scale_is_checked_the_same_way() -> None:
    with pytest.raises(ValueError, match="scale = 'x' is not a number"):
        parse_mapping({"de": {"topic": "/a", "field": "b", "scale": "x"}})
    with pytest.raises(ValueError, match="scale = 0"):
        parse_mapping({"de": {"topic": "/a", "field": "b", "scale": 0}})
    assert parse_mapping({"de": {"topic": "/a", "field": "b", "scale": np.float32(2), "offset": np.int64(3)}})[
        "de"].offset == 3.0
