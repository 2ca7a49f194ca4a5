"""A batch SIGKILLed after 1, half, and all but one of its logs are finished resumes on the
rerun: it skips the finished logs and gives the outputs of a run never killed, with no
temporary file left (``kill_points``; twenty kill points over 32 logs: ``python -m bench kill``)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from indicial.pipeline.cli import main

from testbed import kill_points as kp

N_LOGS = 6
JOBS = 2


@pytest.fixture(scope="session")
def campaign(tmp_path_factory) -> Path:
    return kp.write_campaign(tmp_path_factory.mktemp("kill_campaign"), N_LOGS, seed=500)


@pytest.fixture(scope="session")
def clean(campaign, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("kill_clean") / "out"
    assert main(kp.ensemble_cmd(campaign, out, JOBS)[3:]) == 0
    return out


@pytest.mark.parametrize("k", [1, N_LOGS // 2, N_LOGS - 1], ids=["one", "half", "all_but_one"])
def test_killed_batch_resumes_to_identical_outputs(campaign, clean, tmp_path, k):
    out = tmp_path / "killed"
    cmd = kp.ensemble_cmd(campaign, out, JOBS)
    before = kp.kill_after(cmd, out, k)
    assert k <= len(before) < N_LOGS  # killed inside the batch, past the k-th log
    assert not (out / "results.parquet").exists()
    res = kp.rerun(cmd, out, before, k, N_LOGS)
    need = math.ceil(0.95 * res.at_kill)
    assert res.skipped_said >= need and res.skipped_untouched >= need, res
    assert res.skipped_said <= res.at_kill  # nothing unfinished passed off as done
    assert kp.leftovers(out) == []
    kp.same_outputs(out, clean)


def test_a_rerun_removes_what_a_killed_writer_left(campaign, tmp_path):
    """A SIGKILL inside ``atomic_write_bytes`` or the final swap leaves ``.NAME.PID.tmp`` files and
    a ``.staging-PID`` folder; the next run removes those of dead writers and keeps a live one's."""
    import subprocess
    import sys

    from indicial.ingest.registry import find_logs
    from indicial.model import Aircraft
    from indicial.pipeline.batch import run_batch

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True).stdout.strip()
    out = tmp_path / "out"
    (out / "parts").mkdir(parents=True)
    stale = [out / "parts" / f".abc-123.parquet.{dead}.tmp", out / f".results.parquet.{dead}.tmp"]
    for p in stale:
        p.write_bytes(b"half")
    (out / f".staging-{dead}").mkdir()
    (out / f".staging-{dead}" / "summary.json").write_text("{")
    live = out / "parts" / f".abc-456.json.{os.getpid()}.tmp"  # a run still writing: not ours to remove
    live.write_bytes(b"in progress")
    run_batch(find_logs([campaign])[:1], Aircraft.preset("paper-table3"), out)
    assert kp.leftovers(out) == [str(live.relative_to(out))]
