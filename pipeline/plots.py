"""Figures of the reports, each a function returning PNG bytes."""

from __future__ import annotations

import functools
import io
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from indicial.model.response import PARAMETERS

from . import schema

MODEL_COLORS = {"steady": "tab:red", "unsteady": "tab:blue"}
MODEL_LABELS = {"steady": "quasi-steady", "unsteady": "unsteady (indicial)"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@functools.cache
def _charmap(font_file: str) -> frozenset[int]:
    from matplotlib.ft2font import FT2Font

    return frozenset(FT2Font(font_file).get_charmap())


def _drawable(fig: Any) -> None:
    """Every character the figure's fonts lack (a log named in Chinese or Cyrillic, an emoji) drawn as "?",
    instead of an empty box and a "Glyph missing from font" warning per character."""
    from matplotlib.font_manager import findfont
    from matplotlib.text import Text

    for t in fig.findobj(Text):
        text = t.get_text()
        if not text or text.isascii():
            continue
        have = _charmap(findfont(t.get_fontproperties()))
        fixed = "".join(c if ord(c) in have or c in "\n$" else "?" for c in text)
        if fixed != text:
            t.set_text(fixed)


def _png(fig: Any, dpi: int = 110) -> bytes:
    buf = io.BytesIO()
    _drawable(fig)
    fig.savefig(buf, format="png", dpi=dpi)
    _plt().close(fig)
    return buf.getvalue()


def estimates_by_input(df: Any, params: Sequence[str], truth: Mapping[str, float] | None = None, *,
                       keep_flagged: bool = False) -> bytes:
    """Every maneuver's estimate with its corrected 1-sigma bar, grouped by input type; where the table holds
    the ensemble's widened std (``<param>_std_ensemble``) and it is wider, a faint wide bar behind it.

    Flagged fits are open markers without a bar; the dotted ensemble mean leaves them out
    unless ``keep_flagged``, as the statistics do.
    """
    plt = _plt()
    fig, axes = plt.subplots(len(params), 1, figsize=(11, 2.6 * len(params)), sharex=True)
    axes = np.atleast_1d(axes)
    order = df[df[schema.MODEL] == df[schema.MODEL].iloc[0]].sort_values([schema.INPUT, schema.LOG, schema.INDEX])
    keys = list(zip(order[schema.LOG], order[schema.INDEX]))
    xpos = {k: i for i, k in enumerate(keys)}
    all_bad = df[schema.FLAGGED].astype(bool).to_numpy() if schema.FLAGGED in df else np.zeros(len(df), bool)
    for ax, p in zip(axes, params):
        # The scale is set by the sound fits: a flagged fit far off (on a bound) would flatten them.
        good = df[~all_bad] if (~all_bad).any() else df
        bar = good[schema.std_corrected_col(p)]
        if schema.std_ensemble_col(p) in good:  # the widened bars inside the frame too
            bar = np.fmax(bar, good[schema.std_ensemble_col(p)])
        lo = float((good[schema.value_col(p)] - bar).min())
        hi = float((good[schema.value_col(p)] + bar).max())
        if truth and p in truth:
            lo, hi = min(lo, truth[p]), max(hi, truth[p])
        pad = 0.15 * (hi - lo) if hi > lo else 0.1 * abs(hi) + 1e-9
        lo, hi = lo - pad, hi + pad
        for j, (model, g) in enumerate(df.groupby(schema.MODEL)):
            x = np.array([xpos.get(k, np.nan) for k in zip(g[schema.LOG], g[schema.INDEX])]) + (j - 0.5) * 0.3
            bad = g[schema.FLAGGED].astype(bool).to_numpy() if schema.FLAGGED in g else np.zeros(len(g), bool)
            color = MODEL_COLORS.get(model)
            wide_col = schema.std_ensemble_col(p)
            if wide_col in g:  # the ensemble's widened bar, drawn faint behind the corrected one where it is wider
                wide = g[wide_col].to_numpy(float)
                sel = ~bad & np.isfinite(wide) & (wide > g[schema.std_corrected_col(p)].to_numpy(float) * 1.0001)
                if sel.any():
                    ax.errorbar(x[sel], g[schema.value_col(p)][sel], yerr=wide[sel], fmt="none", lw=4, alpha=0.25,
                                color=color, label=f"{MODEL_LABELS.get(model, model)}, widened by the ensemble")
            ax.errorbar(x[~bad], g[schema.value_col(p)][~bad], yerr=g[schema.std_corrected_col(p)][~bad], fmt="o", ms=3,
                        capsize=2, color=color, label=MODEL_LABELS.get(model, model))
            if bad.any():  # flagged fits: open markers, no error bar; off the scale: a triangle at the edge
                v = g[schema.value_col(p)].to_numpy()[bad]
                inside = (v >= lo) & (v <= hi)
                ax.plot(x[bad][inside], v[inside], "o", ms=5, mfc="none", color=color,
                        label=f"{MODEL_LABELS.get(model, model)}, flagged")
                inset = 0.03 * (hi - lo)  # just inside the frame, so that the whole triangle shows
                for edge, marker, off in ((hi - inset, "^", v > hi), (lo + inset, "v", v < lo)):
                    ax.plot(x[bad][off], np.full(off.sum(), edge), marker, ms=6, mfc="none", color=color)
            used = g[schema.value_col(p)] if keep_flagged else g[schema.value_col(p)][~bad]
            ax.axhline(used.mean(), color=color, lw=0.8, ls=":")
        if truth and p in truth:
            ax.axhline(truth[p], color="k", lw=1.2, label="truth (manifest)")
        ax.set_ylim(lo, hi)
        ax.set_ylabel(f"{p} [{PARAMETERS[p][0]}]" if p in PARAMETERS else p)
        ax.grid(alpha=0.3)
        bounds = order.groupby(schema.INPUT).size().cumsum().to_numpy()
        for b in bounds[:-1]:
            ax.axvline(b - 0.5, color="0.6", lw=0.8)
    labels = order.groupby(schema.INPUT).size()
    starts = np.concatenate([[0], labels.cumsum().to_numpy()[:-1]])
    axes[-1].set_xticks(starts + labels.to_numpy() / 2 - 0.5, [f"{k} (n={n})" for k, n in labels.items()])
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    title = "Estimates per maneuver (bars: corrected 1-sigma), grouped by input type; dotted: ensemble mean"
    if any(schema.std_ensemble_col(p) in df for p in params):
        title += "\nfaint wide bars: widened by the Birge ratio where the maneuvers disagree at their conditions"
    if all_bad.any():
        title += "\nopen markers: flagged fits" + ("" if keep_flagged else " (not in the mean)") + \
            "; triangles: flagged fits off the scale"
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def ratio_chart(params_stats: Mapping[str, Mapping[str, Any]]) -> bytes:
    """Ensemble std / mean reported std per parameter and model, with 95 % intervals."""
    plt = _plt()
    params = list(params_stats)
    models = sorted({m for v in params_stats.values() for m in v})
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    panels = (("ratio", "conventional Cramer-Rao std"), ("ratio_corrected", "corrected for coloured residuals"))
    for ax, (key, title) in zip(axes, panels):
        for j, m in enumerate(models):
            x = np.arange(len(params)) + (j - (len(models) - 1) / 2) * 0.35
            r = np.array([params_stats[p][m][key] for p in params])
            ci = np.array([params_stats[p][m][key + "_ci"] for p in params])
            ax.bar(x, r, width=0.33, color=MODEL_COLORS.get(m), alpha=0.75, label=MODEL_LABELS.get(m, m))
            ax.errorbar(x, r, yerr=[r - ci[:, 0], ci[:, 1] - r], fmt="none", ecolor="k", capsize=3)
        ax.axhline(1.0, color="k", lw=1)
        ax.set_xticks(np.arange(len(params)), params)
        ax.set_yscale("log")
        ax.set_title(f"ensemble std / mean reported std\n({title})", fontsize=10)
        ax.grid(alpha=0.3, axis="y", which="both")
    axes[0].set_ylabel("ratio (1 = honest error bars)")
    if models:
        axes[0].legend(fontsize=8)
    else:  # a ratio needs two usable fits of a model: say so rather than draw empty axes
        for ax in axes:
            ax.text(0.5, 0.75, "no ratio: fewer than 2 usable fits per model", ha="center", va="center",
                    transform=ax.transAxes, fontsize=10, color="0.3")
    fig.tight_layout()
    return _png(fig)


def frf_overlay(omega: np.ndarray, measured: np.ndarray, fitted: Mapping[str, np.ndarray], title: str,
                extra: Mapping[str, np.ndarray] | None = None) -> bytes:
    """Measured Y/U against the fitted models: magnitude and phase of alpha/de and q/de."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    f = omega / (2 * np.pi)
    names = (r"$\alpha/\delta_e$ [-]", r"$q/\delta_e$ [1/s]")
    curves = dict(fitted)
    for j in range(2):
        axes[0, j].semilogy(f, np.abs(measured[j]), "k.", ms=5, label="measured (Fourier transforms)")
        axes[1, j].plot(f, np.degrees(np.unwrap(np.angle(measured[j]))), "k.", ms=5)
        for name, H in curves.items():
            style = dict(color=MODEL_COLORS.get(name, None), label=MODEL_LABELS.get(name, name))
            axes[0, j].semilogy(f, np.abs(H[j]), "-", **style)
            axes[1, j].plot(f, np.degrees(np.unwrap(np.angle(H[j]))), "-", **style)
        ratio, unit = names[j].split(" [")
        axes[0, j].set_ylabel(f"|{ratio}| [{unit}")
        axes[1, j].set_ylabel(f"phase {ratio} [deg]")
        axes[1, j].set_xlabel("frequency [Hz]")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def residual_spectra(omega: np.ndarray, residuals: Mapping[str, np.ndarray], title: str,
                     noise: Mapping[str, Sequence[float] | np.ndarray] | None = None) -> bytes:
    """|residual| per output and frequency for each model (and the noise floor, if known)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharex=True)
    f = omega / (2 * np.pi)
    for j, (ax, out) in enumerate(zip(axes, ("alpha [rad s]", "q [rad]"))):
        for name, v in residuals.items():
            ax.semilogy(f, np.abs(v[j]), "-o", ms=3, color=MODEL_COLORS.get(name), label=MODEL_LABELS.get(name, name))
            if noise and name in noise:
                level = np.sqrt(np.broadcast_to(np.asarray(noise[name][j], float), f.shape))
                ax.plot(f, level, ls=":", lw=1.2, color=MODEL_COLORS.get(name, "0.4"))
        ax.set_title(f"residual |{out.split()[0]}|", fontsize=10)
        ax.set_ylabel(f"|v| [{out.split('[')[1]}")
        ax.set_xlabel("frequency [Hz]")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    fig.suptitle(title + " (dotted: estimated noise level)")
    fig.tight_layout()
    return _png(fig)


