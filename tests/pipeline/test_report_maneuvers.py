"""The report's per-maneuver time histories and per-log table, checked against independent routes."""

from __future__ import annotations

import re
import shutil
from dataclasses import replace

import numpy as np
import pytest
from indicial.model import Aircraft, FlightCondition
from indicial.model.inputs import InputDesign, render
from indicial.model.response import ResponseBasis, evaluate, full_parameters
from indicial.model.timesim import steady_state_space
from indicial.pipeline import batch, store
from indicial.pipeline.ensemble import run_ensemble
from indicial.pipeline.history import TimeHistory, fitted_history
from indicial.pipeline.identify import estimator
from indicial.pipeline.settings import Settings
from scipy import signal


@pytest.fixture(scope="module")
def aircraft():
    return Aircraft.preset("paper-table3")


def test_fitted_history_matches_the_state_space_integration(aircraft):
    """The FRF route's time response (with the record's trim added and removed) equals lsim of the state space."""
    dt = 0.005  # fine enough that the two routes (linear hold, band-limited) agree
    t = 100.0 + np.arange(0.0, 12.0, dt)
    de, _ = render(InputDesign(kind="3211", amplitude=0.03, pulse_s=0.4, rise_s=0.1), t, 102.0)
    p = full_parameters(aircraft, "steady")
    _, y, _ = signal.lsim(steady_state_space(aircraft, p), de, t - t[0])
    trim = {"de": -0.02, "alpha": 0.05, "q": 0.0}
    values = {"de": de + trim["de"], "alpha": y[:, 0] + trim["alpha"], "q": y[:, 1] + trim["q"]}
    h = fitted_history(t, values, aircraft, {"steady": p}, trim_mode="endpoints", trim_end_s=0.5, max_samples=10_000)
    assert h.time_s[0] == t[0]
    np.testing.assert_allclose(h.alpha, y[:, 0], atol=2e-5)  # the trim is gone, the response left as it was
    # lsim holds the input linearly between samples, the FRF route band-limits it: 0.2 % apart.
    np.testing.assert_allclose(h.fitted["steady"][0], y[:, 0], atol=2e-3 * np.abs(y[:, 0]).max())
    np.testing.assert_allclose(h.fitted["steady"][1], y[:, 1], atol=2e-3 * np.abs(y[:, 1]).max())
    assert h.fit_rms("steady")[0] < 1e-3 * np.abs(y[:, 0]).max()  # a one-sample shift gives ~5e-2
    thin = fitted_history(t, values, aircraft, {"steady": p}, trim_mode="endpoints", trim_end_s=0.5, max_samples=100)
    assert thin.time_s.size <= 100 and np.isin(thin.time_s, t).all()  # thinned, never interpolated
    back = TimeHistory.from_arrays(thin.arrays("3/history/"), "3/history/")
    assert back is not None and np.array_equal(back.alpha, thin.alpha) and set(back.fitted) == {"steady"}
    assert TimeHistory.from_arrays({}, "3/history/") is None


def test_report_draws_every_maneuver_and_a_row_per_log(tmp_path, sample_paths, aircraft):
    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(sample_paths[1], logs / sample_paths[1].name)  # the tlog: 6 maneuvers
    shutil.copy(sample_paths[1], logs / "z_copy.tlog")  # a duplicate gets a row, no figures
    out = tmp_path / "ens"
    result = run_ensemble([logs], aircraft, out)
    html = (out / "report.html").read_text()
    drawn = re.findall(r'alt="maneuver ([^"]+)"', html)
    assert len(drawn) == result.n_maneuvers == 6
    assert "<td>z_copy.tlog</td><td>-</td><td>0</td>" in html and "duplicate of cruise_b.tlog" in html
    assert re.search(r"<td>cruise_b.tlog</td><td>tlog</td><td>6</td><td>0</td><td>47.5</td>", html)
    assert "per rad" in html and "mean airspeed [m/s]" in html


@pytest.mark.parametrize("speed_lift", [False, True], ids=["default", "speed_lift"])
def test_stored_fit_curves_are_the_fitted_models(tmp_path, sample_paths, aircraft, speed_lift):
    """Y - v (what the figures draw) equals the model evaluated with the estimates (a second route); with the
    lift's speed term taken off (``[estimator] speed_lift``) too, whose second fit sees other transforms."""
    settings = Settings()
    settings = replace(settings, estimator=replace(settings.estimator, speed_lift=speed_lift))
    res = batch.run_batch([sample_paths[1]], aircraft, tmp_path / "b", settings=settings)
    outcome = res.outcomes[0]
    row = outcome.maneuvers[0]
    trace = store.load_trace(res, outcome, int(row["index"]))
    ac = aircraft.with_flight(FlightCondition(airspeed=row["flight"]["airspeed_mps"], rho=row["flight"]["rho_kgm3"]))
    for model, v in trace.residuals.items():
        est = estimator(ac, model, settings)
        p = {**est.base, **{k: d["value"] for k, d in row["models"][model]["params"].items()}}
        H = evaluate(ResponseBasis(omega=trace.omega, aircraft=ac), p).H
        np.testing.assert_allclose((trace.Y - v) / trace.de, H, rtol=1e-6, atol=1e-9)
    assert trace.history is not None and trace.history.time_s.size > 100
    # The time-domain fit is close where the frequency-domain fit is good: within a few noise levels of alpha.
    a_rms, q_rms = trace.history.fit_rms("unsteady")
    assert a_rms < 0.1 * np.abs(trace.history.alpha).max() and q_rms < 0.1 * np.abs(trace.history.q).max()


