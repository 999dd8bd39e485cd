"""Belief chain states shared between processes: Redis or the database, a miss never an error."""

from __future__ import annotations

import multiprocessing
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import redis

from backend.learning import LearnerConfig
from backend.services import metrics
from backend.services.beliefs import (
    AHEAD,
    BUSY_TASKS,
    URGENT,
    BeliefPool,
    BeliefStep,
    HeldBeliefs,
    Selection,
    Yielded,
)
from backend.store import make_engine, make_session_factory, upgrade_database
from backend.store.chains import ChainSharing, ChainStore, DatabaseChainStore, RedisChainStore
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


@pytest.fixture
def stores(sharing: ChainSharing) -> Iterator[tuple[ChainStore, ChainStore]]:
    """Two processes' stores on one shared Redis or database, closed after the test."""
    first, second = sharing.open(), sharing.open()
    assert first is not None and second is not None
    yield first, second
    first.close()
    second.close()


def test_a_process_continues_from_the_state_another_shared(sharing: ChainSharing) -> None:
    first, second = sharing.open(), sharing.open()
    assert first is not None and second is not None
    here, there = HeldBeliefs(shared=first), HeldBeliefs(shared=second)
    alone = HeldBeliefs()  # nothing shared: the replay the shared states must equal
    for n in range(1, 4):
        here.run(_step(ANSWERS[:n]))
    # The other process holds nothing: it takes the state after 2 answers (the third, a skip,
    # left the chains as they were, so its state is not stored again) and runs one step.
    assert second.get(_step(ANSWERS[:3]).chain_key()) is None
    got = there.belief(_step(ANSWERS[:4]))
    assert got._history[1] is None and got._history[2] is not None  # not replayed from the prior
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


def test_a_step_another_process_computed_is_read_not_computed_again(
    stores: tuple[ChainStore, ChainStore],
) -> None:
    first, second = stores
    here, there = HeldBeliefs(shared=first), HeldBeliefs(shared=second)
    step = _step(ANSWERS[:4])
    computed = here.run(step)  # speculated, say, by the process that showed the pair
    taken = there.run(step)  # the answer came to the other process
    assert taken == computed == HeldBeliefs().run(step)
    assert step.select is not None and taken.pair is not None
    assert tuple(sorted(taken.pair)) not in step.select.asked
    assert there._held.get(SESSION) is None  # it read the pair rather than sample and select
    # The next step there continues from the state the first process stored.
    assert there.run(_step(ANSWERS[:5])) == HeldBeliefs().run(_step(ANSWERS[:5]))


def test_speculation_on_a_query_answered_or_undone_elsewhere_is_stale(
    sharing: ChainSharing,
) -> None:
    store = sharing.open()
    assert store is not None
    beliefs = HeldBeliefs(shared=store)
    after_third = _step(ANSWERS[:3])  # a branch of the third query (two answers before it)
    assert not beliefs.stale(after_third)  # nothing known: worked out
    store.mark_answered(SESSION, 2)  # the third query is open
    assert store.answered(SESSION) == 2
    assert not beliefs.stale(after_third)
    store.mark_answered(SESSION, 3)  # answered by another process
    assert beliefs.stale(after_third) and not beliefs.stale(_step(ANSWERS[:4]))
    store.mark_answered(SESSION, 1)  # ... or undone twice
    assert beliefs.stale(after_third)
    store.close()


