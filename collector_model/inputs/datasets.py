"""CSV datasets: reading, column matching, unit conversion and validation.

The schemas (columns, synonyms, bounds) are :mod:`collector_model.inputs.dataset_types`.

Decoding and sniffing come from :mod:`collector_model.inputs.text`, header matching from
:mod:`collector_model.inputs.columns` and units from :mod:`collector_model.inputs.units`, the same
as for raw logs.

Every problem with an input file raises :class:`~collector_model.errors.InputError` naming the
file, column and row. Nothing here modifies its input.
"""

from __future__ import annotations

import functools
import hashlib
import io
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model import defaults as D
from collector_model.errors import InputError
from collector_model.inputs.columns import KEY_CACHE_SIZE, header_key, match_headers, normalise_header
from collector_model.inputs.dataset_types import (
    DATASET_TYPES,
    DEFAULT_FUEL_DENSITY_KG_PER_L,
    FIELD_TESTS,
    FULL_LOAD_CURVE,
    HST_REFERENCE,
    HYDRAULIC_TESTS,
    NO_LOAD_FUEL,
    unit_to_ask,
)
from collector_model.inputs.spec import DATA_DIR, MACHINE_SPEC_FILE, MachineSpec, study_machine
from collector_model.inputs.text import (
    MAX_HEADER_CHARS,
    NULL_VALUES,
    PARQUET_MAGIC,
    checked_header,
    comma_decimal_cells,
    decoded,
    first_line,
    parquet_as_csv,
    sniff_format,
    source_bytes,
    source_name,
)
from collector_model.inputs.units import (
    QUANTITY_WORDS,
    column_units,
    conversion_factor,
    quantity_of,
    reading_unit,
    unit_aliases,
    unit_from_header,
)


def _required(dtype):
    return [c.name for c in dtype.columns if c.required]


def looks_like(headers, dtype):
    """The other dataset type ``headers`` belong to, or None: one whose required columns are all there, with at
    least two more of its columns that ``dtype`` does not know (a field table has every column no-load samples
    need, and pressures, flows and torques besides). The type with most such columns wins. When ``dtype``'s own
    required columns are missing, a complete type matching at least as many headers is taken too."""
    known = set(match_columns(headers, dtype))
    best, best_extra, fallback = None, 1, None
    for other in DATASET_TYPES.values():
        found = set(match_columns(headers, other))
        extra = len(found - known - {c.name for c in dtype.columns})
        if other.key == dtype.key or not _complete(other, found):
            continue
        if extra > best_extra:
            best, best_extra = other, extra
        if len(found) >= len(known) and (fallback is None or len(found) > fallback[1]):
            fallback = other, len(found)
    # a table ``dtype`` cannot take, whose columns another type takes as well (hydraulic tests as field conditions)
    return best or (fallback[0] if fallback and not _complete(dtype, known) else None)


def _complete(dtype, found):
    return set(_required(dtype)) <= found and all(any(g in found for g in group) for group in dtype.one_of)


@dataclass(frozen=True, eq=False)
class CsvCells:
    """A file's cells as :func:`read_csv_text` read them, given in its place wherever a table is read (``source``
    of :func:`load_dataset` and the loaders): another column mapping, unit or machine then validates the same
    cells again without parsing the file again.

    Attributes
    ----------
    frame : pandas.DataFrame
        The cells (numeric columns already numbers), never changed by a reader.
    name : str
        File name used in messages.
    """

    frame: pd.DataFrame
    name: str


