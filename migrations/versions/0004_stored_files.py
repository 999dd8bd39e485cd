"""Scene files stored in the database, and belief chain states shared between processes.

``stored_files`` holds a scene's arrays (and any other file the service stores) so
that every server process reads them whatever its data dir; ``belief_chains`` holds
sessions' belief chain states (derived from the answers) for processes that share
no Redis. The files an existing data dir holds are uploaded at the next start (or
``stealthnav db upgrade``), not here: a migration does not know the data dir.

Revision ID: 0004_stored_files
Revises: 0003
Create Date: 2026-12-17 02:50:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004_stored_files"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "stored_files",
        sa.Column("name", sa.String(length=300), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.Column("size", sa.BigInteger(), nullable=False),
        sa.Column("sha256", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("name", name=op.f("pk_stored_files")),
    )
    op.create_table(
        "belief_chains",
        sa.Column("key", sa.String(length=100), nullable=False),
        sa.Column("session_id", sa.String(length=32), nullable=False),
        sa.Column("n_answers", sa.Integer(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["sessions.id"],
            name=op.f("fk_belief_chains_session_id_sessions"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("key", name=op.f("pk_belief_chains")),
    )
    with op.batch_alter_table("belief_chains", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_belief_chains_session_id"), ["session_id"], unique=False
        )


def downgrade() -> None:
    with op.batch_alter_table("belief_chains", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_belief_chains_session_id"))
    op.drop_table("belief_chains")
    op.drop_table("stored_files")
