"""The results table's Parquet is typed by the row schema (``pipeline/schema.py``), not by pandas' guesses:
a column whose values are all missing keeps its declared type, a bool column stays bool, the columns come
in the schema's order, and a file an earlier version wrote with guessed types reads back the same."""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from indicial.pipeline import schema
from indicial.pipeline.store import read_results, results_parquet

TYPES = {"string": pa.large_string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}


def _table() -> pd.DataFrame:
    """Two rows as two logs' parts concatenate: the optional columns all missing, the order not the schema's."""
    a = pd.DataFrame([{schema.LOG: "a.bin", schema.INDEX: 0, schema.PARTIAL: True, schema.value_col("CLq"): 5.5,
                       schema.predicted_col("CLq"): np.nan, schema.WARNINGS: None, schema.DERIVED_NOTES: None,
                       schema.MODEL: "steady", schema.MODEL_INADEQUATE: None}])
    b = pd.DataFrame([{schema.MODEL: "unsteady", schema.LOG: "b.tlog", schema.INDEX: 1, schema.PARTIAL: False}])
    return pd.concat([a, b], ignore_index=True)


def test_an_all_missing_column_keeps_its_declared_type():
    df = _table()
    raw = results_parquet(df)
    declared = pq.read_schema(io.BytesIO(raw))
    for name in df.columns:  # warnings, derived_notes: string; model_inadequate: bool; CLq_predicted: float64
        assert declared.field(name).type == TYPES[schema.column(name).dtype], name
    back = pd.read_parquet(io.BytesIO(raw))
    assert back[schema.WARNINGS].dtype == back[schema.LOG].dtype  # a string column, as pandas reads one
    assert back[schema.DERIVED_NOTES].isna().all() and back[schema.predicted_col("CLq")].dtype == np.float64
    assert back[schema.PARTIAL].tolist() == [True, False]


def test_columns_come_in_the_schema_order():
    back = pq.read_schema(io.BytesIO(results_parquet(_table()))).names
    assert back == [schema.LOG, schema.INDEX, schema.PARTIAL, schema.WARNINGS, schema.MODEL,
                    schema.MODEL_INADEQUATE, schema.value_col("CLq"), schema.predicted_col("CLq"),
                    schema.DERIVED_NOTES]
    assert schema.table_order(back) == back


def test_the_reader_casts_a_guessed_file_to_the_schema(tmp_path):
    """A table pandas typed by itself (what results.parquet was before): the null-typed columns read as the
    schema declares them, as the same table written through the schema reads."""
    df = _table()
    guessed = tmp_path / "guessed.parquet"
    df.to_parquet(guessed, index=False)
    assert pq.read_schema(guessed).field(schema.WARNINGS).type == pa.null()  # what pandas guesses
    typed = tmp_path / "typed.parquet"
    typed.write_bytes(results_parquet(df))
    pd.testing.assert_frame_equal(read_results(guessed), read_results(typed))
    pd.testing.assert_frame_equal(read_results(typed), pd.read_parquet(typed))


def test_a_column_outside_the_schema_is_refused():
    with pytest.raises(KeyError, match="not in the results schema"):
        results_parquet(pd.DataFrame([{schema.LOG: "a.bin", "mystery": 1.0}]))