def read_csv_text(source, name=None):
    """Read a CSV (or Parquet, :func:`~collector_model.inputs.text.parquet_as_csv`) file, path, bytes or file object
    into a DataFrame of raw cells (:class:`CsvCells` are returned as they are, in a shallow copy).

    Returns the frame (numeric columns already numbers) and its header names as written.
    """
    if isinstance(source, CsvCells):
        return source.frame.copy(deep=False), source_name(source, name or source.name)
    name = source_name(source, name)
    data = source_bytes(source)
    if data[:4] == PARQUET_MAGIC:
        data = parquet_as_csv(data, name)
    text, data = decoded(data, name)
    text = text[:2 * MAX_HEADER_CHARS]  # all that the sniffing and the header need: the parser reads the bytes
    delimiter, decimal = sniff_format(text)
    header = checked_header(first_line(text), delimiter, name)  # the line pandas takes: blank lines are skipped
    seen, dupes = set(), []
    for h in header:
        key = normalise_header(h)
        if key in seen and key:
            dupes.append(h)
        seen.add(key)
    if dupes:
        raise InputError(f"duplicated column name(s) in the header: {', '.join(dupes)}", file=name,
                         expected="each column named once")
    try:
        frame = pd.read_csv(io.BytesIO(data), encoding="utf-8", sep=delimiter, decimal=decimal, skipinitialspace=True,
                            na_values=list(NULL_VALUES), keep_default_na=False,
                            low_memory=False)
    except pd.errors.EmptyDataError:
        raise InputError("the file has no header row", file=name, expected="a header row naming the columns") from None
    except (pd.errors.ParserError, ValueError) as exc:
        line = re.search(r"line (\d+)", str(exc))
        raise InputError(f"the file is not a regular table: {str(exc).strip()}", file=name,
                         row=int(line.group(1)) - 1 if line else None,
                         expected=f"the same number of '{delimiter}'-separated cells on every row") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    if decimal == ",":  # a column pandas left as text: its comma numbers written with '.', a '.' decimal cell refused
        for i in np.flatnonzero([not pd.api.types.is_numeric_dtype(dtype) for dtype in frame.dtypes]):
            cells = frame.iloc[:, i]
            if cells.astype("string").str.contains(",", regex=False).any():
                frame.isetitem(i, comma_decimal_cells(cells, name, frame.columns[i]))
    return frame, name


def match_columns(headers, dataset_type):
    """Map canonical column names of a dataset type to the headers that match them.

    Matching is on normalised names, with ``_per_`` read as ``/`` so that a header spelling the
    canonical unit (``Fuel rate (kg/h)`` -> ``fuel_rate_kg_h``) matches: the canonical name itself,
    then its synonyms, each alone or followed by a unit of the column's quantity
    (``Pressure (MPa)``, ``Torque L+R (Nm)``). Returns ``{canonical: header}`` for the columns found.
    """
    headers = list(headers)
    return {c: headers[i] for c, i in _matched_positions(tuple(map(str, headers)), dataset_type)}


@functools.lru_cache(maxsize=256)
def _matched_positions(headers, dataset_type):
    """``((canonical, header position), ...)`` of :func:`match_columns`: kept, since every table read is matched
    against every dataset type (:func:`looks_like`) and a dashboard reruns on the same headers."""
    units = {c.name: unit_aliases(quantity_of(c.name)) for c in dataset_type.columns if c.numeric}
    found = match_headers(headers, {c.name: (c.name, *c.synonyms) for c in dataset_type.columns}, units=units)
    found.update(match_by_quantity(headers, dataset_type, {i for i, _unit in found.values()}, set(found)))
    return tuple((c, i) for c, (i, _unit) in found.items())


@functools.lru_cache(maxsize=KEY_CACHE_SIZE)
def _stem_words(column):
    q = quantity_of(column)
    return frozenset((unit_from_header(column, q)[0] if q else header_key(column)).split("_"))


_CAMEL = re.compile(r"(?<=[a-z])(?=[A-Z])")


def _split_any_end(header, quantity):
    """``(stem, unit)`` of a header with a unit of ``quantity`` (at its end or its start), camel case split into
    words (``EngineSpeed``)."""
    return _split_header_text(str(header), quantity)


@functools.lru_cache(maxsize=KEY_CACHE_SIZE)
def _split_header_text(header, quantity):
    return unit_from_header(_CAMEL.sub("_", header), quantity)


