"""The paper's reproductions: Fig. 2, Table 2 and Table 4.

Choices the paper does not state, and that these reproductions make explicit:

- Frequency grid: 60 points, uniformly spaced from 0.5 to 15 rad/s, covering the short
  period (about 6 rad/s for Table 1, 5 rad/s for Table 3) from well below to well above,
  as a Fourier-transform grid of a maneuver would.
- Weighting: each output by its residual noise density (estimated from the fit's own
  residuals, iterated), so alpha/de and q/de count alike whatever their units.
- Variance: the Cramer-Rao bound M^-1 with that noise density; reported as std and variance.
- l: the presets' values (derived from F, G, H, see the preset notes).

The steady-model shifts depend on l and on the band; ``sensitivity`` reports them.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Final

import numpy as np
from indicial.ingest.signals import FrequencyResponse
from indicial.model import (
    OUTPUTS,
    PAPER_FOUR,
    Aircraft,
    OutputErrorEstimator,
    ResponseBasis,
    evaluate,
    full_parameters,
)

PAPER_TABLES: Mapping[str, Mapping[str, Any]] = {
    "2": {
        "aircraft": "paper-table1",
        "truth": {"CLa_t": 3.883, "Cmq": -18.1, "Cmde": -1.420, "CLde": 0.511},
        "paper": {"steady": {"CLa_t": 3.588, "Cmq": -21.4, "Cmde": -1.419, "CLde": 0.611},
                  "unsteady": {"CLa_t": 3.883, "Cmq": -18.1, "Cmde": -1.420, "CLde": 0.511}},
        "paper_variance": {"steady": {"CLa_t": 0.068, "Cmq": 0.405, "Cmde": 0.004, "CLde": 0.008},
                           "unsteady": {"CLa_t": 0.0, "Cmq": 0.0, "Cmde": 0.0, "CLde": 0.0}},
    },
    "4": {
        "aircraft": "paper-table3",
        "truth": {"CLa_t": 2.98, "Cmq": -18.42, "Cmde": -2.93, "CLde": 0.71},
        "paper": {"steady": {"CLa_t": 2.68, "Cmq": -20.64, "Cmde": -2.93, "CLde": 0.94},
                  "unsteady": {"CLa_t": 2.98, "Cmq": -18.42, "Cmde": -2.93, "CLde": 0.71}},
        "paper_variance": {"steady": {"CLa_t": 0.0115, "Cmq": 2.48, "Cmde": 0.020, "CLde": 0.25},
                           "unsteady": {"CLa_t": 0.0078, "Cmq": 1.36, "Cmde": 0.010, "CLde": 0.12}},
    },
}

DEFAULT_BAND = (0.5, 15.0)  # [rad/s]
N_FREQ = 60


def grid(band: tuple[float, float] = DEFAULT_BAND, n: int = N_FREQ) -> np.ndarray:
    """The reproduction's frequency grid [rad/s]."""
    return np.linspace(band[0], band[1], n)


def extract(aircraft: Aircraft, omega: np.ndarray, *, truth_aircraft: Aircraft | None = None) -> dict[str, Any]:
    """Noise-free unsteady responses of ``truth_aircraft`` fitted with both models of ``aircraft``."""
    truth_ac = truth_aircraft or aircraft
    H = evaluate(ResponseBasis(omega=omega, aircraft=truth_ac), full_parameters(truth_ac, "unsteady")).H
    data = FrequencyResponse(freq_hz=omega / (2 * np.pi), H=H[:, None, :], outputs=OUTPUTS)
    basis = ResponseBasis(omega=omega, aircraft=aircraft)
    out: dict[str, Any] = {}
    for model in ("steady", "unsteady"):
        est = OutputErrorEstimator(aircraft, model=model).fit(data, basis=basis)  # type: ignore[arg-type]
        out[model] = est
    return out


def sensitivity(aircraft: Aircraft) -> dict[str, Any]:
    """Steady-model estimates as l (truth and model alike) and the band change."""
    rows: dict[str, Any] = {"l_m": {}, "band_rad_s": {}}
    for f in (0.9, 1.0, 1.1):
        ac = replace(aircraft, l=aircraft.l * f, l_t=aircraft.l_t * f)
        est = extract(ac, grid())["steady"]
        rows["l_m"][f"{ac.l:.3f}"] = {k: round(v, 4) for k, v in est.params.items()}
    for band in ((0.2, 8.0), (0.5, 15.0), (1.0, 30.0)):
        est = extract(aircraft, grid(band))["steady"]
        rows["band_rad_s"][f"{band[0]}-{band[1]}"] = {k: round(v, 4) for k, v in est.params.items()}
    return rows


