"""The JSBSim fleet: every aircraft of testbed/jsbsim_fleet.py, three maneuvers, tlog and
DataFlash .bin, clean and noisy, through ``indicial identify LOG --aircraft FILE --json --model steady``
(no windows, no settings), against JSBSim's linearisation at trim (issue 22 item 7).

    python -m bench.fleet                  # the whole fleet (~2-3 min); writes docs/FLEET.md
    python -m bench.fleet J3Cub B747       # some aircraft (docs/FLEET.md is left alone)

Each row: the dimensional derivatives M_alpha, M_q, M_de, Z_alpha of the 2-state model in percent
off the truth; for a log where nothing is identified, the reason indicial gives (identify's
failures, else inspect's rejection of the maneuver it found). The first column set is the default
fit, which estimates the elevator's delay tau_de beside the parameters (the servo output is logged
at the autopilot's loop, the surface follows it 10-40 ms later); the second holds it at 0
(``--fix tau_de=0``, the fit before issue 23). Then the coverage: how often the truth of Cmq, Cmde,
CLa and CLde lies within 2 corrected std of the estimate, over every fit and over the sound fits (no
flag, not model-inadequate: issue 23 item 3).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

from testbed import jsbsim_fleet as fleet

DOC = Path(__file__).resolve().parent.parent / "docs" / "FLEET.md"
#: The default fit (the elevator's delay estimated beside the parameters) and the one before issue 23
#: (no timing: the delay held at 0).
FITS = {"steady": ("--model", "steady"), "steady, tau_de = 0": ("--model", "steady", "--fix", "tau_de=0")}
#: The default fit with the residuals weighted across outputs (``[estimator] noise_weighting``,
#: ``model.weighting``): a gust moves alpha, q and nz at once.
ACROSS = ("steady, weighted across outputs", '[estimator]\nnoise_weighting = "across_outputs"\n')
#: Coverage (issue 23): the truth within 2 corrected std, over (maneuver, parameter) pairs.
COVERED = ("Cmq", "Cmde", "CLa", "CLde")


def _estimate(o: fleet.Outcome, name: str) -> tuple[float, float] | None:
    """A parameter's (value, corrected std) from identify's JSON; CLa from its derived block."""
    if not o.identified:
        return None
    (res,) = next(m for m in o.doc["maneuvers"] if m.get("models"))["models"].values()
    item = res["derived"][name] if name == "CLa" else res["params"].get(name)
    if not item or item.get("value") is None or item.get("std_corrected") is None:
        return None
    return float(item["value"]), float(item["std_corrected"])


def _truth(t: fleet.Truth, name: str) -> float:
    return t.CLa_tot if name == "CLa" else float(getattr(t, name))


def _cells(o: fleet.Outcome, truth: dict[str, float]) -> str:
    if not o.identified:
        return " | ".join(["-"] * len(fleet.CHECKED))
    return " | ".join(f"{100 * (o.derivatives[k] / truth[k] - 1):+.1f}" for k in fleet.CHECKED)


def _ensemble_row(name: str, n: int, verdicts: dict) -> str:
    """The table row of one aircraft's noisy ensemble: problems 1 and 2 as the parameters found ('-': none)."""
    cells = []
    for key, _ in fleet.PROBLEMS:
        v = verdicts.get(key) or {}
        found = ", ".join(v["parameters"]) if v.get("present") else "-"
        why = sorted(set((v.get("not_tested") or {}).values())) or ["the ensemble failed"]
        cells.append(found if v.get("tested") else f"not tested: {'; '.join(why)}")
    return f"| {name} | {n} | " + " | ".join(cells) + " |"


