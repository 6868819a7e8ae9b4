"""Leave-one-field-out cross-validation: calibrate without a field, predict it."""

from __future__ import annotations

import pandas as pd

from collector_model.identify.calibration import calibrate
from collector_model.identify.validation import QUANTITIES, validate
from collector_model.metrics import fit_metrics


def cross_validate_by_field(datasets, scenario=None, **calibrate_kwargs):
    """Calibrate on all fields but one and validate on the held-out one, for every field.

    Parameters
    ----------
    datasets : Datasets
        Its field table needs a ``field`` column with two or more fields.
    scenario : Scenario, optional
    **calibrate_kwargs
        Passed to :func:`~collector_model.identify.calibration.calibrate`.

    Returns
    -------
    (pandas.DataFrame, dict, pandas.DataFrame)
        Per-field metrics (one row per held-out field and quantity), pooled metrics over all
        held-out predictions (quantity -> metrics), and the held-out pairs.
    """
    from collector_model.errors import InputError

    f = datasets.field
    fields = pd.unique(f["field"])
    if len(fields) < 2:
        raise InputError("cross-validation by field needs two or more fields", file=datasets.sources.get("field"),
                         column="field", expected="a field column naming at least two fields")
    rows, pairs = [], []
    for held_out in fields:
        train = f[f["field"] != held_out].reset_index(drop=True)
        test = f[f["field"] == held_out].reset_index(drop=True)
        train.attrs, test.attrs = dict(f.attrs), dict(f.attrs)
        cal = calibrate(datasets.with_table("field", train, f"{datasets.sources.get('field')} without {held_out}"),
                        **calibrate_kwargs).calibration
        result = validate(cal, test, scenario)
        pairs.append(result.pairs.assign(held_out_field=held_out))
        for key, metrics in result.metrics.items():
            rows.append({"held_out_field": held_out, "quantity": QUANTITIES[key][1], **metrics})
    all_pairs = pd.concat(pairs, ignore_index=True)
    pooled = {key: fit_metrics(all_pairs[f"measured_{col}"].to_numpy(float),
                                      all_pairs[f"simulated_{col}"].to_numpy(float))
              for key, (col, _label) in QUANTITIES.items()}
    return pd.DataFrame(rows), pooled, all_pairs


__all__ = ["cross_validate_by_field"]
