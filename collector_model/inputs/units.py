"""Units of input columns: one table of quantities, unit labels, factors to the canonical unit and header spellings.

Both the table reader (:mod:`collector_model.inputs.datasets`) and the raw-log reader
(:mod:`collector_model.fieldlogs`) take their units from :data:`QUANTITIES`. A canonical column
name carries its unit (``pump_pressure_bar``), so :func:`quantity_of` finds a column's quantity
from its name, and :func:`unit_from_header` reads a unit written at the end of a header
(``Pressure (MPa)`` -> ``("pressure", "MPa")``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache
from types import MappingProxyType

import numpy as np

from collector_model import defaults as D
from collector_model.errors import InputError
from collector_model.inputs.columns import KEY_CACHE_SIZE, header_key


@dataclass(frozen=True)
class Unit:
    """One unit of a quantity.

    Attributes
    ----------
    label : str
        As shown and as given in ``units={column: label}`` (``"MPa"``, ``"L/h"``).
    factor : float
        Multiplier to the quantity's canonical unit; for a volumetric fuel rate, to kg/h per kg/L
        of fuel density (see ``volumetric``).
    aliases : tuple of str
        Header spellings (compared as :func:`~collector_model.inputs.columns.header_key`).
    volumetric : bool
        A fuel volume rate: the value times ``factor`` is then multiplied by the fuel density [kg/L].
    """

    label: str
    factor: float
    aliases: tuple = ()
    volumetric: bool = False


def _units(*units):
    return {u.label: u for u in units}


# exact definitions: pound 0.45359237 kg, foot 0.3048 m, inch 0.0254 m, standard gravity 9.80665 m/s2
_LBF_N = 0.45359237 * 9.80665
_LB_FT_NM = _LBF_N * 0.3048
_PSI_BAR = _LBF_N / 0.0254 ** 2 / 1e5
_US_GAL_L = 231 * 0.0254 ** 3 * 1000

#: ``{quantity: {unit label: Unit}}``; the first unit of each quantity is its canonical unit.
QUANTITIES = {
    "time": _units(Unit("s", 1.0, ("s", "sec", "secs", "second", "seconds")), Unit("ms", 1e-3, ("ms", "msec")),
                   Unit("min", 60.0, ("min",))),
    "rotational_speed": _units(Unit("rpm", 1.0, ("rpm", "1_min", "min_1", "r_min", "rev_min", "u_min", "revs_min")),
                               Unit("rad/s", 60.0 / (2.0 * np.pi), ("rad_s", "rad_per_s")),
                               Unit("Hz", 60.0, ("hz", "rps", "rev_s", "1_s"))),
    "torque": _units(Unit("N m", 1.0, ("nm", "n_m", "newton_metre", "newton_meter")),
                     Unit("kN m", 1000.0, ("knm", "kn_m")),
                     Unit("lbf ft", _LB_FT_NM, ("lbf_ft", "ft_lbf", "lb_ft", "ft_lb", "ftlb", "lbft"))),
    "pressure": _units(Unit("bar", 1.0, ("bar",)), Unit("MPa", 10.0, ("mpa",)), Unit("kPa", 0.01, ("kpa",)),
                       Unit("Pa", 1e-5, ("pa",)), Unit("psi", _PSI_BAR, ("psi", "psig"))),
    "volume_flow": _units(Unit("L/min", 1.0, ("l_per_min", "lpm", "lmin", "l_m")), Unit("L/h", 1.0 / 60.0, ("l_per_h", "lph")),
                          Unit("mL/min", 1e-3, ("ml_per_min",)), Unit("L/s", 60.0, ("l_per_s", "lps")),
                          Unit("m3/h", 1000.0 / 60.0, ("m3_per_h", "m_3_h", "m3h")),
                          Unit("gal/min", _US_GAL_L, ("gpm", "gal_per_min", "us_gpm"))),
    "travel_speed": _units(Unit("m/s", 1.0, ("m_per_s", "mps")), Unit("km/h", 1.0 / 3.6, ("km_per_h", "kmh", "kph")),
                           Unit("m/min", 1.0 / 60.0, ("m_per_min",)), Unit("mph", 0.44704, ("mph", "mi_h"))),
    "fuel_mass_rate": _units(Unit("kg/h", 1.0, ("kg_per_h", "kgph")), Unit("g/h", 1e-3, ("g_per_h",)),
                             Unit("g/min", 0.06, ("g_per_min",)), Unit("g/s", 3.6, ("g_per_s",)),
                             Unit("L/h", 1.0, ("l_per_h", "lph"), volumetric=True),
                             Unit("L/min", 60.0, ("l_per_min", "lpm"), volumetric=True),
                             Unit("mL/min", 0.06, ("ml_per_min",), volumetric=True),
                             Unit("mL/s", 3.6, ("ml_per_s",), volumetric=True)),
    "power": _units(Unit("kW", 1.0, ("kw",)), Unit("W", 1e-3, ("w", "watt", "watts")),
                    Unit("hp", 550 * _LB_FT_NM / 1000, ("hp", "bhp")),
                    Unit("PS", 75 * 9.80665 / 1000, ("ps", "cv"))),
    "specific_fuel": _units(Unit("g/kWh", 1.0, ("g_per_kwh", "g_kw_h")), Unit("kg/kWh", 1000.0, ("kg_per_kwh",))),
    # a ratio's canonical "unit" is its name's ending (displacement_ratio, efficiency)
    "ratio": _units(Unit("-", 1.0, ("ratio", "efficiency", "fraction", "frac")), Unit("%", 0.01, ("pct", "percent"))),
}


#: Words a header may name a quantity by besides its column's own (``Motor revolutions (U/min)``); header keys.
QUANTITY_WORDS = {
    "rotational_speed": {"speed", "revolutions", "revs", "rev", "rpm", "n", "motor", "mot", "drehzahl"},
    "travel_speed": {"speed", "velocity", "v", "gps", "ground"},
    "pressure": {"pressure", "p"},
    "volume_flow": {"flow", "q", "rate"},
    "torque": {"torque", "moment", "t"},
    "fuel_mass_rate": {"fuel", "consumption"},
    "power": {"power"},
}


@cache
def unit_aliases(quantity):
    """``{header spelling: unit label}`` of a quantity's units (empty for None), read-only: it is built once."""
    if quantity is None:
        return MappingProxyType({})
    return MappingProxyType({key: u.label for u in QUANTITIES[quantity].values()
                             for a in (u.label, *u.aliases) if (key := header_key(a))})