def run(names: list[str]) -> str:
    """The fleet's tables (markdown)."""
    planes: list[str] = []
    rows: list[str] = []
    reasons: list[str] = []
    ensembles: list[str] = []
    marks = dict.fromkeys(fleet.MARKS, 0)
    unmarked: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "across.toml"
        cfg.write_text(ACROSS[1], encoding="utf-8")
        fits = {**FITS, ACROSS[0]: ("--model", "steady", "--settings", str(cfg))}
        counts = {label: [0, 0, 0] for label in fits}  # logs, identified, within the tolerance
        covered = {label: {p: [0, 0] for p in COVERED} for label in (*fits, *(f"{k}, sound fits" for k in fits))}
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
                f"{100 * t.truncation:.1f} | {m['3211'].unit_s:.2f} / {m['doublet'].unit_s:.2f} | "
                f"{m['chirp'].f0_hz:.2f}-{m['chirp'].f1_hz:.2f} Hz, "
                f"{m['chirp'].duration_s:.0f} s | {plane.log_hz} / {plane.loop_hz} | {1000 * plane.lag_s:.0f} | "
                f"{gen_s:.0f} |")
            verdicts = {v: fleet.ensemble_verdicts(fl, v, Path(tmp) / name / f"ensemble_{v}")
                        for v in ("clean", "noisy")}
            ensembles.append(_ensemble_row(name, sum(1 for k in fl.logs if k[1:] == ("noisy", "tlog")),
                                           verdicts["noisy"]))
            for (kind, variant, fmt), log in fl.logs.items():
                outs = {label: fleet.identify_log(log, fl.aircraft, opts) for label, opts in fits.items()}
                o = outs["steady"]
                if o.identified and not fleet.within(o, truth, variant):
                    p1 = verdicts[variant].get(fleet.PROBLEMS[0][0]) or {}
                    mark = fleet.mark(o, truth, variant, bool(p1.get("present")))
                    marks[mark] += 1
                    if mark == "unmarked":
                        unmarked.append(f"- {name} {kind} {variant} {fmt}: {_cells(o, truth)}")
                for label, o in outs.items():
                    counts[label][0] += 1
                    counts[label][1] += o.identified
                    counts[label][2] += fleet.within(o, truth, variant)
                    for p in COVERED:
                        est = _estimate(o, p)
                        for into in (label, f"{label}, sound fits") if est is not None and fleet.sound(o) else (label,):
                            if est is not None:
                                covered[into][p][0] += 1
                                covered[into][p][1] += abs(est[0] - _truth(t, p)) <= 2.0 * est[1]
                status = "identified" if outs["steady"].identified else "rejected"
                rows.append(f"| {name} | {kind} | {variant} | {fmt} | {status} | {_cells(outs['steady'], truth)} | "
                            f"{_cells(outs['steady, tau_de = 0'], truth)} | {_cells(outs[ACROSS[0]], truth)} |")
                if not outs["steady"].identified:
                    reasons.append(f"- {name} {kind} {variant} {fmt}: {outs['steady'].reason}")
    head = ["| aircraft | mass [t] | TAS [m/s] | alt [m] | omega_sp [rad/s] | zeta_sp | Z_alpha [1/s] | "
            "M_alpha [1/s^2] | M_q [1/s] | M_de [1/s^2] | 2-state truncation [%] | 3211 / doublet unit [s] | chirp | "
            "log / loop [Hz] | lag [ms] | generate [s] |", "|---" * 16 + "|", *planes]
    cols = " | ".join(fleet.CHECKED)
    table = [f"| aircraft | maneuver | variant | format | steady | {cols} | {cols} (tau_de = 0) | "
             f"{cols} (across outputs) |", "|---" * (5 + 3 * len(fleet.CHECKED)) + "|", *rows]
    summary = [f"- {label}: {ok} of {n} logs identified, {good} within the issue's tolerance"
               for label, (n, ok, good) in counts.items()]
    cover = ["| fit | " + " | ".join(COVERED) + " | all |", "|---" * (len(COVERED) + 2) + "|"]
    for label, per in covered.items():
        n, k = sum(v[0] for v in per.values()), sum(v[1] for v in per.values())
        cover.append(f"| {label} | " + " | ".join(f"{c}/{m} ({100 * c / max(m, 1):.0f} %)" for m, c in per.values())
                     + f" | {k}/{n} ({100 * k / max(n, 1):.0f} %) |")
    return "\n".join(["### The aircraft (truth: JSBSim's linearisation at trim)", "", *head, "",
                      "### Identified against the truth (percent; '-' nothing identified)", "", *summary, "",
                      *table, "", "### Coverage: the truth within 2 corrected std (CLa: the derived total lift slope)",
                      "", "Every identified fit, and the sound fits only: neither flagged nor model-inadequate "
                      "(a residual above the noise the data hold: the error bars assume it is not). One noise seed "
                      "per flight, each flight counted twice (its tlog and its .bin): docs/FLEET_COVERAGE.md counts "
                      "fresh seeds (`python -m bench.fleet_coverage`).", "", *cover, "",
                      "### Why nothing was identified (steady)", "", *(reasons or ["- (none)"]), "",
                      "### The ensemble of each aircraft's three noisy maneuvers (problems 1 and 2)", "",
                      "`indicial ensemble` on the noisy tlogs of one aircraft (its 3211, doublet and chirp at one "
                      "trim, the MD11's doublet and chirp rejected), with only `--aircraft`: where the maneuvers "
                      "disagree beyond their corrected error bars (problem 1) or scatter more than those error "
                      "bars say (problem 2), the parameters it names for the steady model ('-': tested, not "
                      "found). An aircraft that is not linear over its maneuvers gives each input its own "
                      "describing function, which a single fit cannot see and the ensemble can.", "",
                      "| aircraft | logs | " + " | ".join(label for _, label in fleet.PROBLEMS) + " |",
                      "|---" * (2 + len(fleet.PROBLEMS)) + "|", *ensembles, "",
                      "### The default fits out of tolerance: how each is marked", "",
                      "Nothing silently wrong: each identified default fit outside the issue's tolerance, by the "
                      "first of: flagged or model-inadequate; a warning that conditions its numbers (the short "
                      "period near the phugoid, CLq held at 0); `indicial ensemble` on the aircraft's three tlogs "
                      "of that variant finding problem 1; its corrected error bars (2 std) holding the truth of "
                      "every derivative out of tolerance (the data do not hold the tolerance, and the fit says "
                      "so); else unmarked.", "",
                      "| " + " | ".join(fleet.MARKS) + " |", "|---" * len(fleet.MARKS) + "|",
                      "| " + " | ".join(str(marks[k]) for k in fleet.MARKS) + " |", "",
                      "Unmarked (M_alpha, M_q, M_de, Z_alpha, percent off the truth):", "",
                      *(unmarked or ["- (none)"])])


