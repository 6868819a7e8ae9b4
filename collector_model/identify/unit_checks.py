"""Physical cross-checks of the input tables that a column read in the wrong unit trips.

Each check compares a field-table quantity, after unit conversion, with what another table or the
machine says it must be: pump flow with displacement x speed, hydraulic power with the stationary
tests at the same engine speed, fuel with the no-load line, travel speed with the full-displacement
speed, and the implied efficiencies with (0, 1). A tripped check is a warning
``{"column": ..., "message": ..., "unit": ..., "read": ...}`` naming the column and, where one unit explains
the discrepancy, that unit ("pump_pressure_bar looks like MPa"; ``unit`` None where none does) and the unit it
was read in.
"""

from __future__ import annotations

import numpy as np

from collector_model.errors import InputError
from collector_model.inputs.datasets import DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.inputs.units import column_units
from collector_model.model import engine, hydraulics

#: ``check: (low, high)`` plausible median ratios of the checks (the study's data: flow 0.99, hydraulic power
#: 1.08, fuel over no-load 2.8, travel speed over full-displacement speed at most 0.54).
BANDS = {
    "flow": (0.6, 1.1),
    "hydraulic_power": (0.5, 2.0),
    "fuel_over_no_load": (1.02, 8.0),
    "travel_speed": (0.0, 1.05),
}


def _read_unit(frame, column):
    """``(unit, factor)`` a column was read with (the canonical unit when the frame does not say)."""
    units = column_units(column)
    info = frame.attrs.get("reading", {}).get(column) or {}
    unit = info.get("unit") or next(iter(units), None)
    return unit, info.get("factor") or 1.0


def _given(frame, column):
    """Whether a column was read from the file (not derived from others)."""
    reading = frame.attrs.get("reading")
    return column in frame and (reading is None or column in reading)


def likely_unit(frame, column, ratio):
    """The unit of ``column``'s quantity that best explains values ``ratio`` times too large, or None.

    Parameters
    ----------
    frame : pandas.DataFrame
        A table read by :func:`collector_model.inputs.datasets.load_dataset`.
    column : str
        Canonical column.
    ratio : float
        Observed over plausible value [-].
    """
    unit, read_factor = _read_unit(frame, column)
    best, best_err = None, np.log(3.0)
    for label, u in column_units(column).items():
        f = u.factor * (DEFAULT_FUEL_DENSITY_KG_PER_L if u.volumetric else 1.0)
        err = abs(np.log(ratio * f / read_factor))
        if label != unit and err < best_err:
            best, best_err = label, err
    return best


def _warning(frame, column, ratio, what):
    unit, _f = _read_unit(frame, column)
    guess = likely_unit(frame, column, ratio)
    head = f"{column} looks like {guess}" if guess else f"{column} may be in the wrong unit"
    return {"column": column, "message": f"{head} (read as {unit}): {what}", "unit": guess, "read": unit}


def _outside(value, band):
    return not band[0] < value < band[1]


def _flow_check(field, machine):
    q_th = hydraulics.theoretical_pump_flow(field["engine_speed_rpm"].to_numpy(), machine.pump_displacement_cc_per_rev,
                                            machine.pump_speed_ratio)
    r = float(np.median(field["pump_flow_l_per_min"].to_numpy() / q_th))
    if _outside(r, BANDS["flow"]):
        return _warning(field, "pump_flow_l_per_min", r / 0.95,
                        f"the pump flow is {r:.3g} x displacement x pump speed (a volumetric efficiency, expected "
                        f"{BANDS['flow'][0]:g} to {BANDS['flow'][1]:g})")
    return None


def _stationary_hydraulic_power(hydraulic):
    """``(engine speed [rpm], hydraulic power [kW])`` of the stationary tests with every unit running, sorted."""
    rows = hydraulic
    if "operating_mode" in hydraulic:
        both = hydraulic["operating_mode"].astype(str).str.contains("both", case=False)
        rows = hydraulic[both] if both.any() else hydraulic
    order = np.argsort(rows["engine_speed_rpm"].to_numpy())
    return rows["engine_speed_rpm"].to_numpy()[order], rows["hydraulic_power_kw"].to_numpy()[order]


def _hydraulic_power_check(field, hydraulic):
    n, p_h = _stationary_hydraulic_power(hydraulic)
    if n.size == 0:
        return None
    r = float(np.median(field["hydraulic_power_kw"].to_numpy() / np.interp(field["engine_speed_rpm"].to_numpy(), n, p_h)))
    if not _outside(r, BANDS["hydraulic_power"]):
        return None
    what = (f"the hydraulic power of the field points is {r:.3g} x that of the stationary tests at the same engine "
            "speed")
    if _given(field, "hydraulic_power_kw"):
        p_q = np.asarray(hydraulics.hydraulic_power(field["pump_pressure_bar"], field["pump_flow_l_per_min"]), dtype=float)
        c = float(np.median(p_q / field["hydraulic_power_kw"].to_numpy()))
        if not 0.8 < c < 1.25:  # pressure x flow disagrees with the power column: the power column is off
            return _warning(field, "hydraulic_power_kw", r, what)
    return _warning(field, "pump_pressure_bar", r, what)


