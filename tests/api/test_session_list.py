"""The admin's sessions list carries the dashboard's figures: convergence, last activity and the
median response time, read from stored rows (the same values the export and weights give)."""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select, update

from backend.store.models import AnswerRow

Session = dict[str, Any]


Label = Callable[[TestClient, Session, list[str]], list[Any]]


def _listed(client: TestClient, admin: dict[str, str], session_id: str) -> dict[str, Any]:
    r = client.get("/api/sessions", headers=admin)
    assert r.status_code == 200, r.text
    return next(item for item in r.json() if item["id"] == session_id)


def _when(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def test_a_session_without_answers_has_no_convergence_nor_median(
    client: TestClient, admin: dict[str, str], make_session: Callable[..., Session]
) -> None:
    s = make_session()
    item = _listed(client, admin, s["id"])
    assert item["convergence"] is None
    assert item["median_response_ms"] is None
    assert _when(item["last_activity"]) == _when(item["created_at"])


def test_the_figures_match_the_stored_answers_and_the_weights(
    client: TestClient,
    admin: dict[str, str],
    make_session: Callable[..., Session],
    label: Label,
) -> None:
    s = make_session(seed=11)
    label(client, s, ["a", "b", "skip"])
    item = _listed(client, admin, s["id"])
    export = client.get(f"/api/sessions/{s['id']}/export", headers=admin).json()
    weights = client.get(f"/api/sessions/{s['id']}/weights").json()
    assert item["n_answers"] == 3
    assert item["convergence"] == pytest.approx(weights["convergence"])
    assert item["convergence"] == pytest.approx(export["answers"][-1]["weights"]["convergence"])
    assert _when(item["last_activity"]) == _when(export["answers"][-1]["answered_at"])
    ms = [a["response_ms"] for a in export["answers"]]
    assert item["median_response_ms"] == pytest.approx(float(np.median(ms)))


def test_the_median_skips_answers_without_a_response_time(
    client: TestClient,
    admin: dict[str, str],
    make_session: Callable[..., Session],
    label: Label,
) -> None:
    s = make_session(seed=12)
    label(client, s, ["a", "a", "b", "equal"])
    factory = client.app.state.runtime.session_factory  # type: ignore[attr-defined]
    with factory() as db:
        ids = list(
            db.scalars(
                select(AnswerRow.id)
                .where(AnswerRow.session_id == s["id"])
                .order_by(AnswerRow.answered_at, AnswerRow.id)
            )
        )
        for answer_id, ms in zip(ids, [100.0, 400.0, None, 250.0], strict=True):
            db.execute(update(AnswerRow).where(AnswerRow.id == answer_id).values(response_ms=ms))
        db.commit()
    assert _listed(client, admin, s["id"])["median_response_ms"] == 250.0
    with factory() as db:
        db.execute(
            update(AnswerRow).where(AnswerRow.session_id == s["id"]).values(response_ms=None)
        )
        db.commit()
    assert _listed(client, admin, s["id"])["median_response_ms"] is None


def test_undo_takes_the_convergence_back_to_the_answer_before(
    client: TestClient,
    admin: dict[str, str],
    make_session: Callable[..., Session],
    label: Label,
) -> None:
    s = make_session(seed=13)
    label(client, s, ["a"])
    after_one = _listed(client, admin, s["id"])
    label(client, s, ["b"])
    assert _listed(client, admin, s["id"])["n_answers"] == 2
    r = client.delete(
        f"/api/sessions/{s['id']}/answers/last", headers={"X-Session-Token": s["token"]}
    )
    assert r.status_code == 200, r.text
    item = _listed(client, admin, s["id"])
    assert item["n_answers"] == 1
    assert item["convergence"] == pytest.approx(after_one["convergence"])
    assert item["last_activity"] == after_one["last_activity"]


def test_the_list_fields_are_documented(client: TestClient) -> None:
    doc = client.get("/openapi.json").json()
    ref = doc["paths"]["/api/sessions"]["get"]["responses"]["200"]["content"]["application/json"]
    name = ref["schema"]["items"]["$ref"].split("/")[-1]
    props = doc["components"]["schemas"][name]["properties"]
    assert {"convergence", "last_activity", "median_response_ms"} <= set(props)
    # The one-session summary keeps its old shape.
    one = doc["paths"]["/api/sessions/{session_id}"]["get"]["responses"]["200"]["content"]
    assert one["application/json"]["schema"]["$ref"].endswith("/SessionPublic")