#: Task-4 study: why the J3Cub's M_alpha stays low and the T37 doublet high with input_delay. Each
#: hypothesis changes one thing of the flight, its log or the fit (clean tlogs).
STUDY_CASES = (("J3Cub", "3211"), ("J3Cub", "chirp"), ("T37", "doublet"), ("T37", "3211"))
STUDY = (
    ("as the fleet", {}),
    ("no lag, no hold (surface = output, 1600 Hz)", {"plane": {"lag_s": 0.0, "loop_hz": fleet.SIM_HZ}}),
    ("log 200 Hz, loop 400 Hz", {"plane": {"log_hz": 200, "loop_hz": 400}}),
    ("no lag, no hold, log 200 Hz", {"plane": {"lag_s": 0.0, "loop_hz": fleet.SIM_HZ, "log_hz": 200}}),
    ("band up to 4 Hz ([band] max_hz = 4)", {"settings": "[band]\nmax_hz = 4.0\n"}),
    ("records resampled at 200 Hz ([records] rate_hz = 200)", {"settings": "[records]\nrate_hz = 200.0\n"}),
    ("log 200 Hz, loop 400 Hz, records at 200 Hz",
     {"plane": {"log_hz": 200, "loop_hz": 400}, "settings": "[records]\nrate_hz = 200.0\n"}),
    ("half amplitude", {"amplitude": 0.5}),
    ("half amplitude, log 200 Hz, loop 400 Hz", {"amplitude": 0.5, "plane": {"log_hz": 200, "loop_hz": 400}}),
    ("linear twin (the truth's 2-state model flown instead of JSBSim)", {"linear": True}),
    ("linear twin, no lag, no hold, log 200 Hz",
     {"linear": True, "plane": {"lag_s": 0.0, "loop_hz": fleet.SIM_HZ, "log_hz": 200}}),
)


#: The second study: is a maneuver's error the aircraft's non-linearity over it (it shrinks at half the
#: amplitude) or something the 2-state model lacks at any amplitude (the speed term), against the twin?
AMPLITUDE_CASES = (("A320", "doublet"), ("B747", "doublet"))
AMPLITUDE = tuple(h for h in STUDY if h[0] in ("as the fleet", "half amplitude",
                                                "linear twin (the truth's 2-state model flown instead of JSBSim)"))


