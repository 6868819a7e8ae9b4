"""Scenario files: small TOML documents that change the baseline machine and the field it works in.

Every key is optional. Keys, tables, units and bounds are those declared on the fields of
:class:`~collector_model.model.simulation.Scenario` (:func:`scenario_key_reference` lists them);
the README's "Design studies" section shows a complete file, checked against them by the tests.
"""

from __future__ import annotations

from pathlib import Path

import tomli_w

from collector_model.errors import InputError, is_finite_number
from collector_model.files import read_regular_bytes
from collector_model.inputs.documents import parse_toml
from collector_model.model.simulation import Scenario
from collector_model.parameters import parameters

#: (table, key) in the TOML file -> Scenario field, from the fields' metadata.
SCENARIO_KEYS = {p.key: name for name, p in parameters(Scenario).items()}
_TABLES = ("hydraulics", "driving", "field")


def scenario_from_dict(doc, name="scenario.toml"):
    """Build a Scenario from a parsed scenario document; unknown keys and bad values raise InputError."""
    if not isinstance(doc, dict):
        raise InputError("a scenario must be a TOML table", file=name)
    values = {}
    for key, value in doc.items():
        if key in _TABLES:
            if not isinstance(value, dict):
                raise InputError(f"[{key}] must be a table", file=name, column=key)
            for sub, v in value.items():
                if (key, sub) == ("hydraulics", "enabled"):
                    if not isinstance(v, bool):
                        raise InputError(f"hydraulics.enabled = {v!r}", file=name, column="hydraulics.enabled",
                                         expected="true or false")
                    values["driving_only"] = not v
                elif (key, sub) in SCENARIO_KEYS:
                    values[SCENARIO_KEYS[(key, sub)]] = v
                else:
                    known = ", ".join(k for (t, k) in SCENARIO_KEYS if t == key)
                    raise InputError(f"unknown key '{key}.{sub}'", file=name, column=f"{key}.{sub}",
                                     expected=f"one of {known}" + (", enabled" if key == "hydraulics" else ""))
        elif (None, key) in SCENARIO_KEYS:
            values[key] = value
        else:
            raise InputError(f"unknown key '{key}'", file=name, column=key,
                             expected="name, [hydraulics], [driving] or [field]")
    if "name" in values and not isinstance(values["name"], str):
        raise InputError(f"name = {values['name']!r:.60}", file=name, column="name", expected="a text")
    for k, v in values.items():
        if k not in ("name", "pump", "driving_only") and (isinstance(v, bool) or not isinstance(v, (int, float))
                                                          or isinstance(v, int) and not is_finite_number(v)):
            raise InputError(f"{_toml_key(k)} = {v!r:.60} is not a number", file=name, column=_toml_key(k),
                             expected="a number")
    try:
        return Scenario(**{k: float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                           for k, v in values.items()})
    except InputError as exc:
        raise InputError(exc.message.replace(exc.column or "", _toml_key(exc.column)), file=name,
                         column=_toml_key(exc.column), expected=exc.expected) from None


def scenario_key_reference():
    """One row per scenario file key: ``table.key``, Scenario field, unit, bounds as text, label and help."""
    rows = [{"key": "hydraulics.enabled", "field": "driving_only", "unit": "", "accepted": "true or false",
             "label": "Hydraulic working system on (false: driving unit only)", "help": ""}]
    for name, p in parameters(Scenario).items():
        table, key = p.key
        rows.append({"key": f"{table}.{key}" if table else key, "field": name, "unit": p.unit,
                     "accepted": p.expected if p.bounds else "", "label": p.label, "help": p.help})
    return rows


def _toml_key(field_name):
    """The ``table.key`` a Scenario field is written under in a scenario file."""
    return next((f"{t}.{k}" if t else k for (t, k), f in SCENARIO_KEYS.items() if f == field_name), field_name)


def load_scenario(source, name=None):
    """Read a scenario TOML file (path, bytes or text)."""
    if isinstance(source, (bytes, bytearray)):
        raw = bytes(source)
    elif isinstance(source, str) and "\n" in source:
        raw = source.encode("utf-8")
    else:
        name = name or Path(source).name
        try:
            raw = read_regular_bytes(source, name)
        except OSError as exc:
            raise InputError(f"cannot read the file: {exc.strerror or exc}", file=name) from None
    name = name or "scenario.toml"
    return scenario_from_dict(parse_toml(raw, name, "a scenario TOML file (see the README)"), name)


def scenario_to_toml(scenario):
    """TOML text of a scenario; :func:`load_scenario` reads it back to an equal Scenario."""
    doc = {"name": scenario.name}
    tables = {t: {} for t in _TABLES}
    for (table, key), field_name in SCENARIO_KEYS.items():
        value = getattr(scenario, field_name)
        if table is not None and value is not None:
            tables[table][key] = value
    tables["hydraulics"]["enabled"] = not scenario.driving_only
    doc.update(tables)
    return tomli_w.dumps(doc)


