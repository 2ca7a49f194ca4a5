"""Start-up of the command line: building the parser loads none of the library's heavy dependencies."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "pandas", "scipy", "matplotlib", "pymavlink", "mcap", "pyulog")

# main() as `python -m indicial.pipeline.cli ARGS` runs it (argv: HEAVY,NAMES ARGS...), then the
# heavy packages it left loaded, on stderr.
PROBE = """
import sys
from indicial.pipeline.cli import main
code = main(sys.argv[2:])
loaded = sorted({m.split(".")[0] for m in sys.modules} & set(sys.argv[1].split(",")))
print("LOADED:" + ",".join(loaded), file=sys.stderr)
sys.exit(code)
"""


def _loaded(*args: str) -> tuple[int, str, list[str]]:
    proc = subprocess.run([sys.executable, "-c", PROBE, ",".join(HEAVY), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    line = next(ln for ln in proc.stderr.splitlines() if ln.startswith("LOADED:"))
    return proc.returncode, proc.stdout, [m for m in line.removeprefix("LOADED:").split(",") if m]


@pytest.mark.parametrize("args", [("--version",), ("--help",), ("identify", "--help")])
def test_version_and_help_load_no_heavy_library(args):
    code, out, loaded = _loaded(*args)
    assert code == 0
    assert out.startswith("indicial ") if args == ("--version",) else "usage: indicial" in out
    assert loaded == [], f"`indicial {' '.join(args)}` imported {', '.join(loaded)}"


def test_the_probe_sees_a_command_that_runs():
    """The same probe after a command that reads a log: the library and its reader are loaded (it can fail)."""
    code, _, loaded = _loaded("inspect", "--json", str(ROOT / "sample_logs" / "cruise_b.tlog"))
    assert code == 0
    assert {"numpy", "scipy", "pymavlink"} <= set(loaded), loaded


#: What `inspect` has no use for (issue 27): the diagnosis, the simulators, the plots, the tables, and
#: scipy.stats and scipy.optimize, which scipy.signal (for the anti-alias filter) and scipy.interpolate (for
#: makima) import: resampling has both in numpy (ingest.signals.butterworth, .akima).
NOT_FOR_INSPECT = ("indicial.model.diagnose", "indicial.model.timesim", "indicial.model.flight",
                   "matplotlib", "pandas", "scipy.stats", "scipy.optimize", "scipy.signal", "scipy.interpolate")


@pytest.mark.parametrize("log", ["cruise_c.ulg", "cruise_b.tlog", "cruise_a.bin", "cruise_d.mcap"])
def test_inspect_imports_only_what_it_uses(log):
    probe = ("import sys\nfrom indicial.pipeline.cli import main\ncode = main(sys.argv[2:])\n"
             "print('LOADED:' + ','.join(m for m in sys.argv[1].split(',') if m in sys.modules), file=sys.stderr)\n"
             "sys.exit(code)\n")
    proc = subprocess.run([sys.executable, "-c", probe, ",".join(NOT_FOR_INSPECT), "inspect", "--json",
                           str(ROOT / "sample_logs" / log)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-400:]
    line = next(ln for ln in proc.stderr.splitlines() if ln.startswith("LOADED:"))
    assert line == "LOADED:", f"`indicial inspect {log}` imported {line.removeprefix('LOADED:')}"


def test_model_names_still_import_from_the_package():
    """The package's names load on first use and are the modules' own (diagnose: the function)."""
    import indicial.model as model
    from indicial.model import Aircraft, OutputErrorEstimator, diagnose
    from indicial.model.aircraft import Aircraft as A
    from indicial.model.diagnose import diagnose as d

    assert Aircraft is A and diagnose is d and callable(OutputErrorEstimator)
    assert all(hasattr(model, name) for name in model.__all__)
    assert set(model.__all__) <= set(dir(model))
    with pytest.raises(AttributeError, match="no_such_name"):
        model.no_such_name  # noqa: B018
