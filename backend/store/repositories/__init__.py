"""The SQL of the service, one repository per aggregate; the services hold no query of their own.

Each repository wraps one SQLAlchemy ``Session`` (the use case's unit of work:
the service adds rows and commits). A new aggregate (studies, invitations)
gets a module of its own here.
"""

from backend.store.repositories.costmaps import CostmapRepository, MissionRepository
from backend.store.repositories.files import BeliefChainRepository, StoredFileRepository
from backend.store.repositories.ioc import IocFitRepository
from backend.store.repositories.scenes import SceneRepository, ping
from backend.store.repositories.sessions import SessionActivity, SessionRepository

__all__ = [
    "BeliefChainRepository",
    "CostmapRepository",
    "IocFitRepository",
    "MissionRepository",
    "SceneRepository",
    "SessionActivity",
    "SessionRepository",
    "StoredFileRepository",
    "ping",
]
