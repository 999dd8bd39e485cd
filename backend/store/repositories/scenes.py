"""Scenes: the worlds a service knows (their arrays are files the rows name)."""

from __future__ import annotations

from sqlalchemy import delete, func, select, text
from sqlalchemy.orm import Session

from backend.store.models import CostmapRow, SceneRow
from backend.store.repositories.base import TableRepository


def ping(db: Session) -> None:
    """Ask the database a trivial question: raises when it cannot be reached."""
    db.execute(text("SELECT 1"))


class SceneRepository(TableRepository[SceneRow]):
    """The ``scenes`` table."""

    model = SceneRow

    def all(self) -> list[SceneRow]:
        """Every scene, oldest first (the demo scene made at the first start comes first)."""
        return list(self.db.scalars(select(SceneRow).order_by(SceneRow.created_at, SceneRow.id)))

    def count(self) -> int:
        return int(self.db.scalar(select(func.count()).select_from(SceneRow)) or 0)

    def array_files(self) -> list[str]:
        """The file name of every scene's arrays."""
        return list(self.db.scalars(select(SceneRow.array_file).order_by(SceneRow.id)))

    def costmap_files(self, scene_id: str) -> list[str]:
        """The cached array files of the costmaps built on a scene."""
        return list(
            self.db.scalars(select(CostmapRow.array_file).where(CostmapRow.scene_id == scene_id))
        )

    def delete(self, scene_id: str) -> None:
        """Delete the scene; the database deletes what was made on it (foreign key cascade)."""
        self.db.execute(delete(SceneRow).where(SceneRow.id == scene_id))
