"""The calibrations table (schema version 0001).

Revision ID: 0001
Revises:
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision: str | None = None
branch_labels: str | None = None
depends_on: str | None = None


def upgrade() -> None:
    """Create the calibrations table and its indexes."""
    op.create_table(
        "calibrations",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("serial", sa.String(200), nullable=False),
        sa.Column("calibrated_at", sa.String(40), nullable=False),
        sa.Column("calibrated_at_s", sa.Float, nullable=False),
        sa.Column("has_accelerometer", sa.Boolean, nullable=False),
        sa.Column("has_gyroscope", sa.Boolean, nullable=False),
        sa.Column("method", sa.String(200), nullable=False),
        sa.Column("file_text", sa.Text, nullable=False),
        sa.Column("file_sha256", sa.String(64), nullable=False),
        sa.Column("content_sha256", sa.String(64), nullable=False, unique=True),
        sa.Column("input_sha256", sa.String(64), nullable=False),
        sa.Column("temperature_min_k", sa.Float, nullable=True),
        sa.Column("temperature_max_k", sa.Float, nullable=True),
        sa.Column("imukit_version", sa.String(64), nullable=False),
        sa.Column("station", sa.String(200), nullable=True),
        sa.Column("operator", sa.String(200), nullable=True),
        sa.Column("note", sa.Text, nullable=True),
        sa.Column("added_at", sa.String(40), nullable=False),
    )
    op.create_index("ix_calibrations_serial_time", "calibrations", ["serial", "calibrated_at_s"])
    op.create_index("ix_calibrations_input_sha256", "calibrations", ["input_sha256"])


def downgrade() -> None:
    """Drop the calibrations table."""
    op.drop_table("calibrations")
