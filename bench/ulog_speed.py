"""`python -m bench.ulog_speed`: `inspect` of a ~20 MB ULog against pyulog's plain parse of the same topics.

The log is one long flight made by the project's ULog writer (``synth.writers.ulog``) with
every topic it can write (``vehicle_angular_velocity`` and ``sensor_combined`` at 200 Hz,
``vehicle_odometry`` at 100 Hz, ...), then, by default (``--writer pyulog``, issue 27: a log
written by other code), parsed whole by pyulog and written again by pyulog's own writer
(``ULog.write_ulog``: its own definitions, padding and record order); ``--writer indicial``
times the project's file itself. Both are made on first use and cached in ``bench/_data/``
(git-ignored). In one run, alternating, best of ``--repeat`` (default 3) for each side:

* baseline: ``pyulog.ULog(path, message_name_filter_list=WANTED)``, the topics canonical
  resolution reads (``ingest.px4.WANTED``), and nothing else;
* ``read``: the ULog adapter's ``read`` (numpy reader; a FlightLog of those topics);
* ``inspect``: ``pipeline.inspection.inspect_log`` (read, canonical channels, file hash,
  resampling, maneuver detection: the whole command less printing);
* as processes: ``indicial inspect FILE`` against ``python -c 'ULog(...)'``, interpreter
  start and imports included on both sides.

Every figure is a ratio against the baseline of the same run; the machine's load (``uptime``)
is printed before and after. Target (issue 27): ``inspect`` at least ``TARGET`` x pyulog's parse,
as a whole command. Where it is missed the bench says what limits it: the phases of one
``inspect_log`` timed without a profiler (read, resampling, detection and, of it, the
classification's multisine window search), what a process adds (start-up: interpreter and imports),
a cProfile of one ``inspect_log`` and one of the whole command (``python -m cProfile -m
indicial.pipeline.cli inspect FILE``).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / "bench" / "_data"
TARGET = 2.0  # issue 27: inspect at least 2x faster than pyulog's parse of the same topics


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except OSError:
        return os.popen("cat /proc/loadavg").read().strip()


def make_log(maneuvers: int = 28, seed: int = 3) -> Path:
    """The benchmark ULog (cached): a ``maneuvers``-maneuver flight, every topic the writer knows."""
    from indicial.synth.px4 import _RATES
    from indicial.synth.writers.ulog import write

    from bench._data import long_flight

    path = CACHE / f"ulog-speed-{maneuvers}m-s{seed}.ulg"
    if path.exists():
        return path
    CACHE.mkdir(parents=True, exist_ok=True)
    print(f"(making {path.name}: {maneuvers} maneuvers, topics {', '.join(_RATES)} ...)", flush=True)
    flight = long_flight("ulog", maneuvers, seed)
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    write(flight, tmp, topics=tuple(_RATES))
    os.replace(tmp, path)
    return path


def pyulog_written(path: Path) -> Path:
    """``path`` parsed whole by pyulog and written again by ``ULog.write_ulog`` (cached beside it)."""
    from pyulog import ULog

    out = path.with_name(f"{path.stem}-pyulog.ulg")
    if out.exists():
        return out
    print(f"(making {out.name}: {path.name} through pyulog's ULog.write_ulog ...)", flush=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}")
    ULog(str(path)).write_ulog(str(tmp))
    os.replace(tmp, out)
    return out


def _best(fn: Callable[[], Any], times: list[float]) -> None:
    t = time.perf_counter()
    fn()
    times.append(time.perf_counter() - t)


def _process(cmd: list[str]) -> float:
    """Wall time [s] of ``cmd``; NaN (and its error printed) when it fails."""
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        print(f"  ({cmd[2] if len(cmd) > 2 else cmd[0]} failed: {proc.stderr.strip().splitlines()[-1:]})")
        return float("nan")
    return time.perf_counter() - t


def wrapped_labels() -> list[tuple[str, str, str]]:
    """(module, name, label) of what ``phases`` times, in the order it prints them (inner after outer)."""
    return [("extract", "open_log", "read"), ("extract", "resample", "resampling"),
            ("extract", "detect_maneuvers", "detection"), ("maneuvers", "classify_input", "  of it classify_input"),
            ("classify", "_is_multisine", "    of it the multisine window search")]


def phases(path: Path, aircraft: Any, repeat: int) -> tuple[float, dict[str, float]]:
    """One ``inspect_log`` [s] and its phases [s], the fastest of ``repeat``, no profiler: the names
    ``extract_log`` calls are wrapped to add up their time (and put back)."""
    import indicial.ingest.signals.classify as classify
    import indicial.ingest.signals.maneuvers as maneuvers
    import indicial.pipeline.extract as extract
    from indicial.pipeline.inspection import inspect_log

    spent: dict[str, float] = {}
    wrapped = [(mod, name, label) for (mod_name, name, label), mod in
               zip(wrapped_labels(), (extract, extract, extract, maneuvers, classify))]
    assert [m.__name__.rsplit(".", 1)[-1] for m, _, _ in wrapped] == [m for m, _, _ in wrapped_labels()]
    originals = [(mod, name, getattr(mod, name)) for mod, name, _ in wrapped]

    def timed(fn: Callable[..., Any], label: str) -> Callable[..., Any]:
        def run(*a: Any, **kw: Any) -> Any:
            t = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t
        return run

    for (mod, name, label), (_, _, fn) in zip(wrapped, originals):
        setattr(mod, name, timed(fn, label))
    best: tuple[float, dict[str, float]] | None = None
    try:
        for _ in range(repeat):
            spent.clear()
            t = time.perf_counter()
            inspect_log(path, aircraft)
            total = time.perf_counter() - t
            if best is None or total < best[0]:
                best = (total, dict(spent))
    finally:
        for mod, name, fn in originals:
            setattr(mod, name, fn)
    assert best is not None
    return best


def _profile_lines(stats: pstats.Stats, order: str, n: int) -> list[str]:
    out = io.StringIO()
    stats.stream = out  # type: ignore[attr-defined]
    stats.sort_stats(order).print_stats(n)
    body = out.getvalue()
    return ["    " + line for line in body[body.find("ncalls"):].splitlines() if line.strip()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.ulog_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each side; the best counts (default 3)")
    ap.add_argument("--maneuvers", type=int, default=28, help="flight length (default 28: about 20 MB)")
    ap.add_argument("--writer", choices=("pyulog", "indicial"), default="pyulog",
                    help="whose writer wrote the timed file (default pyulog: rewritten by ULog.write_ulog)")
    ap.add_argument("--no-process", action="store_true", help="skip the timings as separate processes")
    ap.add_argument("--no-profile", action="store_true", help="skip the cProfile of inspect")
    args = ap.parse_args(argv)

    import warnings

    from indicial.ingest.formats.ulog import ADAPTER
    from indicial.ingest.px4 import WANTED
    from indicial.model import Aircraft
    from indicial.pipeline.inspection import inspect_log
    from pyulog import ULog

    path = make_log(args.maneuvers)
    path = pyulog_written(path) if args.writer == "pyulog" else path
    mb = path.stat().st_size / 1e6
    aircraft = Aircraft.preset("paper-table3")
    load_before = _uptime()
    warnings.simplefilter("ignore")
    inspect_log(path, aircraft)  # warm: imports, page cache
    sides: dict[str, Callable[[], Any]] = {
        "pyulog parse (baseline)": lambda: ULog(str(path), message_name_filter_list=list(WANTED)),
        "read (numpy reader)": lambda: ADAPTER.read(path),
        "inspect (in process)": lambda: inspect_log(path, aircraft),
    }
    times: dict[str, list[float]] = {k: [] for k in sides}
    for _ in range(args.repeat):  # alternate, so that a burst of load hits every side alike
        for name, fn in sides.items():
            _best(fn, times[name])
    procs: dict[str, list[float]] = {}
    if not args.no_process:
        py = sys.executable
        cmds = {"pyulog parse as a process (baseline)": [py, "-c", "import sys; from pyulog import ULog; "
                f"ULog(sys.argv[1], message_name_filter_list={list(WANTED)!r})", str(path)],
                "indicial inspect as a process": [py, "-m", "indicial.pipeline.cli", "inspect", str(path)]}
        procs = {k: [] for k in cmds}
        for _ in range(args.repeat):
            for name, cmd in cmds.items():
                procs[name].append(_process(cmd))
    load_after = _uptime()

    base = min(times["pyulog parse (baseline)"])
    print(f"ulog_speed: {path.name} ({mb:.1f} MB, written by {args.writer}), topics {len(WANTED)} (ingest.px4.WANTED); "
          f"best of {args.repeat}; Python {sys.version.split()[0]}, {os.cpu_count()} cores")
    print(f"  load before: {load_before}")
    print(f"  {'side':40s} {'best s':>8s} {'MB/s':>8s} {'pyulog/side':>12s}   all runs [s]")
    for name, ts in times.items():
        b = min(ts)
        print(f"  {name:40s} {b:8.3f} {mb / b:8.1f} {base / b:11.2f}x   {', '.join(f'{t:.3f}' for t in ts)}")
    if procs:
        pbase = min(procs["pyulog parse as a process (baseline)"])
        for name, ts in procs.items():
            b = min(ts) if all(t == t for t in ts) else float("nan")
            print(f"  {name:40s} {b:8.3f} {mb / b:8.1f} {pbase / b:11.2f}x   {', '.join(f'{t:.3f}' for t in ts)}")
    ratio = base / min(times["inspect (in process)"])
    verdict = f"in process {ratio:.2f}x {'met' if ratio >= TARGET else 'NOT met'}"
    if procs:
        pratio = min(procs["pyulog parse as a process (baseline)"]) / min(procs["indicial inspect as a process"])
        verdict += f"; as processes (the whole command) {pratio:.2f}x {'met' if pratio >= TARGET else 'NOT met'}"
    print(f"  target (issue 27): inspect >= {TARGET:g}x pyulog's parse of the same topics: {verdict}")
    print(f"  load after:  {load_after}")
    total, spent = phases(path, aircraft, args.repeat)
    listed = sum(v for k, v in spent.items() if not k.startswith(" "))
    print(f"  what limits it: one inspect_log {total * 1e3:.0f} ms (best of {args.repeat}, no profiler; pyulog's "
          f"parse {base * 1e3:.0f} ms; {TARGET:g}x needs {base / TARGET * 1e3:.0f} ms) [ms]:")
    ordered = [(label, spent[label]) for _, _, label in wrapped_labels() if label in spent]
    for k, v in [*ordered, ("the rest (channels, usable spans, records, listing)", total - listed)]:
        print(f"    {k:<52s} {v * 1e3:7.1f}  {v / total:5.0%}")
    if procs:
        extra = min(procs["indicial inspect as a process"]) - min(times["inspect (in process)"])
        print(f"    a process adds {extra * 1e3:.0f} ms: the interpreter and the imports (numpy, scipy.ndimage for the "
              "detection's running median, scipy.special, the format library; `python -m bench startup`)")
    if not args.no_profile:
        prof = cProfile.Profile()
        prof.enable()
        inspect_log(path, aircraft)
        prof.disable()
        print("  cProfile of one inspect_log (internal time):")
        print("\n".join(_profile_lines(pstats.Stats(prof).strip_dirs(), "tottime", 20)))
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "inspect.prof"
            subprocess.run([sys.executable, "-m", "cProfile", "-o", str(out), "-m", "indicial.pipeline.cli", "inspect",
                            str(path)], cwd=ROOT, capture_output=True, check=True)
            whole = pstats.Stats(str(out)).strip_dirs()
        imports = max((v[3] for k, v in whole.stats.items() if k[2] == "_find_and_load"), default=0.0)  # type: ignore[attr-defined]
        print(f"  cProfile of the whole command (python -m cProfile -m indicial.pipeline.cli inspect FILE): "
              f"{whole.total_tt:.2f} s, of which imports {imports:.2f} s (cumulative time):")  # type: ignore[attr-defined]
        print("\n".join(_profile_lines(whole, "cumulative", 25)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
