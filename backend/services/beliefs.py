"""Belief updates and query selection, in worker processes with sessions pinned to them.

Updating a session's :class:`backend.learning.SamplingBelief` after an answer is
a Metropolis-Hastings run: tens of milliseconds of mostly small numpy steps
that hold the GIL. Run in the server's threads, twenty annotators answering at
once would stall each other and the event loop. So the work runs in worker
processes ("slots"), each session always on the same slot (by its id), where
the session's beliefs stay in memory between answers: one answer costs one
sampler run. Every belief a slot computes is also shared, as its chain state
(``SamplingBelief.chain_bytes``), keyed by (session, answers), through Redis or
the database when configured (:mod:`backend.store.chains`): a slot that has not
seen the session (after a restart, or when another server process took the
previous answer) continues from the shared state, and replays the stored
answers from the prior only when there is none. The belief is deterministic
from (answers, seed), so the weights are the same every way.

While the annotator looks at a pair, the slot works out, at low priority, the
belief and the next pair after each possible answer ("speculation"): the answer
then finds its result ready instead of waiting for the sampler. A request's own
step always goes before speculative ones. Because the belief is deterministic,
a speculative result is exactly what the step would have computed. Speculation
takes spare time only: a busy worker (:data:`BUSY_TASKS`) works out a new
pair's skip alone, not its sides; "about equal", rarer than either side, waits
for a worker's spare time (:data:`SPARE`); and speculation gives way to the steps asked
for as it runs: it stops (and goes back to the queue) when one comes to its own
worker, and waits while another worker computes one, so that an answer's step
has the machine's cores rather than sharing them with work that may never be
used. Results are shared with the chain states, so
that a process taking an answer another process worked out ahead reads its
next pair too; and each session's number of stored answers, so that a worker
drops speculation on a query another process has had answered meanwhile, and a
process showing a pair the process that took its last answer works out ahead
leaves it to that one. A worker claims a step before computing it: another
process's worker asked for that step waits for its result rather than computing
it again, and leaves it alone when only speculating.

With ``workers=0`` the same steps run in the calling thread and nothing is
speculated (tests, small tools).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import multiprocessing
import os
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.learning import LearnerConfig, SamplingBelief, kernels, select_batch, select_query
from backend.lru import LruCache
from backend.services import metrics
from backend.services.urgency import HostCounts, default_path
from backend.services.workers import WATCH_S, exit_with_parent
from backend.store.chains import ChainSharing, ChainStore

log = logging.getLogger(__name__)

SPECULATED = ("a", "b", "skip")
"""The answers worked out ahead: the two sides, and skip (no sampler run, only the next pair)."""

SPARE = ("equal",)
"""The answers worked out ahead in a worker's spare time only: "about equal" (where the
learner allows it) is rarer than either side, so it runs after every queued side and skip
of the worker's sessions and gives way to any that comes (:meth:`_Tasks.may_go_on`). On an
idle worker it is ready as the sides are; on a busy one it costs the sides nothing."""

URGENT, AHEAD, IN_SPARE_TIME = 0, 1, 2
"""A task's tier: a step asked for, speculation, speculation in spare time (run in this order)."""

BUSY_TASKS = 8 * len(SPECULATED + SPARE)
"""A worker with this many tasks queued or running (eight pairs' speculation, a second or so of
sampler runs) is busy: the sides (and "equal") of a new pair are not worked out ahead there
(they would not be reached before the answer comes), only its skip. Below that, speculation
costs the steps asked for nothing: it gives way to them as it runs (:func:`_yielding`)."""

WAIT_S = 1.5
"""Longest a step asked for waits for another process computing it (then it is computed here
too): a sampler run takes tens of milliseconds, a few hundred on a loaded machine."""

START_S = 300.0
"""Longest a belief worker may take to start (load the learning code and its compiled loops)."""

YIELD_WAIT_S = 0.5
"""Longest a speculative step waits at once, between two of its sampler's iterations, while
another worker computes a step asked for (a step takes tens of milliseconds; a longer wait
would only mean the count of steps asked for is wrong)."""

YIELD_POLL_S = 0.002
"""How often a waiting speculative step looks whether it may go on."""

MAX_YIELDS = 3
"""A speculative step stopped this many times for steps asked for is given up (its answer's
step is computed when it comes): each stop throws its sampler's work so far away, and a
worker that busy has no spare time to speculate in."""


class Yielded(Exception):
    """A speculative step stopped for a step asked for (it goes back to its queue), or
    because nobody will ask for it any more."""


Answer = tuple[int, int, str]
"""(A's candidate index, B's candidate index, choice), as the belief takes an answer."""