def band_misfit(table: Mapping[str, Mapping[str, tuple[float, float]]]) -> bytes:
    """Misfit (x noise) per output and band, before and after the added effects."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(table), figsize=(11, 3.4), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, (out, bands) in zip(axes, table.items()):
        labels = list(bands)
        x = np.arange(len(labels))
        before = [bands[b][0] for b in labels]
        after = [bands[b][1] for b in labels]
        ax.bar(x - 0.18, before, 0.35, color="tab:red", alpha=0.75, label="base model")
        ax.bar(x + 0.18, after, 0.35, color="tab:blue", alpha=0.75, label="with the named effects")
        ax.axhline(1.0, color="k", lw=1, ls=":")
        ax.set_xticks(x, [f"{b} rad/s" for b in labels], fontsize=8)
        ax.set_yscale("log")
        ax.set_title(f"{out}: misfit per band (1 = noise)", fontsize=10)
        ax.grid(alpha=0.3, axis="y", which="both")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def maneuver_figure(history: Any, omega: np.ndarray, measured: np.ndarray, fitted: Mapping[str, np.ndarray],
                    title: str, band_hz: tuple[float, float], flags: str = "") -> bytes:
    """One maneuver: elevator, alpha and q against time with each model's response, and the fitted |Y/de|.

    Left: deviations from trim, measured (black) and each model's time response to the measured
    elevator; right: the magnitudes of the measured and fitted frequency responses over the band fitted.
    """
    plt = _plt()
    fig = plt.figure(figsize=(11, 5.2))
    grid = fig.add_gridspec(3, 2, width_ratios=(1.6, 1.0))
    t = history.time_s - history.time_s[0]
    left = [fig.add_subplot(grid[i, 0]) for i in range(3)]
    series = ((np.degrees(history.de), None, r"$\delta_e$ [deg]"),
              (np.degrees(history.alpha), 0, r"$\alpha$ [deg]"),
              (np.degrees(history.q), 1, "q [deg/s]"))
    for ax, (y, j, label) in zip(left, series):
        ax.plot(t, y, "k-", lw=1.0, label="measured")
        if j is not None:
            for name, fit in history.fitted.items():
                ax.plot(t, np.degrees(fit[j]), "-", lw=1.0, color=MODEL_COLORS.get(name),
                        label=MODEL_LABELS.get(name, name))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in left[:-1]:
        ax.tick_params(labelbottom=False)
    left[-1].set_xlabel(f"time from record start [s] (record starts {history.time_s[0]:.1f} s into the log)")
    # One legend above the panels, where it hides no data; flags (in red) above it, wrapped.
    top = 0.87
    if flags:
        import textwrap

        lines = textwrap.wrap(flags, 170)[:3]
        fig.text(0.5, 0.935, "\n".join(lines), ha="center", va="top", fontsize=8, color="tab:red")
        top -= 0.035 * len(lines)
    fig.legend(*left[1].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=8,
               bbox_to_anchor=(0.5, top + 0.005), frameon=False)
    f = omega / (2 * np.pi)
    names = (r"$|\alpha/\delta_e|$ [-]", r"$|q/\delta_e|$ [1/s]")
    for j in range(2):
        # alpha/de over the top two rows, q/de in the bottom row beside the pitch rate.
        ax = fig.add_subplot(grid[0:2, 1] if j == 0 else grid[2, 1])
        ax.semilogy(f, np.abs(measured[j]), "k.", ms=4, label="measured")
        for name, H in fitted.items():
            ax.semilogy(f, np.abs(H[j]), "-", color=MODEL_COLORS.get(name), label=MODEL_LABELS.get(name, name))
        ax.set_ylabel(names[j])
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelbottom=j == 1)  # one frequency axis, under q/de
        if j == 1:
            ax.set_xlabel(f"frequency [Hz] (band fitted {band_hz[0]:.2f}-{band_hz[1]:.2f} Hz)")
    fig.suptitle(title, fontsize=10)
    # Fixed margins: tight_layout measured every label and took half the figure's time, and a
    # report draws one of these per maneuver.
    fig.subplots_adjust(left=0.07, right=0.985, bottom=0.1, top=top - 0.04, hspace=0.12, wspace=0.2)
    return _png(fig, dpi=80)
