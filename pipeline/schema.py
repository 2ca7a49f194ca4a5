"""The results table's row schema, declared once: one row per maneuver and model.

``LogResult.rows`` builds its rows from these names; every Parquet file of the table (the store's
parts, ``results.parquet``, ``identify --out``) is written with ``arrow_schema`` in ``table_order``
and read back cast to it (``store.results_parquet``, ``store.read_results``), so a column keeps its
declared type when all its values are missing; every reader (ensemble, ensemble_stats, plots,
report_logs) takes its column names from here. The names are the command-line contract's
(``results.parquet``, ``identify --out``): they do not change with the Python names.

Three kinds of column:

- ``FIXED``: one column each, in the order a row lists them (``LOG`` ... ``SETTINGS_SHA``);
- per fit output: ``cifer_cost_col(o)``, ``whiteness_p_col(o)`` (``QUALITY_OUTPUTS``),
  ``noise_misfit_col(o)``, ``adequacy_p_col(o)`` (``ADEQUACY_OUTPUTS``), ``fit_pct_col(o)``;
- per estimated parameter and per derived quantity (``model.derived.QUANTITIES``), after the
  fixed ones: ``value_col(k)``, ``std_col(k)``, ``std_corrected_col(k)`` (in an ensemble's table also
  ``std_ensemble_col(k)``), and for a parameter
  the geometry predicts (CLq) ``predicted_col(k)``; then ``DERIVED_NOTES``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final, Literal

Dtype = Literal["string", "int64", "float64", "bool"]


@dataclass(frozen=True, kw_only=True)
class Column:
    """One column: its name, its type in the Parquet file, what it holds (units in brackets)."""

    name: str
    dtype: Dtype
    doc: str


LOG: Final = "log"
LOG_SHA256: Final = "log_sha256"
FORMAT: Final = "format"
INDEX: Final = "index"
T_START_S: Final = "t_start_s"
T_END_S: Final = "t_end_s"
INPUT: Final = "input"
AMPLITUDE_RAD: Final = "amplitude_rad"
AIRSPEED_MPS: Final = "airspeed_mps"
RHO_KGM3: Final = "rho_kgm3"
ALTITUDE_M: Final = "altitude_m"
AIRSPEED_TIME_DRIFT: Final = "airspeed_time_drift"
BAND_LO_HZ: Final = "band_lo_hz"
BAND_HI_HZ: Final = "band_hi_hz"
PARTIAL: Final = "partial"
BY_HAND: Final = "by_hand"
FILLED_FRACTION: Final = "filled_fraction"
WARNINGS: Final = "warnings"
MODEL: Final = "model"
CONVERGED: Final = "converged"
ON_BOUND: Final = "on_bound"
AT_LIMIT: Final = "at_limit"
FLAGGED: Final = "flagged"
FLAGS: Final = "flags"
MODEL_INADEQUATE: Final = "model_inadequate"
COST: Final = "cost"
CIFER_COST: Final = "cifer_cost"
OUTPUTS: Final = "outputs"
TOOL_VERSION: Final = "tool_version"
SETTINGS_SHA: Final = "settings_sha"
DERIVED_NOTES: Final = "derived_notes"

#: The outputs whose fit quality has columns of its own: CIFER's cost and whiteness for alpha and
#: q, the worst band's misfit and its p for alpha, q and nz.
QUALITY_OUTPUTS: Final = ("alpha", "q")
ADEQUACY_OUTPUTS: Final = ("alpha", "q", "nz")


def cifer_cost_col(output: str) -> str:
    return f"cifer_cost_{output}"


def whiteness_p_col(output: str) -> str:
    return f"whiteness_p_{output}"


def noise_misfit_col(output: str) -> str:
    return f"noise_misfit_{output}"


def adequacy_p_col(output: str) -> str:
    return f"adequacy_p_{output}"


def fit_pct_col(output: str) -> str:
    """An output's percent fit [%]."""
    return f"fit_{output}_pct"


FIT_ALPHA_PCT: Final = fit_pct_col("alpha")
FIT_Q_PCT: Final = fit_pct_col("q")
FIT_NZ_PCT: Final = fit_pct_col("nz")


def value_col(name: str) -> str:
    """A parameter's or derived quantity's estimate."""
    return f"{name}_value"


def std_col(name: str) -> str:
    """Its Cramer-Rao standard deviation, as the estimator reports it."""
    return f"{name}_std"


def std_corrected_col(name: str) -> str:
    """Its standard deviation corrected for coloured residuals."""
    return f"{name}_std_corrected"


def std_ensemble_col(name: str) -> str:
    """The corrected std widened by the Birge ratio of the fit's flight-condition group in an ensemble
    (``ensemble_stats.ensemble_std``): only in an ensemble's results table."""
    return f"{name}_std_ensemble"


def predicted_col(name: str) -> str:
    """The geometry's value beside the fitted one (CLq)."""
    return f"{name}_predicted"


def _fixed(*cols: tuple[str, Dtype, str]) -> tuple[Column, ...]:
    return tuple(Column(name=n, dtype=t, doc=d) for n, t, d in cols)