def match_by_quantity(headers, dataset_type, taken=(), found=()):
    """Columns no spelling matched, recognised by a unit of their quantity and the quantity's words.

    A header matches a column when it ends in a unit of the column's quantity (``Total sprocket torque
    (N·m)``), names the quantity (a word of the column's name or of :data:`~collector_model.inputs.units.QUANTITY_WORDS`),
    holds the words that tell the column from the table's others of that quantity (``engine`` against
    ``sprocket`` for rpm) and no leading word of another column (``Fuel flow`` is no pump flow). Only a column
    with exactly one such free header is matched.

    Returns
    -------
    dict
        ``{column: (header position, unit label)}``.
    """
    taken, out = set(taken), {}
    numeric = [c.name for c in dataset_type.columns if c.numeric and quantity_of(c.name) not in (None, "ratio")]
    leading = {c.name: header_key(c.name).split("_")[0] for c in dataset_type.columns}
    for column in numeric:
        if column in found:
            continue
        q = quantity_of(column)
        own = _stem_words(column)
        rivals = [_stem_words(c) for c in numeric if c != column and quantity_of(c) == q]
        distinct = own - set().union(*rivals) if rivals else set()
        foreign = {w for c, w in leading.items() if c != column and w not in own}
        hits = []
        required = next(c.required for c in dataset_type.columns if c.name == column)
        alone = required and not any(c.required for c in dataset_type.columns if c.name != column and c.numeric
                                     and quantity_of(c.name) == q)
        for i, header in enumerate(headers):
            stem, unit = _split_any_end(header, q)
            words = set(stem.split("_"))
            if i in taken or unit is None or not words & (own | QUANTITY_WORDS.get(q, set())) or words & foreign:
                continue
            # the words telling it from its rivals (engine against sprocket speed), or, without them, the only
            # required column of its quantity
            if (distinct and not words & distinct and not alone) or any(words & (r - own) for r in rivals):
                continue
            hits.append((i, unit))
        if len(hits) == 1:
            out[column] = hits[0]
            taken.add(hits[0][0])
    return out


def check_unit_given(column, header, name, ask_units):
    """Refuse ``column`` read from a ``header`` that leaves its unit open (:func:`unit_to_ask`): InputError naming
    the file and column, ``ask_units`` (``{column}`` in it replaced by the column) saying how to settle it."""
    if unit_to_ask(column, header):
        raise InputError(f"the header '{header}' does not say its unit (by mass or volume, per minute or per hour)",
                         file=name, column=column,
                         expected=f"{ask_units.replace('{column}', column)} with UNIT one of {', '.join(column_units(column))}")


def _row_numbers(mask):
    return (np.flatnonzero(np.asarray(mask)) + 1).tolist()


