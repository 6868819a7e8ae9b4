"""Sensitivity of the design optimiser's best design: fuel per hectare along each decision variable and over two.

Every design of a line or a map is evaluated by :meth:`~collector_model.studies.design.DesignProblem.fuel_per_hectare_many`,
so a stall margin's jam runs of many designs are integrated together.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from collector_model.errors import InputError


def sensitivity_lines(result, n_points=41):
    """Fuel per hectare against each variable over its bounds, the others at the best design.

    Returns
    -------
    pandas.DataFrame
        ``variable``, ``value``, ``fuel_l_per_ha`` (NaN where infeasible), ``feasible``, ``failing_constraint``.
    """
    p = result.problem
    best = np.array([result.values[v.key] for v in p.variables])
    points = [(var, i, x) for i, var in enumerate(p.variables) for x in np.linspace(var.low, var.high, n_points)]
    designs = []
    for _var, i, x in points:
        values = best.copy()
        values[i] = x
        designs.append(values)
    rows = [{"variable": var.key, "value": x, "fuel_l_per_ha": fuel, "feasible": not failing,
             "failing_constraint": ", ".join(failing)}
            for (var, _i, x), (fuel, failing, _) in zip(points, p.fuel_per_hectare_many(designs), strict=True)]
    return pd.DataFrame(rows)


def sensitivity_map(result, keys=None, n_points=21):
    """Fuel per hectare over two variables (the first two unless ``keys`` names them), the others at the best.

    Returns
    -------
    (str, str, ndarray, ndarray, ndarray)
        The two keys, their values (``n_points`` each) and fuel per hectare of shape
        ``(n_points, n_points)`` indexed ``[second, first]`` (NaN where infeasible).
    """
    p = result.problem
    by_key = {v.key: i for i, v in enumerate(p.variables)}
    keys = tuple(keys or [v.key for v in p.variables[:2]])
    if len(keys) != 2 or any(k not in by_key for k in keys) or keys[0] == keys[1]:
        raise InputError(f"a sensitivity map needs two different decision variables, got {', '.join(keys) or 'none'}",
                         expected="two of " + ", ".join(by_key))
    (ia, ib) = (by_key[k] for k in keys)
    va = np.linspace(p.variables[ia].low, p.variables[ia].high, n_points)
    vb = np.linspace(p.variables[ib].low, p.variables[ib].high, n_points)
    best = np.array([result.values[v.key] for v in p.variables])
    designs = []
    for b in vb:
        for a in va:
            values = best.copy()
            values[ia], values[ib] = a, b
            designs.append(values)
    z = np.array([fuel for fuel, _failing, _ in p.fuel_per_hectare_many(designs)]).reshape(n_points, n_points)
    return keys[0], keys[1], va, vb, z