@pytest.mark.slow
def test_a_worker_drops_speculation_another_process_overtook_and_a_busy_one_speculates_less(
    sharing: ChainSharing,
) -> None:
    other = sharing.open()
    assert other is not None
    pool = BeliefPool(1, sharing)
    try:
        pool.start()
        slot = pool._slot(SESSION)
        assert slot is not None
        branch = _step(ANSWERS[:3])  # an answer to the third query, worked out ahead here ...
        other.mark_answered(SESSION, 3)  # ... which another process has taken meanwhile
        assert slot.submit("step", (branch,), tier=AHEAD).result(timeout=120) is None
        asked_for = slot.submit("step", (branch,), tier=URGENT).result(timeout=120)
        assert asked_for == HeldBeliefs().run(branch)  # a step asked for is always computed

        # Speculation on the fourth pair, here: worked out, and the answer finds it ready.
        before, pair = _step(ANSWERS[:3]), (6, 7)
        select = Selection.of("mutual_information", [a[:2] for a in ANSWERS[:4]], 4)
        started = metrics.SPECULATIONS.value()
        pool.speculate(before, pair, select)
        assert other.answered(SESSION) == 3
        hits = metrics.SPECULATION_HITS.value()
        answered = before.then((6, 7, "b"), select)
        assert pool.step(answered) == HeldBeliefs().run(answered)
        assert metrics.SPECULATION_HITS.value() == hits + 1
        assert metrics.SPECULATIONS.value() == started + 4  # a, b, skip and, in spare time, "equal"

        # A worker busy with other sessions' steps works out only the skip of a new pair.
        busy = [
            slot.submit("step", (replace(_step(ANSWERS[:n]), session_id="b" * 32),), tier=URGENT)
            for n in range(2, BUSY_TASKS + 3)
        ]
        started = metrics.SPECULATIONS.value()
        pool.speculate(answered, (1, 6), Selection.of("mutual_information", [(1, 6)], 5))
        assert metrics.SPECULATIONS.value() == started + 1
        for future in busy:
            future.result(timeout=120)
    finally:
        pool.shutdown()
        other.close()


