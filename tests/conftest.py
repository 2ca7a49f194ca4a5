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
