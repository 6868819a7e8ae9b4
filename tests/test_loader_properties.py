"""Properties of the table loaders on generated files: valid tables of every dataset type load and
give back the values written; a table with one corrupted cell or a missing column is refused with
an InputError naming that column (and the row of the cell)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from collector_model.errors import InputError
from collector_model.inputs.datasets import DATASET_TYPES, LOADERS

#: Columns that must increase strictly from row to row.
INCREASING = {"full_load": "engine_speed_rpm", "hst_reference": "displacement_ratio"}
FORMATS = [(",", "."), (";", "."), ("\t", "."), (";", ",")]
WORDS = st.text(alphabet="abcdefghijkmopqrstuvwxyz", min_size=1, max_size=8)  # never one of the null spellings
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _values(col, n):
    if not col.numeric:
        return st.lists(WORDS, min_size=n, max_size=n)
    low, high, low_inclusive = col.bounds
    number = st.floats(low, high, exclude_min=not low_inclusive, allow_nan=False, allow_subnormal=False)
    return st.lists(number, min_size=n, max_size=n)


@st.composite
def tables(draw, key=None):
    """``(key, {column: values}, separator, decimal)``: a valid table of one dataset type."""
    key = key or draw(st.sampled_from(sorted(DATASET_TYPES)))
    dtype = DATASET_TYPES[key]
    optional = [c.name for c in dtype.columns if not c.required]
    names = {c.name for c in dtype.columns if c.required} | set(draw(st.lists(st.sampled_from(optional), unique=True))
                                                                 if optional else [])
    for group in dtype.one_of:
        if not names & set(group):
            names.add(draw(st.sampled_from(group)))
    if key == "hydraulic" and "pump_pressure_bar" in names and "hydraulic_power_kw" not in names:
        names.add("pump_flow_l_per_min")  # pressure alone gives no hydraulic power
    n = draw(st.integers(max(dtype.min_rows, 1), 8))
    columns = {}
    for col in dtype.columns:  # schema order
        if col.name in names:
            columns[col.name] = draw(_values(col, n))
    if key in INCREASING:
        c = INCREASING[key]
        values = draw(st.lists(_values(dtype.column(c), 1).map(lambda v: v[0]), min_size=n, max_size=n, unique=True))
        columns[c] = sorted(values)
    sep, decimal = draw(st.sampled_from(FORMATS))
    return key, columns, sep, decimal


def _cell(v, decimal):
    return v if isinstance(v, str) else repr(float(v)).replace(".", decimal)


def _csv(columns, sep, decimal):
    names = list(columns)
    rows = zip(*(columns[c] for c in names), strict=True)
    return (sep.join(names) + "\n" + "\n".join(sep.join(_cell(v, decimal) for v in r) for r in rows) + "\n").encode()


@FAST
@given(tables())
def test_valid_tables_load_and_give_back_the_values_written(table):
    key, columns, sep, decimal = table
    frame = LOADERS[key](_csv(columns, sep, decimal), name="gen.csv")
    assert len(frame) == len(next(iter(columns.values())))
    for name, values in columns.items():
        got = frame[name].to_numpy()
        if DATASET_TYPES[key].column(name).numeric:
            np.testing.assert_allclose(got.astype(float), values, rtol=1e-13, atol=0, err_msg=name)
        else:
            assert list(got) == values, name


def _bad_value(col, draw, decimal):
    """Text, a blank, infinity, or a number outside the column's plausible range (in the file's decimal mark)."""
    low, high, low_inclusive = col.bounds
    return draw(st.sampled_from(["abc", "", "inf", _cell(high * 2 + 1, decimal), _cell(low - 1 if low_inclusive else low,
                                                                                         decimal)]))


@FAST
@given(tables(), st.data())
def test_one_corrupted_cell_is_refused_naming_its_column_and_row(table, data):
    key, columns, sep, decimal = table
    dtype = DATASET_TYPES[key]
    numeric = [c for c in columns if dtype.column(c).numeric]
    name = data.draw(st.sampled_from(numeric))
    row = data.draw(st.integers(0, len(columns[name]) - 1))
    bad = _bad_value(dtype.column(name), data.draw, decimal)
    columns = {**columns, name: [bad if i == row else v for i, v in enumerate(columns[name])]}
    with pytest.raises(InputError) as info:
        LOADERS[key](_csv(columns, sep, decimal), name="gen.csv")
    err = info.value
    assert (err.file, err.column) == ("gen.csv", name), str(err)
    assert row + 1 in ([err.row] if isinstance(err.row, int) else list(err.row)), str(err)


@FAST
@given(tables(), st.data())
def test_a_missing_required_column_is_refused_naming_it(table, data):
    key, columns, sep, decimal = table
    required = [c.name for c in DATASET_TYPES[key].columns if c.required]
    name = data.draw(st.sampled_from(required))
    with pytest.raises(InputError, match=f"missing required column\\(s\\) {name}") as info:
        LOADERS[key](_csv({c: v for c, v in columns.items() if c != name}, sep, decimal), name="gen.csv")
    assert info.value.file == "gen.csv"


@pytest.mark.parametrize("key", sorted(INCREASING))
def test_a_row_out_of_order_is_refused_naming_column_and_row(key):
    dtype = DATASET_TYPES[key]
    c = INCREASING[key]
    columns = {col.name: [0.5, 0.6, 0.7] if col.name == c else [0.5, 0.5, 0.5] for col in dtype.columns}
    if key == "full_load":
        columns = {"engine_speed_rpm": [1000.0, 2000.0, 1500.0], "torque_nm": [100.0] * 3, "bsfc_g_per_kwh": [250.0] * 3}
    else:
        columns[c] = [0.2, 0.5, 0.5]
    with pytest.raises(InputError) as info:
        LOADERS[key](_csv(columns, ",", "."), name="gen.csv")
    assert (info.value.column, info.value.row) == (c, [3])
