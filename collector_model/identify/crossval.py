"""Leave-one-field-out cross-validation: calibrate without a field, predict it."""

from __future__ import annotations

import numpy as np
import pandas as pd

from collector_model.errors import ImplausibleCalibrationError, InputError
from collector_model.identify.calibration import calibrate
from collector_model.identify.reconstruction import published_correction_factor, reconstruct_hst_reference
from collector_model.identify.validation import QUANTITIES, validate
from collector_model.metrics import METRIC_NAMES, fit_metrics


def rebuilds_hst_reference(datasets, hst_reference="auto"):
    """Whether cross-validation rebuilds the HST reference curve per fold (see :func:`cross_validate_by_field`).

    Parameters
    ----------
    datasets : Datasets
    hst_reference : {"auto", "rebuild", "keep"}
        ``auto`` rebuilds a reconstructed curve and keeps a measured one.
    """
    if hst_reference not in ("auto", "rebuild", "keep"):
        raise InputError(f"unknown HST reference handling '{hst_reference}'", expected="auto, rebuild or keep")
    return hst_reference == "rebuild" or (
        hst_reference == "auto" and "_reconstructed" in str(datasets.sources.get("hst_reference", "")))


def training_datasets(datasets, train, name, hst_reference="auto", **calibrate_kwargs):
    """The datasets with the field table ``train``, and its HST reference curve rebuilt from ``train`` if asked.

    The rebuilt curve is :func:`~collector_model.identify.reconstruction.reconstruct_hst_reference` of the
    training conditions' field efficiencies, divided by the published correction factor, as the shipped
    reconstructed file is from all conditions.

    Parameters
    ----------
    datasets : Datasets
    train : pandas.DataFrame
        The training conditions' field table.
    name : str
        Source name of the training table (shown in messages and provenance).
    hst_reference : {"auto", "rebuild", "keep"}
        As in :func:`rebuilds_hst_reference`.
    **calibrate_kwargs
        Passed to :func:`~collector_model.identify.calibration.calibrate` when the curve is rebuilt.
    """
    ds = datasets.with_table("field", train, name)
    if not rebuilds_hst_reference(datasets, hst_reference):
        return ds
    points = calibrate(ds, **calibrate_kwargs).hst_points
    curve = reconstruct_hst_reference(points["displacement_ratio"], points["field_efficiency"],
                                      published_correction_factor())
    return ds.with_table("hst_reference", curve, f"reconstructed from {name}")


def cross_validate_by_field(datasets, scenario=None, hst_reference="auto", load="representative", **calibrate_kwargs):
    """Calibrate on all fields but one and validate on the held-out one, for every field.

    Parameters
    ----------
    datasets : Datasets
        Its field table needs a ``field`` column with two or more fields.
    scenario : Scenario, optional
    hst_reference : {"auto", "rebuild", "keep"}
        ``rebuild``: the HST reference curve of each fold is reconstructed from its training fields
        only, so the held-out field did not shape it; ``keep``: the table given is used in every fold
        (right for a measured manufacturer curve); ``auto``: rebuild when the curve's source is a
        reconstructed file (name containing ``_reconstructed``), as the embedded default is.
    load : {"representative", "measured"}
        How the held-out conditions are loaded (:func:`~collector_model.identify.validation.validate`).
    **calibrate_kwargs
        Passed to :func:`~collector_model.identify.calibration.calibrate`.

    Returns
    -------
    (pandas.DataFrame, dict, pandas.DataFrame)
        Per-field metrics (one row per held-out field and quantity, with a ``calibration_refused`` text
        that is empty where the fold's calibration was used), pooled metrics over the held-out predictions
        of the folds whose calibration was used (quantity -> metrics), and their held-out pairs.

    A fold whose training fields identify an implausible calibration
    (:class:`~collector_model.errors.ImplausibleCalibrationError`) predicts nothing: its rows carry
    the reason and undefined metrics, and it is left out of the pooled metrics. If every fold is
    refused, the first refusal is raised.
    """
    f = datasets.field
    fields = pd.unique(f["field"])
    if len(fields) < 2:
        raise InputError("cross-validation by field needs two or more fields", file=datasets.sources.get("field"),
                         column="field", expected="a field column naming at least two fields")
    rows, pairs, refusals = [], [], []
    for held_out in fields:
        train = f[f["field"] != held_out].reset_index(drop=True)
        test = f[f["field"] == held_out].reset_index(drop=True)
        train.attrs, test.attrs = dict(f.attrs), dict(f.attrs)
        try:
            ds = training_datasets(datasets, train, f"{datasets.sources.get('field')} without {held_out}", hst_reference,
                                   **calibrate_kwargs)
            cal = calibrate(ds, **calibrate_kwargs).calibration
        except ImplausibleCalibrationError as exc:
            refusals.append(exc)
            undefined = {name: 0 if name == "n" else np.nan for name in METRIC_NAMES}
            rows += [{"held_out_field": held_out, "quantity": label, **undefined, "calibration_refused": str(exc)}
                     for _col, label in QUANTITIES.values()]
            continue
        result = validate(cal, test, scenario, load=load)
        pairs.append(result.pairs.assign(held_out_field=held_out))
        for key, metrics in result.metrics.items():
            rows.append({"held_out_field": held_out, "quantity": QUANTITIES[key][1], **metrics, "calibration_refused": ""})
    if not pairs:
        raise refusals[0]
    all_pairs = pd.concat(pairs, ignore_index=True)
    pooled = {key: fit_metrics(all_pairs[f"measured_{col}"].to_numpy(float),
                               all_pairs[f"simulated_{col}"].to_numpy(float))
              for key, (col, _label) in QUANTITIES.items()}
    return pd.DataFrame(rows), pooled, all_pairs


__all__ = ["cross_validate_by_field", "rebuilds_hst_reference", "training_datasets"]
