"""Every ``fit_*`` of the model and the identification returns one kind of result: a frozen object with ``r2`` [-],
``rmse`` (in the unit of the fitted quantity, named in its docstring), ``n`` and the fitted values."""

import dataclasses
import importlib
import inspect
import pkgutil

import numpy as np
import pandas as pd
import pytest

import collector_model.identify as identify_pkg
import collector_model.model as model_pkg
from collector_model.identify import validation
from collector_model.model import driving, engine, governor, hydraulics

SPEEDS = np.array([1500.0, 1800.0, 2100.0, 2400.0, 2700.0, 1600.0, 2000.0, 2500.0])
CURVE = engine.FullLoadCurve((1200.0, 1800.0, 2400.0, 3000.0), (95.0, 100.0, 98.0, 90.0), (250.0, 240.0, 245.0, 260.0))
REFERENCE = driving.HstEfficiencyCurve((0.1, 0.5, 0.9), (0.5, 0.8, 0.7))

#: Each fit called on samples of its model (the names must be every ``fit_*`` found below).
CALLS = {
    "fit_no_load_fuel_line": lambda: engine.fit_no_load_fuel_line(SPEEDS, 0.3 + 0.5 * SPEEDS / 1000),
    "fit_willans_line": lambda: engine.fit_willans_line(SPEEDS, SPEEDS / 200, 0.4 + SPEEDS / 1e4 + 0.25 * SPEEDS / 200),
    "fit_willans_line_from_full_load": lambda: engine.fit_willans_line_from_full_load(
        CURVE, engine.NoLoadFuelLine(0.4, 0.45)),
    "fit_volumetric_efficiency": lambda: hydraulics.fit_volumetric_efficiency(SPEEDS, SPEEDS * 0.0095, 14.0, 0.7),
    "fit_hydraulic_efficiency": lambda: hydraulics.fit_hydraulic_efficiency([3.0, 3.5, 4.2], [4.2, 4.9, 5.8]),
    "fit_hst_correction_factor": lambda: driving.fit_hst_correction_factor([0.2, 0.4, 0.6], [0.55, 0.68, 0.75],
                                                                           REFERENCE),
    "fit_governor_droop": lambda: governor.fit_governor_droop([2000.0, 2000.0, 2600.0, 2600.0],
                                                              [1950.0, 1900.0, 2580.0, 2555.0], [2.0, 4.0, 2.0, 4.0]),
    "fit_droop_to_tests": lambda: governor.fit_droop_to_tests(pd.DataFrame({
        "set_engine_speed_rpm": [2000.0, 2000.0, 2600.0, 2600.0], "engine_speed_rpm": [1950.0, 1900.0, 2580.0, 2555.0],
        "engine_power_kw": [2.0, 4.0, 2.0, 4.0]})),
    "fit_regression_line": lambda: validation.fit_regression_line([1.0, 2.0, 3.0, 4.0], [1.1, 1.9, 3.2, 3.9]),
}


def _fits():
    found = {}
    for pkg in (model_pkg, identify_pkg):
        for info in pkgutil.iter_modules(pkg.__path__):
            module = importlib.import_module(f"{pkg.__name__}.{info.name}")
            for name, fn in inspect.getmembers(module, inspect.isfunction):
                if name.startswith("fit_") and fn.__module__ == module.__name__:
                    found[name] = fn
    return found


def test_every_fit_is_listed():
    assert set(_fits()) == set(CALLS)


@pytest.mark.parametrize("name", sorted(CALLS))
def test_every_fit_returns_a_frozen_result_with_r2_rmse_and_n(name):
    result = CALLS[name]()
    assert dataclasses.is_dataclass(result) and result.__dataclass_params__.frozen
    fields = {f.name for f in dataclasses.fields(result)}
    assert {"r2", "rmse", "n"} <= fields and len(fields) > 3  # the statistics and the fitted values
    assert isinstance(result.n, int) and result.n > 0
    assert np.isfinite(result.rmse) and result.rmse >= 0 and result.r2 <= 1
    doc = inspect.getdoc(type(result))
    rmse_doc = doc[doc.index("rmse :"):].split("\n")[1]
    assert "[" in rmse_doc and "]" in rmse_doc, f"{type(result).__name__}.rmse states no unit"