def _at_once(calls: list[Callable[[], object]]) -> list[object]:
    """Run ``calls`` in threads of their own released together; their results in order."""
    gate = threading.Barrier(len(calls))
    out: list[object] = [None] * len(calls)

    def run(k: int) -> None:
        gate.wait()
        out[k] = calls[k]()

    threads = [threading.Thread(target=run, args=(k,)) for k in range(len(calls))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    return out


def test_two_simultaneous_writes_of_a_mark_or_state_both_succeed(
    stores: tuple[ChainStore, ChainStore], caplog: pytest.LogCaptureFixture
) -> None:
    # Two processes writing one key at the same moment (the answered mark of a session whose
    # answer one takes while the other shows its next pair; one step's state computed by
    # both): each write is one statement, so neither fails on the other's row.
    first, second = stores
    state = HeldBeliefs().belief(_step(ANSWERS[:2])).chain_bytes()
    key = _step(ANSWERS[:2]).chain_key()
    for n in range(2, 12, 2):
        _at_once([partial(first.mark_answered, SESSION, n),
                  partial(second.mark_answered, SESSION, n + 1)])  # fmt: skip
        assert first.answered(SESSION) in (n, n + 1) and second.answered(SESSION) in (n, n + 1)
        _at_once([partial(store.put, key, session_id=SESSION, n_answers=2, data=state)
                  for store in (first, second)])  # fmt: skip
        assert second.get(key) == state
    assert "unavailable" not in caplog.text  # no write was dropped as a failure


def test_of_two_processes_claiming_a_step_at_once_exactly_one_computes_it(
    stores: tuple[ChainStore, ChainStore],
) -> None:
    first, second = stores
    for n in range(1, 5):
        key = _step(ANSWERS[:n]).result_key()
        claims = _at_once([partial(store.claim, key, session_id=SESSION, n_answers=n)
                           for store in (first, second)])  # fmt: skip
        assert claims.count(True) == 1 and claims.count(False) == 1
        assert not first.claim(key, session_id=SESSION, n_answers=n)  # held until it expires


def test_a_step_another_process_is_computing_is_waited_for_not_computed_again(
    stores: tuple[ChainStore, ChainStore],
) -> None:
    first, second = stores
    here, there = HeldBeliefs(shared=first), HeldBeliefs(shared=second)
    step = _step(ANSWERS[:4])
    # The first process has claimed the step and is computing it (its worker started the
    # speculation): the other one's speculation leaves it, and its request waits for it.
    assert there.shared_result(step) is None  # nobody has it or is computing it
    assert first.claim(step.result_key(), session_id=SESSION, n_answers=4)
    assert there.run_ahead(step) is None
    result = here._run(step)  # what the first one computes (not stored yet)
    computed: list[object] = []
    waiting = [
        threading.Thread(target=lambda: computed.append(there.run(step))),  # in a worker
        threading.Thread(target=lambda: computed.append(there.shared_result(step))),  # a server
    ]
    for thread in waiting:
        thread.start()
    time.sleep(0.2)
    assert all(t.is_alive() for t in waiting)  # they wait for the first one's result, ...
    first.put_result(step.result_key(), session_id=SESSION, n_answers=4, data=result.to_bytes())
    for thread in waiting:
        thread.join(timeout=30)
    assert computed == [result, result] and result == HeldBeliefs().run(step)
    assert there._held.get(SESSION) is None  # the waiting process ran no sampler


def test_a_step_given_up_is_no_longer_claimed_and_a_waiting_process_computes_it(
    stores: tuple[ChainStore, ChainStore],
) -> None:
    """Speculation that gives way to a step asked for gives up its claim: a process waiting
    for its result stops waiting and computes the step itself."""
    here_store, there_store = stores
    here, there = HeldBeliefs(shared=here_store), HeldBeliefs(shared=there_store)
    step = _step(ANSWERS[:2])
    waited: list[object] = []
    waiter = threading.Thread(target=lambda: waited.append(there.shared_result(step)))
    calls: list[int] = []

    def give_way() -> None:
        calls.append(1)
        if len(calls) == 1:  # the step is claimed here now: the other process waits for it
            waiter.start()
            time.sleep(0.3)
            assert waiter.is_alive()
        else:
            raise Yielded

    with pytest.raises(Yielded):
        here.run_ahead(step, stop=give_way)
    assert not here_store.computing(step.result_key())
    waiter.join(timeout=1.2)  # not the 1.5 s a claim held to its end would make it wait
    assert not waiter.is_alive() and waited == [None]
    assert there.run(step) == HeldBeliefs().run(step)  # so it computes the step itself


def test_a_pair_another_process_works_out_ahead_is_left_to_it(sharing: ChainSharing) -> None:
    other = sharing.open()
    assert other is not None
    pool = BeliefPool(0, sharing)  # no workers: only what it knows of the shared store
    try:
        assert not pool.is_speculating(SESSION, 3)
        other.mark_answered(SESSION, 3)  # the process that took the third answer speculates
        assert pool.is_speculating(SESSION, 3)
        assert not pool.is_speculating(SESSION, 4) and not pool.is_speculating(SESSION)
    finally:
        pool.shutdown()
        other.close()


def _note_done(done: list[str], name: str, _future: object) -> None:
    done.append(name)


@pytest.mark.slow
def test_speculation_whose_answer_came_runs_before_the_rest_of_the_queue() -> None:
    pool = BeliefPool(1)
    try:
        pool.start()
        slot = pool._slot(SESSION)
        assert slot is not None
        others = [  # queued ahead: other sessions' speculation (fewer than a busy worker's)
            slot.submit("step", (replace(_step(ANSWERS), session_id=f"{n:x}" * 32),),
                        tier=AHEAD)
            for n in range(1, BUSY_TASKS)
        ]  # fmt: skip
        before, pair = _step(ANSWERS[:3]), (6, 7)
        select = Selection.of("mutual_information", [a[:2] for a in ANSWERS[:4]], 4)
        pool.speculate(before, pair, select)
        done: list[str] = []
        for k, future in enumerate(others):
            future.add_done_callback(partial(_note_done, done, f"other {k}"))
        answered = before.then((6, 7, "a"), select)
        assert pool.step(answered) == HeldBeliefs().run(answered)  # the speculated branch
        done.append("answered")
        for future in others:
            future.result(timeout=120)
        # It went before the one queued ahead of it that had not started.
        assert done.index("answered") < done.index(f"other {len(others) - 1}")
    finally:
        pool.shutdown()


def test_speculation_waits_before_it_claims_a_step_and_never_once_it_holds_the_claim(
    sharing: ChainSharing,
) -> None:
    """While it waits, no process would wait for it: the claim comes after the wait."""
    store = sharing.open()
    assert store is not None
    here = HeldBeliefs(shared=store)
    step = _step(ANSWERS[:2])
    seen: list[tuple[str, bool]] = []
    key = step.result_key()
    result = here.run_ahead(
        step,
        pause=lambda: seen.append(("pause", store.computing(key))),
        stop=lambda: seen.append(("stop", store.computing(key))),
    )
    assert result == HeldBeliefs().run(step)
    assert seen[0] == ("pause", False) and {w for w, _ in seen[1:]} == {"stop"}
    assert all(claimed for _, claimed in seen[1:])
    store.close()


def test_a_step_asked_for_counts_while_computed_not_while_it_waits_for_another_process(
    stores: tuple[ChainStore, ChainStore],
) -> None:
    """Speculation gives way to the steps asked for that a worker computes; one waiting for
    another process's result takes no core, and nobody need give way to it."""
    first, second = stores
    computing = multiprocessing.get_context("spawn").Value("i", 0)
    there = HeldBeliefs(shared=second, computing=computing)
    step = _step(ANSWERS)
    assert first.claim(step.result_key(), session_id=SESSION, n_answers=len(ANSWERS))
    seen: set[int] = set()
    waiting = threading.Thread(target=lambda: there.run(step))
    waiting.start()
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:  # it waits for the first process's result
        seen.add(computing.value)
        time.sleep(0.005)
    assert waiting.is_alive() and seen == {0}
    first.release(step.result_key())  # given up: it computes the step itself, counted
    while waiting.is_alive():
        seen.add(computing.value)
        time.sleep(0.001)
    assert seen == {0, 1} and computing.value == 0


@pytest.mark.postgres
def test_chain_states_are_written_without_waiting_for_the_disk_and_answers_are_not(
    postgres_schema_factory: Callable[[], str],
) -> None:
    """A chain state is derived (the answers rebuild it): its commit need not wait for the
    write-ahead log's flush. The answers' engine keeps waiting for it."""
    from sqlalchemy import text

    url = postgres_schema_factory()
    _database_with_a_session(url)
    store = ChainSharing("database", url).open()
    assert isinstance(store, DatabaseChainStore)
    store.put(f"{SESSION}:x", session_id=SESSION, n_answers=1, data=b"state")
    assert store.get(f"{SESSION}:x") == b"state"
    with store._engine.connect() as conn:
        assert conn.execute(text("SHOW synchronous_commit")).scalar() == "off"
    store.close()
    engine = make_engine(url)
    with engine.connect() as conn:
        assert conn.execute(text("SHOW synchronous_commit")).scalar() == "on"
    engine.dispose()


@pytest.mark.postgres
def test_a_chain_store_whose_connection_the_server_dropped_goes_on_with_a_new_one(
    postgres_schema_factory: Callable[[], str],
) -> None:
    """Its connections are not pinged before use: the first statement on a dropped one fails
    (a state not found: a replay at most), and the next runs on a new connection."""
    from sqlalchemy import text

    url = postgres_schema_factory()
    _database_with_a_session(url)
    store = ChainSharing("database", url).open()
    assert isinstance(store, DatabaseChainStore)
    store.put(f"{SESSION}:x", session_id=SESSION, n_answers=1, data=b"state")
    with store._engine.connect() as conn:
        pid = conn.execute(text("SELECT pg_backend_pid()")).scalar()
    killer = make_engine(url)
    with killer.connect() as conn:
        conn.execute(text("SELECT pg_terminate_backend(:pid)"), {"pid": pid})
    killer.dispose()
    found = [store.get(f"{SESSION}:x") for _ in range(2)]
    assert found[-1] == b"state" and found[0] in (None, b"state")
    store.close()