@dataclass(frozen=True)
class Selection:
    """Ask for the next pair after a step: by ``acquisition``, never a pair of ``asked``.

    With a ``batch`` method, queries come in batches of ``batch_size``: the queries at
    indices ``[s, s + batch_size)`` (``s`` a multiple of the size) are the batch chosen
    by :func:`backend.learning.select_batch` from the belief after the first ``s``
    answers, asked in its order while the belief goes on learning from each answer.
    The batch is chosen again, the same, for each of its queries: a replay after a
    restart asks the same pairs.
    """

    acquisition: str
    asked: tuple[tuple[int, int], ...]
    """The pairs already asked, each (i, j) with i < j, sorted."""
    index: int
    """The position of the query to select (it seeds the acquisition's randomness)."""
    batch: str | None = None
    """None: one pair at a time; else a :data:`backend.learning.BATCH_METHODS` method."""
    batch_size: int = 1

    @classmethod
    def of(
        cls,
        acquisition: str,
        asked: Iterable[Iterable[int]],
        index: int,
        *,
        batch: str | None = None,
        batch_size: int = 1,
    ) -> Selection:
        pairs = sorted({tuple(sorted(int(x) for x in p)) for p in asked})
        return cls(
            str(acquisition),
            tuple((p[0], p[1]) for p in pairs),
            int(index),
            None if batch is None else str(batch),
            int(batch_size) if batch is not None else 1,
        )

    @classmethod
    def of_learner(
        cls, learner: LearnerConfig, asked: Iterable[Iterable[int]], index: int
    ) -> Selection:
        """The selection ``learner`` makes (its acquisition and batches)."""
        return cls.of(
            learner.acquisition, asked, index, batch=learner.batch, batch_size=learner.batch_size
        )


@dataclass(frozen=True, eq=False)
class BeliefStep:
    """One belief step, as it crosses into a worker process: everything it is computed from.

    The belief after ``answers`` (all of the session's, oldest first) over the
    candidates' ``features``, from the prior and ``seed``, and, with ``select``,
    the next pair, by the session's ``learner`` (its belief, in ``mode``). Deterministic
    from these fields alone.
    """

    session_id: str
    features: NDArray[np.float64]
    """(K, G) candidate feature vectors."""
    answers: tuple[Answer, ...]
    seed: int
    group_names: tuple[str, ...]
    """The G feature names, for the summary."""
    select: Selection | None = None
    learner: LearnerConfig = field(default_factory=LearnerConfig.thesis)
    """The session's learner: its belief (features, annotator model) and selection."""
    mode: str = "traversability"
    """The session's mode (a concealment belief ties the costs of the hidden features)."""
    times: tuple[float | None, ...] = ()
    """Seconds each answer took (None where unknown), as evidence when the learner's user
    model takes response times; empty otherwise."""

    def __post_init__(self) -> None:
        # Plain ints and strings: numpy scalars would make equal keys differ across processes.
        object.__setattr__(
            self, "answers", tuple((int(i), int(j), str(c)) for i, j, c in self.answers)
        )
        object.__setattr__(self, "features", np.asarray(self.features, np.float64))
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "group_names", tuple(str(g) for g in self.group_names))
        object.__setattr__(self, "mode", str(self.mode))
        object.__setattr__(
            self, "times", tuple(None if t is None else float(t) for t in self.times)
        )

    @property
    def key(self) -> tuple[tuple[Answer, ...], Selection | None, tuple[float | None, ...]]:
        """What tells two steps of one session apart."""
        return (self.answers, self.select, self.times)

    def chain_key(self, n: int | None = None) -> str:
        """The shared chain state's key after the first ``n`` answers (all by default)."""
        answers = self.answers if n is None else self.answers[:n]
        times = self.times[: len(answers)]
        digest = hashlib.sha256(repr((self.seed, answers, times)).encode()).hexdigest()[:32]
        return f"{self.session_id}:{digest}"

    def result_key(self) -> str:
        """The shared result's key: the step's answers and its selection."""
        digest = hashlib.sha256(
            repr((self.seed, self.answers, self.times, self.select)).encode()
        ).hexdigest()[:32]
        return f"{self.session_id}:{digest}"

    def then(self, answer: Answer, select: Selection | None) -> BeliefStep:
        """The step after one more answer (of unknown response time)."""
        return dataclasses.replace(
            self,
            answers=(*self.answers, answer),
            select=select,
            times=(*self.times, None) if self.times else (),
        )


@dataclass(frozen=True)
class StepResult:
    """What a step gives back: the belief's summary and, if asked for, the next pair."""

    summary: dict[str, Any]
    """``SamplingBelief.summary``: features, mean, std, n_answers, convergence, centred..."""
    pair: tuple[int, int] | None
    """The acquisition's pair (i, j), or None when every pair was asked (or none was asked for)."""

    def to_bytes(self) -> bytes:
        """JSON, as another process reads it back with :meth:`from_bytes` (floats exactly)."""
        return json.dumps({"summary": self.summary, "pair": self.pair}).encode()

    @classmethod
    def from_bytes(cls, data: bytes) -> StepResult:
        value = json.loads(data)
        pair = value["pair"]
        return cls(summary=value["summary"], pair=None if pair is None else (pair[0], pair[1]))


def _times(step: BeliefStep, n: int) -> list[float | None] | None:
    """The response times of the step's first ``n`` answers, or None when none is known."""
    return list(step.times[:n]) if step.times else None


def _prior(step: BeliefStep) -> SamplingBelief:
    """The session's belief before any answer (its learner's configuration and seed)."""
    return step.learner.belief(step.features.shape[1], seed=step.seed, mode=step.mode)


