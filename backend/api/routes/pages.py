"""The static pages: ``/label``, ``/admin``, ``/plan`` from ``frontend/``; ``/`` goes to ``/label``."""

from __future__ import annotations

from html import escape

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse, Response

from backend.api.deps import SettingsDep

router = APIRouter(include_in_schema=False)

PAGES = {"label": "Label pairs", "admin": "Sessions dashboard", "plan": "Plan a mission"}


@router.get("/")
def root() -> RedirectResponse:
    return RedirectResponse("/label", status_code=307)


def _page(name: str, settings: SettingsDep) -> Response:
    path = settings.frontend_dir / f"{name}.html"
    if path.is_file():
        return FileResponse(path, media_type="text/html")
    # The page is not there (an install without the frontend): say where to go instead.
    title = escape(PAGES[name])
    return HTMLResponse(
        f"<!doctype html><html><head><meta charset='utf-8'><title>Stealthnav - {title}</title>"
        f"</head><body><h1>Stealthnav - {title}</h1><p>This page is not installed; the REST "
        f"API is at <a href='/docs'>/docs</a>.</p></body></html>"
    )


@router.get("/label")
def label_page(settings: SettingsDep) -> Response:
    return _page("label", settings)


@router.get("/admin")
def admin_page(settings: SettingsDep) -> Response:
    return _page("admin", settings)


@router.get("/plan")
def plan_page(settings: SettingsDep) -> Response:
    return _page("plan", settings)
