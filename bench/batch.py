"""Batch benchmarks (issue: ensemble throughput).

The work: the five sample logs plus ``INDICIAL_BENCH_BATCH_COPIES`` (default 5) re-simulations
of their campaign with other seeds (``bench._data.campaign_copies``: distinct contents, so
``run_batch``'s content-hash resume skips nothing), each run into a fresh output folder. The
suite runs in a process of its own (``python -m bench.batch``), as ``indicial ensemble`` would.

1. Throughput in maneuvers per second through ``pipeline.batch.run_batch``: ``jobs=1`` (the
   baseline), ``jobs=2``, and a Dask ``LocalCluster(n_workers=2, threads_per_worker=1,
   processes=True)`` given to ``run_batch`` by its scheduler address. The cluster's start and
   its workers' first imports (a warm-up batch of the tiny log) are timed apart, not in its
   throughput.
   Then ``jobs=1`` and ``jobs=2`` again after this process has identified one log of every
   format: ``run_batch`` forks one process per task, and a task whose format library the
   parent never imported imports it itself; the difference is that cost. Last, the plain
   loop ``identify_log(p)`` over the same logs in this process: what isolation, hashing and
   writing the parts cost in all.
2. Fixed cost per task: a batch of one tiny log (one doublet) against ``identify_log`` of the
   same log in this process (median of 5; the difference is forking or shipping the task,
   hashing the file, and writing its Parquet and JSON parts).
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench import _data

REPEAT = 3  # runs of each whole batch


def copies() -> int:
    raw = os.environ.get("INDICIAL_BENCH_BATCH_COPIES", "5")
    try:
        n = int(raw)
    except ValueError:
        raise SystemExit(f"INDICIAL_BENCH_BATCH_COPIES={raw!r} is not a whole number") from None
    return max(0, n)


def one_batch(paths: Sequence[Path], ac: Any, **kw: Any) -> tuple[float, int, int]:
    """(wall seconds, maneuvers identified, failed logs) of one run_batch into a fresh folder."""
    from indicial.pipeline.batch import run_batch

    with tempfile.TemporaryDirectory(prefix="indicial-bench-") as out:
        t0 = time.perf_counter()
        res = run_batch(list(paths), ac, Path(out), **kw)
        wall = time.perf_counter() - t0
    if any(o.skipped for o in res.outcomes):
        raise RuntimeError("run_batch skipped logs in a fresh folder")
    return wall, sum(len(o.maneuvers) for o in res.outcomes if o.ok), len(res.failed)


def median(fn: Callable[[], float], repeat: int) -> float:
    return float(np.median([fn() for _ in range(repeat)]))


def batches(paths: Sequence[Path], ac: Any, repeat: int = REPEAT, **kw: Any) -> tuple[float, int, int]:
    """``one_batch`` ``repeat`` times: the median wall time, maneuvers and failures of the runs."""
    runs = [one_batch(paths, ac, **kw) for _ in range(repeat)]
    if len({(m, f) for _, m, f in runs}) != 1:
        raise RuntimeError(f"run_batch gave different results on the same logs: {runs}")
    return float(np.median([w for w, _, _ in runs])), runs[0][1], runs[0][2]


def main() -> None:
    """Measure in a fresh process (as ``indicial ensemble`` runs): ``run_batch`` forks its tasks
    from the calling process, and forking the bench's own process after other suites have
    grown its heap would tax every task with copying that heap's page tables."""
    sys.stdout.flush()
    subprocess.run([sys.executable, "-m", "bench.batch"], cwd=_data.ROOT, check=True)


def here() -> None:
    with _data.OtherLoad() as load:
        _main()
    print(f"   ({load.text})")


def _main() -> None:
    from indicial.pipeline.identify import identify_log

    ac = _data.aircraft()
    n_copies = copies()
    paths = _data.sample_logs() + _data.campaign_copies(n_copies)
    tiny = _data.tiny_log()
    mb = sum(p.stat().st_size for p in paths) / 1e6
    print(f"batch: {len(paths)} logs ({mb:.0f} MB; sample_logs/ + {n_copies} re-seeded copies of its campaign, "
          f"INDICIAL_BENCH_BATCH_COPIES); {_data.machine()}")
    one_batch([tiny], ac, jobs=1)  # the parent's first imports (pandas, pyarrow), not timed
    identify_log(tiny, ac)
    results: dict[str, tuple[float, int, int]] = {}
    results["jobs=1"] = batches(paths, ac, jobs=1)
    results["jobs=2"] = batches(paths, ac, jobs=2)
    t_in = median(lambda: _timed(lambda: identify_log(tiny, ac)), 5)
    t_local = median(lambda: one_batch([tiny], ac, jobs=1)[0], 5)

    from distributed import LocalCluster

    t0 = time.perf_counter()
    # silence_logs: a worker's heartbeat racing the cluster's close logs a harmless traceback; a
    # failed task is still counted (the "failed" column)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.CRITICAL) as cluster:
        t_start = time.perf_counter() - t0
        address = cluster.scheduler_address
        t_warm = one_batch([tiny], ac, scheduler=address)[0]
        t_dask_one = median(lambda: one_batch([tiny], ac, scheduler=address)[0], 5)
        results["dask 2 workers"] = batches(paths, ac, scheduler=address)
    for sample in _data.sample_logs():  # every adapter and its library imported in this process
        identify_log(sample, ac)
    loop = [_timed(lambda: [identify_log(p, ac) for p in paths]) for _ in range(REPEAT)]
    results["plain loop"] = (float(np.median(loop)), results["jobs=1"][1], 0)
    results["jobs=1 preimport"] = batches(paths, ac, jobs=1)
    results["jobs=2 preimport"] = batches(paths, ac, jobs=2)
    base = results["jobs=1"]
    print(f"1. throughput [maneuvers/s] through run_batch (median of {REPEAT} runs); baseline = jobs=1")
    print(f"   {'runner':<16} {'logs':>5} {'maneuvers':>10} {'failed':>7} {'wall s':>8} {'man./s':>8} "
          f"{'vs jobs=1':>10}")
    for name, (wall, man, failed) in results.items():
        print(f"   {name:<16} {len(paths):5d} {man:10d} {failed:7d} {wall:8.2f} {man / wall:8.1f} "
              f"{(man / wall) / (base[1] / base[0]):9.2f}x")
    print(f"   (Dask LocalCluster start {t_start:.1f} s and first batch {t_warm:.1f} s, not in its throughput; "
          "preimport: the same after this process has read every format once, so that the forked tasks "
          "inherit the format libraries instead of importing them; plain loop: identify_log on every log in "
          "this process, no isolation, no parts written)")
    print("2. fixed cost of one task: a batch of one tiny log against identify_log in this process [ms, median of 5]")
    print(f"   {'runner':<16} {'batch':>8} {'in-process':>11} {'overhead':>9} {'batch/in-process':>17}")
    for name, t in (("jobs=1", t_local), ("dask 2 workers", t_dask_one)):
        print(f"   {name:<16} {t * 1e3:8.1f} {t_in * 1e3:11.1f} {(t - t_in) * 1e3:9.1f} {t / t_in:16.2f}x")


def _timed(fn: Callable[[], Any]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    here()