_PRIOR_CONVERGENCE: LruCache[tuple[Any, ...], float] = LruCache(1024)
"""The prior's convergence by what it follows from (the learner, seed, mode, candidates)."""


def _prior_convergence(step: BeliefStep) -> float:
    """The convergence of the session's prior draws on its candidates (made once per session:
    a prior is a thousand draws)."""
    key = (step.learner, step.seed, step.mode, step.features.shape, step.features.tobytes())
    return _PRIOR_CONVERGENCE.get_or_make(
        key, lambda: _prior(step).update(step.features, []).convergence
    )


def _summary(step: BeliefStep, belief: SamplingBelief) -> dict[str, Any]:
    """The belief's summary, with the weights to plan with and the annotator model's spread.

    Beside :meth:`SamplingBelief.summary`: ``weights`` (the learner's weights for a
    costmap, :meth:`LearnerConfig.weights`, in feature order), ``beta_mean`` /
    ``beta_std`` (the rationality's posterior) and ``equal_margin_mean`` /
    ``equal_margin_std`` (the "about equal" margin's; 0 without "equal").

    With metres features ``convergence`` is measured from the prior: a belief in
    costs has every sample in the negative orthant, so the samples' mean resultant
    length (:attr:`SamplingBelief.convergence`) starts near 0.94 before any answer
    and would read as collapsed at once. The share of the way from the prior's
    resultant length to 1, ``(R - R0) / (1 - R0)``, is 0 before any answer and 1
    for a collapsed belief, as the thesis's (whose prior's R0 is about 0) is.
    """
    out = dict(belief.summary(list(step.group_names)))
    if step.learner.relative:
        r0 = _prior_convergence(step)
        out["convergence"] = float(
            min(1.0, max(0.0, (belief.convergence - r0) / max(1.0 - r0, 1e-12)))
        )
    beta = belief.beta_samples
    margin = belief.delta_samples if belief.user.weak else np.zeros(1)
    out["weights"] = [float(v) for v in step.learner.weights(belief)]
    out["beta_mean"] = float(beta.mean())
    out["beta_std"] = float(beta.std())
    out["equal_margin_mean"] = float(margin.mean())
    out["equal_margin_std"] = float(margin.std())
    return out


