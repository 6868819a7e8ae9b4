"""History of the calibrations a project has used.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15
"""

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade():
    op.create_table(
        "calibration_history",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("project_id", sa.String(64), sa.ForeignKey("projects.id", ondelete="CASCADE"), nullable=False),
        sa.Column("version", sa.Integer, nullable=False),
        sa.Column("saved_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("change", sa.Text, nullable=False),
        sa.Column("calibration", sa.Text, nullable=False),
    )
    op.create_index("ix_calibration_history_project_id", "calibration_history", ["project_id"])


def downgrade():
    op.drop_index("ix_calibration_history_project_id", "calibration_history")
    op.drop_table("calibration_history")