def _fuel_check(field, no_load):
    try:
        line = engine.fit_no_load_fuel_line(no_load["engine_speed_rpm"].to_numpy(),
                                            no_load["fuel_rate_kg_per_h"].to_numpy())
    except InputError:  # samples at one engine speed: no line to compare with
        return None
    r = float(np.median(field["fuel_rate_kg_per_h"].to_numpy()
                        / engine.no_load_fuel_rate(field["engine_speed_rpm"].to_numpy(), line)))
    if _outside(r, BANDS["fuel_over_no_load"]):
        low, high = BANDS["fuel_over_no_load"]
        return _warning(field, "fuel_rate_kg_per_h", r / 2.8,
                        f"the field fuel rate is {r:.3g} x the no-load fuel at the same engine speed (a loaded engine "
                        f"burns {low:g} to {high:g} x)")
    return None


def _travel_speed_check(field, machine):
    full = machine.max_travel_speed_m_per_s * field["engine_speed_rpm"].to_numpy() / machine.reference_engine_speed_rpm
    r = float(np.max(field["travel_speed_m_per_s"].to_numpy() / full))
    if _outside(r, BANDS["travel_speed"]):
        return _warning(field, "travel_speed_m_per_s", r / 0.5,
                        f"the travel speed reaches {r:.3g} x the speed at full HST displacement and that engine speed")
    return None


def _efficiency_checks(field):
    out = []
    if not _given(field, "engine_power_kw"):
        return out
    p_e = field["engine_power_kw"].to_numpy()
    eta = (field["hydraulic_power_kw"].to_numpy() + field["driving_power_kw"].to_numpy()) / p_e
    bad = ~((eta > 0) & (eta < 1))
    if bad.any():
        rows = ", ".join(str(i + 1) for i in np.flatnonzero(bad)[:10])
        out.append({"column": "engine_power_kw", "unit": None, "read": "kW",
                    "message": f"engine_power_kw is below the hydraulic plus driving power it delivers (implied "
                               f"efficiency {np.max(eta):.3g}, outside (0, 1)) at row(s) {rows}: a power, pressure, flow, "
                               "torque or speed column in the wrong unit?"})
    brake = p_e / (field["fuel_rate_kg_per_h"].to_numpy() * engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG / 3.6)
    if np.any(brake >= 1):
        out.append(_warning(field, "fuel_rate_kg_per_h", float(np.median(brake)) / 0.2,
                            f"the engine would turn {np.max(brake):.3g} x the fuel energy into work (outside (0, 1))"))
    return out


def unit_warnings(datasets):
    """Cross-checks of the field table against the machine and the other tables.

    Parameters
    ----------
    datasets : collector_model.inputs.datasets.Datasets

    Returns
    -------
    list of dict
        ``{"column": canonical column, "message": text, "unit": suspected unit or None, "read": unit read}``,
        one per tripped check (empty when all pass). A column the user settled the unit of
        (``attrs["reading"]``) keeps its warning but suspects no other unit.
    """
    field, src = datasets.field, datasets.sources
    flow = _flow_check(field, datasets.machine)
    checks = [_against(flow, src, "machine"),
              # a wrong flow already explains a wrong hydraulic power
              None if flow else _against(_compared(_hydraulic_power_check(field, datasets.hydraulic), src, "hydraulic"),
                                         src, "hydraulic"),
              _against(_compared(_fuel_check(field, datasets.no_load), src, "no_load"), src, "no_load"),
              _against(travel := _travel_speed_check(field, datasets.machine), src, "machine"),
              # a wrong travel speed already explains the implied efficiencies
              *(() if travel else _efficiency_checks(field))]
    reading = field.attrs.get("reading", {})
    return [{**c, "unit": None} if (reading.get(c["column"]) or {}).get("settled") else c for c in checks if c]


def _against(warning, sources, other):
    """The warning with ``against``: the source of the table (or machine specification) it was checked against."""
    return None if warning is None else {**warning, "against": str(sources.get(other, other))}


def _compared(warning, sources, other):
    """A check of the field table against another table names both files: either may be the one in error."""
    if warning is None:
        return None
    names = {"hydraulic": "hydraulic tests", "no_load": "no-load samples"}
    return {**warning, "message": f"{warning['message']} (field table: {sources.get('field', 'field')}; "
                                  f"{names[other]}: {sources.get(other, other)}; either may be the one in error)"}
