"""Fuzzing campaign over every reader (issue: reliability, damaged and hostile logs).

1. Random mutations of each seed log (the mutations of ``tests/ingest/test_fuzz.py``, drawn
   with ``random`` instead of hypothesis, 40 % of them format-aware): per format the cases
   run, their outcomes (ok, ok with issues, partial, each error type), the slowest case and
   every failure, with the ops that rebuild it (``mutate(name, seed(name), ops)``). A failure
   is any other exception, a partial log without issues, a warning other than the one
   UserWarning, or a case slower than ``CASE_BOUND_S``; a case still running after
   ``CASE_LIMIT_S`` is interrupted and reported as a hang.
2. The known hostile vectors (``testbed/hostile.VECTORS``): what the tool does with each,
   the table for the README.

Run from the repository root: ``python -m bench fuzz`` (20,000 cases per format, at most
120 s each), or ``python -c "import bench.fuzz as f; f.main(cases=2000)"`` for a short run.
"""

from __future__ import annotations

import collections
import random
import signal
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

from indicial.ingest import FlightLog, IngestError, open_log

from testbed.hostile import SEEDS, SUFFIX, VECTORS, Op, Vector, mutate, random_ops, seed

CASE_BOUND_S = 2.0  # slower than this is a failure
CASE_LIMIT_S = 20.0  # a case still running then is interrupted: a hang


class _Hang(BaseException):
    """Raised by the alarm into a case that runs too long (not an Exception: readers catch those)."""


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise _Hang


@dataclass(kw_only=True)
class Tally:
    """What one format's campaign found."""

    name: str
    cases: int = 0
    outcomes: collections.Counter[str] = field(default_factory=collections.Counter)
    slowest_s: float = 0.0
    failures: list[tuple[str, list[Op]]] = field(default_factory=list)


def _outcome(log: FlightLog | None, err: BaseException | None, caught: list[warnings.WarningMessage],
             path: Path) -> tuple[str, str | None]:
    """(outcome, failure or None) of one case."""
    if err is not None:
        name = type(err).__name__
        if not isinstance(err, IngestError):
            return name, f"{name}: {err}"
        return name, None if str(err).startswith(f"{path}: ") and "\n" not in str(err) else f"bad message: {err}"
    assert log is not None
    stray = [f"{w.category.__name__}: {w.message}" for w in caught if w.category is not UserWarning]
    if stray:
        return "warning", "; ".join(stray)
    if log.partial and not log.issues:
        return "partial", "partial without issues"
    if len(caught) != (1 if log.issues else 0):
        return "warning", f"{len(caught)} warnings for {len(log.issues)} issues"
    return ("partial" if log.partial else "issues" if log.issues else "ok"), None


def _run_case(name: str, ops: list[Op], path: Path) -> tuple[str, str | None, float]:
    path.write_bytes(mutate(name, seed(name), ops))
    log, err = None, None
    start = time.perf_counter()
    signal.setitimer(signal.ITIMER_REAL, CASE_LIMIT_S)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            log = open_log(path)
    except _Hang:
        return "hang", f"still running after {CASE_LIMIT_S:g} s", CASE_LIMIT_S
    except Exception as e:  # noqa: BLE001 - every outcome is tallied
        err = e
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    elapsed = time.perf_counter() - start
    outcome, failure = _outcome(log, err, caught, path)
    if failure is None and elapsed > CASE_BOUND_S:
        failure = f"took {elapsed:.2f} s"
    return outcome, failure, elapsed


def campaign(name: str, *, cases: int, budget_s: float, rng: random.Random, folder: Path) -> Tally:
    """Up to ``cases`` random mutations of seed ``name`` within ``budget_s`` seconds."""
    tally = Tally(name=name)
    path = folder / f"case{SUFFIX[name]}"
    deadline = time.perf_counter() + budget_s
    while tally.cases < cases and time.perf_counter() < deadline:
        ops = random_ops(rng)
        outcome, failure, elapsed = _run_case(name, ops, path)
        tally.cases += 1
        tally.outcomes[outcome] += 1
        tally.slowest_s = max(tally.slowest_s, elapsed)
        if failure is not None:
            tally.failures.append((failure, ops))
    return tally


def _print_tallies(tallies: list[Tally]) -> None:
    kinds = ["ok", "issues", "partial", "UnknownFormat", "DamagedLog", "IngestError"]
    kinds += sorted({k for t in tallies for k in t.outcomes} - set(kinds))
    print(f"   {'format':<10} {'cases':>6} " + " ".join(f"{k:>13}" for k in kinds) + "  slowest [s]  failures")
    for t in tallies:
        counts = " ".join(f"{t.outcomes[k]:>13}" for k in kinds)
        print(f"   {t.name:<10} {t.cases:>6} {counts}  {t.slowest_s:>11.3f}  {len(t.failures):>8}")
    for t in tallies:
        for failure, ops in t.failures[:5]:
            print(f"   FAILURE {t.name}: {failure[:200]}\n           ops={ops}")


def _vector_row(vector: Vector, folder: Path) -> tuple[str, float]:
    """What the tool does with one vector, in words, and how long it took [s]."""
    path = vector.make(folder)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            log = open_log(path)
        what = "partial" if log.partial else "read"
        said = "; ".join(i.message for i in log.issues[:2]) or f"as {log.format}, no issue"
        return f"{what}: {said}", time.perf_counter() - start
    except IngestError as err:
        return f"{type(err).__name__}: {str(err)[len(str(path)) + 2:]}", time.perf_counter() - start


def hostile_table(folder: Path) -> None:
    """The known vectors and what the tool does with each (a README table)."""
    print("   | bad input | reader | what the tool does | time [ms] |")
    print("   |---|---|---|---|")
    for vector in VECTORS:
        sub = folder / vector.name
        sub.mkdir()
        text, elapsed = _vector_row(vector, sub)
        print(f"   | {vector.what} | {vector.reader} | {text[:160].replace('|', '/')} | {elapsed * 1e3:.0f} |")


def main(cases: int = 20_000, budget_s: float = 120.0, seed_value: int = 0) -> None:
    """Run the campaign (``cases`` per format, at most ``budget_s`` [s] each) and the vector table."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            print(f"1. random mutations: up to {cases} cases per format, at most {budget_s:g} s each, "
                  f"seed {seed_value}")
            start = time.perf_counter()
            rng = random.Random(seed_value)
            tallies = [campaign(name, cases=cases, budget_s=budget_s, rng=rng, folder=folder) for name in SEEDS]
            _print_tallies(tallies)
            total = sum(t.cases for t in tallies)
            print(f"   {total} cases in {time.perf_counter() - start:.1f} s")
            print("2. known hostile vectors")
            hostile_table(folder)
    finally:
        signal.signal(signal.SIGALRM, previous)