def load_dataset(source, dataset_type, name=None, column_map=None, units=None,
                 fuel_density_kg_per_l=DEFAULT_FUEL_DENSITY_KG_PER_L, upper_bounds=None, unit_overrides=None,
                 ask_units=None):
    """Read and validate a CSV of the given dataset type.

    Parameters
    ----------
    source : path, bytes or file object
        The CSV.
    dataset_type : DatasetType or str
        Schema (or its key: ``field``, ``hydraulic``, ``no_load``, ``full_load``, ``hst_reference``).
    name : str, optional
        File name used in messages.
    column_map : dict, optional
        ``{canonical: header}`` overriding the automatic matching.
    units : dict, optional
        ``{canonical: unit label}`` for columns recorded in another unit (any unit of the column's
        quantity in :data:`collector_model.inputs.units.QUANTITIES`). A unit written in the header
        (``Pressure (MPa)``) is used when none is given; a given unit contradicting it is an error.
    fuel_density_kg_per_l : float, default :data:`collector_model.defaults.FUEL_DENSITY_KG_PER_L`
        Used when fuel is given in L/h [kg/L].
    upper_bounds : dict, optional
        ``{canonical: highest plausible value}`` replacing the schema's, e.g. a machine's sensor ranges
        (see :func:`loader_options`).
    unit_overrides : dict, optional
        ``{canonical: unit label}`` the user settled against the header (MPa under ``pump_pressure_bar``):
        these replace ``units`` and the unit written in the header; ``attrs["reading"]`` marks them (``settled``),
        and a unit given where the header leaves it open (``asked``).
    ask_units : str, optional
        How the user settles a unit (``"--unit {column}=UNIT"``, ``{column}`` replaced by the column): when given, a column
        whose header leaves its unit open (:func:`unit_to_ask`) and that neither ``units`` nor ``unit_overrides``
        gives is refused before its values are read, instead of read in the canonical unit.

    Returns
    -------
    pandas.DataFrame
        Canonical columns only, numeric columns as float, in canonical units. ``attrs["reading"]``
        records, per canonical column, the header it came from, the unit and the conversion factor.
    """
    dtype = DATASET_TYPES[dataset_type] if isinstance(dataset_type, str) else dataset_type
    frame, name = read_csv_text(source, name)
    mapping = match_columns(frame.columns, dtype)
    for canonical, header in (column_map or {}).items():
        if header in (None, ""):
            mapping.pop(canonical, None)
            continue
        if header not in frame.columns:
            raise InputError(f"mapped column '{header}' is not in the file", file=name, column=canonical,
                             expected=f"one of {', '.join(map(str, frame.columns))}")
        mapping[canonical] = header
    missing = [c.name for c in dtype.columns if c.required and c.name not in mapping]
    other = looks_like(frame.columns, dtype)
    if other is not None:
        raise InputError(f"this looks like a table of {other.title.lower()} (it has {', '.join(_required(other))}), "
                         f"not of {dtype.title.lower()}", file=name, expected=f"it uploaded as the {other.title.lower()}")
    if missing:
        raise InputError(f"missing required column(s) {', '.join(missing)}", file=name,
                         expected=f"a header naming {', '.join(missing)}; found {', '.join(map(str, frame.columns))}")
    for group in dtype.one_of:
        if not any(g in mapping for g in group):
            raise InputError(f"needs at least one of the columns {' or '.join(group)}", file=name,
                             expected=f"found {', '.join(map(str, frame.columns))}")
    if len(frame) < dtype.min_rows:
        raise InputError(f"the file has {len(frame)} data row(s)", file=name,
                         expected=f"at least {dtype.min_rows} data row(s) below the header")
    out, reading = {}, {}
    for col in dtype.columns:
        if col.name not in mapping:
            continue
        raw = frame[mapping[col.name]]
        if not col.numeric:
            out[col.name] = raw.astype("string").fillna("").str.strip().to_numpy(dtype=object)
            reading[col.name] = {"header": mapping[col.name], "unit": None, "factor": None}
            continue
        overridden = col.name in (unit_overrides or {})
        chosen = unit_overrides[col.name] if overridden else (units or {}).get(col.name)
        if ask_units and chosen in (None, ""):
            check_unit_given(col.name, mapping[col.name], name, ask_units)
        unit = reading_unit(col.name, mapping[col.name], chosen, name, override=overridden)
        scale = conversion_factor(col.name, unit, fuel_density_kg_per_l, name)
        reading[col.name] = {"header": mapping[col.name], "unit": unit, "factor": scale, "settled": overridden,
                             "asked": chosen not in (None, "") and unit_to_ask(col.name, mapping[col.name])}
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        blank = raw.isna().to_numpy()
        text = np.isnan(values) & ~blank
        if text.any():
            sample = raw[text].astype(str).iloc[0]
            raise InputError(f"text '{sample[:40]}' where a number belongs", file=name, column=col.name,
                             row=_row_numbers(text), expected=col.description)
        if blank.any():
            raise InputError("blank or NaN cell", file=name, column=col.name, row=_row_numbers(blank),
                             expected=col.description)
        if np.isinf(values).any():
            raise InputError("infinite value", file=name, column=col.name, row=_row_numbers(np.isinf(values)),
                             expected=col.description)
        values = values * scale if scale != 1.0 else values
        low, high, low_inclusive = col.bounds
        high = (upper_bounds or {}).get(col.name, high)
        below = values < low if low_inclusive else values <= low
        outside = below | (values > high)
        if outside.any():
            bad = values[outside][0]
            raise InputError(f"value {bad:g} is outside the plausible range", file=name, column=col.name,
                             row=_row_numbers(outside),
                             expected=f"{col.description} {'>=' if low_inclusive else '>'} {low:g} and <= {high:g}")
        out[col.name] = values
    result = pd.DataFrame(out)
    result.attrs["source"] = name
    result.attrs["reading"] = reading
    result.attrs["rows_read"] = len(frame)
    return result