def test_flagged_fits_are_named_in_the_report(tmp_path, sample_paths, aircraft):
    from indicial.synth.campaign import LogSpec, simulate_log

    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(sample_paths[1], logs / "good.tlog")
    simulate_log(aircraft, LogSpec(file="rough.tlog", maneuvers=("doublet", "doublet"), sigma_w=8.0, seed=3), logs)
    out = tmp_path / "ens"
    result = run_ensemble([logs], aircraft, out)
    flagged = result.to_dict()["flagged_fits"]
    assert flagged["n"] > 0 and flagged["excluded"]
    html = (out / "report.html").read_text()
    section = html.split("<h2>Flagged fits</h2>")[1].split("<h2>")[0]
    assert f"{flagged['n']} fit{'s' * (flagged['n'] != 1)} flagged" in section
    assert "left out of every statistic" in section
    assert section.count("<li>rough.tlog maneuver") == flagged["n"] and "good.tlog" not in section
    rough_row = re.search(r"<td>rough.tlog</td>.*?</tr>", html).group(0)
    assert "flagged fit" in rough_row
    assert "flagged fit" not in re.search(r"<td>good.tlog</td>.*?</tr>", html).group(0)


def _pngs(out) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in (out / "parts").glob("*.png")}


def test_maneuver_figures_are_drawn_in_the_workers(tmp_path, sample_paths, aircraft, monkeypatch):
    """Issue 27 item 4: the workers draw each maneuver's figure, kept beside its part: the same files, byte for
    byte, with one worker and two; the report embeds them, the parent draws none (not on a resumed run either),
    and each is what the parent would have drawn."""
    import base64
    import os

    from indicial.pipeline import report_logs

    logs = tmp_path / "logs"
    logs.mkdir()
    for p in sample_paths[:3]:
        shutil.copy(p, logs / p.name)
    parent, drawn_here = os.getpid(), []
    real = report_logs.maneuver_png

    def counting(*args, **kw):
        if os.getpid() == parent:
            drawn_here.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(report_logs, "maneuver_png", counting)
    one, two = tmp_path / "one", tmp_path / "two"
    result = run_ensemble([logs], aircraft, one, jobs=1)
    run_ensemble([logs], aircraft, two, jobs=2)
    assert drawn_here == []
    figures = _pngs(one)
    assert len(figures) == result.n_maneuvers > 10
    assert figures == _pngs(two)
    assert all(png.startswith(b"\x89PNG\r\n\x1a\n") and png.endswith(b"IEND\xaeB`\x82") for png in figures.values())
    html = (one / "report.html").read_text()
    assert all(base64.b64encode(png).decode() in html for png in figures.values())
    assert len(re.findall(r'alt="maneuver ([^"]+)"', html)) == result.n_maneuvers
    # A resumed run embeds the kept figures without drawing; the report is the same page.
    again = run_ensemble([logs], aircraft, one, jobs=1)
    assert all(o.skipped for o in again.batch.outcomes) and drawn_here == []
    assert (one / "report.html").read_text() == html
    # What the parent would draw from the stored rows and traces, byte for byte.
    df = store.collect_rows(again.batch)
    r = df[df["model"] == "unsteady"].iloc[0]
    outcome = next(o for o in again.batch.outcomes if o.path.endswith(str(r["log"])))
    png = real(df, r, store.load_trace(again.batch, outcome, int(r["index"])))
    assert png == figures[store.part_path(again.batch, outcome, store.figure_suffix(int(r["index"]))).name]


def test_kept_figures_serve_only_the_name_they_were_drawn_for(tmp_path, sample_paths, aircraft):
    """A figure's title names its log: the same content under another name is drawn again, with that name."""
    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(sample_paths[1], logs / "first.tlog")
    out = tmp_path / "ens"
    run_ensemble([logs], aircraft, out)
    (logs / "first.tlog").rename(logs / "second.tlog")
    again = run_ensemble([logs], aircraft, out)
    (o,) = again.batch.outcomes
    assert o.skipped and o.figures_kept == ()
    html = (out / "report.html").read_text()
    assert "maneuver second.tlog #0" in html and "first.tlog" not in html
