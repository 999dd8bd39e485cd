"""A study's invitations have distinct numbers: (study_id, number) is unique.

An invitation's number seeds its session and orders the annotators; two
invitations made at the same instant could read the same largest number and
take the same one. From this revision the database refuses the second, which
reads again and takes the next. Invitations stored before with a number taken
twice keep the first one made (by time, then id); the later ones get the
numbers after the study's largest, in the order they were made (their sessions
keep the seeds they were made with).

Revision ID: 0008_invitation_numbers
Revises: 0007_studies
Create Date: 2026-12-17 05:10:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008_invitation_numbers"
down_revision: str | None = "0007_studies"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    invitations = sa.table(
        "invitations",
        sa.column("id", sa.String),
        sa.column("study_id", sa.String),
        sa.column("number", sa.Integer),
        sa.column("created_at", sa.DateTime),
    )
    bind = op.get_bind()
    rows = bind.execute(
        sa.select(invitations.c.id, invitations.c.study_id, invitations.c.number).order_by(
            invitations.c.study_id, invitations.c.created_at, invitations.c.id
        )
    ).all()
    largest: dict[str, int] = {}
    for row in rows:
        largest[row.study_id] = max(largest.get(row.study_id, -1), int(row.number))
    seen: set[tuple[str, int]] = set()
    for row in rows:
        if (row.study_id, row.number) not in seen:
            seen.add((row.study_id, row.number))
            continue
        largest[row.study_id] += 1
        bind.execute(
            invitations.update()
            .where(invitations.c.id == row.id)
            .values(number=largest[row.study_id])
        )
    with op.batch_alter_table("invitations", schema=None) as batch_op:
        batch_op.create_unique_constraint(
            batch_op.f("uq_invitations_study_id_number"), ["study_id", "number"]
        )


def downgrade() -> None:
    with op.batch_alter_table("invitations", schema=None) as batch_op:
        batch_op.drop_constraint(batch_op.f("uq_invitations_study_id_number"), type_="unique")
