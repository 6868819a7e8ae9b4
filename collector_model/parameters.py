"""Metadata of a parameter (unit, bounds, label, help, file key) declared once, on its dataclass field.

Validators (:func:`check_bounds`), the dashboard's widgets and the documentation all read it from
:func:`parameters`, so a bound or a label is never written twice.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields

from collector_model.errors import InputError, is_finite_number


@dataclass(frozen=True)
class Parameter:
    """What a field holds and which values it accepts.

    Attributes
    ----------
    label : str
        Short description for people, without the unit.
    unit : str
        Unit as written in labels (``"-"`` for a ratio).
    bounds : tuple or None
        ``(low, high, low_inclusive)``: accepted values are ``low <= v`` (or ``low < v``) and ``v <= high``.
    help : str
        One sentence on what the value changes, or empty.
    key : tuple or None
        ``(table, key)`` under which the value is written in its TOML file (table None: top level).
    """

    label: str
    unit: str
    bounds: tuple | None = None
    help: str = ""
    key: tuple | None = None

    @property
    def labelled(self):
        """Label with its unit in brackets ("Working width [m]")."""
        return f"{self.label} [{self.unit}]" if self.unit else self.label

    def accepts(self, value):
        """Whether ``value`` is a finite number within the bounds (True without bounds)."""
        if self.bounds is None:
            return True
        low, high, inclusive = self.bounds
        return is_finite_number(value) and (value >= low if inclusive else value > low) and value <= high

    @property
    def expected(self):
        """The bounds as text for an error message ("a number > 0 and <= 20")."""
        low, high, inclusive = self.bounds
        return f"a number {'>=' if inclusive else '>'} {low:g} and <= {high:g}"


def parameter(default=MISSING, *, label, unit, bounds=None, help="", key=None):
    """A dataclass field carrying its :class:`Parameter` metadata (omit ``default`` for a required field)."""
    meta = {"parameter": Parameter(label, unit, bounds, help, key)}
    return field(metadata=meta) if default is MISSING else field(default=default, metadata=meta)


def parameters(cls):
    """``{field name: Parameter}`` of the fields of a dataclass (or instance) declared with :func:`parameter`."""
    return {f.name: f.metadata["parameter"] for f in fields(cls) if "parameter" in f.metadata}


def check_bounds(obj, what):
    """Raise InputError naming the first field of ``obj`` outside its bounds (None values are skipped).

    ``what`` starts the message ("scenario", "machine specification").
    """
    for name, p in parameters(obj).items():
        v = getattr(obj, name)
        if v is None or p.bounds is None:
            continue
        if not p.accepts(v):
            raise InputError(f"{what} {name} = {v!r} is impossible", column=name, expected=p.expected)
