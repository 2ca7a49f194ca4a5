"""The house rules: import directions, optional libraries in their rooms, a pinned public surface."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(package: str) -> set[str]:
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split(".")[0])
    return found


def test_ingest_and_model_never_import_each_other():
    assert not {"model", "pipeline"} & _imports("ingest")
    assert not {"ingest", "pipeline"} & _imports("model")


def test_model_needs_numpy_and_scipy_only():
    assert _imports("model") - {"numpy", "scipy", "model", "__future__", "collections", "dataclasses", "functools",
                                "importlib", "math", "pathlib", "tomllib", "types", "typing"} == set()


@pytest.mark.parametrize("package", ["model", "ingest"])
def test_import_loads_no_log_library(package):
    code = (f"import sys, {package}; bad = [m for m in ('pymavlink', 'mcap', 'pyulog', 'pandas', 'matplotlib') "
            "if m in sys.modules]; print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_public_surface_is_pinned():
    import ingest
    import model

    assert sorted(ingest.__all__) == sorted([
        "CANONICAL", "REQUIRED", "Channel", "DamagedLog", "ElevatorSetup", "FlightLog", "IngestError", "LogIssue",
        "MissingChannel", "ServoSetup", "SimulatedFlight", "SysIdRun", "Topic", "TrueManeuver", "UnknownFormat",
        "open_log", "open_log_bounded", "canonical_channels", "sniff", "write_log"])
    assert {"Aircraft", "OutputErrorEstimator", "Estimate", "ResponseBasis", "evaluate", "diagnose",
            "time_response", "fit_fgh", "solve_l"} <= set(model.__all__)
    for name in ingest.__all__:
        assert hasattr(ingest, name)
    for name in model.__all__:
        assert hasattr(model, name)
