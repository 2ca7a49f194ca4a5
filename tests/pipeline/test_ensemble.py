"""Ensemble runs: outputs and their contract, resumption, failures, isolation, Dask (kills: test_kill_resume)."""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest
from indicial.ingest.registry import find_logs
from indicial.model import Aircraft
from indicial.pipeline import batch, store
from indicial.pipeline.cli import main
from indicial.pipeline.ensemble import run_ensemble


@pytest.fixture(scope="module")
def aircraft():
    return Aircraft.preset("paper-table3")


@pytest.fixture()
def two_logs(tmp_path, sample_paths):
    d = tmp_path / "logs"
    d.mkdir()
    for p in (sample_paths[1], sample_paths[3]):  # the tlog and the ROS 2 MCAP: the smallest
        shutil.copy(p, d / p.name)
    return d


def _rows(out: Path) -> pd.DataFrame:
    df = pd.read_parquet(out / "results.parquet")
    return df.sort_values(["log", "index", "model"]).reset_index(drop=True)


def test_ensemble_writes_results_summary_and_report(two_logs, tmp_path, aircraft):
    out = tmp_path / "ens"
    result = run_ensemble([two_logs], aircraft, out)
    assert result.n_logs == 2 and result.n_maneuvers == 11 and result.failed == ()
    doc = json.loads((out / "summary.json").read_text())
    s = doc["parameters"]["Cmq"]["unsteady"]
    assert {"mean", "std", "mean_reported_std", "ratio", "ratio_ci", "input_dependence_p"} <= set(s)
    assert s["ratio_ci"][0] <= s["ratio"] <= s["ratio_ci"][1]
    assert set(doc["verdicts"]) >= {"1_scatter_under_similar_conditions", "2_variances_too_optimistic",
                                    "3_input_dependence"}
    assert doc["settings_sha"] == result.settings_sha and doc["n_maneuvers"] == result.n_maneuvers
    df = _rows(out)
    assert len(df) == 22 and set(df["model"]) == {"steady", "unsteady"}
    assert {"log_sha256", "tool_version", "settings_sha"} <= set(df.columns)
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 4 + 11 and "Verdicts" in html  # 4 summary figures, 1 per maneuver
    assert not list(out.rglob("*.tmp"))


def test_rerun_skips_finished_logs(two_logs, tmp_path, aircraft):
    out = tmp_path / "ens"
    run_ensemble([two_logs], aircraft, out)
    first = _rows(out)
    res = batch.run_batch(find_logs([two_logs]), aircraft, out)
    assert all(o.skipped for o in res.outcomes)
    run_ensemble([two_logs], aircraft, out)
    pd.testing.assert_frame_equal(_rows(out), first)


def test_bad_logs_are_listed_and_good_ones_unchanged(two_logs, tmp_path, aircraft, capsys):
    clean = tmp_path / "clean"
    run_ensemble([two_logs], aircraft, clean)
    (two_logs / "garbage.bin").write_bytes(b"\xa3\x95" + os.urandom(300))
    (two_logs / "empty.tlog").write_bytes(b"")
    data = (two_logs / "cruise_b.tlog").read_bytes()
    (two_logs / "cut.ulg").write_bytes(b"not a ulog at all")
    out = tmp_path / "dirty"
    code = main(["ensemble", str(two_logs), "--out", str(out), "--aircraft", "paper-table3"])
    assert code == 3
    doc = json.loads((out / "summary.json").read_text())
    failed = {Path(f["log"]).name: f["reason"] for f in doc["failed"]}
    assert set(failed) == {"garbage.bin", "empty.tlog", "cut.ulg"} and all(failed.values())
    pd.testing.assert_frame_equal(_rows(out), _rows(clean))
    assert data == (two_logs / "cruise_b.tlog").read_bytes()


