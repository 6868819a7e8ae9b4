"""The SHA-256 of the zip a project was imported from (a zip imported twice makes one project).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-20
"""

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade():
    # A column and a unique index, not a batch table copy: on SQLite the copy would drop the projects table,
    # and with foreign keys on that deletes every project's blobs and history.
    op.add_column("projects", sa.Column("import_digest", sa.String(64), nullable=True))
    op.create_index("ix_projects_import_digest", "projects", ["import_digest"], unique=True)


def downgrade():
    op.drop_index("ix_projects_import_digest", "projects")
    op.drop_column("projects", "import_digest")
