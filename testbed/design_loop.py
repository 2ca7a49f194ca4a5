"""The closed loop of issue 14, run once: shared by ``tests/pipeline/test_design_loop.py`` (one seed,
in ``make test``) and ``bench/design_loop.py`` (20 seeds). ``closed_loop`` reports what each stage
found and asserts nothing but that the simulations ran; ``succeeded`` is the loop's success rule."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from indicial.model import Aircraft
from indicial.model.detectability import INDICIAL
from indicial.pipeline.cli.shell import main
from indicial.pipeline.design import design_flight
from indicial.pipeline.diagnose import run_diagnose

AIRCRAFT = "paper-table3"


def closed_loop(seed: int, folder: Path) -> dict[str, Any]:
    """Run the loop once; returns what each stage found (no assertions: the test and the bench judge)."""
    logs = []
    for i, kind in enumerate(("3211", "chirp", "doublet")):
        out = folder / f"{kind}.tlog"
        rc = main(["simulate", "--aircraft", AIRCRAFT, "--maneuver", kind, "--format", "tlog", "--out", str(out),
                   "--seed", str(100 * seed + i), "--effect", "unsteady=1"])
        assert rc == 0
        logs.append(out)
    ac = Aircraft.load(AIRCRAFT)
    before = run_diagnose(logs, ac)
    design = design_flight(ac, "unsteady", logs=logs)
    flown = folder / "designed.bin"
    rc = main(["simulate", *design.simulate_args, "--out", str(flown),
               "--seed", str(100 * seed + 9), "--effect", "unsteady=1"])
    assert rc == 0
    after = run_diagnose([*logs, flown], ac)
    named = [s for s in after.diagnosis.steps if s.effect in INDICIAL]
    value = {p: v for s in named for p, v in s.params.items()}
    det0 = before.to_dict()["detectability"]["unsteady"]
    return {"before_named": list(before.diagnosis.named), "before_detectable": det0["detectable"],
            "before_min_detectable": det0["min_detectable"], "before_conclusion": before.conclusion(),
            "design": design.to_dict(ac.elevator_throw_rad), "after_named": list(after.diagnosis.named),
            "claimed_power": design.power, "effect_named": bool(set(after.diagnosis.named) & set(INDICIAL)),
            "indicial_named": value, "after_conclusion": after.conclusion(),
            "gap_before": before.diagnosis.misfit_base, "gap_shrink": after.diagnosis.gap_shrink,
            "misfit_base": after.diagnosis.misfit_base, "misfit_final": after.diagnosis.misfit_final}


def succeeded(r: dict[str, Any]) -> bool:
    """Not seen before, named after with a value consistent with 1 (within 3 std or 0.3), gap shrunk."""
    ok_before = not (set(r["before_named"]) & set(INDICIAL)) and r["before_detectable"] is False
    vals = list(r["indicial_named"].values())
    ok_value = bool(vals) and any(abs(v["value"] - 1.0) <= max(3 * v["std"], 0.3) for v in vals)
    return ok_before and ok_value and r["misfit_final"] < r["misfit_base"]
