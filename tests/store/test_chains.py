"""Belief chain states shared between processes: Redis or the database, a miss never an error."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import redis

from backend.learning import LearnerConfig
from backend.services.beliefs import BeliefStep, HeldBeliefs, Selection
from backend.store import make_engine, make_session_factory, upgrade_database
from backend.store.chains import ChainSharing, ChainStore, RedisChainStore
from backend.store.models import LabelSession, SceneRow

REDIS_URL = "redis://127.0.0.1:6379/0"
GROUPS = ("tree", "water", "road", "sand")
FEATURES = np.random.default_rng(3).dirichlet(np.ones(4), size=8)
ANSWERS = [(0, 1, "a"), (2, 3, "b"), (4, 5, "skip"), (6, 7, "equal"), (1, 6, "a")]
SESSION = "5e55" + "0" * 28


def _step(answers: list[tuple[int, int, str]]) -> BeliefStep:
    return BeliefStep(
        session_id=SESSION,
        features=FEATURES,
        answers=tuple(answers),
        seed=9,
        group_names=GROUPS,
        select=Selection.of("mutual_information", [a[:2] for a in answers], len(answers)),
    )


def _redis_answers() -> None:
    try:
        redis.Redis.from_url(REDIS_URL, socket_connect_timeout=2).ping()
    except (redis.RedisError, OSError) as exc:
        pytest.skip(f"No Redis server answers at 127.0.0.1:6379: {exc}")


def _database_with_a_session(url: str) -> None:
    """Migrate ``url`` and add the session the states belong to (their foreign key)."""
    upgrade_database(url)
    engine = make_engine(url)
    with make_session_factory(engine)() as db:
        db.add(SceneRow(id="5" * 32, name="s", width=1, height=1, resolution=1.0, origin_x=0,
                        origin_y=0, classes=[], groups={}, lethal=[], fingerprint="f",
                        array_file="", source="demo", source_detail={}))  # fmt: skip
        db.flush()  # the scene before the session that names it
        db.add(LabelSession(id=SESSION, scene_id="5" * 32, annotator="a", mode="traversability",
                            start_x=0, start_y=0, goal_x=0, goal_y=0, adversary_x=None,
                            adversary_y=None, n_requested=8, acquisition="mutual_information",
                            seed=9, token_hash="", features=list(GROUPS), message=None,
                            learner=LearnerConfig.thesis().to_dict()))  # fmt: skip
        db.commit()
    engine.dispose()


@pytest.fixture(params=["redis", "sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def sharing(
    request: pytest.FixtureRequest, tmp_path: Path, postgres_schema_factory: Callable[[], str]
) -> Iterator[ChainSharing]:
    if request.param == "redis":
        _redis_answers()
        prefix = f"test-{uuid.uuid4().hex[:12]}:"
        yield ChainSharing("redis", REDIS_URL, prefix)
        client = redis.Redis.from_url(REDIS_URL)
        for key in client.scan_iter(f"{prefix}*"):
            client.delete(key)
        return
    url = (
        f"sqlite:///{tmp_path / 'c.db'}" if request.param == "sqlite" else postgres_schema_factory()
    )
    _database_with_a_session(url)
    yield ChainSharing("database", url)


def test_a_process_continues_from_the_state_another_shared(sharing: ChainSharing) -> None:
    first, second = sharing.open(), sharing.open()
    assert first is not None and second is not None
    here, there = HeldBeliefs(shared=first), HeldBeliefs(shared=second)
    alone = HeldBeliefs()  # nothing shared: the replay the shared states must equal
    for n in range(1, 4):
        here.run(_step(ANSWERS[:n]))
    # The other process holds nothing: it takes the state after 3 answers and runs one step.
    got = there.belief(_step(ANSWERS[:4]))
    assert got._history[2] is None and got._history[3] is not None  # not replayed from the prior
    assert there.run(_step(ANSWERS[:4])) == alone.run(_step(ANSWERS[:4]))
    # ... and the first one, after that answer, takes exactly the state the other stored.
    exact = here.belief(_step(ANSWERS[:5]))
    assert exact.chain_bytes() == alone.belief(_step(ANSWERS[:5])).chain_bytes()
    assert second.get(_step(ANSWERS[:4]).chain_key()) is not None
    if sharing.kind == "database":  # it keeps a session's last few answers' states only
        assert second.get(_step(ANSWERS[:1]).chain_key()) is None
    first.close()
    second.close()


def test_a_stale_or_foreign_state_is_replayed_over(sharing: ChainSharing) -> None:
    store = sharing.open()
    assert store is not None
    key = _step(ANSWERS[:2]).chain_key()
    other = BeliefStep(session_id=SESSION, features=FEATURES[::-1], answers=tuple(ANSWERS[:2]),
                       seed=9, group_names=GROUPS)  # fmt: skip
    # A state of other candidates under this key (say, written by other code): not taken.
    store.put(key, session_id=SESSION, n_answers=2, data=HeldBeliefs().belief(other).chain_bytes())
    got = HeldBeliefs(shared=store).run(_step(ANSWERS[:2]))
    assert got == HeldBeliefs().run(_step(ANSWERS[:2]))
    store.close()


def test_an_unreachable_redis_is_a_miss_and_a_warning(caplog: pytest.LogCaptureFixture) -> None:
    store: ChainStore = RedisChainStore("redis://127.0.0.1:9/0", prefix="nowhere:")
    assert store.get("x") is None
    store.put("x", session_id=SESSION, n_answers=1, data=b"state")  # dropped, not raised
    assert HeldBeliefs(shared=store).run(_step(ANSWERS[:3])) == HeldBeliefs().run(
        _step(ANSWERS[:3])
    )
    assert "Redis unavailable, replaying answers instead" in caplog.text
    assert caplog.text.count("Redis unavailable") == 1  # once a minute, not once per call
    store.close()