@lru_cache(maxsize=1)
def _all_unit_aliases():
    """:func:`unit_aliases` of every quantity, the first quantity's label where two share a spelling."""
    aliases = {}
    for q in QUANTITIES:
        for alias, label in unit_aliases(q).items():
            aliases.setdefault(alias, label)
    return MappingProxyType(aliases)


def _split_unit(key, aliases):
    """``(stem, label)`` of the longest alias ending ``key`` after an underscore (or equal to it), else of the
    longest starting it before one (``km_h_travel_speed``)."""
    best = None
    for alias, label in aliases.items():
        if (key == alias or key.endswith("_" + alias)) and (best is None or len(alias) > len(best[0])):
            best = (alias, label)
    if best is not None:
        return key[:-len(best[0])].rstrip("_"), best[1]
    for alias, label in aliases.items():
        if key.startswith(alias + "_") and (best is None or len(alias) > len(best[0])):
            best = (alias, label)
    return (key, None) if best is None else (key[len(best[0]) + 1:], best[1])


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
    return _unit_from_key(header_key(header), quantity)


@lru_cache(maxsize=KEY_CACHE_SIZE)
def _unit_from_key(key, quantity):
    return _split_unit(key, _all_unit_aliases() if quantity is None else unit_aliases(quantity))


def quantity_of(column):
    """Quantity of a canonical column from the unit in its name (``"pump_pressure_bar"`` -> ``"pressure"``), or None."""
    return _quantity_of_key(header_key(column))


@lru_cache(maxsize=KEY_CACHE_SIZE)
def _quantity_of_key(key):
    best = None
    for q, table in QUANTITIES.items():
        canonical = next(iter(table.values()))
        for alias in filter(None, (header_key(canonical.label), *map(header_key, canonical.aliases))):
            if (key == alias or key.endswith("_" + alias)) and (best is None or len(alias) > best[1]):
                best = (q, len(alias))
    return best[0] if best else None


def column_units(column):
    """``{unit label: Unit}`` accepted for a canonical column (``{}`` when it has no unit)."""
    q = quantity_of(column)
    return dict(QUANTITIES[q]) if q else {}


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


def header_unit(column, header):
    """Unit label written in ``header`` for canonical ``column`` (``"Pressure (MPa)"`` -> ``"MPa"``), or None."""
    q = quantity_of(column)
    return unit_from_header(header, q)[1] if q else None


def reading_unit(column, header, chosen=None, name=None, override=False):
    """The unit a column is read in: the chosen one, else the header's, else the canonical unit.

    With ``override`` the chosen unit replaces the one written in the header (the user settled that the
    header is wrong, e.g. MPa values under ``pump_pressure_bar``).

    Parameters
    ----------
    column : str
        Canonical column (or log channel) name.
    header : str
        The header it was read from, as written.
    chosen : str, optional
        Unit label the user chose.
    name : str, optional
        File name for messages.

    Raises
    ------
    InputError
        For an unknown unit, or a chosen unit that contradicts the unit written in the header.
    """
    units = column_units(column)
    written = header_unit(column, header)
    if chosen in (None, ""):
        return written or next(iter(units), None)
    if chosen not in units:
        raise InputError(f"unknown unit '{chosen}'", file=name, column=column,
                         expected=f"one of {', '.join(units) or 'no unit (text)'}")
    if written is not None and written != chosen and not override:
        raise InputError(f"the header '{header}' says {written} but {chosen} was chosen for {column}", file=name,
                         column=column, expected=f"the unit {written} written in the header, or a header without a unit")
    return chosen


def conversion_factor(column, unit, fuel_density_kg_per_l=None, name=None):
    """Multiplier from ``unit`` to the canonical unit of ``column`` (a volume fuel rate times the fuel density [kg/L])."""
    u = column_units(column).get(unit)
    if u is None:
        return 1.0
    if u.volumetric:
        check_fuel_density(fuel_density_kg_per_l, name, column)
        return u.factor * fuel_density_kg_per_l
    return u.factor
