"""Campaign benchmark (issue 15.4): many small logs through ``indicial ensemble``.

The logs: ``INDICIAL_BENCH_CAMPAIGN`` (default 1,000) small flights of one maneuver each,
made once by the project's own simulator and writers (``synth.campaign.simulate_log``) and
cached in ``bench/_data/campaign-small/`` (git-ignored): the formats in turn (``.bin``,
``.tlog``, ``.ulg``, MCAP ROS 2, MCAP JSON), the four input types in turn, seed = index.

Each run is the whole command, ``indicial ensemble FOLDER --out FRESH``, in a process of its
own (``python -m bench.campaign --child ...`` calls the CLI's ``main``; its own peak resident
set, ``VmHWM``, is the parent's peak: the workers are other processes), for 10, 100 and
N logs (the first 10, 100, N of the same set):

* ``--jobs 1`` (the baseline), ``--jobs 2``;
* ``--scheduler`` of a Dask ``LocalCluster(n_workers=2, threads_per_worker=1)`` started here
  (its start and a warm-up batch are timed apart).

Reported: maneuvers per second, the ratio to ``--jobs 1`` on the same logs, the per-log cost
(the slope of wall time against the number of logs, 100 -> N) and what of it is fixed (the
slope less ``identify_log`` of the same logs in one process), the parent's peak memory,
the growth 10 -> 100 -> N (per-log time at each size: flat is linear), and a Dask cluster of
M machines estimated as ``min(M * w / t_task, c / t_sched)``: ``t_task`` the per-log cost a
worker measured here, ``t_sched`` the scheduler's per-task cost measured with empty tasks, and ``c``
the logs one Dask task carries (``pipeline.batch.chunk_size`` for a fleet of ``FLEET_LOGS``). The
scheduler's share of the Dask run (its tasks x ``t_sched`` over the batch phase) is printed, and
how busy the estimate keeps the scheduler.

The machine's load (``/proc/loadavg``) is printed with every row: other processes share it.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from indicial.pipeline.batch import chunk_size

from bench import _data

FORMATS: tuple[tuple[str, dict[str, Any]], ...] = (
    (".bin", {}), (".tlog", {}), (".ulg", {}), (".mcap", {"encoding": "ros2"}), (".mcap", {"encoding": "json"}))
FOLDER = _data.DATA / "campaign-small"
SIZES = (10, 100)
#: The fleet the cluster estimate is for [logs].
FLEET_LOGS = 100_000


def campaign_size() -> int:
    raw = os.environ.get("INDICIAL_BENCH_CAMPAIGN", "1000")
    try:
        n = int(raw)
    except ValueError:
        raise SystemExit(f"INDICIAL_BENCH_CAMPAIGN={raw!r} is not a whole number") from None
    if n < 20:
        raise SystemExit(f"INDICIAL_BENCH_CAMPAIGN={raw!r}: at least 20 logs (two sizes for the slope)")
    return n


def load() -> str:
    """The 1, 5 and 15 minute load averages (other agents share this machine)."""
    try:
        return "load " + " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "load unknown"


def _spec(i: int) -> tuple[Any, Path]:
    from indicial.synth.campaign import LogSpec

    suffix, options = FORMATS[i % len(FORMATS)]
    kind = _data.KINDS[(i // len(FORMATS)) % len(_data.KINDS)]
    name = f"log{i:04d}{'_json' if options.get('encoding') == 'json' else ''}{suffix}"
    spec = LogSpec(file=name, maneuvers=(kind,), effects={"unsteady": 1.0}, sigma_w=0.1, seed=10_000 + i,
                   options=dict(options))
    return spec, FOLDER / name


def _params(spec: Any) -> dict[str, Any]:
    return {"version": _data.VERSION, "file": spec.file, "maneuvers": list(spec.maneuvers), "seed": spec.seed,
            "options": dict(spec.options)}


def _make(i: int) -> None:
    from indicial.synth.campaign import simulate_log

    spec, path = _spec(i)
    simulate_log(_data.aircraft(), spec, path.parent)
    _data._record(path, _params(spec))


def logs(n: int) -> list[Path]:
    """The first ``n`` campaign logs, made where missing (two processes)."""
    missing = [i for i in range(n) if not _data._cached(_spec(i)[1], _params(_spec(i)[0]))]
    if missing:
        from multiprocessing import get_context

        t0 = time.perf_counter()
        print(f"   (making {len(missing)} campaign logs in {FOLDER} ...)", file=sys.stderr, flush=True)
        FOLDER.mkdir(parents=True, exist_ok=True)
        with get_context("fork").Pool(2) as pool:
            pool.map(_make, missing, chunksize=8)
        print(f"   (made in {time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    return [_spec(i)[1] for i in range(n)]


def child(out: str, args: Sequence[str]) -> dict[str, Any]:
    """In this fresh process: ``indicial ensemble ARGS --out OUT``; wall time and own peak."""
    from indicial.pipeline import ensemble as _ensemble
    from indicial.pipeline.cli import main

    phases = {"batch": 0.0, "report": 0.0}

    def timed(name: str, fn: Any) -> Any:
        def run(*a: Any, **kw: Any) -> Any:
            t = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                phases[name] += time.perf_counter() - t
        return run

    # the phases of run_ensemble, timed by wrapping the names it calls (nothing else changes)
    _ensemble.run_batch = timed("batch", _ensemble.run_batch)  # type: ignore[assignment]
    _ensemble.render_report = timed("report", _ensemble.render_report)  # type: ignore[assignment]
    t0 = time.perf_counter()
    rc = main(["ensemble", *args, "--out", out])
    wall = time.perf_counter() - t0
    peak = 0
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            peak = int(line.split()[1]) * 1024
    return {"rc": rc, "wall": wall, "peak": peak, **phases}


def ensemble(paths: Sequence[Path], *extra: str) -> dict[str, Any]:
    """One ``indicial ensemble`` of ``paths`` (given as a folder of links) in a fresh process."""
    with tempfile.TemporaryDirectory(prefix="indicial-campaign-") as tmp:
        folder = Path(tmp) / "logs"
        folder.mkdir()
        for p in paths:
            (folder / p.name).symlink_to(p)
        out = Path(tmp) / "out"
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "bench.campaign", "--child", str(out), str(folder), *extra],
                              cwd=_data.ROOT, capture_output=True, text=True, check=False)
        total = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"indicial ensemble {' '.join(extra)} failed:\n{proc.stderr[-2000:]}")
        rec = json.loads(proc.stdout.strip().splitlines()[-1])
        summary = json.loads((out / "summary.json").read_text())
    return {**rec, "total": total, "maneuvers": summary["n_maneuvers"], "logs": summary["n_logs"],
            "failed": len(summary["failed"]), "load": load()}


def in_process(paths: Sequence[Path]) -> float:
    """Seconds per log of ``identify_log`` in this process (no isolation, nothing written)."""
    from indicial.pipeline.identify import identify_log

    ac = _data.aircraft()
    for p in paths[:5]:  # every format's imports
        identify_log(p, ac)
    t0 = time.perf_counter()
    for p in paths:
        identify_log(p, ac)
    return (time.perf_counter() - t0) / len(paths)


def _noop(i: int) -> int:
    return i


def scheduler_overhead(client: Any, n: int = 2000) -> float:
    """Seconds per empty task through the Dask scheduler (submit, run, gather)."""
    client.gather(client.map(_noop, range(50), pure=False))  # warm
    t0 = time.perf_counter()
    client.gather(client.map(_noop, range(n), pure=False))
    return (time.perf_counter() - t0) / n


def main() -> None:
    sys.stdout.flush()
    subprocess.run([sys.executable, "-m", "bench.campaign"], cwd=_data.ROOT, check=True)


def here() -> None:
    with _data.OtherLoad() as other:
        _main()
    print(f"   ({other.text})")


def _row(label: str, n: int, r: dict[str, Any], base: dict[str, Any] | None) -> str:
    rate, batch_rate = r["maneuvers"] / r["wall"], r["maneuvers"] / r["batch"]
    ratio = "" if base is None else f"{rate / (base['maneuvers'] / base['wall']):6.2f}x"
    batch_ratio = "" if base is None else f"{batch_rate / (base['maneuvers'] / base['batch']):6.2f}x"
    return (f"   {label:<16} {n:5d} {r['maneuvers']:6d} {r['failed']:4d} {r['wall']:8.1f} {r['wall'] / n * 1e3:9.1f} "
            f"{rate:8.1f} {ratio:>8} {r['batch']:8.1f} {batch_rate:8.1f} {batch_ratio:>8} {r['report']:8.1f} "
            f"{r['peak'] / 1e6:8.0f}   {r['load']}")


def _main() -> None:
    from distributed import Client, LocalCluster

    n = campaign_size()
    sizes = tuple(s for s in SIZES if s < n) + (n,)
    every = logs(n + 10)
    paths, spare = every[:n], every[n:]  # spare: the Dask workers' warm-up, none of the timed logs
    mb = sum(p.stat().st_size for p in paths) / 1e6
    print(f"campaign: {n} small logs of one maneuver ({mb:.0f} MB, 5 formats in turn; INDICIAL_BENCH_CAMPAIGN) "
          f"through `indicial ensemble`, each run a fresh process and --out; {_data.machine()}; {load()}")
    runs: dict[tuple[str, int], dict[str, Any]] = {}
    ensemble(spare[:5])  # the page cache and .pyc files, not timed
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        address = cluster.scheduler_address
        t0 = time.perf_counter()
        ensemble(spare, "--scheduler", address)  # the workers' imports
        t_warm = time.perf_counter() - t0
        t_sched = scheduler_overhead(client)
        for size in sizes:  # the largest last: on a shared machine the small ones come back first
            runs["--jobs 1", size] = ensemble(paths[:size], "--jobs", "1")
            runs["--jobs 2", size] = ensemble(paths[:size], "--jobs", "2")
            runs["dask 2 workers", size] = ensemble(paths[:size], "--scheduler", address)
            print(f"   ({size} logs done; {load()})", file=sys.stderr, flush=True)
    per_log_in = in_process(paths[:min(n, 100)])
    print("1. throughput [maneuvers/s] of the whole command (wall) and of its batch phase (run_batch: read, "
          "detect, fit every log, and draw the report's per-maneuver figures of the first logs, in the workers); "
          "report = render_report (in the parent: the summary figures, the typical maneuver's, the page); "
          "baseline = --jobs 1 on the same logs; peak = the ensemble process's own VmHWM")
    print(f"   {'runner':<16} {'logs':>5} {'man.':>6} {'fail':>4} {'wall s':>8} {'ms / log':>9} {'man./s':>8} "
          f"{'vs jobs=1':>8} {'batch s':>8} {'man./s':>8} {'vs jobs=1':>8} {'report s':>8} {'peak MB':>8}"
          "   load (1, 5, 15 min)")
    for size in sizes:
        for label in ("--jobs 1", "--jobs 2", "dask 2 workers"):
            print(_row(label, size, runs[label, size], None if label == "--jobs 1" else runs["--jobs 1", size]))
    lo, hi = sizes[-2], sizes[-1]
    print(f"2. cost per log: slope of the time from {lo} to {hi} logs, whole command and batch phase; fixed = "
          f"the batch slope x workers less identify_log in one process ({per_log_in * 1e3:.1f} ms per log, the "
          f"first {min(n, 100)} logs); start = the whole command's intercept")
    print(f"   {'runner':<16} {'ms / log':>9} {'batch ms':>9} {'fixed ms':>9} {'start s':>8}   growth: ms per log "
          "(whole command) at " + " -> ".join(str(s) for s in sizes))
    slopes = {}
    for label in ("--jobs 1", "--jobs 2", "dask 2 workers"):
        a, b = runs[label, lo], runs[label, hi]
        slope = (b["wall"] - a["wall"]) / (hi - lo)
        slopes[label] = (b["batch"] - a["batch"]) / (hi - lo)
        start = a["wall"] - slope * lo
        workers = 1 if label == "--jobs 1" else 2
        growth = " -> ".join(f"{runs[label, s]['wall'] / s * 1e3:.1f}" for s in sizes)
        print(f"   {label:<16} {slope * 1e3:9.1f} {slopes[label] * 1e3:9.1f} "
              f"{(slopes[label] * workers - per_log_in) * 1e3:9.1f} {start:8.1f}   {growth}")
    tasks = -(-n // chunk_size(n, 2))
    dask_batch = runs["dask 2 workers", n]["batch"]
    print(f"   scheduler's share of the Dask run of {n} logs: {tasks} tasks of {chunk_size(n, 2)} logs (chunk_size for "
          f"2 worker threads) x t_sched {t_sched * 1e3:.2f} ms = {tasks * t_sched:.2f} s of its {dask_batch:.1f} s "
          f"batch phase ({tasks * t_sched / dask_batch:.1%}; one log per task: {n * t_sched / dask_batch:.1%})")
    t_task = slopes["dask 2 workers"] * 2  # what one worker spends per log
    print(f"3. a Dask cluster of M machines (w workers each) on {FLEET_LOGS:,} logs: min(M * w / t_task, c / t_sched) "
          f"logs/s, with t_task = {t_task * 1e3:.1f} ms per log per worker (measured: 2 x the 2-worker batch slope), "
          f"t_sched = {t_sched * 1e3:.2f} ms per task (2,000 empty tasks through this scheduler) and c the logs per "
          "task (pipeline.batch.chunk_size); ESTIMATE, not measured")
    man_per_log = runs["--jobs 1", n]["maneuvers"] / n
    for machines, w in ((1, 2), (4, 2), (16, 16), (64, 16), (256, 16)):
        c = chunk_size(FLEET_LOGS, machines * w)
        rate = min(machines * w / t_task, c / t_sched)
        bound = "scheduler-bound" if rate == c / t_sched else "worker-bound"
        print(f"   M = {machines:4d}, w = {w:3d}, c = {c:2d}: {rate:9.0f} logs/s, "
              f"{rate * man_per_log:9.0f} maneuvers/s, scheduler busy {rate * t_sched / c:4.0%}  ({bound})")
    print(f"   (Dask: cluster warm-up batch of 10 logs {t_warm:.1f} s, not in the rows; {load()})")


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--child":
        print(json.dumps(child(sys.argv[2], sys.argv[3:])))
    else:
        here()
