"""Whole-command fuzzing, shared by ``tests/pipeline/test_command_fuzz.py`` (a sample, in ``make test``)
and ``bench/command_fuzz.py`` (the long campaign).

The seeds are the bundled sample logs, each cut at the record boundary nearest ``SEED_FRACTION``
of its bytes (the first ~25 s of flight, one or two maneuvers in each: what a cut log is, and cheap
enough for ``make test``; an MCAP so cut has lost its summary and footer, and is read as a partial
log), mutated by ``testbed.hostile.mutate`` and run through ``indicial.pipeline.cli.main``. ``check``
is the CLI contract: exit 0, 2 or 3; no traceback on stderr; on exit 2 one line naming the command;
with ``--json`` stdout is one JSON document. The ops are drawn by ``random_ops`` from a seeded
generator (``cases``), so every run checks the same cases, and a failure prints the ops that
rebuild the file.

The long logs (``LONG``, issue 27) are on clocks far from zero, written by other code
(``testbed.foreign_logs``: pymavlink's encoder, the mcap library's writer), a doublet a minute:
tlogs whose 32-bit ``time_usec`` wraps mid-log (booted 2^32 us - 150 s before) and whose
``time_boot_ms`` does (2^32 ms - 150 s), JSON MCAPs whose ``log_time`` starts at an epoch
(1.7e18 ns) and at 2^63 ns.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import warnings
from functools import cache
from pathlib import Path

import numpy as np
from indicial.pipeline.cli import main

from testbed.hostile import Op, mutate, random_ops, starts_of

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
FILES = {"dataflash": "cruise_a.bin", "tlog": "cruise_b.tlog", "ulog": "cruise_c.ulg",
         "mcap-ros2": "cruise_d.mcap", "mcap-json": "cruise_e_json.mcap"}
SEED_FRACTION = 0.25
LONG_SPAN_S = 300.0  # the long logs' length in the tests [s] (the bench's are an hour)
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
    from testbed.foreign_logs import DEG, fine_grid, pulses, write_json_mcap, write_tlog

    fmt, clock = LONG[name]
    t = fine_grid(span_s)
    de = sum((pulses(t, t0, (0.5, 0.5), (3.0 * DEG, -3.0 * DEG)) for t0 in np.arange(20.0, span_s - 20.0, 60.0)),
             np.zeros_like(t))
    if fmt == "tlog":
        return write_tlog(folder / f"{name}.tlog", span_s, de, seed=5, boot_offset_s=float(clock))
    return write_json_mcap(folder / f"{name}.mcap", span_s, de, seed=5, start_ns=int(clock))


def json_topic_map(folder: Path) -> Path:
    from testbed.foreign_logs import JSON_MCAP_TOPIC_MAP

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