def study(folder: Path, cases: tuple[tuple[str, str], ...] = STUDY_CASES,
          hypotheses: tuple[tuple[str, dict], ...] = STUDY) -> list[str]:
    """The hypotheses' table (markdown): percent off the truth, the default fit and tau_de = 0."""
    rows = []
    for name in dict.fromkeys(n for n, _ in cases):
        base = fleet.BY_NAME[name]
        fdm = fleet.trimmed(base)
        tr = fleet.trim_of(fdm, name)
        truth = fleet.truth_at_trim(fdm, tr)
        aircraft = folder / f"{name}.toml"
        fleet.aircraft_toml(aircraft, tr, truth)
        mans = fleet.maneuvers(truth)
        for label, h in hypotheses:
            plane = dataclasses.replace(base, **h.get("plane", {}))
            extra: tuple[str, ...] = ()
            if "settings" in h:
                cfg = folder / "settings.toml"
                cfg.write_text(h["settings"], encoding="utf-8")
                extra = ("--settings", str(cfg))
            for nm, kind in cases:
                if nm != name:
                    continue
                man = mans[kind]
                if "amplitude" in h:
                    man = dataclasses.replace(man, amplitude_rad=man.amplitude_rad * h["amplitude"])
                rec = fleet.fly(plane, truth, man)
                if h.get("linear"):
                    rec = fleet.linear_twin(plane, truth, man, rec)
                log = folder / f"{name}_{kind}.tlog"
                fleet.write_tlog(log, plane, rec, fleet.sense(plane, truth, rec, 0, 0.0))
                cells = [_cells(fleet.identify_log(log, aircraft, (*opts, *extra)), truth.dimensional())
                         for opts in FITS.values()]
                rows.append(f"| {name} | {kind} | {label} | {math.degrees(man.amplitude_rad):.2f} | "
                            + " | ".join(cells) + " |")
    cols = " | ".join(fleet.CHECKED)
    return [f"| aircraft | maneuver | hypothesis | amplitude [deg] | {cols} | {cols} (tau_de = 0) |",
            "|---" * (4 + 2 * len(fleet.CHECKED)) + "|", *rows]