def _next_pair(
    step: BeliefStep, belief: SamplingBelief, select: Selection, asked: set[frozenset[int]]
) -> tuple[int, int]:
    """The pair to ask at ``select.index``: the acquisition's best, or the batch's next."""
    if select.batch is not None and select.batch_size > 1:
        start = select.index - select.index % select.batch_size
        if start < select.index and start <= len(step.answers):
            # Later in a batch: the batch chosen at its start, from the belief then.
            later = {frozenset((i, j)) for i, j, _ in step.answers[start:]}
            asked_then = asked - later
            times = list(step.times[:start]) if step.times else None
            then = belief.update(step.features, list(step.answers[:start]), times)
            k = step.features.shape[0]
            size = min(select.batch_size, k * (k - 1) // 2 - len(asked_then))
            batch = select_batch(
                step.features, then, size, acquisition=select.acquisition,
                method=select.batch, asked=asked_then,
                rng=np.random.default_rng([step.seed, start, 1]),
            )  # fmt: skip
            offset = select.index - start
            if offset < len(batch) and frozenset(batch[offset]) not in asked:
                return batch[offset]
        else:
            # A batch starts here: its first pair is the batch's best.
            k = step.features.shape[0]
            size = min(select.batch_size, k * (k - 1) // 2 - len(asked))
            batch = select_batch(
                step.features, belief, size, acquisition=select.acquisition,
                method=select.batch, asked=asked,
                rng=np.random.default_rng([step.seed, select.index, 1]),
            )  # fmt: skip
            return batch[0]
    i, j = select_query(
        step.features,
        belief,
        acquisition=select.acquisition,
        asked=asked,
        rng=np.random.default_rng([step.seed, select.index, 1]),
    )
    return (int(i), int(j))


def _shared_prefixes(answers: Sequence[Answer]) -> list[int]:
    """How many of ``answers`` a shared state to continue from may follow, longest first: all,
    all but the last, and then as many fewer as skips came just before the last one."""
    n = len(answers)
    out = [m for m in (n, n - 1) if m >= 1]
    m = n - 1
    while m >= 2 and answers[m - 1][2] == "skip":
        m -= 1
        out.append(m)
    return out


@dataclass
class HeldBeliefs:
    """The beliefs one process holds: per session, a few branches keyed by their answers.

    With a ``shared`` store, every belief computed here is shared as its chain state
    keyed by (session, answers), and a belief not held here is looked for there
    first: after exactly the step's answers, or after all but the last one (or
    before the skips that came last: a skip leaves the chains as they were, so
    its state is not stored again). A step's result with its next pair is shared
    too, and taken from there when another process computed it first.
    """

    sessions: int = 512
    branches: int = 8
    shared: ChainStore | None = None
    computing: Any = None
    """This worker's count (a :class:`~backend.services.urgency.HostSlot`, or anything with
    ``get_lock()`` and ``value``), or None: how many steps asked for it is computing now (not
    waiting for another process's result), for the host's speculation to give way to
    (:func:`_yielding`)."""
    _held: LruCache[str, LruCache[tuple[Answer, ...], SamplingBelief]] = field(init=False)

    def __post_init__(self) -> None:
        self._held = LruCache(self.sessions)

    def _nearest(
        self, session_id: str, answers: tuple[Answer, ...]
    ) -> tuple[SamplingBelief | None, int]:
        """The held belief sharing the longest prefix with ``answers``, and that prefix's length."""
        branches = self._held.get(session_id)
        if branches is None:
            return None, 0

        def shared(item: tuple[tuple[Answer, ...], SamplingBelief]) -> int:
            key, n = item[0], 0
            while n < min(len(key), len(answers)) and key[n] == answers[n]:
                n += 1
            return n

        held = branches.items()
        if not held:
            return None, 0
        best = max(held, key=shared)
        return best[1], shared(best)

    def _fetch(self, step: BeliefStep, n: int) -> SamplingBelief | None:
        """The shared belief after the step's first ``n`` answers, or None (missing or stale)."""
        if self.shared is None:
            return None
        data = self.shared.get(step.chain_key(n))
        if data is None:
            return None
        try:
            return _prior(step).from_chain(
                step.features, list(step.answers[:n]), data, _times(step, n)
            )
        except ValueError:
            return None  # made by other code or settings: the answers decide, replay them

    def belief(self, step: BeliefStep, pause: Callable[[], None] | None = None) -> SamplingBelief:
        """The belief after the step's answers: held, shared, or updated from the nearest
        (``pause``: see :meth:`SamplingBelief.update`)."""
        answers = step.answers
        n = len(answers)
        base, known = self._nearest(step.session_id, answers)
        if base is not None and known == n == base.n_answers:
            return base
        # Exactly these answers (another process, or its speculation, got there first),
        # else all but the last (the previous answer was taken elsewhere): one step; the
        # skips before it left the chains as they were, and their states are not stored.
        for m in _shared_prefixes(answers):
            if m <= known:
                break
            fetched = self._fetch(step, m)
            if fetched is not None:
                base, known = fetched, m
                break
        if base is None:
            base = _prior(step)
        if known == n == base.n_answers:
            belief = base
        else:
            belief = base.update(step.features, answers, _times(step, n), pause=pause)
        if self.shared is not None and n > 0 and belief is not base and answers[-1][2] != "skip":
            self.shared.put(
                step.chain_key(),
                session_id=step.session_id,
                n_answers=n,
                data=belief.chain_bytes(),
            )
        return belief

    def stale(self, step: BeliefStep) -> bool:
        """Whether ``step`` is speculation on a query that has been answered (or undone) since,
        here or in another process, as the shared store says."""
        if self.shared is None:
            return False
        stored = self.shared.answered(step.session_id)
        return stored is not None and stored != len(step.answers) - 1

    def run(self, step: BeliefStep) -> StepResult:
        """The belief after the step's answers (see :meth:`belief`) and its next pair.

        With a shared store a step is computed once among the processes: one that finds
        another computing it (its claim, :meth:`ChainStore.claim`) waits for that result,
        at most :data:`WAIT_S` (then it computes the step itself).
        """
        result = self._shared_run(step, speculative=False)
        assert result is not None  # only speculation is left to another process
        return result

    def run_ahead(
        self,
        step: BeliefStep,
        pause: Callable[[], None] | None = None,
        stop: Callable[[], None] | None = None,
    ) -> StepResult | None:
        """:meth:`run` for speculation: None when another process is computing the step (its
        result will be shared; computing it here too would only take the machine's time).

        ``pause`` (it may wait, or raise) is called before the step is claimed, and between
        the sampler's iterations when nothing is shared; ``stop`` (it may raise, never wait)
        between the iterations of a claimed step: another process may be waiting for its
        result. When either raises, the claim is given up (a process asking for the step
        computes it) and the exception goes on."""
        return self._shared_run(step, speculative=True, pause=pause, stop=stop)

    def shared_result(self, step: BeliefStep) -> StepResult | None:
        """The step's result as another process stored it, waiting (at most :data:`WAIT_S`)
        when one is computing it now; None when no process has or is computing it. Read in
        the server's thread, the worker's queue is not waited for: it may be running
        another session's step."""
        if self.shared is None or step.select is None:
            return None
        key = step.result_key()
        data = self.shared.get_result(key)
        if data is None and self.shared.computing(key):
            data = self.shared.wait_result(key, WAIT_S)
        return None if data is None else StepResult.from_bytes(data)

    def _shared_run(
        self,
        step: BeliefStep,
        *,
        speculative: bool,
        pause: Callable[[], None] | None = None,
        stop: Callable[[], None] | None = None,
    ) -> StepResult | None:
        shared = self.shared if step.select is not None else None
        claimed = False
        if shared is not None:
            key = step.result_key()
            data = shared.get_result(key)
            if data is None and pause is not None:
                pause()
                data = shared.get_result(key)  # another process may have computed it meanwhile
            if data is None:
                claimed = shared.claim(key, session_id=step.session_id, n_answers=len(step.answers))
                pause = stop
            if data is None and not claimed:
                if speculative:
                    return None
                data = shared.wait_result(key, WAIT_S)
            if data is not None:
                # Another process computed this step (it speculated on this answer): its
                # result is this one's, the belief is deterministic. The chains are fetched
                # when a later step needs them.
                return StepResult.from_bytes(data)
        try:
            if speculative or self.computing is None:
                result = self._run(step, pause)
            else:
                with self.computing.get_lock():
                    self.computing.value += 1
                try:
                    result = self._run(step)
                finally:
                    with self.computing.get_lock():
                        self.computing.value -= 1
        except BaseException:
            if shared is not None and claimed:
                shared.release(step.result_key())
            raise
        if shared is not None:
            shared.put_result(
                step.result_key(),
                session_id=step.session_id,
                n_answers=len(step.answers),
                data=result.to_bytes(),
            )
        return result

    def _run(self, step: BeliefStep, pause: Callable[[], None] | None = None) -> StepResult:
        belief = self.belief(step, pause)
        self._held.get_or_make(step.session_id, lambda: LruCache(self.branches)).put(
            step.answers, belief
        )
        pair = None
        select = step.select
        if select is not None:
            k = step.features.shape[0]
            asked = {frozenset(p) for p in select.asked}
            if len(asked) < k * (k - 1) // 2:
                pair = _next_pair(step, belief, select, asked)
        return StepResult(summary=_summary(step, belief), pair=pair)

    def forget(self, session_id: str | None = None) -> None:
        if session_id is None:
            self._held.clear()
        else:
            self._held.discard(session_id)


# ---------------------------------------------------------------------- worker processes
class _Tasks:
    """A worker's tasks in the order they run: the urgent ones first, then speculation, then
    speculation in spare time, each oldest first. Filled by a thread reading the slot's one
    queue, so the worker blocks until a task comes instead of polling, a drop takes queued
    speculation out at once and a promotion (the answer it was worked out for has come)
    moves it among the urgent tasks.

    The speculative task running is followed too: a drop of it, or an urgent task coming
    (or, for one in spare time, any speculation), is seen by :meth:`may_go_on` between its
    sampler's iterations; a promotion lets it run on to the end."""

    def __init__(self, results: Any, computing: Any = None) -> None:
        self._results = results
        self._computing = computing
        """:attr:`HeldBeliefs.computing`: a speculative task asked for as it runs counts there
        from then on, as a step asked for."""
        self._urgent: deque[tuple[int, str, tuple[Any, ...]]] = deque()
        self._speculative: dict[int, tuple[int, str, tuple[Any, ...]]] = {}
        """By task id, in the order they came (dicts keep it)."""
        self._spare: dict[int, tuple[int, str, tuple[Any, ...]]] = {}
        """Speculation in spare time, the same way."""
        self._ready = threading.Condition()
        self._stopped = False
        self._running: int | None = None
        """The speculative task running now (None: none, or an urgent one)."""
        self._running_spare = False
        """Whether that task runs in spare time."""
        self._running_dropped = False
        self._running_asked = False
        self._yields: dict[int, int] = {}
        """How many times each queued speculative task has stopped for an urgent one."""
        self._running_yields = 0

    def feed(self, incoming: Any) -> None:
        """Move the tasks sent on ``incoming`` here until the stop (None) comes."""
        while True:
            item = incoming.get()
            with self._ready:
                if item is None:
                    self._stopped = True
                    self._ready.notify()
                    return
                task_id, kind, args, tier = item
                if kind == "drop":  # speculation nobody will ask for any more
                    for dropped in args:
                        self._yields.pop(dropped, None)
                        if (
                            self._speculative.pop(dropped, None) is not None
                            or self._spare.pop(dropped, None) is not None
                        ):
                            self._results.put((dropped, True, None))
                        elif dropped == self._running:
                            self._running_dropped = True
                    continue
                if kind == "promote":  # speculation asked for now: it goes before the rest
                    for asked in args:
                        promoted = self._speculative.pop(asked, None) or self._spare.pop(
                            asked, None
                        )
                        if promoted is not None:
                            self._urgent.append(promoted)
                        elif asked == self._running and not self._running_asked:
                            self._running_asked = True
                            self._count(1)
                    self._ready.notify()
                    continue
                if tier == URGENT:
                    self._urgent.append((task_id, kind, args))
                elif tier == AHEAD:
                    self._speculative[task_id] = (task_id, kind, args)
                else:
                    self._spare[task_id] = (task_id, kind, args)
                self._ready.notify()

    def next(self) -> tuple[tuple[int, str, tuple[Any, ...]], bool] | None:
        """The next task to run and whether it is speculative, waiting for one; None: stop."""
        with self._ready:
            self._end_running()  # the one before is over
            self._running = None
            while not (self._stopped or self._urgent or self._speculative or self._spare):
                self._ready.wait()
            if self._stopped:
                return None
            if self._urgent:
                return self._urgent.popleft(), False
            tier = self._speculative or self._spare
            task_id = next(iter(tier))
            self._running = task_id
            self._running_spare = tier is self._spare
            self._running_yields = self._yields.pop(task_id, 0)
            return tier.pop(task_id), True

    def may_go_on(self) -> None:
        """For the speculative task running: raises :class:`Yielded` when it was dropped, or
        (unless its answer has come) an urgent task waits here, or speculation does while it
        runs in spare time: it goes back to the queue."""
        with self._ready:
            if self._running_dropped or self._stopped:
                raise Yielded
            if self._running_asked:
                return
            if self._urgent or (self._running_spare and self._speculative):
                raise Yielded

    def requeue(self, task: tuple[int, str, tuple[Any, ...]]) -> None:
        """Put a speculative task that yielded back first in line (among the urgent ones when
        its answer came meanwhile; answered with None when it was dropped while it ran, or
        has yielded :data:`MAX_YIELDS` times)."""
        with self._ready:
            yields = self._running_yields + 1
            if self._running_asked:  # its answer came as it stopped: it is urgent now
                self._urgent.append(task)
                self._ready.notify()
            elif self._running_dropped or yields >= MAX_YIELDS:
                self._results.put((task[0], True, None))
            else:
                self._yields[task[0]] = yields
                if self._running_spare:
                    self._spare = {task[0]: task, **self._spare}
                else:
                    self._speculative = {task[0]: task, **self._speculative}
                self._ready.notify()
            self._end_running()
            self._running = None

    def _end_running(self) -> None:
        """The running task is over (held lock)."""
        if self._running_asked:
            self._count(-1)
        self._running_dropped = self._running_asked = self._running_spare = False

    def _count(self, n: int) -> None:
        if self._computing is not None:
            with self._computing.get_lock():
                self._computing.value += n

    def asked_for(self) -> bool:
        """Whether the speculative task running has been promoted (its answer came)."""
        with self._ready:
            return self._running_asked


def _yielding(tasks: _Tasks, urgent: Any) -> Callable[[], None]:
    """The ``pause`` of a speculative step in a worker: it stops for an urgent task of its
    own worker or a drop (:meth:`_Tasks.may_go_on`, also the step's ``stop`` once it is
    claimed), and while ``urgent`` (the count of steps asked for being computed by the
    host's belief workers, :class:`~backend.services.urgency.HostCounts`, of this server
    process and of others) says another worker computes one (a step waiting for another
    process's result does not count), it waits, at most :data:`YIELD_WAIT_S` at a time, so
    that step has the cores."""

    def pause() -> None:
        tasks.may_go_on()
        if urgent.value <= 0 or tasks.asked_for():
            return
        deadline = time.monotonic() + YIELD_WAIT_S
        while urgent.value > 0 and time.monotonic() < deadline:
            time.sleep(YIELD_POLL_S)
            tasks.may_go_on()
            if tasks.asked_for():
                return

    return pause


def _slot_main(
    incoming: Any, results: Any, sharing: ChainSharing, counts_path: str, nice: int
) -> None:
    """A worker process: take the next task, the urgent ones first, and send back its result.
    It counts the steps asked for it computes in a slot of the host's counts (``counts_path``,
    :class:`~backend.services.urgency.HostCounts`), and its speculation gives way to the
    host's. It runs ``nice`` lower in CPU priority than the server."""
    # The learning code is loaded with this module, before any task; the shared store's
    # client (Redis, or an engine) is this process's own.
    exit_with_parent()
    if nice > 0 and hasattr(os, "nice"):
        os.nice(nice)
    host = HostCounts(counts_path)
    own = host.claim()
    beliefs = HeldBeliefs(shared=sharing.open(), computing=own)
    tasks = _Tasks(results, computing=own)
    threading.Thread(target=tasks.feed, args=(incoming,), name="tasks", daemon=True).start()
    pause = _yielding(tasks, host)
    kernels.warm_up()  # so that no step waits for the compiled likelihood to load
    results.put((0, True, "ready"))
    while True:
        got = tasks.next()
        if got is None:
            own.release()
            return
        (task_id, kind, args), speculative = got
        if speculative and kind == "step" and beliefs.stale(*args):
            # Its query was answered in another process meanwhile.
            results.put((task_id, True, None))
            continue
        try:
            if kind == "step" and speculative:
                ahead = beliefs.run_ahead(args[0], pause=pause, stop=tasks.may_go_on)
                results.put((task_id, True, ahead))
            elif kind == "step":
                results.put((task_id, True, beliefs.run(*args)))
            else:
                beliefs.forget(*args)
                results.put((task_id, True, None))
        except Yielded:
            tasks.requeue((task_id, kind, args))
        except Exception as exc:  # the caller re-raises it
            results.put((task_id, False, exc))


class WorkerLost(RuntimeError):
    """A belief worker process ended (killed, out of memory) before giving a task's result."""


class _Slot:
    """One worker process, its tasks (urgent or speculative) sent on one queue; it counts the
    steps asked for it computes in the host's counts at ``counts_path``, for speculation
    elsewhere to give way to them (:attr:`HeldBeliefs.computing`).

    When the process ends unasked, every task waiting for it fails with :class:`WorkerLost`
    within :data:`WATCH_S` (its results' reader watches it), and :attr:`lost` is set."""

    def __init__(self, ctx: Any, sharing: ChainSharing, counts_path: Path, nice: int = 0) -> None:
        self.lost = False
        self._tasks, self._results = ctx.Queue(), ctx.Queue()
        self._futures: dict[int, Future[Any]] = {}
        self._lock = threading.Lock()
        self._next = 1
        self.process = ctx.Process(
            target=_slot_main,
            args=(self._tasks, self._results, sharing, str(counts_path), int(nice)),
            daemon=True,
        )
        self.process.start()
        deadline = time.monotonic() + START_S
        while True:
            try:
                ready = self._results.get(timeout=WATCH_S)
                break
            except queue.Empty:
                if not self.process.is_alive() or time.monotonic() > deadline:
                    self.process.kill()
                    raise RuntimeError("A belief worker did not start.") from None
        if ready[2] != "ready":
            raise RuntimeError("A belief worker did not start.")
        self._reader = threading.Thread(target=self._read, name="belief-results", daemon=True)
        self._reader.start()

    def submit(self, kind: str, args: tuple[Any, ...], *, tier: int) -> Future[Any]:
        """Send a task of ``tier`` (:data:`URGENT`, :data:`AHEAD` or :data:`IN_SPARE_TIME`)."""
        future: Future[Any] = Future()
        with self._lock:
            if self.lost:
                future.set_exception(WorkerLost("The belief worker has ended."))
                return future
            task_id = self._next
            self._next += 1
            self._futures[task_id] = future
        future.task_id = task_id  # type: ignore[attr-defined]  # for drop()
        self._tasks.put((task_id, kind, args, tier))
        return future

    def pending(self) -> int:
        """Tasks sent to the worker whose result has not come back."""
        with self._lock:
            return len(self._futures)

    def promote(self, future: Future[Any]) -> None:
        """Tell the worker that this speculative task, if still queued, is asked for now: it
        runs before the other queued tasks, as the urgent ones do."""
        if not future.done():
            self._tasks.put((0, "promote", [future.task_id], URGENT))  # type: ignore[attr-defined]

    def drop(self, futures: Sequence[Future[Any]]) -> None:
        """Tell the worker to skip these queued speculative tasks (their results go unused)."""
        ids = [f.task_id for f in futures if not f.done()]  # type: ignore[attr-defined]
        if ids:
            self._tasks.put((0, "drop", ids, URGENT))

    def _read(self) -> None:
        while True:
            try:
                task_id, ok, value = self._results.get(timeout=WATCH_S)
            except queue.Empty:
                if self.process.is_alive():
                    continue
                self._lose()
                return
            if task_id is None:
                return
            with self._lock:
                future = self._futures.pop(task_id, None)
            if future is not None:
                if ok:
                    future.set_result(value)
                else:
                    future.set_exception(value)

    def _lose(self) -> None:
        """The process is gone: fail what waited for it (the pool starts another)."""
        with self._lock:
            self.lost = True
            futures = list(self._futures.values())
            self._futures.clear()
        code = self.process.exitcode
        for future in futures:
            future.set_exception(
                WorkerLost(f"The belief worker (pid {self.process.pid}) ended with code {code}.")
            )

    def stop(self) -> None:
        self._tasks.put(None)
        self.process.join(timeout=10)
        if self.process.is_alive():
            self.process.kill()
        self._results.put((None, True, None))
        with self._lock:
            for future in self._futures.values():
                future.cancel()
            self._futures.clear()


class BeliefPool:
    """Belief steps on ``workers`` pinned worker processes (0: in the calling thread), sharing
    chain states with other server processes as ``sharing`` says."""

    def __init__(
        self,
        workers: int,
        sharing: ChainSharing | None = None,
        counts_path: Path | None = None,
        nice: int = 0,
    ) -> None:
        self.workers = max(0, int(workers))
        self.nice = int(nice)
        """How much lower the workers' CPU priority is than this process's (Unix nice)."""
        self.sharing = sharing or ChainSharing()
        self.counts_path = default_path() if counts_path is None else Path(counts_path)
        """The host's counts of steps asked for (:mod:`backend.services.urgency`)."""
        self._local = HeldBeliefs(shared=self.sharing.open())
        self._slots: list[_Slot] = []
        self._ctx: Any = None
        self._host: HostCounts | None = None
        """The host's counts, opened once here at the start (the workers open their own)."""
        self._lock = threading.Lock()
        self._speculative: dict[str, dict[Any, Future[Any]]] = {}
        self._spec_lock = threading.Lock()

    def start(self) -> None:
        """Start the worker processes and wait until each has loaded the learning code."""
        with self._lock:
            if self._slots or self.workers == 0:
                return
            self._host = HostCounts(self.counts_path)  # here: a bad path is the server's error
            self._ctx = multiprocessing.get_context("spawn")
            self._slots = [
                _Slot(self._ctx, self.sharing, self.counts_path, self.nice)
                for _ in range(self.workers)
            ]

    def _slot(self, session_id: str) -> _Slot | None:
        if self.workers == 0:
            return None
        if not self._slots:
            self.start()
        return self._slot_at(int(session_id[:8], 16) % self.workers)

    def _slot_at(self, index: int) -> _Slot:
        """The worker at ``index``; a new one in its place when it was lost (its count of
        steps asked for, left as it was mid-step, counts no more: its process is gone)."""
        slot = self._slots[index]
        if not slot.lost:
            return slot
        with self._lock:
            if self._slots and self._slots[index] is slot:
                log.warning(
                    "Belief worker %d (pid %s) ended with code %s; starting another",
                    index, slot.process.pid, slot.process.exitcode,
                )  # fmt: skip
                metrics.BELIEF_WORKER_RESTARTS.inc()
                self._slots[index] = _Slot(self._ctx, self.sharing, self.counts_path, self.nice)
            return self._slots[index]

    def _computed(self, step: BeliefStep) -> StepResult:
        """The step computed by the session's worker: asked again of a new worker when the
        one computing it is lost (once; the step itself may be what ended it)."""
        try:
            return self._ask(step)
        except WorkerLost:
            return self._ask(step)

    def _ask(self, step: BeliefStep) -> StepResult:
        slot = self._slot(step.session_id)
        assert slot is not None
        result: StepResult = slot.submit("step", (step,), tier=URGENT).result()
        return result

    def step(self, step: BeliefStep) -> StepResult:
        """The belief after ``step.answers`` and, with ``step.select``, the next pair.

        Runs on the session's worker (or here, without workers); a result speculated
        for exactly this step is taken instead of computing it again.
        """
        metrics.BELIEF_STEPS.inc()
        slot = self._slot(step.session_id)
        if slot is None:
            return self._local.run(step)
        with self._spec_lock:
            branches = self._speculative.get(step.session_id, {})
            ready = branches.get(step.key)
            if ready is not None or step.select is not None:
                # Answered (or moved on): the other branches will not be asked for.
                self._speculative.pop(step.session_id, None)
                slot.drop([f for f in branches.values() if f is not ready])
        if ready is not None:
            # Queued behind other sessions' steps and speculation, it would wait for them all.
            slot.promote(ready)
        if ready is not None and not ready.cancelled():
            try:
                result: StepResult | None = ready.result()
            except WorkerLost:
                result = None  # computed below, by the worker started in its place
            if result is not None:
                metrics.SPECULATION_HITS.inc()
                return result
            # Dropped as stale (another process had moved the session on, then back).
        if branches:
            metrics.SPECULATION_MISSES.inc()
        shared = self._local.shared_result(step)
        if shared is not None:
            return shared
        return self._computed(step)

    def speculate(self, before: BeliefStep, pair: tuple[int, int], select: Selection) -> None:
        """Start working out, at low priority, the steps after each answer to ``pair``.

        ``before`` holds the answers before the query; ``pair`` is (A's index, B's
        index) as shown; ``select`` chooses the query after it (its ``asked`` includes
        ``pair``).
        """
        if self._local.shared is not None:
            # The query after these answers is open: what any process speculated for an
            # earlier (or later) one is stale now.
            self._local.shared.mark_answered(before.session_id, len(before.answers))
        slot = self._slot(before.session_id)
        if slot is None or before.learner.user_model.response_time:
            # With response times as evidence, a step depends on how long the answer takes,
            # which cannot be known ahead.
            return
        futures = {}
        busy = slot.pending() >= BUSY_TASKS
        choices = [(c, AHEAD) for c in (("skip",) if busy else SPECULATED)]
        if not busy and before.learner.user_model.equal_margin > 0:
            choices += [(c, IN_SPARE_TIME) for c in SPARE]
        metrics.SPECULATIONS.inc(len(choices))
        for choice, tier in choices:
            branch = before.then((int(pair[0]), int(pair[1]), choice), select)
            futures[branch.key] = slot.submit("step", (branch,), tier=tier)
        with self._spec_lock:
            stale = self._speculative.get(before.session_id, {})
            self._speculative[before.session_id] = futures
        slot.drop(list(stale.values()))

    def queue_depth(self) -> int:
        """Belief tasks (asked for or speculative) queued or running in the workers."""
        return sum(slot.pending() for slot in list(self._slots))

    def is_speculating(self, session_id: str, n_answers: int | None = None) -> bool:
        """Whether this process, or (given ``n_answers``, the answers before the open query)
        another one sharing chain states, works out the answers to the session's open query
        ahead: the process that took the last answer marked it (:meth:`speculate`)."""
        with self._spec_lock:
            if session_id in self._speculative:
                return True
        shared = self._local.shared
        return (
            n_answers is not None
            and shared is not None
            and shared.answered(session_id) == n_answers
        )

    def forget(self, session_id: str | None = None) -> None:
        """Drop the beliefs of one session (or all) from memory, as a restart would."""
        self._local.forget(session_id)
        with self._spec_lock:
            if session_id is None:
                self._speculative.clear()
            else:
                self._speculative.pop(session_id, None)
        for index in range(len(self._slots)):
            try:
                self._slot_at(index).submit("forget", (session_id,), tier=URGENT).result()
            except WorkerLost:
                pass  # a worker lost meanwhile holds nothing; the one after it starts empty

    def shutdown(self) -> None:
        with self._lock:
            slots, self._slots = self._slots, []
        for slot in slots:
            slot.stop()
        if self._local.shared is not None:
            self._local.shared.close()
