"""Session set-up and fixtures.

Projects the dashboard and the command line save go to a SQLite file of this test run, never the
user's. The embedded default datasets and their calibration are built once for the whole run: tests
take them as arguments (``ds``, ``report``, ``cal``) instead of calibrating at import time or per
module. They are shared, so a test that needs a changed table builds a copy (``ds.with_table``).
"""

import os
import tempfile

import pytest

from collector_model.identify.calibration import calibrate
from collector_model.inputs.datasets import default_datasets

# Set before any test opens the store: every test process gets its own empty SQLite file.
if not os.environ.get("COLLECTOR_DB_URL"):
    os.environ["COLLECTOR_DB_URL"] = f"sqlite:///{tempfile.mkdtemp(prefix='collector-test-db-')}/projects.sqlite"


def _worker_postgres_database():
    """Give each parallel worker (pytest -n) its own PostgreSQL database: the storage tests empty theirs."""
    url, worker = os.environ.get("COLLECTOR_TEST_POSTGRES_URL", "").strip(), os.environ.get("PYTEST_XDIST_WORKER")
    if not url or not worker:
        return
    import sqlalchemy as sa

    base = sa.engine.make_url(url)
    name = f"{base.database}_{worker}"
    admin = sa.create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        if not connection.execute(sa.text("SELECT 1 FROM pg_database WHERE datname = :n"), {"n": name}).first():
            connection.execute(sa.text(f'CREATE DATABASE "{name}"'))
    admin.dispose()
    os.environ["COLLECTOR_TEST_POSTGRES_URL"] = base.set(database=name).render_as_string(hide_password=False)


_worker_postgres_database()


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