def settled_units(frame):
    """``{column: unit}`` the user chose for a table read by :func:`load_dataset`: against its header (its
    ``unit_overrides``) or where the header says none (:func:`unit_to_ask`)."""
    return {c: r["unit"] for c, r in frame.attrs.get("reading", {}).items() if r.get("settled") or r.get("asked")}


def load_field_tests(source, name=None, sprocket_pitch_diameter_mm=None, **kwargs):
    """Field condition summaries (Table A1 layout); derives missing sprocket speed and powers.

    Parameters
    ----------
    sprocket_pitch_diameter_mm : float, optional
        Sprocket of the machine [mm] to derive a missing sprocket speed with; the study machine's when omitted.

    Extra keyword arguments go to :func:`load_dataset`.
    """
    from collector_model.model.driving import driving_power, sprocket_speed_from_travel_speed
    from collector_model.model.hydraulics import hydraulic_power

    df = load_dataset(source, FIELD_TESTS, name, **kwargs)
    if "field" not in df:
        df.insert(0, "field", "all")
    if "sprocket_speed_rpm" not in df:
        diameter = sprocket_pitch_diameter_mm or study_machine().sprocket_pitch_diameter_mm
        df["sprocket_speed_rpm"] = sprocket_speed_from_travel_speed(df["travel_speed_m_per_s"], diameter)
    if "hydraulic_power_kw" not in df:
        df["hydraulic_power_kw"] = hydraulic_power(df["pump_pressure_bar"], df["pump_flow_l_per_min"])
    if "driving_power_kw" not in df:
        df["driving_power_kw"] = driving_power(df["sprocket_torque_nm"], df["sprocket_speed_rpm"])
    return _in_schema_order(df, FIELD_TESTS)


def load_hydraulic_tests(source, name=None, **kwargs):
    """Hydraulic-only tests (Table 6 layout); derives hydraulic power from pressure and flow when absent."""
    from collector_model.model.hydraulics import hydraulic_power

    df = load_dataset(source, HYDRAULIC_TESTS, name, **kwargs)
    if "hydraulic_power_kw" not in df:
        if "pump_flow_l_per_min" not in df:
            raise InputError("pump pressure is given without pump flow", file=df.attrs["source"],
                             column="pump_flow_l_per_min", expected="hydraulic_power_kw, or pressure and flow")
        df["hydraulic_power_kw"] = hydraulic_power(df["pump_pressure_bar"], df["pump_flow_l_per_min"])
    return _in_schema_order(df, HYDRAULIC_TESTS)


def _in_schema_order(df, dataset_type):
    """``df`` with its columns in the schema's order, derived ones included: the same table whether a column was
    read or derived, so that a stored table read back has the digest it was saved with."""
    order = [c.name for c in dataset_type.columns if c.name in df]
    if order == list(df.columns):
        return df
    out = df[order]
    out.attrs = dict(df.attrs)
    return out


def _increasing(df, column, name):
    steps = np.diff(df[column].to_numpy())
    if np.any(steps <= 0):
        raise InputError("values must increase strictly from row to row", file=name, column=column,
                         row=(np.flatnonzero(steps <= 0) + 2).tolist(), expected="strictly increasing values")


def load_no_load_fuel(source, name=None, **kwargs):
    """No-load fuel samples (engine speed, fuel rate)."""
    return load_dataset(source, NO_LOAD_FUEL, name, **kwargs)


def load_full_load_curve(source, name=None, **kwargs):
    """Full-load curve (engine speed, torque or power, BSFC), speeds strictly increasing."""
    df = load_dataset(source, FULL_LOAD_CURVE, name, **kwargs)
    _increasing(df, "engine_speed_rpm", df.attrs["source"])
    return df