def test_a_crashing_or_hanging_worker_is_isolated_and_quarantined(two_logs, tmp_path, aircraft, monkeypatch):
    real = batch.identify_log

    def flaky(path, *a, **k):
        if Path(path).name == "cruise_b.tlog":
            os._exit(9)  # a segfaulting C extension, as the worker sees it
        if Path(path).name == "cruise_d.mcap":
            time.sleep(60)
        return real(path, *a, **k)

    monkeypatch.setattr(batch, "identify_log", flaky)
    logs = find_logs([two_logs])
    out = tmp_path / "ens"
    for _attempt in range(store.QUARANTINE_AFTER):
        res = batch.run_batch(logs, aircraft, out, timeout_s=3)
        reasons = {Path(o.path).name: o.reason for o in res.outcomes}
        assert "exit code 9" in reasons["cruise_b.tlog"] and "timed out" in reasons["cruise_d.mcap"]
    res = batch.run_batch(logs, aircraft, out, timeout_s=3)
    assert all("quarantined" in o.reason for o in res.outcomes)


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning", "ignore::UserWarning")
def test_dask_cluster_gives_the_same_results(two_logs, tmp_path, aircraft, monkeypatch):
    """Both logs in one Dask task (a chunk of 2): the scheduler sees one task, the results are the local run's."""
    from distributed import Client, LocalCluster
    from indicial.pipeline import batch

    local = tmp_path / "local"
    run_ensemble([two_logs], aircraft, local)
    submitted: list[int] = []
    real_submit = Client.submit

    def counting(self, fn, *args, **kw):
        submitted.append(len(args[0]))
        return real_submit(self, fn, *args, **kw)

    monkeypatch.setattr(Client, "submit", counting)
    monkeypatch.setattr(batch, "chunk_size", lambda n_tasks, n_threads: 2)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = tmp_path / "dask"
        run_ensemble([two_logs], aircraft, remote, scheduler=cluster.scheduler_address)
    assert submitted == [2]
    pd.testing.assert_frame_equal(_rows(remote), _rows(local))
    # the Dask workers drew the report's per-maneuver figures, as the local workers do
    figures = {p.name: p.read_bytes() for p in (local / "parts").glob("*.png")}
    assert figures and figures == {p.name: p.read_bytes() for p in (remote / "parts").glob("*.png")}


def test_dask_chunks_keep_every_thread_busy_and_stay_small():
    from indicial.pipeline.batch import CHUNKS_PER_THREAD, MAX_CHUNK, chunk_size

    assert chunk_size(0, 4) == 1 and chunk_size(5, 2) == 1  # few logs: one each, every thread gets work
    assert chunk_size(1000, 4) == MAX_CHUNK  # a fleet: the scheduler's share kept small
    for n, threads in ((40, 2), (100, 8), (333, 3)):
        size = chunk_size(n, threads)
        assert 1 <= size <= MAX_CHUNK and -(-n // size) >= min(n, CHUNKS_PER_THREAD * threads)


def test_full_disk_is_reported_and_leaves_nothing_half_written(two_logs, tmp_path, monkeypatch, capsys):
    import errno

    real_replace = os.replace

    def no_space(src, dst):
        if str(dst).endswith(("results.parquet", "summary.json", "report.html")):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", no_space)
    out = tmp_path / "full"
    assert main(["ensemble", str(two_logs), "--out", str(out), "--aircraft", "paper-table3"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # progress lines come before it
    assert last.startswith("indicial ensemble: disk full writing") and "results.parquet" in last
    assert not (out / "results.parquet").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    monkeypatch.setattr(os, "replace", real_replace)
    assert main(["ensemble", str(two_logs), "--out", str(out), "--aircraft", "paper-table3"]) == 0


@pytest.mark.parametrize("name", ["cruise_a.bin", "cruise_b.tlog"])
def test_identify_says_where_a_logs_maneuvers_disagree_as_the_ensemble_of_it_does(name, tmp_path, capsys):
    """identify on a log of several maneuvers runs the ensemble's problem 1 on them: its JSON's
    ``maneuvers_disagree`` is the ensemble's verdict on that one log (cruise_b: the steady model's Cmq,
    the paper's unsteady truth; cruise_a: none), and the text says it in one line only where there is one."""
    from ..conftest import SAMPLES

    log = str(SAMPLES / name)
    assert main(["identify", log, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (said,) = [entry["maneuvers_disagree"] for entry in doc["logs"]]
    (widened,) = [entry["widened"] for entry in doc["logs"]]
    assert main(["ensemble", log, "--out", str(tmp_path / "ens"), "--json"]) == 0
    ens = json.loads(capsys.readouterr().out)
    p1 = ens["verdicts"]["1_scatter_under_similar_conditions"]
    assert said == {m: v["parameters"] for m, v in p1.items() if v["present"]}
    assert bool(said) is (name == "cruise_b.tlog")
    # the factors that widen the error bars are the ensemble's, and those of its results table
    assert widened == {m: {p: max(g.values()) for p, g in per.items() if g}
                       for m, per in ens["verdicts"]["scale_factors"].items() if any(per.values())}
    assert (set(widened.get("steady", {})) >= set(said.get("steady", []))) and all(
        S > 1 for per in widened.values() for S in per.values())
    table = pd.read_parquet(tmp_path / "ens" / "results.parquet")
    for m, per in widened.items():
        rows = table[table["model"] == m]
        for p, S in per.items():
            assert (rows[f"{p}_std_ensemble"] / rows[f"{p}_std_corrected"]).max() == pytest.approx(S)
    assert main(["identify", log]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "the maneuvers disagree" in line]
    assert len(lines) == bool(said) and all(f"{m}: {', '.join(ps)}" in lines[0] for m, ps in said.items())
    assert all(f"{p} x{S:.2g}" in lines[0] for per in widened.values() for p, S in per.items())
