"""Whole-command fuzzing, the long campaign (``tests/pipeline/test_command_fuzz.py`` runs a sample).

The same cut sample-log seeds and mutations as the test, drawn with other salts so that the
cases are not the test's: per format ``INDICIAL_BENCH_COMMAND_INSPECT`` (default 3,000)
mutants through ``inspect --json`` and ``INDICIAL_BENCH_COMMAND_IDENTIFY`` (default 600)
through ``identify --json``, in-process through the CLI's main. A case fails when it breaks
the CLI contract (``check``: exit 0, 2 or 3, no traceback, one-line errors, one JSON document);
each failure is printed with the ops that rebuild it (``write_case(name, ops, folder)``).
Then the long logs on far clocks (``LONG``: tlogs wrapping 2^32 us and 2^32 ms, JSON MCAPs from
an epoch and 2^63 ns), ``INDICIAL_BENCH_COMMAND_LONG_S`` (default 3,600) seconds each, whole
through inspect and identify and ``INDICIAL_BENCH_COMMAND_LONG`` (default 20) mutants through inspect.

``python -m bench command_fuzz``.
"""

from __future__ import annotations

import collections
import os
import tempfile
import time
from pathlib import Path

from testbed.command_fuzz import FILES, LONG, cases, check, long_argv, run_cli, write_case, write_long
from testbed.hostile import mutate, starts_of

SALT = 1000  # the test uses salts 0-3


def main() -> None:
    n_inspect = int(os.environ.get("INDICIAL_BENCH_COMMAND_INSPECT", "3000"))
    n_identify = int(os.environ.get("INDICIAL_BENCH_COMMAND_IDENTIFY", "600"))
    print(f"command fuzz: per format {n_inspect} inspect and {n_identify} identify mutants (in-process)")
    print(f"{'format':<10} {'command':<9} {'cases':>6} {'exit 0':>7} {'exit 2':>7} {'exit 3':>7} {'failed':>7} "
          f"{'s':>6}")
    failures: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in FILES:
            for command, n, salt in (("inspect", n_inspect, SALT), ("identify", n_identify, SALT + 1)):
                exits: collections.Counter[int] = collections.Counter()
                bad = 0
                t0 = time.perf_counter()
                for ops in cases(name, n, salt):
                    path = write_case(name, ops, folder)
                    rc, out, err = run_cli([command, "--json", str(path)])
                    exits[rc] += 1
                    try:
                        check(rc, out, err, command=command, json_out=True, what=f"{name} {ops}")
                    except AssertionError as e:
                        bad += 1
                        failures.append(str(e).splitlines()[0])
                print(f"{name:<10} {command:<9} {n:>6} {exits[0]:>7} {exits[2]:>7} {exits[3]:>7} {bad:>7} "
                      f"{time.perf_counter() - t0:>6.0f}")
        long_s = float(os.environ.get("INDICIAL_BENCH_COMMAND_LONG_S", "3600"))
        n_long = int(os.environ.get("INDICIAL_BENCH_COMMAND_LONG", "20"))
        print(f"long logs, {long_s:.0f} s each, on far clocks: whole, then {n_long} inspect mutants")
        for name in LONG:
            path = write_long(name, folder, long_s)
            for command in ("inspect", "identify"):
                t0 = time.perf_counter()
                rc, out, err = run_cli(long_argv(command, name, path, folder))
                try:
                    check(rc, out, err, command=command, json_out=True, what=f"{name} whole")
                except AssertionError as e:
                    failures.append(str(e).splitlines()[0])
                print(f"{name:<16} {command:<9} whole ({path.stat().st_size / 1e6:.1f} MB) exit {rc} "
                      f"{time.perf_counter() - t0:6.1f} s")
            fmt = LONG[name][0]
            data = path.read_bytes()
            starts = starts_of(fmt, data)
            mutant = folder / f"mutant{path.suffix}"
            exits = collections.Counter()
            t0 = time.perf_counter()
            for ops in cases(name, n_long, SALT + 4):
                mutant.write_bytes(mutate(fmt, data, ops, starts))
                rc, out, err = run_cli(long_argv("inspect", name, mutant, folder))
                exits[rc] += 1
                try:
                    check(rc, out, err, command="inspect", json_out=True, what=f"{name} {ops}")
                except AssertionError as e:
                    failures.append(str(e).splitlines()[0])
            print(f"{name:<16} inspect   {n_long} mutants: exits {dict(sorted(exits.items()))} "
                  f"{time.perf_counter() - t0:6.1f} s")
    print(f"   {len(failures)} failures")
    for line in failures[:50]:
        print(f"   {line}")


if __name__ == "__main__":
    main()
