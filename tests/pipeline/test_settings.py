"""One settings object: every option is hashed, a changed option recomputes, TOML reads back, bad files say where."""

from __future__ import annotations

import dataclasses
import json
import shutil
import typing

import pytest
from indicial.ingest.registry import find_logs
from indicial.model import Aircraft
from indicial.pipeline import batch, settings
from indicial.pipeline.cli import main
from indicial.pipeline.extract import extract_log
from indicial.pipeline.identify import identify_log
from indicial.pipeline.settings import (
    BandOptions,
    EnsembleOptions,
    EstimatorOptions,
    RecordOptions,
    Settings,
    SettingsError,
)

from ..conftest import SAMPLES

TOPIC_MAP = (("alpha", (("field", "aoa_rad"), ("scale", 1.0), ("topic", "/fmu/out/airflow_aoa"))),)


@pytest.fixture(scope="module")
def aircraft() -> Aircraft:
    return Aircraft.preset("paper-table3")


def _other(value: typing.Any, hint: typing.Any, name: str) -> typing.Any:
    """A valid value of an option other than ``value``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if name == "bounds":
        (first, (lo, hi)), *rest = value
        return ((first, (lo, hi / 2)), *rest)
    if name == "free":
        return value[:3]
    if name == "models":
        return ("unsteady",)
    if name == "timing":  # no timing estimated
        return ()
    if name == "lift_terms":  # no lift term freed by nz
        return ()
    if name == "outputs":  # alpha and q without the accelerometer
        return ("alpha", "q")
    if name == "fixed":  # --fix: a parameter that is not free, held at a value inside its bounds
        return (("CLa_w", 4.0),)
    if name == "windows":  # --window: a hand window of one log
        return (("a.tlog", 1.0, 5.0, "", "--window 1:5"),)
    if value is None:  # the optional ones: a band, elevator limits, lags, a gap threshold
        return {"fixed_hz": (0.2, 2.0), "de_limits": (-0.4, 0.4), "correction_lags": 2, "max_gap_s": 0.5}[name]
    if origin is typing.Literal:
        return next(a for a in args if a != value)
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value / 2 if 0 < value < 1 else value * 1.5 + 0.1
    raise AssertionError(f"no other value for {name}={value!r}")


def _variants() -> dict[str, Settings]:
    """Settings with exactly one option changed, for every option of every table."""
    base = Settings()
    out = {"topic_map": dataclasses.replace(base, topic_map=TOPIC_MAP)}
    for table in dataclasses.fields(Settings):
        if table.name == "topic_map":
            continue
        options = getattr(base, table.name)
        hints = typing.get_type_hints(type(options))
        for f in dataclasses.fields(options):
            changed = dataclasses.replace(options, **{f.name: _other(getattr(options, f.name), hints[f.name], f.name)})
            out[f"{table.name}.{f.name}"] = dataclasses.replace(base, **{table.name: changed})
    return out


def test_every_option_changes_the_hash(aircraft):
    variants = _variants()
    n_options = 1 + sum(len(dataclasses.fields(getattr(Settings(), t.name))) for t in dataclasses.fields(Settings)
                        if t.name != "topic_map")
    assert len(variants) == n_options > 40  # detection alone has 17
    base = Settings().digest(aircraft)
    digests = {name: s.digest(aircraft) for name, s in variants.items()}
    assert [name for name, d in digests.items() if d == base] == []
    assert len(set(digests.values())) == len(digests)
    for name in ("detection.activity_k", "records.lead_s", "records.min_samples", "band.search_points",
                 "band.min_power_fraction", "band.min_cycles", "estimator.bounds", "estimator.tol", "ensemble.alpha"):
        assert name in digests  # the ones the old hash left out


def test_aircraft_and_version_change_the_hash(aircraft, monkeypatch):
    base = Settings().digest(aircraft)
    assert Settings().digest(Aircraft.preset("paper-table1")) != base
    monkeypatch.setattr(settings, "TOOL_VERSION", "9.9.9")
    assert Settings().digest(aircraft) != base


@pytest.mark.parametrize("changed", [
    Settings(records=RecordOptions(lead_s=1.25)),
    Settings(band=BandOptions(min_power_fraction=0.04)),
    Settings(estimator=EstimatorOptions(tol=1e-9)),
    Settings(ensemble=EnsembleOptions(alpha=0.05)),
], ids=["records.lead_s", "band.min_power_fraction", "estimator.tol", "ensemble.alpha"])
def test_a_changed_option_recomputes_and_an_unchanged_rerun_skips(tmp_path, aircraft, changed):
    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(SAMPLES / "cruise_b.tlog", logs)
    paths, out = find_logs([logs]), tmp_path / "out"
    first = batch.run_batch(paths, aircraft, out)
    assert not any(o.skipped for o in first.outcomes)
    assert all(o.skipped for o in batch.run_batch(paths, aircraft, out).outcomes)
    again = batch.run_batch(paths, aircraft, out, settings=changed)
    assert again.settings_sha != first.settings_sha and not any(o.skipped for o in again.outcomes)
    assert all(o.ok for o in again.outcomes)
    assert all(o.skipped for o in batch.run_batch(paths, aircraft, out, settings=changed).outcomes)


def test_options_reach_the_code_that_uses_them(aircraft):
    log = SAMPLES / "cruise_b.tlog"
    base = extract_log(log, aircraft)
    wider = extract_log(log, aircraft, Settings(records=RecordOptions(lead_s=2.0)))
    assert all(w.t_start_s <= b.t_start_s for w, b in zip(wider.records, base.records))
    assert any(w.t_start_s < b.t_start_s for w, b in zip(wider.records, base.records))
    no_bank = dataclasses.replace(Settings().detection, max_bank_rad=1e-4)
    strict = extract_log(log, aircraft, Settings(detection=no_bank))
    assert not any(r.accepted for r in strict.records) and any(r.accepted for r in base.records)
    narrow = Settings(band=BandOptions(fixed_hz=(0.3, 1.5)),
                      estimator=EstimatorOptions(models=("steady",), bounds=(("Cmq", (-19.0, -18.0)),)))
    res = identify_log(log, aircraft, narrow)
    for m in res.maneuvers:
        assert m.band_hz[0] >= 0.3 and m.band_hz[1] <= 1.5 and set(m.estimates) == {"steady"}
        assert -19.0 <= m.estimates["steady"].params["Cmq"] <= -18.0


def test_toml_round_trip(tmp_path):
    assert Settings.from_toml(_write(tmp_path / "default.toml", Settings().to_toml())) == Settings()
    everything = Settings()
    for name, s in _variants().items():  # every option changed at once
        table = name.split(".")[0]
        everything = dataclasses.replace(everything, **{table: _merge(getattr(everything, table), getattr(s, table))})
    assert everything != Settings()
    back = Settings.from_toml(_write(tmp_path / "all.toml", everything.to_toml()))
    assert back == everything and back.to_toml() == everything.to_toml()


def _merge(current: typing.Any, changed: typing.Any) -> typing.Any:
    if not dataclasses.is_dataclass(current):
        return changed
    default = type(current)()
    diff = {f.name: getattr(changed, f.name) for f in dataclasses.fields(current)
            if getattr(changed, f.name) != getattr(default, f.name)}
    return dataclasses.replace(current, **diff)


def _write(path, text):
    path.write_text(text)
    return path


def test_a_partial_file_keeps_the_other_defaults(tmp_path):
    s = Settings.from_toml(_write(tmp_path / "s.toml", '[band]\nmax_hz = 2\n\n[estimator.bounds]\ntau_de = [0, 0.2]\n'))
    assert s.band == BandOptions(max_hz=2.0) and s.records == Settings().records
    assert s.estimator.bounds_dict["tau_de"] == (0.0, 0.2)
    assert s.estimator.bounds_dict["Cmq"] == Settings().estimator.bounds_dict["Cmq"]


@pytest.mark.parametrize("text, needle", [
    ("[band]\nmax_hz = 2.0\nmaxhz = 3\n", "band.maxhz"),
    ("[bands]\nmax_hz = 2.0\n", "'bands'"),
    ("[band]\nmax_hz = \"high\"\n", "band.max_hz must be a number"),
    ("[records]\nmin_samples = 2.5\n", "records.min_samples must be an integer"),
    ("[records]\ntrim_mode = \"median\"\n", "records.trim_mode must be one of"),
    ("[estimator]\nmodels = [\"steady\", 3]\n", "estimator.models[1]"),
    ("[estimator.bounds]\nwarp = [0, 1]\n", "warp"),
    ("[detection]\nactivity_k = -1.0\n", "activity_k"),
    ("[ensemble]\nalpha = 1.5\n", "alpha"),
    ("[topic_map.warp]\ntopic = \"/x\"\nfield = \"y\"\n", "topic_map"),
    ("band = 3\n", "band must be a table"),
    ("[band\n", "not valid TOML"),
])
def test_bad_settings_name_the_file_and_key(tmp_path, text, needle):
    path = _write(tmp_path / "bad.toml", text)
    with pytest.raises(SettingsError) as exc:
        Settings.from_toml(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: ") and needle in msg and "\n" not in msg


@pytest.mark.parametrize("command", ["identify", "ensemble", "diagnose"])
def test_cli_bad_settings_file_is_one_line_and_exit_2(tmp_path, capsys, command):
    path = _write(tmp_path / "bad.toml", "[estimator]\ntol = \"small\"\n")
    extra = ["--out", str(tmp_path / "out")] if command == "ensemble" else []
    assert main([command, str(SAMPLES / "cruise_b.tlog"), "--settings", str(path), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"indicial {command}: ") and "bad.toml" in err and "estimator.tol" in err and "\n" not in err


def test_cli_identify_uses_the_settings_file(tmp_path, capsys, aircraft):
    path = _write(tmp_path / "s.toml", '[estimator]\nmodels = ["unsteady"]\n\n[band]\nmax_hz = 2.0\n')
    assert main(["identify", str(SAMPLES / "cruise_b.tlog"), "--json", "--settings", str(path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["settings_sha"] == Settings.from_toml(path).digest(aircraft) != Settings().digest(aircraft)
    assert doc["maneuvers"] and all(set(m["models"]) == {"unsteady"} and m["band_hz"][1] <= 2.0
                                    for m in doc["maneuvers"])
