"""Shared fixtures: the bundled sample logs and their manifest."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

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
