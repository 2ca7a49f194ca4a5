"""Start-up: what each command imports, and how long that takes (issue 27, item 1).

Per command, a fresh interpreter imports the CLI and runs ``indicial.pipeline.cli.main(ARGS)``
twice (``REPEATS`` processes, the fastest kept). Import time = the CLI's own import + (first run -
second run): the second run finds every module loaded (it may also find warm caches, so this
is an upper bound). ``python -X importtime`` would miss what loads through
``importlib.import_module`` (the packages' lazy names, scipy's submodules), so it is not used.
Also printed: the modules loaded and which of the heavy ones (scipy.signal would bring scipy.stats,
scipy.interpolate scipy.optimize; resampling has its filter and makima in numpy, so neither loads
for ``inspect``; scipy.ndimage, for detection's running median, does). Times on this loaded
2-core machine vary by +-30 %; the lists of modules do not.

``python -m bench startup``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
REPEATS = 3
HEAVY = ("scipy.stats", "scipy.optimize", "scipy.signal", "scipy.interpolate", "scipy.ndimage", "matplotlib", "pandas",
         "pyarrow", "indicial.model.diagnose", "indicial.model.estimate", "pymavlink", "pyulog", "mcap")
PROBE = """
import json, sys, time
t0 = time.perf_counter()
from indicial.pipeline.cli import main
t1 = time.perf_counter()
args = sys.argv[2:]
main(args)
t2 = time.perf_counter()
loaded = sorted(sys.modules)
main([a.replace("RUN1", "RUN2") for a in args])
t3 = time.perf_counter()
print(json.dumps({"cli": t1 - t0, "first": t2 - t1, "second": t3 - t2, "modules": len(loaded),
                  "heavy": [h for h in sys.argv[1].split(",") if h in loaded]}), file=sys.stderr)
"""


def commands(out: Path) -> dict[str, list[str]]:
    return {
        "--version": ["--version"],
        "identify --help": ["identify", "--help"],
        "inspect ulog": ["inspect", str(SAMPLES / "cruise_c.ulg")],
        "inspect tlog": ["inspect", str(SAMPLES / "cruise_b.tlog")],
        "inspect dataflash": ["inspect", str(SAMPLES / "cruise_a.bin")],
        "inspect mcap": ["inspect", str(SAMPLES / "cruise_d.mcap")],
        "identify ulog": ["identify", str(SAMPLES / "cruise_c.ulg"), "--json"],
        "ensemble ulog": ["ensemble", str(SAMPLES / "cruise_c.ulg"), "--out", str(out / "RUN1")],
    }


def measure(args: list[str]) -> dict[str, object]:
    """One fresh process: the CLI's import, both runs [s], the modules loaded and the heavy ones."""
    proc = subprocess.run([sys.executable, "-c", PROBE, ",".join(HEAVY), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    doc: dict[str, object] = json.loads(proc.stderr.strip().splitlines()[-1])
    doc["imports"] = float(doc["cli"]) + max(float(doc["first"]) - float(doc["second"]), 0.0)  # type: ignore[arg-type]
    return doc


def main() -> None:
    print(f"start-up per command: CLI import + (first - second run of main) in one process, fastest of {REPEATS}")
    print(f"{'command':<20} {'imports s':>9} {'1st run s':>9} {'2nd run s':>9} {'modules':>8}  heavy modules loaded")
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in commands(Path(tmp)).items():
            runs = [measure(args) for _ in range(REPEATS)]
            best = min(runs, key=lambda r: float(r["imports"]))  # type: ignore[arg-type]
            print(f"{name:<20} {best['imports']:>9.3f} {best['cli'] + best['first']:>9.2f} {best['second']:>9.2f} "
                  f"{best['modules']:>8}  {', '.join(best['heavy']) or '-'}")  # type: ignore[arg-type]


if __name__ == "__main__":
    main()
