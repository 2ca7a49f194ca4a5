"""Kill and resume (issue 17): twenty SIGKILLs of an ``indicial ensemble`` batch of 32 logs.

The campaign: 32 small logs (one doublet each, the four formats in turn; the last three
maneuvers long) written by the campaign code (``testbed/kill_points.write_campaign``)
into ``bench/_data/kill/`` once. One run never killed gives the reference outputs. Then, for
twenty kill points ``k`` spread from 1 to 31 finished logs, a fresh batch (``--jobs 2``) is
SIGKILLed, process group and workers, once ``k`` logs are finished, and rerun. Each row: the
logs finished at the kill, how many the rerun skipped (its progress lines, and the finished
records it left untouched), whether the outputs equal the reference (results.parquet content,
summary.json but for timing fields) and whether a temporary file was left. A point fails when
the rerun skips under 95 % of the finished logs, the outputs differ, or a temporary file is left.

``python -m bench kill``; ``INDICIAL_BENCH_KILL_POINTS`` (default 20) and
``INDICIAL_BENCH_KILL_LOGS`` (default 32) for a shorter run.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import time

from bench import _data
from testbed import kill_points as kp

JOBS = 2


def _campaign(n: int):
    folder = _data.DATA / "kill" / f"n{n}-v{_data.VERSION}"
    logs = folder / "logs"
    if not (logs / "manifest.json").exists():
        shutil.rmtree(folder, ignore_errors=True)
        kp.write_campaign(folder, n, seed=9000)
    return logs


def points(n_points: int, n_logs: int) -> list[int]:
    """``n_points`` kill points from 1 to ``n_logs - 1`` finished logs, evenly spread."""
    if n_points == 1:
        return [1]
    return sorted({round(1 + i * (n_logs - 2) / (n_points - 1)) for i in range(n_points)})


def main() -> None:
    n_points = int(os.environ.get("INDICIAL_BENCH_KILL_POINTS", "20"))
    n_logs = int(os.environ.get("INDICIAL_BENCH_KILL_LOGS", "32"))
    logs = _campaign(n_logs)
    work = _data.DATA / "kill" / "runs"
    shutil.rmtree(work, ignore_errors=True)
    clean = work / "clean"
    t0 = time.perf_counter()
    subprocess.run(kp.ensemble_cmd(logs, clean, JOBS), cwd=kp.ROOT, check=True, capture_output=True)
    print(f"kill: {n_logs} logs, --jobs {JOBS}, reference run {time.perf_counter() - t0:.0f} s; {_data.machine()}")
    print(f"{'k':>4} {'at kill':>8} {'skipped (said)':>15} {'untouched':>10} {'same outputs':>13} {'temp left':>10}")
    failures = []
    for k in points(n_points, n_logs):
        out = work / f"k{k:03d}"
        cmd = kp.ensemble_cmd(logs, out, JOBS)
        before = kp.kill_after(cmd, out, k)
        res = kp.rerun(cmd, out, before, k, n_logs)
        try:
            kp.same_outputs(out, clean)
            same = "yes"
        except AssertionError:
            same = "NO"
        left = kp.leftovers(out)
        need = math.ceil(0.95 * res.at_kill)
        bad = same != "yes" or left or min(res.skipped_said, res.skipped_untouched) < need
        if bad:
            failures.append(k)
        print(f"{k:>4} {res.at_kill:>8} {res.skipped_said:>15} {res.skipped_untouched:>10} {same:>13} "
              f"{len(left):>10}" + ("  FAILED" if bad else ""))
        shutil.rmtree(out)
    print(f"   {len(failures)} of {len(points(n_points, n_logs))} kill points failed"
          + (f": k = {', '.join(map(str, failures))}" if failures else ""))


if __name__ == "__main__":
    main()
