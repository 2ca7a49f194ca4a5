"""Shared fixtures: the bundled sample logs and their manifest."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

# testbed's comparisons (testbed.reference, testbed.command_fuzz ...) assert like test code: pytest rewrites
# their asserts to show the values, as it did when they lived in test modules.
pytest.register_assert_rewrite("testbed")

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"


@pytest.fixture(scope="session")
def manifest() -> dict:
    return json.loads((SAMPLES / "manifest.json").read_text())


@pytest.fixture(scope="session")
def sample_paths(manifest) -> list[Path]:
    return [SAMPLES / e["file"] for e in manifest["logs"]]


def one_line_exit_2(argv, capsys, *needles):
    """Run the CLI: exit 2, a single stderr line with every needle, no traceback; returns the line."""
    from indicial.pipeline.cli import main

    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err and "internal error" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


def assert_same_topics(fast, ref) -> None:
    """A fast reader's topics equal the library reference's: names, times, columns, values and dtypes."""
    import numpy as np

    assert sorted(fast.topics) == sorted(ref.topics)
    for name, topic in fast.topics.items():
        other = ref.topics[name]
        np.testing.assert_array_equal(topic.time_s, other.time_s, err_msg=name)
        assert sorted(topic.columns) == sorted(other.columns), name
        for col, values in topic.columns.items():
            np.testing.assert_array_equal(values, other.columns[col], err_msg=f"{name}.{col}")
            assert values.dtype == other.columns[col].dtype, f"{name}.{col}"