def main(argv: list[str] | None = None) -> int:
    names = list(argv if argv is not None else sys.argv[1:]) or list(fleet.BY_NAME)
    if names == ["--study"]:
        with tempfile.TemporaryDirectory() as tmp:
            print("\n".join(study(Path(tmp))))
        return 0
    unknown = [n for n in names if n not in fleet.BY_NAME]
    if unknown:
        print(f"bench.fleet: unknown aircraft {unknown}; the fleet is {', '.join(fleet.BY_NAME)}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    text = run(names)
    took = time.perf_counter() - t0
    print(text)
    if names == list(fleet.BY_NAME):
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            rows = study(Path(tmp))
            rows += ["", AMPLITUDE_HEAD, *study(Path(tmp), AMPLITUDE_CASES, AMPLITUDE)]
        print("\n".join(rows))
        took_study = time.perf_counter() - t1
        command = "python -m bench.fleet"
        DOC.write_text(DOC_HEAD.format(command=command, took=took) + text + "\n\n"
                       + STUDY_HEAD.format(took=took_study) + "\n".join(rows) + "\n", encoding="utf-8")
        print(f"\n(written to {DOC}, {took:.0f} s)")
    return 0


DOC_HEAD = """# The JSBSim fleet (issue 22 item 7)

Aircraft nobody here designed: the ones shipped in JSBSim's wheel, each trimmed straight and level
at a cruise condition of its own (`testbed/jsbsim_fleet.py`). The truth is JSBSim's
linearisation at trim (`jsbsim.FGLinearization`): its alpha and q rows in the alpha, q and
elevator columns (per radian of surface: DeCmd's column over the elevator channel's slope at trim,
measured by running the FCS alone) are the 2-state model's alpha' = Z_alpha alpha + (1 + Z_q) q +
Z_de de, q' = M_alpha alpha + M_q q + M_de de, alpha-dot effects folded in. Each aircraft flies a
3211, a doublet and a chirp sized to its own short period (the chirp at least 1.5 deg of surface,
three times detection's smallest input, so that its slow first cycles are not cut into pieces),
with quiet trim before (>= 6 s, 4 times 1/(zeta omega)) and after: at least 9 s or 6 times
1/(zeta omega), and long enough that indicial's record (1.5 s of lead, the input, the quiet after it)
holds 12 lines 1/T across the input's band (where its energy is >= 5 % of the peak: a doublet of unit
u 0.05-0.78/u Hz, so T >= 18 u; a 3211 0-0.49/u Hz, T >= 28 u; above the band floor 2/T), up to a
55 s record (`jsbsim_fleet.quiet_s`). An autopilot's wings-level hold flies every flight (aileron on
bank, its integral and roll rate at the loop rate, placed from the linearisation's L_p and L_da at
1 rad/s, damping 0.8; the flight is refused if the bank strays 5 deg from trim): it acts on the
lateral states only, zero at the trim where the truth is taken (the DHC6 rolls off its trim at
about 1 deg/s without it, and its chirp was rejected at 26 deg of bank). The engines are settled at
the trim's controls before the flight (JSBSim's trim left the DHC6's turboprops spooling down, N1 94.5 ->
60 %, and every quiet trim carried a 1.4 m/s phugoid). The tangent at trim is the truth only where the
aircraft's tables are linear over the maneuver: the DHC6 flies at 128 kt, its trim alpha (1.15 deg)
inside one 2-deg cell of its lift table; at 140 kt (alpha -0.41 deg, on a breakpoint where the slope
changes by 17 %) its fits were 10-118 % off the tangent, amplitude-dependent, and every one flagged
model inadequate. The J3Cub stays at 60 kt (trim alpha -0.85 deg): its propwash pitching-moment table
is zero below alpha -0.57 deg and rises steeply above it (a kink 0.28 deg above the trim, which its
maneuvers cross), its lift table kinks at 0. No trim speed was found that keeps its maneuvers linear:
at 45-47 kt (alpha 2.2 deg) the doublet is still 10 % off; at 56-76 kt (alpha 0 to -3 deg) the clean
doublet's M_alpha is +14 to +33 % and every one of those fits is flagged model inadequate. The study below.

The column "2-state truncation" says how far the truth's own alpha/q block is from the whole
longitudinal linearisation (speed, attitude and engine speed with it) over 0.5-2 omega_sp, where a
2-state fit takes its weight: the largest |H_2 / H_long - 1| of alpha/de and q/de
(`jsbsim_fleet.truncation`). At 1 % or less the tangent's block is the aircraft the log records; the
MD11's short period (0.60 rad/s) lies 7 times above its phugoid, and its block is 5.9 % off the
aircraft: no 2-state fit can match both the truth and its own data there better than that.

The logs: the elevator is the autopilot's servo output, held between its loop ticks, in integer PWM
through SERVOn_MIN/TRIM/MAX/REVERSED/FUNCTION (the channel, range and reversal vary per aircraft),
and the surface moves by the deflection of those whole microseconds; the surface follows the output
10-40 ms later (per aircraft); 25-100 Hz streams (per aircraft); tlogs by pymavlink's MAVLink 2
encoder, DataFlash .bin by the test module's own minimal writer (FMT, PARM, MSG, MODE, IMU, ATT in
centidegrees, AOA, RCOU, ARSP, BARO); both carry the accelerometer (RAW_IMU zacc in mG, IMU AccZ:
JSBSim's load factor at the c.g.), which the fits take as a third output with CLq beside it. Clean: no
noise. Noisy: alpha 0.05 deg, pitch 0.03 deg, q 0.1 deg/s, airspeed 0.2 m/s, the accelerometer 0.1
m/s^2 of sensor noise and a vertical gust of 0.1 deg rms in alpha (first-order, L = 300 m, through
JSBSim's wind).

The fits: `indicial identify LOG --aircraft FILE --json --model steady`, no windows, no settings
(the derivatives are identify's own, `models.steady.derived`, at the maneuver's logged airspeed
and density; the default fit estimates the elevator's delay `tau_de`); and the same with `--fix
tau_de=0` (no timing, the fit before issue 23). Both refine the held elevator's steps (each edge of a
3211 or doublet placed within its log interval from the response, `model/input_steps.py`), and
both take a record on the airspeed's own time where its band stands clear of the phugoid
(`pipeline/speed_time.py`: the derivatives of the record's mean speed while the speed drifts).
Third, the default fit with the residuals weighted by the inverse of their covariance across the
outputs, per maneuver (`[estimator] noise_weighting = "across_outputs"`, `model/weighting.py`; the
default weights each output by its own noise density): the gust moves alpha, q and nz at once,
and on the noisy logs of the heavy aircraft their residuals are 0.8-0.95 coherent. Each such fit is
made per output too, and its shift from that fit joins its error bars (C + d d^T,
`OutputErrorEstimator.with_shift`): the narrower bars alone expose what the model leaves out.
Tolerances of the issue: 5 % clean, 10 % noisy
(tests/independent/test_fleet.py checks a fast subset).

Made by `{command}` ({took:.0f} s on a shared 2-core machine, and the study below).

"""

STUDY_HEAD = """### Study: the J3Cub's M_alpha and the T37 doublet (clean tlogs)

`python -m bench.fleet --study` ({took:.0f} s): one thing changed at a time against the fleet's own
flight: the surface lag and the loop's hold removed (the surface is the logged output), faster
logging, the band's top raised to 4 Hz, the records resampled faster than indicial's 50 Hz, half
the input amplitude, and the linear twin: the same surface history through the truth's own
2-state model (JSBSim's linearisation at trim), logged identically, which leaves only what the
logging, resampling and fit do (no nonlinearity, speed change or unmodelled state; it also bounds
what the J3Cub's overdamped short period, zeta 1.01, costs the fit).

What it shows (as measured at this commit: the held elevator's steps refined from the response,
`model/input_steps.py`, and the accelerometer fitted beside alpha and q, both the default): the linear
twin comes out within 1.4 % (J3Cub 3211 +1.4 / +1.0 / +1.3 %, chirp +0.5 / +0.4 / +0.6 %, T37 doublet
0.0 / +0.1 / 0.0 %; without lag at 200 Hz within 0.3 %), so the logging, resampling and fit add little
beyond that, and what remains against JSBSim is JSBSim's aircraft against the 2-state model. The
J3Cub's chirp M_alpha (-7.8 %) is JSBSim's J3Cub not being linear over the input: its lift and
propwash pitching-moment tables kink at alpha 0 and -0.57 deg, 0.85 and 0.28 deg above the 60 kt
trim (half the amplitude:
+1.6 %); its 3211 is 0.0 / -6.0 / -3.0 % (+1.8 / -4.8 / -1.7 % on the clock, `[records] airspeed_time
= false`: its elevator's moment is that of the propeller-induced dynamic pressure, which does not fall
with the free stream's as the time map assumes; half the amplitude +1.9 / +1.1 / +1.8 %; at 200 Hz,
where the log places the steps itself, the nonlinearity shows, -3.8 / -15.0 / -10.4 %: at 25 Hz the
refined steps take up part of it). The T37 doublet is +4.6 / +3.5 / +4.0 % (half the amplitude +1.9 /
+2.3 / +2.3 %; on alpha and q alone, as
logged, it was +8.6 / +8.8 / +8.6 %: its edges were seen 0, 4.4 and 9.4 ms late on the 100 Hz log,
which one delay cannot take up). The band's top and the records' rate do not move either. With
tau_de = 0 the fits are 7-40 % off: the delay belongs in the fit. (Half the amplitude once raised the
T37 doublet's M_q to +33 %: the generator's surface took the unrounded servo output, a rounding error
of up to half a microsecond per level that no autopilot has; it now follows the integer PWM it logs.)

"""

AMPLITUDE_HEAD = """#### The heavy aircraft's doublets: the amplitude or the model?

The heavy aircraft's doublets, as the fleet flies them, at half the amplitude, and the linear twin
(the default fit's CLde quoted beside them was read off the same flights' fits in session 7; `python -m
bench.speed_lift A320 B747` prints it for the fleet's own flights). The
A320's doublet is its non-linearity: M_q +9.7 % and CLde -110 % (of 0.193) at the fleet's amplitude,
-0.4 % and -3.8 % at half, 0.0 % in the twin; JSBSim's A320 is not linear over a doublet that lifts
its lightly damped (zeta 0.21) short period this far, and its clean fit is flagged model-inadequate
for it. The B747's is not: its derivatives hold within 2.2 % at both amplitudes, and its CLde, -23 %
at both and 0.2 % in the twin, is the lift's own speed term the 2-state model lacks (with `[estimator]
speed_lift` -3.4 %). Seen this way the across-outputs weighting's misses before its error bars held its
shift from the per-output fit (docs/FLEET_COVERAGE.md, 84.2 % of pairs) were these: its narrower error
bars exposed what the model leaves out (the phugoid's lines in the light aircraft's chirps, the speed
term in the heavy ones', the A320's and T37's doublets' amplitude); with the shift, 92.9 %.
"""


if __name__ == "__main__":
    sys.exit(main())
