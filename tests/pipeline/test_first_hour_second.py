"""Issue 25, a new user's first hour (second round): strict JSON, identify's rejections in its
JSON, a command list for a missing or mistyped command, one-line errors for bad settings and
schedulers, a hint when nothing was identified, singular nouns for one."""

from __future__ import annotations

import dataclasses
import json

import pytest
from indicial.pipeline.cli import identify as identify_cli
from indicial.pipeline.cli import main

from ..conftest import SAMPLES, one_line_exit_2

A = SAMPLES / "cruise_a.bin"


def strict_loads(text: str):
    """RFC 8259 JSON only: NaN, Infinity and -Infinity are refused."""
    def refuse(c):
        raise ValueError(f"not JSON: {c}")

    return json.loads(text, parse_constant=refuse)


def run_json(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr().out
    return code, strict_loads(out)


# -- 1. every --json document is strict JSON --------------------------------------------


def test_strict_encoder_writes_null_for_nan_and_infinity():
    import numpy as np
    from indicial.pipeline.cli.output import dumps

    doc = strict_loads(dumps({"a": float("nan"), "b": [np.float64("inf"), -np.inf], "c": np.float32(1.5),
                              "d": (np.int64(3), np.bool_(True)), "e": np.array([1.0, np.nan])}))
    assert doc == {"a": None, "b": [None, None], "c": 1.5, "d": [3, True], "e": [1.0, None]}


def test_identify_json_with_nan_altitude_is_strict(capsys, monkeypatch):
    real = identify_cli.identify_log

    def no_altitude(path, ac, opts=None):  # a log without a barometer: altitude unknown
        res = real(path, ac, opts)
        ms = tuple(dataclasses.replace(m, flight={**m.flight, "altitude_m": float("nan")}) for m in res.maneuvers)
        return dataclasses.replace(res, maneuvers=ms)

    monkeypatch.setattr(identify_cli, "identify_log", no_altitude)
    code, doc = run_json(["identify", A, "--json", "--model", "steady"], capsys)
    assert code == 0 and doc["maneuvers"]
    assert all(m["flight"]["altitude_m"] is None for m in doc["maneuvers"])


def test_ensemble_json_of_one_log_is_strict(tmp_path, capsys):
    code, doc = run_json(["ensemble", A, "--out", tmp_path / "ens", "--json"], capsys)
    assert code == 0
    assert "input_dependence_p" in json.dumps(doc)  # NaN with one log's inputs: written as null


def test_files_the_tool_writes_are_strict_json_too(tmp_path, capsys):
    """summary.json and diagnose.json, not only stdout: a strict parser reads them (they held NaN)."""
    assert main(["ensemble", str(A), "--out", str(tmp_path / "ens")]) == 0
    summary = strict_loads((tmp_path / "ens" / "summary.json").read_text())
    assert summary["parameters"]
    assert main(["diagnose", str(A), "--out", str(tmp_path / "dg")]) in (0, 3)
    assert strict_loads((tmp_path / "dg" / "diagnose.json").read_text())
    capsys.readouterr()


@pytest.mark.parametrize("cmd", ["inspect", "diagnose"])
def test_inspect_and_diagnose_json_are_strict(cmd, capsys):
    code, doc = run_json([cmd, A, "--json"], capsys)
    assert code in (0, 3) and doc


# -- 2. identify --json says per log what was rejected and the log's warnings -----------------


def test_identify_json_lists_rejections_and_warnings_per_log(capsys):
    code, doc = run_json(["identify", A, "--json", "--model", "steady", "--window", "8:12"], capsys)
    assert code == 0
    assert {"maneuvers", "failed", "duplicates", "settings_sha", "aircraft"} <= set(doc)  # the keys kept
    (log,) = doc["logs"]
    assert log["log"] == str(A) and log["n_maneuvers"] == len(doc["maneuvers"]) == 0
    (r,) = log["rejected"]
    assert set(r) == {"index", "t_start_s", "t_end_s", "input", "reason"}
    assert "no elevator input" in r["reason"] and r["t_start_s"] < r["t_end_s"]
    assert any("AOA.AOA" in w for w in log["warnings"])


# -- 3. no command, `help`, a mistyped command: one line of error, the command list, exit 2 ---


@pytest.mark.parametrize("argv, needle", [
    ([], "a command is needed"),
    (["help"], "'help' is not a command"),
    (["inspekt", "x.bin"], "unknown command 'inspekt'; did you mean inspect?"),
    (["idnetify"], "did you mean identify?"),
    (["zzzz"], "unknown command 'zzzz'"),
])
def test_missing_or_unknown_command_lists_the_commands(argv, needle, capsys):
    from indicial.pipeline.cli import COMMANDS

    assert main(argv) == 2
    cap = capsys.readouterr()
    first, *rest = cap.err.strip().splitlines()
    assert needle in first and "Traceback" not in cap.err and cap.out == ""
    assert "did you mean" not in first or argv[0] != "zzzz"
    listed = [line.split()[0] for line in rest[1:]]
    assert rest[0] == "commands:" and listed == [c.name for c in COMMANDS]


# -- 4. an empty free list, no Dask, a bad scheduler address: one line, exit 2 -----------------




@pytest.mark.parametrize("cmd", ["identify", "diagnose"])
def test_settings_with_nothing_free_is_one_line(cmd, tmp_path, capsys):
    s = tmp_path / "s.toml"
    s.write_text("[estimator]\nfree = []\n")
    one_line_exit_2([cmd, A, "--settings", s], capsys, str(s), "estimator", "free=[]", "CLa_t")


def test_scheduler_without_dask_says_how_to_install(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    one_line_exit_2(["ensemble", A, "--out", tmp_path / "e", "--scheduler", "tcp://127.0.0.1:8786"], capsys,
                    "--scheduler needs the dask extra: pip install 'indicial[dask]'")


def test_scheduler_nonsense_says_it_cannot_be_reached(tmp_path, capsys):
    pytest.importorskip("distributed")
    one_line_exit_2(["ensemble", A, "--out", tmp_path / "e", "--scheduler", "nonsense"], capsys,
                    "cannot reach the scheduler at nonsense:", "tcp://")


# -- 5. identify finding nothing in every log: exit 0 (README) and a hint on stderr -------------


def test_identify_with_no_maneuver_gives_a_hint(capsys):
    assert main(["identify", str(A), "--model", "steady", "--window", "8:12"]) == 0
    cap = capsys.readouterr()
    assert "0 maneuvers identified" in cap.out or "0 maneuver" in cap.out
    hint = [line for line in cap.err.splitlines() if "no maneuver identified" in line]
    assert hint == ["indicial identify: no maneuver identified; try --window START:END, --force, or --band "
                    "LO:HI; `indicial inspect LOG` lists what was found"]


def test_identify_with_maneuvers_gives_no_hint(capsys):
    assert main(["identify", str(A), "--model", "steady", "--window", "3:5"]) == 0
    assert "no maneuver identified" not in capsys.readouterr().err


# -- 6. one of a thing is singular in the text outputs ------------------------------------------


def test_count_is_singular_for_one():
    from indicial.pipeline.cli.output import count

    assert [count(n, "log") for n in (0, 1, 2)] == ["0 logs", "1 log", "2 logs"]


def test_identify_of_one_maneuver_says_maneuver(capsys):
    assert main(["identify", str(A), "--model", "steady", "--window", "3:5"]) == 0
    out = capsys.readouterr().out
    assert f"{A}: 1 maneuver identified" in out and "1 maneuvers" not in out


def test_ensemble_of_one_log_says_log(tmp_path, capsys, monkeypatch):
    from indicial.pipeline import ensemble as ens

    class One:  # run_ensemble's result, as the summary line reads it
        n_logs, n_maneuvers, verdicts, duplicates, partial_logs, failed, flagged = 1, 1, {}, (), (), (), {"n": 0}

    monkeypatch.setattr(ens, "run_ensemble", lambda *a, **k: One())
    assert main(["ensemble", str(A), "--out", str(tmp_path / "e")]) == 0
    err = capsys.readouterr().err
    assert "1 log, 1 maneuver; report" in err, err


def test_simulate_of_one_maneuver_says_maneuver(tmp_path, capsys):
    assert main(["simulate", "--aircraft", "paper-table3", "--maneuver", "doublet", "--format", "bin",
                 "--repeats", "1", "--out", str(tmp_path / "d.bin")]) == 0
    err = capsys.readouterr().err
    assert "1 doublet maneuver," in err, err
