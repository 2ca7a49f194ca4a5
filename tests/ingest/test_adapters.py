"""Every log format satisfies one ``LogAdapter`` with the same signatures, sniffs its own logs
and no other format's, reads its sample logs into the canonical channels identification needs,
and its fast ``read`` equals its ``read_reference`` (field by field, ``testbed.reference``' comparisons)."""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import ElevatorSetup, FlightLog, LogAdapter, ReadOptions, registry

from testbed.reference import SAMPLES, assert_identical, assert_same_channels, both

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = json.loads((ROOT / "sample_logs" / "manifest.json").read_text())
#: format -> its sample logs, from the manifest
BY_FORMAT = {fmt: [ROOT / "sample_logs" / e["file"] for e in MANIFEST["logs"] if e["format"] == fmt]
             for fmt in registry.ADAPTERS}
ELEVATOR = ElevatorSetup(throw_rad=float(np.deg2rad(25.0)), sign=1)
METHODS = ("sniff", "read", "read_reference", "canonical", "sysid_windows")


def _head(path: Path) -> bytes:
    with path.open("rb") as f:
        return f.read(registry.HEAD_BYTES)


@pytest.fixture(params=registry.ADAPTERS)
def name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def test_every_format_has_a_sample_log() -> None:
    assert all(BY_FORMAT.values()) and sum(map(len, BY_FORMAT.values())) == len(SAMPLES)


def test_adapter_satisfies_the_protocol(name: str) -> None:
    ad = registry.adapter(name)
    assert isinstance(ad, LogAdapter)
    assert ad.name == name


@pytest.mark.parametrize("method", METHODS)
def test_signatures_are_identical(method: str) -> None:
    """The Protocol's signature, parameter for parameter (names, kinds, defaults, annotations)."""
    expected = inspect.signature(getattr(LogAdapter, method))
    expected = expected.replace(parameters=list(expected.parameters.values())[1:])  # without self
    for name in registry.ADAPTERS:
        assert inspect.signature(getattr(registry.adapter(name), method)) == expected, name


def test_sniffs_its_own_logs_and_no_other(name: str) -> None:
    ad = registry.adapter(name)
    for fmt, paths in BY_FORMAT.items():
        for path in paths:
            assert ad.sniff(_head(path)) == (fmt == name), path.name
    assert not ad.sniff(b"")


def test_reads_its_sample_logs_into_canonical_channels(name: str) -> None:
    ad = registry.adapter(name)
    for path in BY_FORMAT[name]:
        log = ad.read(path)
        assert isinstance(log, FlightLog) and log.format == name and not log.issues
        channels = ad.canonical(log, ELEVATOR)
        assert {"alpha", "q", "de", "airspeed"} <= set(channels), path.name
        assert all(ch.name == key and ch.time_s.size for key, ch in channels.items())
        assert isinstance(ad.sysid_windows(log), list)


def test_options_it_does_not_use_are_ignored(name: str) -> None:
    """One ReadOptions for every format: each takes every field, and uses those that apply."""
    ad = registry.adapter(name)
    path = BY_FORMAT[name][0]
    everything = ReadOptions(topic_map={}, validate_crcs=True, strict=True, max_chunk_bytes=1 << 30,
                             required=("q", "de"))
    log = ad.read(path, options=everything)
    assert set(ad.canonical(log, ELEVATOR, options=everything)) == set(ad.canonical(log, ELEVATOR))


@pytest.mark.parametrize("path", SAMPLES, ids=[p.name for p in SAMPLES])
def test_sample_log_read_equals_reference(path: Path) -> None:
    fast, ref = both(path)
    assert fast.topics and not fast.issues
    assert_identical(fast, ref)
    assert_same_channels(fast, ref)
