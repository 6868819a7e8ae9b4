"""Alembic migrations of the project database (run by :func:`collector_model.projects.store.migrate`)."""
