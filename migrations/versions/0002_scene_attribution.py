"""Scenes keep the credit owed for their map data (e.g. OpenStreetMap's).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13 16:49:51.635807
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("scenes", schema=None) as batch_op:
        batch_op.add_column(sa.Column("attribution", sa.Text(), server_default="", nullable=False))


def downgrade() -> None:
    with op.batch_alter_table("scenes", schema=None) as batch_op:
        batch_op.drop_column("attribution")