def load_hst_reference_curve(source, name=None, **kwargs):
    """HST reference efficiency curve (displacement ratio, efficiency), ratios strictly increasing."""
    df = load_dataset(source, HST_REFERENCE, name, **kwargs)
    _increasing(df, "displacement_ratio", df.attrs["source"])
    return df


def loader_options(key, machine):
    """Keyword arguments of ``LOADERS[key]`` that read a table against a machine: its sprocket for a derived
    sprocket speed, and its pressure sensor and flowmeter ranges as the plausible maxima (the study's
    sensors where the specification gives none)."""
    options = {}
    if key in ("field", "hydraulic"):
        options["upper_bounds"] = {
            "pump_pressure_bar": machine.pressure_sensor_max_bar or D.PRESSURE_SENSOR_RANGE_BAR[1],
            "pump_flow_l_per_min": machine.hydraulic_flowmeter_max_l_per_min or D.HYDRAULIC_FLOWMETER_RANGE_L_PER_MIN[1],
        }
    if key == "field":
        options["sprocket_pitch_diameter_mm"] = machine.sprocket_pitch_diameter_mm
    return options


LOADERS = {
    "field": load_field_tests,
    "hydraulic": load_hydraulic_tests,
    "no_load": load_no_load_fuel,
    "full_load": load_full_load_curve,
    "hst_reference": load_hst_reference_curve,
}


#: Source prefix of the embedded tables in :attr:`Datasets.sources` (``default: data/field_tests.csv``).
DEFAULT_SOURCE = "default:"


