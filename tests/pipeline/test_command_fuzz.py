"""Whole-command fuzzing: a damaged log never makes inspect, identify or ensemble exit 1.

The adapters are fuzzed on their own (``tests/ingest/test_fuzz.py``); this drives the same
mutations (``tests.ingest.hostile.mutate``) through the commands' own code path, as calls
of ``indicial.pipeline.cli.main``. The seeds are the bundled sample logs, each cut at the
record boundary nearest ``SEED_FRACTION`` of its bytes (the first ~25 s of flight, one or
two maneuvers in each: what a cut log is, and cheap enough for ``make test``; an MCAP so
cut has lost its summary and footer, and is read as a partial log). The property
(the CLI contract): exit 0, 2 or 3; no traceback on stderr; on exit 2 one line naming the
command; with ``--json`` stdout is one JSON document. The ops are drawn by ``random_ops``
from a fixed seed, so every run checks the same cases, and a failure prints the ops that
rebuild the file. ``python -m bench command_fuzz`` runs a longer campaign (3,000 inspect and
600 identify mutants per format, other cases than these).

Long logs on clocks far from zero (issue 27), written by other code (``tests.ingest.foreign_logs``:
pymavlink's encoder, the mcap library's writer), a doublet a minute: tlogs whose 32-bit
``time_usec`` wraps mid-log (booted 2^32 us - 150 s before) and whose ``time_boot_ms`` does
(2^32 ms - 150 s), JSON MCAPs whose ``log_time`` starts at an epoch (1.7e18 ns) and at 2^63 ns.
Each is run whole through inspect and identify, then ``LONG_CASES`` mutants of it through inspect.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import subprocess
import sys
import warnings
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from indicial.pipeline.cli import main

from tests.ingest.hostile import Op, mutate, random_ops, starts_of

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
FILES = {"dataflash": "cruise_a.bin", "tlog": "cruise_b.tlog", "ulog": "cruise_c.ulg",
         "mcap-ros2": "cruise_d.mcap", "mcap-json": "cruise_e_json.mcap"}
SEED_FRACTION = 0.25
INSPECT_CASES = 500  # per format
IDENTIFY_CASES = 60  # per format (identify also fits every accepted maneuver; the 500 of issue 12 are inspect's)
ENSEMBLE_CASES = 2  # per format
SUBPROCESS_CASES = 1  # per format, inspect --json as a real process
LONG_SPAN_S = 300.0  # the long logs' length in the tests [s] (the bench's are an hour)
LONG_CASES = 3  # inspect mutants per long log
#: The long logs: their format (hostile's name) and clock (tlog: boot time of the first sample [s];
#: JSON MCAP: log_time of the first message [ns]).
LONG: dict[str, tuple[str, float | int]] = {
    "tlog-2^32us": ("tlog", 2**32 / 1e6 - 150.0), "tlog-2^32ms": ("tlog", 2**32 / 1e3 - 150.0),
    "mcap-json-epoch": ("mcap-json", 1_700_000_000_000_000_000), "mcap-json-2^63": ("mcap-json", 2**63)}


@cache
def command_seed(name: str) -> tuple[bytes, tuple[int, ...]]:
    """The cut sample log of format ``name`` and its record starts."""
    data = (SAMPLES / FILES[name]).read_bytes()
    starts = starts_of(name, data)
    cut = min(starts, key=lambda s: abs(s - SEED_FRACTION * len(data)))
    kept = tuple(s for s in starts if s < cut)
    return data[:cut], kept


def write_long(name: str, folder: Path, span_s: float = LONG_SPAN_S) -> Path:
    """The long log ``name`` of ``LONG``, ``span_s`` seconds with a doublet every minute, in ``folder``."""
    from tests.ingest.foreign_logs import DEG, fine_grid, pulses, write_json_mcap, write_tlog

    fmt, clock = LONG[name]
    t = fine_grid(span_s)
    de = sum((pulses(t, t0, (0.5, 0.5), (3.0 * DEG, -3.0 * DEG)) for t0 in np.arange(20.0, span_s - 20.0, 60.0)),
             np.zeros_like(t))
    if fmt == "tlog":
        return write_tlog(folder / f"{name}.tlog", span_s, de, seed=5, boot_offset_s=float(clock))
    return write_json_mcap(folder / f"{name}.mcap", span_s, de, seed=5, start_ns=int(clock))


def json_topic_map(folder: Path) -> Path:
    from tests.ingest.foreign_logs import JSON_MCAP_TOPIC_MAP

    path = folder / "json_topics.toml"
    path.write_text(JSON_MCAP_TOPIC_MAP)
    return path


def long_argv(command: str, name: str, path: Path, folder: Path) -> list[str]:
    """``command --json`` of a long log (a JSON MCAP with its topic map)."""
    extra = ["--topic-map", str(json_topic_map(folder))] if LONG[name][0] == "mcap-json" else []
    return [command, "--json", str(path), *extra]


def cases(name: str, n: int, salt: int) -> list[list[Op]]:
    rng = random.Random(f"{name}-{salt}")
    return [random_ops(rng) for _ in range(n)]


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        warnings.simplefilter("ignore")  # the adapters' one UserWarning is tested with them
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def check(rc: int, out: str, err: str, *, command: str, json_out: bool, what: str) -> None:
    """The CLI contract for one run (module docstring)."""
    assert rc in (0, 2, 3), f"{what}: exit {rc}: {err[-400:]}"
    assert "Traceback" not in err and "internal error" not in err, f"{what}: {err[-400:]}"
    if rc == 2:
        last = [line for line in err.splitlines() if line.startswith(f"indicial {command}: ")
                and ": warning: " not in line]
        assert last, f"{what}: exit 2 without a one-line error: {err[-400:]}"
    if json_out and rc != 2:
        json.loads(out)  # one JSON document and nothing else


def write_case(name: str, ops: list[Op], folder: Path) -> Path:
    data, starts = command_seed(name)
    path = folder / f"case{Path(FILES[name]).suffix}"
    path.write_bytes(mutate(name, data, ops, starts))
    return path


@pytest.mark.parametrize("name", FILES)
def test_seeds_hold_maneuvers(name: str, tmp_path: Path) -> None:
    """The cut seeds exercise detection: each has at least one accepted maneuver."""
    path = write_case(name, [], tmp_path)
    rc, out, err = run_cli(["inspect", "--json", str(path)])
    assert rc == 0, err
    assert any(m["accepted"] for m in json.loads(out)["maneuvers"]), out


@pytest.mark.parametrize("name", FILES)
def test_inspect_survives_mutants(name: str, tmp_path: Path) -> None:
    for ops in cases(name, INSPECT_CASES, 0):
        path = write_case(name, ops, tmp_path)
        check(*run_cli(["inspect", "--json", str(path)]), command="inspect", json_out=True, what=f"{name} {ops}")


@pytest.mark.parametrize("name", FILES)
def test_identify_survives_mutants(name: str, tmp_path: Path) -> None:
    for ops in cases(name, IDENTIFY_CASES, 1):
        path = write_case(name, ops, tmp_path)
        check(*run_cli(["identify", "--json", str(path)]), command="identify", json_out=True, what=f"{name} {ops}")


@pytest.mark.parametrize("name", FILES)
def test_ensemble_survives_mutants(name: str, tmp_path: Path) -> None:
    for i, ops in enumerate(cases(name, ENSEMBLE_CASES, 2)):
        path = write_case(name, ops, tmp_path)
        argv = ["ensemble", str(path), "--out", str(tmp_path / f"out{i}")]
        check(*run_cli(argv), command="ensemble", json_out=False, what=f"{name} {ops}")


@pytest.mark.parametrize("name", FILES)
def test_inspect_subprocess_survives_mutants(name: str, tmp_path: Path) -> None:
    for ops in cases(name, SUBPROCESS_CASES, 3):
        path = write_case(name, ops, tmp_path)
        proc = subprocess.run([sys.executable, "-m", "indicial.pipeline.cli", "inspect", "--json", str(path)],
                              capture_output=True, text=True, timeout=120)
        check(proc.returncode, proc.stdout, proc.stderr, command="inspect", json_out=True, what=f"{name} {ops}")


@pytest.mark.parametrize("name", LONG)
def test_long_logs_far_from_zero(name: str, tmp_path: Path) -> None:
    """A long log on a far clock, whole and mutated: the CLI contract holds (no exit 1)."""
    path = write_long(name, tmp_path)
    for command in ("inspect", "identify"):
        check(*run_cli(long_argv(command, name, path, tmp_path)), command=command, json_out=True,
              what=f"{name} whole")
    data = path.read_bytes()
    fmt = LONG[name][0]
    starts = starts_of(fmt, data)
    mutant = tmp_path / f"mutant{path.suffix}"
    for ops in cases(name, LONG_CASES, 4):
        mutant.write_bytes(mutate(fmt, data, ops, starts))
        check(*run_cli(long_argv("inspect", name, mutant, tmp_path)), command="inspect", json_out=True,
              what=f"{name} {ops}")
