"""The 3D view of a query: its viser recording, and viser's own client to play it.

``GET /api/queries/{id}/scene.viser`` builds the query's scene once (on first
request) and serves the cached recording from the data dir afterwards;
``GET /viewer`` serves the viser client of the installed package from the same
origin, so ``/viewer?playbackPath=/api/queries/{id}/scene.viser`` plays it with
no server state per annotator and no extra port.
"""

from __future__ import annotations

import threading
from pathlib import Path

import viser
from fastapi import APIRouter
from fastapi.responses import FileResponse

from backend.api.deps import DbDep, RuntimeDep
from backend.api.schemas.common import error_responses
from backend.services import sessions
from backend.services.errors import NotFoundError
from viewer.recording import RecordingCache
from viewer.scene import QueryScene, record_query_scene

router = APIRouter(tags=["viewer"])

CLIENT_DIR = Path(viser.__file__).resolve().parent / "client" / "build"
"""viser's built web client (``index.html`` and whatever files sit beside it)."""

_caches: dict[Path, RecordingCache] = {}
_caches_lock = threading.Lock()


def recording_cache(root: Path) -> RecordingCache:
    """The one recording cache of the data dir ``root`` in this process."""
    directory = root / "viewer"
    with _caches_lock:
        cache = _caches.get(directory)
        if cache is None:
            cache = _caches[directory] = RecordingCache(directory)
        return cache


@router.get(
    "/api/queries/{query_id}/scene.viser",
    summary="The 3D scene of a query as a viser recording",
    description=(
        "Terrain, trajectory A in blue and B in pink, start, goal, adversary and an animated "
        "replay of two robots driving A and B in step. Built on the first request, then "
        "served from the cache. Play it with `/viewer?playbackPath=<this path>`."
    ),
    response_class=FileResponse,
    responses={
        200: {"content": {"application/octet-stream": {}}, "description": "A .viser recording."},
        **error_responses(404),
    },
)
def query_scene(query_id: str, db: DbDep, runtime: RuntimeDep) -> FileResponse:
    cache = recording_cache(runtime.data.root)
    try:
        cache.path(query_id)
    except ValueError:
        raise NotFoundError(f"There is no query '{query_id}'.") from None

    def build() -> bytes:
        pair = sessions.get_query_pair(db, query_id)
        return record_query_scene(QueryScene.of_pair(pair))

    path = cache.get(query_id, build)
    return FileResponse(
        path,
        media_type="application/octet-stream",
        filename=f"query-{query_id}.viser",
        content_disposition_type="inline",
        # A query's pair never changes; a new viewer version is a new cache, so an hour is safe.
        headers={"Cache-Control": "private, max-age=3600"},
    )


@router.get(
    "/viewer",
    summary="viser's web client (add ?playbackPath=... to play a recording)",
    response_class=FileResponse,
    include_in_schema=True,
)
def viewer_client() -> FileResponse:
    return FileResponse(CLIENT_DIR / "index.html", media_type="text/html")


@router.get("/viewer/{asset:path}", include_in_schema=False)
def viewer_asset(asset: str) -> FileResponse:
    """Any other file of viser's client build, never outside it."""
    path = (CLIENT_DIR / asset).resolve()
    if not path.is_relative_to(CLIENT_DIR) or not path.is_file():
        raise NotFoundError(f"The viewer has no file '{asset}'.")
    return FileResponse(path)