@dataclass(frozen=True)
class Datasets:
    """The five input tables a calibration is built from (validated DataFrames), and the machine."""

    field: pd.DataFrame
    hydraulic: pd.DataFrame
    no_load: pd.DataFrame
    full_load: pd.DataFrame
    hst_reference: pd.DataFrame
    sources: dict = field(default_factory=dict)
    machine: MachineSpec = field(default_factory=study_machine)

    def with_table(self, key, frame, source):
        """A copy with one table (or, with key ``"machine"``, the machine specification) replaced."""
        return replace(self, **{key: frame}, sources={**self.sources, key: source})

    def digest(self):
        """SHA-256 (hex) of the five tables' contents and the machine constants, whatever the files were called."""
        return self._digest

    @functools.cached_property
    def _digest(self):  # once per Datasets: the tables are never changed in place
        h = hashlib.sha256()
        for key in DATASET_TYPES:
            table = getattr(self, key).copy(deep=False)
            table.attrs = {}  # a column taken from a frame with attrs deep-copies them
            for column in table.columns:  # numbers as their exact bytes, text cells joined
                values = table[column].to_numpy()
                h.update(f"\x1e{key}.{column}\x1f".encode())
                h.update(values.tobytes() if values.dtype.kind == "f" else "\x1f".join(map(str, values)).encode())
        h.update(self.machine.to_toml().encode())
        return h.hexdigest()

    def given_sources(self):
        """Names of the files a user gave (tables and machine), in table order; the study's defaults left out."""
        return [Path(str(s)).name for s in self.sources.values() if s and not str(s).startswith(DEFAULT_SOURCE)]

    def blamed(self, exc):
        """``exc``, raised on these tables together, naming the one file whose numbers are inconsistent.

        With the study's machine, a table the user gave is the one in question: a given table can make one
        of the study's other tables fail (hydraulic tests of a low efficiency leave the study's field table
        no power for the drive), and the message then names the given file and says which default table
        failed where. With another machine, the study's tables still in use are the ones in question: a check
        of a given table against one of them names that default table (``file``), still in use, and the given
        one it was checked against (``against``). An error naming a given file checked against another given
        one (or nothing), or raised on the defaults alone, is returned as it is.
        """
        given = self.given_sources()
        named, against = str(exc.file or ""), exc.against_files
        defaults = [a for a in against if str(a).startswith(DEFAULT_SOURCE)]
        if not given or (exc.file and not named.startswith(DEFAULT_SOURCE) and not defaults):
            return exc
        if not exc.file:
            return type(exc)(exc.message, file=" and ".join(given), column=exc.column, row=exc.row, expected=exc.expected,
                             against=exc.against)
        where = f" at {', '.join(exc.location)}" if exc.location else ""
        if self.machine == study_machine():
            if not named.startswith(DEFAULT_SOURCE):  # a given table checked against a default one: its own problem
                return exc
            mine = [Path(str(a)).name for a in against if not str(a).startswith(DEFAULT_SOURCE)]
            return type(exc)(f"with it, the study's default {self._described(named)} fails{where}: {exc.message}",
                             file=" and ".join(mine or given), expected=exc.expected)
        upload = "upload this machine's"
        if named.startswith(DEFAULT_SOURCE):
            return type(exc)(f"the study's {self._described(named)} is still in use with this machine ({upload}): "
                             f"{exc.message}", file=named, column=exc.column, row=exc.row,
                             against=exc.against or self.sources.get("machine"), expected=exc.expected)
        others = "".join(f" (the study's {self._described(d)} too)" for d in defaults[1:])
        return type(exc)(f"the study's {self._described(defaults[0])} is still in use with this machine ({upload})"
                         f"{others}: {exc.message} (at {', '.join(exc.location) or 'the values'} of {named})",
                         file=defaults[0], against=named, expected=exc.expected)

    def _title(self, source):
        """Lower-case title of the table (or machine specification) a source names."""
        key = next((k for k, s in self.sources.items() if str(s) == str(source)), None)
        if key not in DATASET_TYPES:
            return "machine specification"
        title = DATASET_TYPES[key].title
        return title if title[:2].isupper() else title[0].lower() + title[1:]

    def _described(self, source):
        """``data/field_tests.csv (field condition summaries)`` for a default source."""
        return f"{str(source).removeprefix(DEFAULT_SOURCE).strip()} ({self._title(source)})"

    def unit_choices(self):
        """``{table key: {column: unit}}`` of the tables read in a unit against their header (:func:`settled_units`:
        the Data page's unit choices, the command line's ``--unit``)."""
        return {key: chosen for key in DATASET_TYPES if (chosen := settled_units(getattr(self, key)))}

    def borrowed_keys(self):
        """Keys of the study's default tables in use with another machine (empty for the study's)."""
        if self.machine == study_machine():
            return []
        return [key for key in DATASET_TYPES if str(self.sources.get(key, DEFAULT_SOURCE)).startswith(DEFAULT_SOURCE)]

    def borrowed_tables(self):
        """Titles of the study's default tables in use with another machine (lower case; empty for the study's)."""
        titles = (DATASET_TYPES[key].title for key in self.borrowed_keys())
        return [t if t[:2].isupper() else t[0].lower() + t[1:] for t in titles]


@functools.lru_cache(maxsize=1)
def _default_tables():
    # read once per process: every staged set of uploads starts from them (two readings per upload)
    return {key: LOADERS[key](DATA_DIR / t.default_file) for key, t in DATASET_TYPES.items()}


def default_datasets():
    """The embedded default dataset: the study's machine (see data/README.md for what is published)."""
    tables = {key: frame.copy() for key, frame in _default_tables().items()}  # a caller may change its own
    sources = {k: f"{DEFAULT_SOURCE} data/{t.default_file}" for k, t in DATASET_TYPES.items()}
    return Datasets(**tables, sources={**sources, "machine": f"{DEFAULT_SOURCE} data/{MACHINE_SPEC_FILE}"},
                    machine=MachineSpec.from_toml(DATA_DIR / MACHINE_SPEC_FILE))


def template_csv(dataset_type):
    """A CSV template for a dataset type: its header and the first two rows of the embedded default."""
    dtype = DATASET_TYPES[dataset_type] if isinstance(dataset_type, str) else dataset_type
    df = LOADERS[dtype.key](DATA_DIR / dtype.default_file).head(2)
    cols = [c.name for c in dtype.columns if c.name in df]
    return df[cols].to_csv(index=False)
