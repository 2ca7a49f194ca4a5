"""The JSBSim fleet: every aircraft of tests/independent/jsbsim_fleet.py, three maneuvers, tlog and
DataFlash .bin, clean and noisy, through ``indicial identify LOG --aircraft FILE --json --model steady``
(no windows, no settings), against JSBSim's linearisation at trim (issue 22 item 7).

    python -m bench.fleet                  # the whole fleet (~2-3 min); writes docs/FLEET.md
    python -m bench.fleet J3Cub B747       # some aircraft (docs/FLEET.md is left alone)

Each row: the dimensional derivatives M_alpha, M_q, M_de, Z_alpha of the 2-state model in percent
off the truth; for a log where nothing is identified, the reason indicial gives (identify's
failures, else inspect's rejection of the maneuver it found). The second column set fits the same
log with ``--with input_delay``: the servo output is logged at the autopilot's loop, the surface
follows it 10-40 ms later (per aircraft), which the steady model has no term for.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from tests.independent import jsbsim_fleet as fleet

DOC = Path(__file__).resolve().parent.parent / "docs" / "FLEET.md"
FITS = {"steady": ("--model", "steady"), "steady + input_delay": ("--model", "steady", "--with", "input_delay")}


def _cells(o: fleet.Outcome, truth: dict[str, float]) -> str:
    if not o.identified:
        return " | ".join(["-"] * len(fleet.CHECKED))
    return " | ".join(f"{100 * (o.derivatives[k] / truth[k] - 1):+.1f}" for k in fleet.CHECKED)


def run(names: list[str]) -> str:
    """The fleet's tables (markdown)."""
    planes: list[str] = []
    rows: list[str] = []
    reasons: list[str] = []
    counts = {label: [0, 0] for label in FITS}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            plane = fleet.BY_NAME[name]
            t0 = time.perf_counter()
            fl = fleet.make_flights(Path(tmp) / name, plane)
            gen_s = time.perf_counter() - t0
            tr, t = fl.trim, fl.truth
            truth = t.dimensional()
            m = fl.maneuvers
            planes.append(
                f"| {name} | {tr.mass / 1000:.2f} | {tr.airspeed:.1f} | {tr.altitude:.0f} | {t.omega_sp:.2f} | "
                f"{t.zeta_sp:.2f} | {t.Z_alpha:.3f} | {t.M_alpha:.3f} | {t.M_q:.3f} | {t.M_de:.3f} | "
                f"{m['3211'].unit_s:.2f} / {m['doublet'].unit_s:.2f} | "
                f"{m['chirp'].f0_hz:.2f}-{m['chirp'].f1_hz:.2f} Hz, "
                f"{m['chirp'].duration_s:.0f} s | {plane.log_hz} / {plane.loop_hz} | {1000 * plane.lag_s:.0f} | "
                f"{gen_s:.0f} |")
            for (kind, variant, fmt), log in fl.logs.items():
                outs = {label: fleet.identify_log(log, fl.aircraft, opts) for label, opts in FITS.items()}
                for label, o in outs.items():
                    counts[label][0] += 1
                    counts[label][1] += o.identified
                status = "identified" if outs["steady"].identified else "rejected"
                rows.append(f"| {name} | {kind} | {variant} | {fmt} | {status} | {_cells(outs['steady'], truth)} | "
                            f"{_cells(outs['steady + input_delay'], truth)} |")
                if not outs["steady"].identified:
                    reasons.append(f"- {name} {kind} {variant} {fmt}: {outs['steady'].reason}")
    head = ["| aircraft | mass [t] | TAS [m/s] | alt [m] | omega_sp [rad/s] | zeta_sp | Z_alpha [1/s] | "
            "M_alpha [1/s^2] | M_q [1/s] | M_de [1/s^2] | 3211 / doublet unit [s] | chirp | log / loop [Hz] | "
            "lag [ms] | generate [s] |", "|---" * 15 + "|", *planes]
    cols = " | ".join(fleet.CHECKED)
    table = [f"| aircraft | maneuver | variant | format | steady | {cols} | {cols} (+ input_delay) |",
             "|---" * (5 + 2 * len(fleet.CHECKED)) + "|", *rows]
    summary = [f"- {label}: {ok} of {n} logs identified" for label, (n, ok) in counts.items()]
    return "\n".join(["### The aircraft (truth: JSBSim's linearisation at trim)", "", *head, "",
                      "### Identified against the truth (percent; '-' nothing identified)", "", *summary, "",
                      *table, "", "### Why nothing was identified (steady)", "", *(reasons or ["- (none)"])])


def main(argv: list[str] | None = None) -> int:
    names = list(argv if argv is not None else sys.argv[1:]) or list(fleet.BY_NAME)
    unknown = [n for n in names if n not in fleet.BY_NAME]
    if unknown:
        print(f"bench.fleet: unknown aircraft {unknown}; the fleet is {', '.join(fleet.BY_NAME)}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    text = run(names)
    took = time.perf_counter() - t0
    print(text)
    if names == list(fleet.BY_NAME):
        command = "python -m bench.fleet"
        DOC.write_text(DOC_HEAD.format(command=command, took=took) + text + "\n", encoding="utf-8")
        print(f"\n(written to {DOC}, {took:.0f} s)")
    return 0


DOC_HEAD = """# The JSBSim fleet (issue 22 item 7)

Aircraft nobody here designed: the ones shipped in JSBSim's wheel, each trimmed straight and level
at a cruise condition of its own (`tests/independent/jsbsim_fleet.py`). The truth is JSBSim's
linearisation at trim (`jsbsim.FGLinearization`): its alpha and q rows in the alpha, q and
elevator columns (per radian of surface: DeCmd's column over the elevator channel's slope at trim,
measured by running the FCS alone) are the 2-state model's alpha' = Z_alpha alpha + (1 + Z_q) q +
Z_de de, q' = M_alpha alpha + M_q q + M_de de, alpha-dot effects folded in. Each aircraft flies a
3211, a doublet and a chirp sized to its own short period, with quiet trim before (>= 6 s) and after
(>= 9 s), longer for slow short periods (4 and 6 times 1/(zeta omega)).

The logs: the elevator is the autopilot's servo output, held between its loop ticks, in integer
PWM through SERVOn_MIN/TRIM/MAX/REVERSED/FUNCTION (the channel, range and reversal vary per
aircraft); the surface follows the output 10-40 ms later (per aircraft); 25-100 Hz streams (per
aircraft); tlogs by pymavlink's MAVLink 2 encoder, DataFlash .bin by the test module's own
minimal writer (FMT, PARM, MSG, MODE, IMU, ATT in centidegrees, AOA, RCOU, ARSP, BARO). Clean:
no noise. Noisy: alpha 0.05 deg, pitch 0.03 deg, q 0.1 deg/s, airspeed 0.2 m/s of sensor noise and
a vertical gust of 0.1 deg rms in alpha (first-order, L = 300 m, through JSBSim's wind).

The fits: `indicial identify LOG --aircraft FILE --json --model steady`, no windows, no settings
(the derivatives are identify's own, `models.steady.derived`, at the maneuver's logged airspeed
and density); and the same with `--with input_delay`. Tolerances of the issue: 5 %
clean, 10 % noisy (tests/independent/test_fleet.py checks a fast subset).

Made by `{command}` ({took:.0f} s on a shared 2-core machine).

"""


if __name__ == "__main__":
    sys.exit(main())
