"""Units of input columns: one table of quantities, unit labels, factors to the canonical unit and header spellings.

Both the table reader (:mod:`collector_model.inputs.datasets`) and the raw-log reader
(:mod:`collector_model.fieldlogs`) take their units from :data:`QUANTITIES`. A canonical column
name carries its unit (``pump_pressure_bar``), so :func:`quantity_of` finds a column's quantity
from its name, and :func:`unit_from_header` reads a unit written at the end of a header
(``Pressure (MPa)`` -> ``("pressure", "MPa")``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector_model import defaults as D
from collector_model.errors import InputError
from collector_model.inputs.columns import header_key


@dataclass(frozen=True)
class Unit:
    """One unit of a quantity.

    Attributes
    ----------
    label : str
        As shown and as given in ``units={column: label}`` (``"MPa"``, ``"L/h"``).
    factor : float or None
        Multiplier to the quantity's canonical unit; None for a volumetric fuel rate, which
        needs the fuel density (see :func:`convert`).
    aliases : tuple of str
        Header spellings (compared as :func:`~collector_model.inputs.columns.header_key`).
    """

    label: str
    factor: float | None
    aliases: tuple = ()


def _units(*units):
    return {u.label: u for u in units}


#: ``{quantity: {unit label: Unit}}``; the first unit of each quantity is its canonical unit.
QUANTITIES = {
    "time": _units(Unit("s", 1.0, ("s", "sec", "secs", "second", "seconds")), Unit("ms", 1e-3, ("ms", "msec")),
                   Unit("min", 60.0, ("min",))),
    "rotational_speed": _units(Unit("rpm", 1.0, ("rpm", "1_min", "min_1", "r_min", "rev_min", "u_min")),
                               Unit("rad/s", 60.0 / (2.0 * np.pi), ("rad_s", "rad_per_s")),
                               Unit("Hz", 60.0, ("hz", "rps", "rev_s", "1_s"))),
    "torque": _units(Unit("N m", 1.0, ("nm", "n_m")), Unit("kN m", 1000.0, ("knm", "kn_m"))),
    "pressure": _units(Unit("bar", 1.0, ("bar",)), Unit("MPa", 10.0, ("mpa",)), Unit("kPa", 0.01, ("kpa",)),
                       Unit("psi", 0.0689475729, ("psi",))),
    "volume_flow": _units(Unit("L/min", 1.0, ("l_per_min", "lpm", "lmin")), Unit("L/h", 1.0 / 60.0, ("l_per_h", "lph")),
                          Unit("mL/min", 1e-3, ("ml_per_min",))),
    "travel_speed": _units(Unit("m/s", 1.0, ("m_per_s", "mps")), Unit("km/h", 1.0 / 3.6, ("km_per_h", "kmh", "kph"))),
    "fuel_mass_rate": _units(Unit("kg/h", 1.0, ("kg_per_h", "kgph")), Unit("L/h", None, ("l_per_h", "lph"))),
    "power": _units(Unit("kW", 1.0, ("kw",))),
}


def unit_aliases(quantity):
    """``{header spelling: unit label}`` of a quantity's units (``{}`` for None)."""
    if quantity is None:
        return {}
    return {header_key(a): u.label for u in QUANTITIES[quantity].values() for a in (u.label, *u.aliases)}


def _split_unit(key, aliases):
    """``(stem, label)`` of the longest alias ending ``key`` after an underscore (or equal to it)."""
    best = None
    for alias, label in aliases.items():
        if (key == alias or key.endswith("_" + alias)) and (best is None or len(alias) > len(best[0])):
            best = (alias, label)
    if best is None:
        return key, None
    return key[:-len(best[0])].rstrip("_"), best[1]


def unit_from_header(header, quantity=None):
    """A header without the unit at its end, and that unit.

    Parameters
    ----------
    header : str
        As written (``"Pressure (MPa)"``, ``"Engine speed [1/min]"``, ``"pump_pressure_bar"``).
    quantity : str, optional
        Only units of this quantity (a key of :data:`QUANTITIES`); all quantities when omitted.

    Returns
    -------
    (str, str or None)
        The header key without the unit (``"pressure"``) and the unit label (``"MPa"``), or the
        whole key and None when no unit is recognised.
    """
    if quantity is not None:
        return _split_unit(header_key(header), unit_aliases(quantity))
    aliases = {}
    for q in QUANTITIES:
        for alias, label in unit_aliases(q).items():
            aliases.setdefault(alias, label)
    return _split_unit(header_key(header), aliases)


def quantity_of(column):
    """Quantity of a canonical column from the unit in its name (``"pump_pressure_bar"`` -> ``"pressure"``), or None."""
    key = header_key(column)
    best = None
    for q, table in QUANTITIES.items():
        canonical = next(iter(table.values()))
        for alias in (header_key(canonical.label), *map(header_key, canonical.aliases)):
            if key.endswith("_" + alias) and (best is None or len(alias) > best[1]):
                best = (q, len(alias))
    return best[0] if best else None


def column_units(column):
    """``{unit label: Unit}`` accepted for a canonical column (``{}`` when it has no unit)."""
    q = quantity_of(column)
    return dict(QUANTITIES[q]) if q else {}


def factor(column, unit):
    """Multiplier from ``unit`` to the canonical unit of ``column`` (None: volumetric fuel, needs a density)."""
    return column_units(column)[unit].factor


def check_fuel_density(rho, name=None, column="fuel_density_kg_per_l"):
    """Raise InputError unless ``rho`` is a plausible fuel density (:data:`collector_model.defaults.FUEL_DENSITY_RANGE_KG_PER_L`).

    Parameters
    ----------
    rho : float
        Fuel density [kg/L].
    name : str, optional
        File name for the message.
    column : str
        Column (or setting) named in the message.
    """
    low, high = D.FUEL_DENSITY_RANGE_KG_PER_L
    if isinstance(rho, bool) or not isinstance(rho, (int, float, np.floating)) or not low < rho < high:
        raise InputError(f"fuel density {rho} kg/L is implausible", file=name, column=column,
                         expected=f"a density between {low:g} and {high:g} kg/L (diesel: about {D.FUEL_DENSITY_KG_PER_L:g})")
