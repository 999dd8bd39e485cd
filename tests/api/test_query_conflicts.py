"""A 409 from a labelling session says which kind it is: ``complete`` (nothing left to ask)
or ``busy`` (other writers kept winning; try again, ``Retry-After: 1``).

"Busy" is made for real: a database trigger refuses every insert into the session's
queries (or answers) the way a competing writer's unique row would, so the service
retries and gives up exactly as it does under contention.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from fastapi.testclient import TestClient
from sqlalchemy import delete, text

from backend.store.models import QueryRow

Session = dict[str, Any]


@contextmanager
def _inserts_refused(client: TestClient, table: str, session_id: str) -> Iterator[None]:
    """Every insert into ``table`` for ``session_id`` fails with an integrity error meanwhile."""
    engine = client.app.state.runtime.engine  # type: ignore[attr-defined]
    name = f"refuse_{table}"
    with engine.begin() as conn:
        if engine.dialect.name == "sqlite":
            conn.execute(
                text(
                    f"CREATE TRIGGER {name} BEFORE INSERT ON {table} "
                    f"WHEN NEW.session_id = '{session_id}' "
                    "BEGIN SELECT RAISE(ABORT, 'taken by another writer'); END"
                )
            )
        else:
            conn.execute(
                text(
                    f"CREATE FUNCTION {name}() RETURNS trigger AS $$ BEGIN "
                    "RAISE unique_violation USING MESSAGE = 'taken by another writer'; "
                    "END $$ LANGUAGE plpgsql"
                )
            )
            conn.execute(
                text(
                    f"CREATE TRIGGER {name} BEFORE INSERT ON {table} FOR EACH ROW "
                    f"WHEN (NEW.session_id = '{session_id}') EXECUTE FUNCTION {name}()"
                )
            )
    try:
        yield
    finally:
        with engine.begin() as conn:
            if engine.dialect.name == "sqlite":
                conn.execute(text(f"DROP TRIGGER {name}"))
            else:
                conn.execute(text(f"DROP TRIGGER {name} ON {table}"))
                conn.execute(text(f"DROP FUNCTION {name}()"))


def _answer(client: TestClient, s: Session, query_id: str, choice: str) -> Any:
    return client.post(
        f"/api/sessions/{s['id']}/answers",
        json={"query_id": query_id, "choice": choice},
        headers={"X-Session-Token": s["token"]},
    )


def test_a_complete_session_says_complete_and_not_to_retry(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session(n_candidates=2, seed=21)
    assert s["n_candidates"] == 2  # one pair to ask
    q = client.get(f"/api/sessions/{s['id']}/query").json()
    assert _answer(client, s, q["query_id"], "a").status_code == 201
    r = client.get(f"/api/sessions/{s['id']}/query")
    assert r.status_code == 409
    assert r.json()["status"] == "complete"
    assert "complete" in r.json()["detail"]
    assert "retry-after" not in r.headers
    assert client.get(f"/api/sessions/{s['id']}").json()["status"] == "complete"


def test_a_busy_session_says_busy_with_retry_after_and_recovers(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session(seed=22)
    # No open query (as after an interrupted write): the next GET must add one.
    factory = client.app.state.runtime.session_factory  # type: ignore[attr-defined]
    with factory() as db:
        db.execute(delete(QueryRow).where(QueryRow.session_id == s["id"]))
        db.commit()
    with _inserts_refused(client, "queries", s["id"]):
        r = client.get(f"/api/sessions/{s['id']}/query")
        assert r.status_code == 409
        assert r.json() == {"detail": r.json()["detail"], "status": "busy"}
        assert "busy" in r.json()["detail"]
        assert r.headers["retry-after"] == "1"
    r = client.get(f"/api/sessions/{s['id']}/query")
    assert r.status_code == 200, r.text
    assert r.json()["index"] == 0


def test_an_answer_refused_by_other_writers_is_busy_too(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session(seed=23)
    q = client.get(f"/api/sessions/{s['id']}/query").json()
    with _inserts_refused(client, "answers", s["id"]):
        r = _answer(client, s, q["query_id"], "b")
        assert (r.status_code, r.json()["status"], r.headers["retry-after"]) == (409, "busy", "1")
    assert _answer(client, s, q["query_id"], "b").status_code == 201


def test_other_conflicts_keep_the_plain_error_shape(
    client: TestClient, make_session: Callable[..., Session]
) -> None:
    s = make_session(seed=24)
    q = client.get(f"/api/sessions/{s['id']}/query").json()
    assert _answer(client, s, q["query_id"], "a").status_code == 201
    r = _answer(client, s, q["query_id"], "b")
    assert r.status_code == 409
    assert set(r.json()) == {"detail"} and "retry-after" not in r.headers


def test_the_query_conflicts_are_documented(client: TestClient) -> None:
    doc = client.get("/openapi.json").json()
    conflict = doc["paths"]["/api/sessions/{session_id}/query"]["get"]["responses"]["409"]
    assert "Retry-After" in conflict["headers"]
    body = conflict["content"]["application/json"]
    assert set(body["examples"]) == {"complete", "busy"}
    schema = doc["components"]["schemas"][body["schema"]["$ref"].split("/")[-1]]
    assert {"detail", "status"} <= set(schema["properties"])
