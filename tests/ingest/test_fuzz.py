"""Mutation fuzzing of every reader: a damaged log is read, flagged or refused, never anything else.

For each seed (``testbed.hostile.SEEDS``, logs written by the project's own writers) hypothesis
draws 1 to 4 mutations: format-blind ones (bit flips, cuts, inserted garbage, duplicated and
swapped chunks, deletions, interesting integers) and crafted ones (a lying header field, a
forged record that passes the format's own checks). The property, for each of
``GENERIC_EXAMPLES + CRAFTED_EXAMPLES`` cases per format:

* ``open_log`` returns a FlightLog (partial only with issues; one UserWarning exactly when it
  has issues, and no other warning) or raises an IngestError whose message is one line
  naming the file; no other exception;
* and it ends: a case still reading after ``CASE_HANG_S`` seconds is interrupted and fails as a
  hang. No speed is asserted (a loaded machine reads slower); ``python -m bench fuzz`` reports
  the slowest cases.

2,000 cases per format, the minimum issue 8 set for the suite; the deep runs are in the bench.

The examples are derandomised, so every run checks the same cases; a failure prints the ops,
and ``mutate(name, seed(name), ops)`` rebuilds the file. ``python -m bench fuzz`` runs a longer
random campaign over the same mutations.
"""

from __future__ import annotations

import signal
import warnings
from pathlib import Path
from types import FrameType

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from indicial.ingest import IngestError, open_log

from testbed.hostile import CRAFTED, GENERIC, SEEDS, SUFFIX, Op, mutate, seed

GENERIC_EXAMPLES = 1100
CRAFTED_EXAMPLES = 900  # together 2,000 cases per format
CASE_HANG_S = 60  # far beyond any read of these small seeds: only a hang gets here

_SETTINGS = dict(deadline=None, derandomize=True, database=None, print_blob=False,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def ops(kinds: tuple[str, ...]) -> st.SearchStrategy[list[Op]]:
    """1 to 4 mutations ``(kind, where, seed)`` of the given kinds."""
    op = st.tuples(st.sampled_from(kinds), st.integers(0, 2**31 - 1), st.integers(0, 2**31 - 1))
    return st.lists(op, min_size=1, max_size=4)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


class _Hang(BaseException):
    """Raised by the alarm into a read that runs too long (not an Exception: readers catch those)."""


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise _Hang


def check_case(name: str, case: list[Op], folder: Path) -> None:
    """The property for one mutated log (module docstring)."""
    path = folder / f"case{SUFFIX[name]}"
    path.write_bytes(mutate(name, seed(name), case))
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, CASE_HANG_S)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                log = open_log(path)
            except IngestError as err:
                assert str(err).startswith(f"{path}: ") and "\n" not in str(err), str(err)
                log = None
    except _Hang:
        pytest.fail(f"still reading after {CASE_HANG_S} s: a hang (ops {case})")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert all(w.category is UserWarning for w in caught), [f"{w.category.__name__}: {w.message}" for w in caught]
    if log is not None:
        assert log.issues or not log.partial
        assert len(caught) == (1 if log.issues else 0), [str(w.message) for w in caught]
        assert log.source == str(path) and all(len(t.time_s) == len(t) for t in log.topics.values())


@pytest.mark.parametrize("name", SEEDS)
@settings(max_examples=GENERIC_EXAMPLES, **_SETTINGS)  # type: ignore[arg-type]
@given(case=ops(GENERIC))
def test_generic_mutations(name: str, case: list[Op], folder: Path) -> None:
    check_case(name, case, folder)


@pytest.mark.parametrize("name", SEEDS)
@settings(max_examples=CRAFTED_EXAMPLES, **_SETTINGS)  # type: ignore[arg-type]
@given(case=ops(CRAFTED + GENERIC[:3]))
def test_crafted_mutations(name: str, case: list[Op], folder: Path) -> None:
    check_case(name, case, folder)


@pytest.mark.parametrize("name", SEEDS)
def test_seeds_are_clean(name: str, folder: Path) -> None:
    path = folder / f"seed{SUFFIX[name]}"
    path.write_bytes(seed(name))
    log = open_log(path)
    assert not log.issues and len(log.topics) >= 5


def test_mutations_are_reproducible() -> None:
    case: list[Op] = [("record", 5, 1), ("flip", 1000, 2), ("header", 3, 3), ("cut", 40_000, 4)]
    for name in SEEDS:
        assert mutate(name, seed(name), case) == mutate(name, seed(name), case) != seed(name)
