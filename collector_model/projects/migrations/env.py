"""Alembic environment: migrations run on the connection :func:`collector_model.projects.store.migrate` passes."""

from alembic import context

from collector_model.projects.models import metadata

connection = context.config.attributes["connection"]
context.configure(connection=connection, target_metadata=metadata, render_as_batch=True)
with context.begin_transaction():
    context.run_migrations()
