"""Issue 22 item 4: a hand window over quiet trim holds no input; it is rejected, not typed and fitted.

The quiet stretch is found from the log itself: between the inputs ``inspect`` detects, away from
their analysis windows. Exit code 0, as for any rejected maneuver (``identify --json`` lists
identified maneuvers only; the text output states the rejection and its reason).
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest
from indicial.pipeline.cli import main

from ..conftest import SAMPLES

LOG = SAMPLES / "cruise_a.bin"  # doublet, 3211, chirp, multisine, doublet


def run(*argv: str) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main([*argv, "--model", "steady"]) if argv[0] == "identify" else main(list(argv))
    return rc, out.getvalue()


@pytest.fixture(scope="module")
def found() -> list[dict]:
    rc, out = run("inspect", str(LOG), "--json")
    assert rc == 0
    return json.loads(out)["maneuvers"]


@pytest.fixture(scope="module")
def quiet(found: list[dict]) -> str:
    """A 4 s window well inside the trim between the first two maneuvers' analysis windows."""
    start, end = found[0]["t_end_s"] + 1.5, found[1]["t_start_s"] - 1.5
    assert end - start >= 4.0, found[:2]
    return f"{start:.2f}:{start + 4.0:.2f}"


NO_INPUT = "no elevator input above the noise in the marked window (largest |de - trim| "


def test_window_over_quiet_trim_is_rejected_with_the_reason(quiet: str) -> None:
    rc, out = run("identify", str(LOG), "--window", quiet, "--json")
    assert rc == 0
    assert json.loads(out)["maneuvers"] == []  # nothing typed and fitted
    rc, out = run("identify", str(LOG), "--window", quiet)
    assert rc == 0
    assert "0 maneuvers identified, 1 rejected" in out, out
    [line] = [ln for ln in out.splitlines() if ln.strip().startswith("rejected ")]
    assert NO_INPUT in line and "deg, threshold 0.50 deg)" in line, line
    # the window is printed on the user's clock (from the log's first sample) and holds the one asked for
    span = line.split("rejected ", 1)[1].split(" s ", 1)[0]
    lo, hi = (float(v) for v in span.split("-"))
    a, b = (float(v) for v in quiet.split(":"))
    assert lo <= a < b <= hi < a + 10.0, (line, quiet)
    assert "(other)" in line  # not typed as an input it does not hold


def test_window_over_an_input_is_not_rejected_for_it(found: list[dict]) -> None:
    m = found[1]
    assert m["input"] == "3211"
    rc, out = run("identify", str(LOG), "--window", f"{m['input_start_s']:.2f}:{m['input_end_s']:.2f}", "--json")
    assert rc == 0
    [fitted] = json.loads(out)["maneuvers"]
    assert fitted["input"] == "3211" and fitted["models"]
