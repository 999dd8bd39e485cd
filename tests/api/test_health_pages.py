"""Health, the static pages, the OpenAPI document and the error contract."""

from __future__ import annotations

from fastapi.testclient import TestClient

from backend import __version__


def test_health_says_ok_and_the_version(client: TestClient) -> None:
    r = client.get("/api/health")
    assert r.status_code == 200
    assert r.json() == {"status": "ok", "version": __version__}


def test_root_redirects_to_the_labelling_page(client: TestClient) -> None:
    r = client.get("/", follow_redirects=False)
    assert r.status_code == 307
    assert r.headers["location"] == "/label"


def test_pages_are_html(client: TestClient) -> None:
    for page in ("/label", "/admin", "/plan"):
        r = client.get(page)
        assert r.status_code == 200, page
        assert r.headers["content-type"].startswith("text/html")
        assert "<html" in r.text.lower()


def test_static_files_come_from_the_frontend_dir(client: TestClient) -> None:
    settings = client.app.state.runtime.settings  # type: ignore[attr-defined]
    # The pages' own files: not the Python (and its cache) that makes them a package.
    files = sorted(
        p
        for p in settings.frontend_dir.rglob("*.*")
        if p.is_file()
        and not any(part.startswith("__") for part in p.relative_to(settings.frontend_dir).parts)
    )
    if files:
        rel = files[0].relative_to(settings.frontend_dir).as_posix()
        r = client.get(f"/static/{rel}")
        assert r.status_code == 200
        assert r.content == files[0].read_bytes()
    assert client.get("/static/no-such-file.js").status_code == 404
    # The pages are a package of the install (backend.pages); its Python is not served.
    assert client.get("/static/__init__.py").status_code == 404
    assert client.get("/static/__pycache__/__init__.cpython-311.pyc").status_code == 404


def test_openapi_describes_every_endpoint_of_the_contract_with_examples(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    paths = spec["paths"]
    contract = {
        ("get", "/api/health"),
        ("get", "/api/scenes"),
        ("post", "/api/scenes"),
        ("post", "/api/scenes/upload"),
        ("get", "/api/scenes/{scene_id}"),
        ("get", "/api/scenes/{scene_id}/map.png"),
        ("post", "/api/scenes/{scene_id}/visibility"),
        ("delete", "/api/scenes/{scene_id}"),
        ("post", "/api/sessions"),
        ("get", "/api/sessions"),
        ("get", "/api/sessions/{session_id}"),
        ("get", "/api/sessions/{session_id}/query"),
        ("post", "/api/sessions/{session_id}/answers"),
        ("delete", "/api/sessions/{session_id}/answers/last"),
        ("get", "/api/sessions/{session_id}/weights"),
        ("get", "/api/sessions/{session_id}/export"),
        ("delete", "/api/sessions/{session_id}"),
        ("post", "/api/costmaps"),
        ("get", "/api/costmaps/{costmap_id}.png"),
        ("get", "/api/costmaps/{costmap_id}.npy"),
        ("get", "/api/costmaps/{costmap_id}/ros.zip"),
        ("post", "/api/plan"),
        ("post", "/api/ioc"),
        ("get", "/api/costmaps/{costmap_id}/nav2.zip"),
        ("post", "/api/scenes/{scene_id}/trajectories"),
        ("get", "/api/missions/{mission_id}/path.geojson"),
        ("get", "/api/missions/{mission_id}/path.csv"),
        ("get", "/api/missions/{mission_id}/path.mcap"),
    }
    missing = {(m, p) for m, p in contract if m not in paths.get(p, {})}
    assert not missing
    schemas = spec["components"]["schemas"]
    for name in ("SessionCreate", "AnswerCreate", "CostmapCreate", "PlanCreate", "WeightsPublic",
                 "PlanPublic", "RecordingPublic"):  # fmt: skip
        assert schemas[name].get("examples"), name
    answers = paths["/api/sessions/{session_id}/answers"]["post"]["responses"]
    assert {"200", "201", "401", "404", "409", "422"} <= set(answers)


def test_unknown_api_path_is_a_404_with_a_detail(client: TestClient) -> None:
    r = client.get("/api/no-such-thing")
    assert r.status_code == 404
    assert "detail" in r.json()


def test_a_malformed_body_is_a_422(client: TestClient) -> None:
    r = client.post(
        "/api/sessions", content=b"{not json", headers={"content-type": "application/json"}
    )
    assert r.status_code == 422
