"""Session fixtures: the embedded default datasets and their calibration, built once for the whole run.

Tests take them as arguments (``ds``, ``report``, ``cal``) instead of calibrating at import time or per
module. They are shared, so a test that needs a changed table builds a copy (``ds.with_table``).
"""

import pytest

from collector_model.identify.calibration import calibrate
from collector_model.inputs.datasets import default_datasets


@pytest.fixture(scope="session")
def ds():
    """The embedded default datasets (:func:`~collector_model.inputs.datasets.default_datasets`)."""
    return default_datasets()


@pytest.fixture(scope="session")
def report(ds):
    """The calibration report of the default datasets."""
    return calibrate(ds)


@pytest.fixture(scope="session")
def cal(report):
    """The default calibration."""
    return report.calibration
