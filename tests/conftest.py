"""Test session set-up: the dashboard and command line save projects into a database of the test run only."""

import os
import tempfile

# Set before any test imports the store: every test process gets its own empty SQLite file, never the user's.
if not os.environ.get("COLLECTOR_DB_URL"):
    os.environ["COLLECTOR_DB_URL"] = f"sqlite:///{tempfile.mkdtemp(prefix='collector-test-db-')}/projects.sqlite"
