"""The front door (issue 26 item 4): ``indicial.pipeline`` exports the library's API, loaded on first use."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ..conftest import ROOT

#: What a user needs to do what each command does, from one import.
FRONT_DOOR = {"Settings", "Aircraft", "inspect_log", "extract_log", "identify_log", "run_ensemble",
              "run_diagnose", "design_flight", "LogResult", "ManeuverResult", "Rejected", "Inspection",
              "ExtractedLog", "EnsembleResult", "DiagnoseResult", "Design"}


def test_the_library_api_is_exported():
    import indicial.pipeline as pipeline

    assert FRONT_DOOR <= set(pipeline.__all__)
    assert len(set(pipeline.__all__)) == len(pipeline.__all__)


def test_every_exported_name_resolves_is_documented_and_listed():
    import indicial.pipeline as pipeline

    listed = set(dir(pipeline))
    for name in pipeline.__all__:
        value = getattr(pipeline, name)
        assert (value.__doc__ or "").strip(), f"indicial.pipeline.{name} has no docstring"
        assert name in listed, f"dir(indicial.pipeline) lacks {name}"
        assert value.__name__ == name  # the defining module's own object, not a wrapper


def test_names_are_the_modules_own_and_unknown_names_fail():
    import indicial.pipeline as pipeline
    from indicial.pipeline import Settings, identify_log, run_diagnose
    from indicial.pipeline.diagnose import run_diagnose as rd
    from indicial.pipeline.identify import identify_log as il
    from indicial.pipeline.settings import Settings as S

    assert (Settings, identify_log, run_diagnose) == (S, il, rd)
    with pytest.raises(AttributeError, match="no_such_name"):
        pipeline.no_such_name  # noqa: B018


def test_importing_the_package_loads_nothing_heavy():
    """The CLI imports ``indicial.pipeline`` for every command: it binds its names on first use."""
    code = ("import sys, indicial.pipeline as p; assert p.__all__; "
            "print(','.join(m for m in ('numpy', 'scipy', 'pandas', 'matplotlib', 'pymavlink', "
            "'indicial.pipeline.identify', 'indicial.model.aircraft', 'indicial.synth') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
