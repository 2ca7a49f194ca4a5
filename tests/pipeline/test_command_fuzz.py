"""Whole-command fuzzing: a damaged log never makes inspect, identify or ensemble exit 1.

The adapters are fuzzed on their own (``tests/ingest/test_fuzz.py``); this drives the same
mutations (``testbed.hostile.mutate``) through the commands' own code path, as calls
of ``indicial.pipeline.cli.main`` (the seeds, the cases and the contract: ``testbed/command_fuzz.py``,
shared with the bench). The seeds are the bundled sample logs, each cut at the
record boundary nearest ``SEED_FRACTION`` of its bytes (the first ~25 s of flight, one or
two maneuvers in each: what a cut log is, and cheap enough for ``make test``; an MCAP so
cut has lost its summary and footer, and is read as a partial log). The property
(the CLI contract): exit 0, 2 or 3; no traceback on stderr; on exit 2 one line naming the
command; with ``--json`` stdout is one JSON document. The ops are drawn by ``random_ops``
from a fixed seed, so every run checks the same cases, and a failure prints the ops that
rebuild the file. ``python -m bench command_fuzz`` runs a longer campaign (3,000 inspect and
600 identify mutants per format, other cases than these).

Long logs on clocks far from zero (issue 27), written by other code (``testbed.foreign_logs``:
pymavlink's encoder, the mcap library's writer), a doublet a minute: tlogs whose 32-bit
``time_usec`` wraps mid-log (booted 2^32 us - 150 s before) and whose ``time_boot_ms`` does
(2^32 ms - 150 s), JSON MCAPs whose ``log_time`` starts at an epoch (1.7e18 ns) and at 2^63 ns.
Each is run whole through inspect and identify, then ``LONG_CASES`` mutants of it through inspect.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from testbed.command_fuzz import FILES, LONG, cases, check, long_argv, run_cli, write_case, write_long
from testbed.hostile import mutate, starts_of

INSPECT_CASES = 500  # per format
IDENTIFY_CASES = 60  # per format (identify also fits every accepted maneuver; the 500 of issue 12 are inspect's)
ENSEMBLE_CASES = 2  # per format
SUBPROCESS_CASES = 1  # per format, inspect --json as a real process
LONG_CASES = 3  # inspect mutants per long log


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