#: The fixed columns in the order of a row; the quality columns (``QUALITY``) follow ``CIFER_COST``.
HEAD: Final = _fixed(
    (LOG, "string", "the log's file name"),
    (LOG_SHA256, "string", "the log's content hash"),
    (FORMAT, "string", "the log's format"),
    (INDEX, "int64", "the maneuver's position among the log's detected maneuvers"),
    (T_START_S, "float64", "its analysis record's start [s, log clock]"),
    (T_END_S, "float64", "its analysis record's end [s, log clock]"),
    (INPUT, "string", "the input type as classified"),
    (AMPLITUDE_RAD, "float64", "the elevator input's amplitude [rad]"),
    (AIRSPEED_MPS, "float64", "mean true airspeed [m/s]"),
    (RHO_KGM3, "float64", "mean air density [kg/m^3]"),
    (ALTITUDE_M, "float64", "mean altitude [m]"),
    (AIRSPEED_TIME_DRIFT, "float64", "on the airspeed's own time: the largest |V / V_mean - 1| [-] (null: the clock)"),
    (BAND_LO_HZ, "float64", "the fit's first frequency [Hz]"),
    (BAND_HI_HZ, "float64", "the fit's last frequency [Hz]"),
    (PARTIAL, "bool", "the log is truncated or damaged: read up to the damage"),
    (BY_HAND, "bool", "a hand window"),
    (FILLED_FRACTION, "float64", "the record's share the resampler filled across gaps [0..1]"),
    (WARNINGS, "string", "vetting reasons overruled, '; '-joined"),
    (MODEL, "string", "steady or unsteady"),
    (CONVERGED, "bool", "the fit converged"),
    (ON_BOUND, "string", "parameters on a bound, ','-joined"),
    (AT_LIMIT, "string", "parameters at a physical limit, ','-joined"),
    (FLAGGED, "bool", "a flag other than a caution: the fit is not to be trusted as it stands"),
    (FLAGS, "string", "every flag, '; '-joined"),
    (MODEL_INADEQUATE, "bool", "the caution 'model inadequate'"),
    (COST, "float64", "the fit's cost"),
    (CIFER_COST, "float64", "CIFER's cost J"),
)
QUALITY: Final = (
    *(Column(name=c(o), dtype="float64", doc=d) for o in QUALITY_OUTPUTS
      for c, d in ((cifer_cost_col, "CIFER's cost J of the output"), (whiteness_p_col, "the residuals' whiteness p"))),
    *(Column(name=c(o), dtype="float64", doc=d) for o in ADEQUACY_OUTPUTS
      for c, d in ((noise_misfit_col, "the worst band's residual over the noise"),
                   (adequacy_p_col, "its p (NaN where not computed)"))),
)
TAIL: Final = _fixed(
    (FIT_ALPHA_PCT, "float64", "percent fit of alpha [%]"),
    (FIT_Q_PCT, "float64", "percent fit of q [%]"),
    (FIT_NZ_PCT, "float64", "percent fit of nz [%] (NaN without nz)"),
    (OUTPUTS, "string", "the outputs fitted, ','-joined"),
    (TOOL_VERSION, "string", "the tool version"),
    (SETTINGS_SHA, "string", "the digest of the settings tree with the aircraft and tool version"),
)
#: Every column of a row that does not depend on the parameters, in order.
FIXED: Final = (*HEAD, *QUALITY, *TAIL)
_BY_NAME: Final = MappingProxyType({c.name: c for c in (*FIXED, Column(name=DERIVED_NOTES, dtype="string",
                                                                      doc="the derived quantities' notes"))})
#: The suffixes of a parameter's or derived quantity's columns, all float64.
FAMILY_SUFFIXES: Final = ("_value", "_std_corrected", "_std_ensemble", "_std", "_predicted")


def column(name: str) -> Column:
    """The column of a name: a fixed one, or one of a parameter's or derived quantity's family."""
    if name in _BY_NAME:
        return _BY_NAME[name]
    for suffix in FAMILY_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            return Column(name=name, dtype="float64", doc=f"{name.removesuffix(suffix)}: {suffix[1:]}")
    raise KeyError(f"column {name!r} is not in the results schema (pipeline/schema.py)")


def estimate_columns(name: str, value: float, std: float, std_corrected: float) -> dict[str, float]:
    """A parameter's or derived quantity's three columns, in order."""
    return {value_col(name): value, std_col(name): std, std_corrected_col(name): std_corrected}


def table_order(names: Iterable[str]) -> list[str]:
    """The columns of a table in the schema's order: the fixed ones as ``FIXED`` lists them, then the
    parameters' and derived quantities' families in the order given, then ``DERIVED_NOTES``. A name
    outside the schema raises ``KeyError`` (``column``)."""
    given = list(dict.fromkeys(names))
    for name in given:
        column(name)
    present = set(given)
    families = [n for n in given if n not in _BY_NAME]
    notes = [DERIVED_NOTES] if DERIVED_NOTES in present else []
    return [*(c.name for c in FIXED if c.name in present), *families, *notes]


def arrow_schema(names: Iterable[str]) -> Any:
    """The Parquet (pyarrow) schema of a table with these columns, in their order."""
    import pyarrow as pa

    types = {"string": pa.large_string(),  # as pandas writes its str columns
             "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
    return pa.schema([pa.field(n, types[column(n).dtype]) for n in names])
