"""The lift's own speed term (``[estimator] speed_lift``) on JSBSim's fleet: CLde with and without it.

    python -m bench.speed_lift                  # the c172p, global5000 and B747 (about 90 s)
    python -m bench.speed_lift 737 MD11         # others

Each aircraft's 3211, doublet and chirp, clean and noisy tlogs (``testbed.jsbsim_fleet``, the fleet's own
seeds), identified with only ``--aircraft`` and ``--model steady``, once as the default does (the speed
held constant) and once with ``speed_lift = true`` (the term's response to the speed the speed equation
fitted to the logged airspeed gives, ``pipeline.speed_time.speed_estimate``, taken off before a second
fit). Printed: CLde and Cmq against the truth, CLde's corrected std, both in percent of the truth. The
over-seeds coverage of both fits is ``bench.fleet_coverage``'s.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from testbed import jsbsim_fleet as fleet

NAMES = ("c172p", "global5000", "B747")


def rows(name: str, folder: Path) -> list[str]:
    fl = fleet.make_flights(folder / name, fleet.BY_NAME[name], formats=("tlog",))
    cfg = folder / "speed_lift.toml"
    cfg.write_text("[estimator]\nspeed_lift = true\n", encoding="utf-8")
    out = []
    for (kind, variant, _), log in fl.logs.items():
        cells = []
        for opts in ((), ("--settings", str(cfg))):
            o = fleet.identify_log(log, fl.aircraft, ("--model", "steady", *opts))
            if not o.identified:
                cells.append("- | - | -")
                continue
            (res,) = next(m for m in o.doc["maneuvers"] if m.get("models"))["models"].values()
            p = res["params"]
            cells.append(f"{100 * (p['CLde']['value'] / fl.truth.CLde - 1):+.1f} | "
                         f"{100 * p['CLde']['std_corrected'] / abs(fl.truth.CLde):.1f} | "
                         f"{100 * (p['Cmq']['value'] / fl.truth.Cmq - 1):+.1f}")
        out.append(f"| {name} | {kind} | {variant} | {' | '.join(cells)} |")
    return out


def main(argv: list[str] | None = None) -> int:
    names = tuple(argv) if argv else NAMES
    print("| aircraft | maneuver | variant | CLde [%] | std [%] | Cmq [%] | CLde, speed lift [%] | std [%] | "
          "Cmq, speed lift [%] |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            print("\n".join(rows(name, Path(tmp))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
