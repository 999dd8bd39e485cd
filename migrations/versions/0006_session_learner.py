"""Sessions keep their learner's configuration; costmaps say what their layers' weights are of.

A session's belief is rebuilt from its answers, its seed and its learner
(``LearnerConfig.to_dict``): the features its candidates carry, the annotator
model, the acquisition, the batches. Sessions stored before this revision were
all made with the thesis's learner, so they get its configuration (with the
acquisition each one was made with) and keep learning as they did.

A costmap's layers may now hold metres weights (per metre of each path-integral
feature) beside the thesis's per-group weights; ``costmaps.features`` says which,
by mode. Costmaps stored before hold thesis weights: an empty mapping says so.

Revision ID: 0006_session_learner
Revises: 0004_stored_files
Create Date: 2026-12-17 02:50:00.000000
"""

from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

revision: str = "0006_session_learner"
down_revision: str | None = "0004_stored_files"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def thesis_learner(acquisition: str) -> dict[str, Any]:
    """``LearnerConfig.thesis().to_dict()`` as of this revision, with a session's acquisition.

    Written out rather than imported: a revision must keep doing what it did when the
    learner's code moves on.
    """
    return {
        "features": "thesis",
        "user_model": {
            "beta": 20.0,
            "infer_beta": False,
            "lapse": 0.0,
            "equal_margin": 0.5,
            "infer_margin": False,
            "response_time": False,
        },
        "acquisition": acquisition,
        "batch": None,
        "batch_size": 1,
        "cover_groups": False,
        "ratio_prior": False,
    }


def upgrade() -> None:
    with op.batch_alter_table("sessions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("learner", sa.JSON(), nullable=True))
    sessions = sa.table(
        "sessions", sa.column("learner", sa.JSON()), sa.column("acquisition", sa.String())
    )
    conn = op.get_bind()
    for (acquisition,) in conn.execute(sa.select(sessions.c.acquisition).distinct()).all():
        conn.execute(
            sessions.update()
            .where(sessions.c.acquisition == acquisition)
            .values(learner=thesis_learner(str(acquisition)))
        )
    with op.batch_alter_table("sessions", schema=None) as batch_op:
        batch_op.alter_column("learner", existing_type=sa.JSON(), nullable=False)
    with op.batch_alter_table("costmaps", schema=None) as batch_op:
        batch_op.add_column(sa.Column("features", sa.JSON(), server_default="{}", nullable=False))


def downgrade() -> None:
    with op.batch_alter_table("costmaps", schema=None) as batch_op:
        batch_op.drop_column("features")
    with op.batch_alter_table("sessions", schema=None) as batch_op:
        batch_op.drop_column("learner")