def table(number: str) -> dict[str, Any]:
    """Table 2 or 4 as the JSON document of the CLI contract."""
    spec = PAPER_TABLES[number]
    ac = Aircraft.preset(spec["aircraft"])
    fits = extract(ac, grid())
    doc: dict[str, Any] = {"table": number, "truth": dict(spec["truth"]), "paper": spec["paper"],
                           "paper_variance": spec["paper_variance"]}
    for model, est in fits.items():
        doc[model] = {k: {"value": est.params[k], "std": est.std[k], "variance": est.std[k] ** 2}
                      for k in PAPER_FOUR}
        doc[model + "_fit"] = {"converged": est.converged, "iterations": est.iterations, "cost": est.cost,
                               "fit_percent": dict(est.fit_percent)}
    doc["settings"] = {"aircraft": ac.name, "l_m": ac.l, "l_t_m": ac.l_t, "mean_chord_m": ac.mean_chord,
                       "band_rad_s": list(DEFAULT_BAND), "n_freq": N_FREQ, "grid": "uniform",
                       "data": "noise-free unsteady frequency responses alpha/de, q/de (Eq. 22)",
                       "weighting": "per output, by the residual noise density (iterated)",
                       "variance": "Cramer-Rao bound with the residual noise density",
                       "notes": list(ac.notes)}
    doc["sensitivity"] = sensitivity(ac)
    return doc


#: A shift of the "omitted" column smaller than this share of the truth is no shift [-].
NO_SHIFT: Final = 0.005


def shift_direction(truth: float, paper: float, ours: float) -> str:
    """How our quasi-steady value moves from the truth against how the paper's does."""
    def moved(v: float) -> bool:
        return abs(v - truth) >= NO_SHIFT * abs(truth)

    ours_pct = f"{100 * (ours - truth) / abs(truth):+.1f} %"
    if not moved(paper):
        return "no shift, as paper" if not moved(ours) else f"paper: no shift; ours {ours_pct}"
    if not moved(ours):
        return "paper shifts; ours does not"
    return "same as paper" if np.sign(ours - truth) == np.sign(paper - truth) else "OPPOSITE to paper"


def format_table(doc: Mapping[str, Any]) -> str:
    """A text table: truth, paper's columns, ours (std), and the shift's direction."""
    lines = [f"Table {doc['table']}: parameters from unsteady data, fitted without and with unsteady aerodynamics",
             f"{'param':>7} {'truth':>8} | {'paper omit':>10} {'ours omit (std)':>20} | {'paper ret':>9} "
             f"{'ours ret':>10}  direction"]
    for k in PAPER_FOUR:
        t, ps, pu = doc["truth"][k], doc["paper"]["steady"][k], doc["paper"]["unsteady"][k]
        os_, ou = doc["steady"][k], doc["unsteady"][k]
        lines.append(f"{k:>7} {t:8.3f} | {ps:10.3f} {os_['value']:10.3f} ({os_['std']:7.4f}) | {pu:9.3f} "
                     f"{ou['value']:10.4f}  {shift_direction(t, ps, os_['value'])}")
    lines.append("units: every parameter per rad (Cmq per unit of q c/(2U)); std: the Cramer-Rao bound")
    s = doc["settings"]
    lines.append(f"grid {s['band_rad_s'][0]}-{s['band_rad_s'][1]} rad/s, {s['n_freq']} points; l = {s['l_m']:.3f} m"
                 " (derived); variances in the paper's sense are std^2")
    lines.append("sensitivity of the 'omitted' column:")
    for key, rows in doc["sensitivity"].items():
        for label, vals in rows.items():
            lines.append(f"  {key}={label}: " + ", ".join(f"{k} {v:.3f}" for k, v in vals.items()))
    return "\n".join(lines)


def fig2(out_dir: Path, omega: Sequence[float] | None = None) -> tuple[Path, Path]:
    """Fig. 2: |alpha/de|, phase, |q/de|, phase, steady and unsteady, as PNG and CSV."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ac = Aircraft.preset("paper-table1")
    w = np.asarray(omega if omega is not None else np.geomspace(0.1, 30.0, 300))
    basis = ResponseBasis(omega=w, aircraft=ac)
    H = {m: evaluate(basis, full_parameters(ac, m)).H for m in ("steady", "unsteady")}
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, png_path = out_dir / "fig2.csv", out_dir / "fig2.png"
    with csv_path.open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["omega_rad_s"] + [f"{o}_{q}_{m}" for m in H for o in ("alpha", "q")
                                       for q in ("mag", "phase_deg")])
        for i, wi in enumerate(w):
            row = [f"{wi:.6g}"]
            for m in H:
                for j in range(2):
                    row += [f"{abs(H[m][j, i]):.6g}", f"{np.degrees(np.angle(H[m][j, i])):.4f}"]
            wr.writerow(row)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    labels = {"alpha": (r"$|\alpha/\delta_e|$ [-]", r"phase $\alpha/\delta_e$ [deg]"),
              "q": (r"$|q/\delta_e|$ [1/s]", r"phase $q/\delta_e$ [deg]")}
    for j, o in enumerate(("alpha", "q")):
        for m, style in (("steady", "--"), ("unsteady", "-")):
            label = f"unsteady aerodynamics {'omitted' if m == 'steady' else 'included'}"
            axes[0, j].loglog(w, np.abs(H[m][j]), style, label=label)
            axes[1, j].semilogx(w, np.degrees(np.unwrap(np.angle(H[m][j]))), style)
        axes[0, j].set_ylabel(labels[o][0])
        axes[1, j].set_ylabel(labels[o][1])
        axes[1, j].set_xlabel(r"$\omega$ [rad/s]")
        for ax in axes[:, j]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Fig. 2: frequency responses of the Table 1 aircraft "
                 f"(U = {ac.flight.airspeed} m/s, l = {ac.l:.2f} m)")
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)
    plt.close(fig)
    return png_path, csv_path
