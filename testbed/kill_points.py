"""Killing an ensemble batch where it matters, and checking that the rerun resumes.

Shared by ``test_kill_resume.py`` (three kill points, in ``make test``) and ``bench/kill.py``
(twenty). The batch runs as ``indicial ensemble DIR --out OUT --jobs N`` in its own process
group; the killer polls ``OUT/parts`` until ``k`` logs are finished (a log is finished when
its ``.json`` record, written last, exists) and SIGKILLs the whole group, workers included.
The rerun must then skip the finished logs (counted twice: the rerun's progress lines, and
the finished records' mtimes, which a recomputed log would change) and give the outputs of
a run never killed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
FORMATS = (".tlog", ".bin", ".ulg", ".mcap")
HANG_S = 300.0  # only a hang gets near this: a kill point is reached in seconds
POLL_S = 0.002  # between looks at the parts folder


def write_campaign(folder: Path, n: int, *, seed: int = 0) -> Path:
    """``n`` small logs (one doublet each, the four formats in turn; the last, sorted, three
    maneuvers long so that it finishes last) written by the campaign code; returns their folder."""
    from indicial.synth.campaign import run_campaign

    lines = ['aircraft = "paper-table3"']
    for i in range(n):
        maneuvers = '["doublet", "3211", "doublet"]' if i == n - 1 else '["doublet"]'
        lines += ["[[log]]", f'file = "log{i:03d}{FORMATS[i % len(FORMATS)]}"', f"maneuvers = {maneuvers}",
                  "sigma_w = 0.1", f"seed = {seed + i}"]
    folder.mkdir(parents=True, exist_ok=True)
    toml = folder / "campaign.toml"
    toml.write_text("\n".join(lines) + "\n")
    logs = folder / "logs"
    run_campaign(toml, logs, command="kill_points.write_campaign")
    return logs


def ensemble_cmd(logs: Path, out: Path, jobs: int) -> list[str]:
    return [sys.executable, "-m", "indicial.pipeline.cli", "ensemble", str(logs), "--out", str(out),
            "--jobs", str(jobs), "--aircraft", "paper-table3"]


def finished(out: Path) -> dict[str, int]:
    """The finished logs' records under ``out/parts``: name -> mtime [ns]."""
    parts = out / "parts"
    if not parts.is_dir():
        return {}
    found = {}
    for p in parts.iterdir():
        if p.name.endswith(".json") and not p.name.endswith(".failed.json") and not p.name.startswith("."):
            try:
                found[p.name] = p.stat().st_mtime_ns
            except FileNotFoundError:  # replaced while we looked
                continue
    return found


def _gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def kill_after(cmd: Sequence[str], out: Path, k: int) -> dict[str, int]:
    """Start the batch, SIGKILL its process group once ``k`` logs are finished; the records then."""
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + HANG_S
    try:
        while len(finished(out)) < k:
            if proc.poll() is not None:
                raise AssertionError(f"the batch ended (exit {proc.returncode}) before {k} logs were finished")
            if time.monotonic() > deadline:
                raise AssertionError(f"no {k} finished logs after {HANG_S:.0f} s: a hang")
            time.sleep(POLL_S)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    until = time.monotonic() + 30.0  # the workers die with the group; wait until none can still write
    while not _gone(proc.pid) and time.monotonic() < until:
        time.sleep(POLL_S)
    return finished(out)


@dataclass(frozen=True, kw_only=True)
class Resumed:
    """One kill point: logs finished when killed, and how the rerun treated them."""

    wanted: int  # kill once this many logs are finished
    at_kill: int  # finished when the group was dead
    skipped_said: int  # "done earlier" lines of the rerun
    skipped_untouched: int  # records finished at the kill whose mtime the rerun left alone
    total: int


def rerun(cmd: Sequence[str], out: Path, before: dict[str, int], wanted: int, total: int) -> Resumed:
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    if done.returncode != 0:
        raise AssertionError(f"the rerun failed (exit {done.returncode}): {done.stderr[-2000:]}")
    said = sum(line.endswith(": done earlier") for line in done.stderr.splitlines())
    after = finished(out)
    untouched = sum(after.get(name) == mtime for name, mtime in before.items())
    return Resumed(wanted=wanted, at_kill=len(before), skipped_said=said, skipped_untouched=untouched, total=total)


TIMING_KEYS = frozenset({"elapsed_s", "wall_s", "started", "finished", "duration_s"})


def without_timing(doc: Any) -> Any:
    """A JSON document with timing fields (none today; any added later) dropped at every level."""
    if isinstance(doc, dict):
        return {k: without_timing(v) for k, v in doc.items() if k not in TIMING_KEYS}
    if isinstance(doc, list):
        return [without_timing(v) for v in doc]
    return doc


def leftovers(out: Path) -> list[str]:
    """Temporary files and staging folders anywhere under ``out``."""
    return sorted(str(p.relative_to(out)) for p in out.rglob("*")
                  if p.name.endswith(".tmp") or p.name.startswith(".staging-"))


def same_outputs(out: Path, clean: Path) -> None:
    """results.parquet equal in content and order, summary.json equal but for timing fields."""
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), pd.read_parquet(clean / "results.parquet"))
    a = json.loads((out / "summary.json").read_text())
    b = json.loads((clean / "summary.json").read_text())
    assert without_timing(a) == without_timing(b)
