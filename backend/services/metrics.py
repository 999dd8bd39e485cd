"""The process's counters, in Prometheus's text format (``GET /api/metrics``).

A few counters, one histogram and gauges, kept in this process (each server
process is scraped on its own, as Prometheus expects); no dependency. The
request counters are filled by the API's request log, the belief ones where the
steps are asked for (:class:`backend.services.beliefs.BeliefPool`), the study fit
ones where the fits finish (:class:`backend.services.fits.FitPool`).

>>> c = Counter("demo_total", "Things done.", ("kind",))
>>> c.inc(kind="a"); c.inc(2, kind="a")
>>> print(render([c]), end="")
# HELP demo_total Things done.
# TYPE demo_total counter
demo_total{kind="a"} 3.0
"""

from __future__ import annotations

import bisect
import math
import threading
from collections.abc import Iterable, Sequence

LabelValues = tuple[str, ...]


def _escape(value: str) -> str:
    return value.replace("\\", "\\\\").replace("\n", "\\n").replace('"', '\\"')


def _labels(names: Sequence[str], values: Sequence[str], extra: str = "") -> str:
    parts = [f'{n}="{_escape(v)}"' for n, v in zip(names, values, strict=True)]
    if extra:
        parts.append(extra)
    return "{" + ",".join(parts) + "}" if parts else ""


def _number(value: float) -> str:
    if math.isinf(value):
        return "+Inf" if value > 0 else "-Inf"
    return repr(float(value))


class Metric:
    """A named family of samples with fixed label names."""

    kind = "untyped"

    def __init__(self, name: str, help: str, labels: Sequence[str] = ()) -> None:
        self.name = name
        self.help = help
        self.label_names = tuple(labels)
        self._lock = threading.Lock()

    def _key(self, labels: dict[str, str]) -> LabelValues:
        if set(labels) != set(self.label_names):
            raise ValueError(
                f"{self.name} takes the labels {self.label_names}, not {sorted(labels)}."
            )
        return tuple(str(labels[n]) for n in self.label_names)

    def samples(self) -> list[str]:
        raise NotImplementedError

    def exposition(self) -> list[str]:
        return [
            f"# HELP {self.name} {self.help}",
            f"# TYPE {self.name} {self.kind}",
            *self.samples(),
        ]


class Counter(Metric):
    """A count that only goes up."""

    kind = "counter"

    def __init__(self, name: str, help: str, labels: Sequence[str] = ()) -> None:
        super().__init__(name, help, labels)
        # One without labels is served from the start, at 0 (as Prometheus's clients do):
        # a scrape before the first event reads 0, not a missing family.
        self._values: dict[LabelValues, float] = {} if self.label_names else {(): 0.0}

    def inc(self, amount: float = 1.0, **labels: str) -> None:
        key = self._key(labels)
        with self._lock:
            self._values[key] = self._values.get(key, 0.0) + amount

    def value(self, **labels: str) -> float:
        with self._lock:
            return self._values.get(self._key(labels), 0.0)

    def samples(self) -> list[str]:
        with self._lock:
            items = sorted(self._values.items())
        return [f"{self.name}{_labels(self.label_names, k)} {_number(v)}" for k, v in items]


class Gauge(Metric):
    """A value that is set to what it is now."""

    kind = "gauge"

    def __init__(self, name: str, help: str, labels: Sequence[str] = ()) -> None:
        super().__init__(name, help, labels)
        self._values: dict[LabelValues, float] = {} if self.label_names else {(): 0.0}

    def set(self, value: float, **labels: str) -> None:
        key = self._key(labels)
        with self._lock:
            self._values[key] = float(value)

    def samples(self) -> list[str]:
        with self._lock:
            items = sorted(self._values.items())
        return [f"{self.name}{_labels(self.label_names, k)} {_number(v)}" for k, v in items]


class Histogram(Metric):
    """Observations counted into cumulative buckets (upper bounds), with their sum and count."""

    kind = "histogram"

    def __init__(
        self, name: str, help: str, labels: Sequence[str] = (), *, buckets: Sequence[float]
    ) -> None:
        super().__init__(name, help, labels)
        self.buckets = tuple(sorted(float(b) for b in buckets))
        self._counts: dict[LabelValues, list[int]] = {}
        self._sums: dict[LabelValues, float] = {}

    def observe(self, value: float, **labels: str) -> None:
        key = self._key(labels)
        slot = bisect.bisect_left(self.buckets, value)  # the first bucket whose bound >= value
        with self._lock:
            counts = self._counts.setdefault(key, [0] * (len(self.buckets) + 1))
            counts[slot] += 1
            self._sums[key] = self._sums.get(key, 0.0) + value

    def count(self, **labels: str) -> int:
        with self._lock:
            return sum(self._counts.get(self._key(labels), []))

    def samples(self) -> list[str]:
        out = []
        with self._lock:
            items = sorted((k, list(v), self._sums[k]) for k, v in self._counts.items())
        for key, counts, total in items:
            running = 0
            for bound, n in zip((*self.buckets, math.inf), counts, strict=True):
                running += n
                le = _labels(self.label_names, key, f'le="{_number(bound)}"')
                out.append(f"{self.name}_bucket{le} {running}")
            out.append(f"{self.name}_sum{_labels(self.label_names, key)} {_number(total)}")
            out.append(f"{self.name}_count{_labels(self.label_names, key)} {running}")
        return out


def render(metrics: Iterable[Metric]) -> str:
    """The text exposition format (version 0.0.4) of ``metrics``."""
    lines: list[str] = []
    for metric in metrics:
        lines.extend(metric.exposition())
    return "\n".join(lines) + "\n"


CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"
"""The media type of :func:`render`'s text."""

# ---------------------------------------------------------------------- this service's metrics
REQUESTS = Counter(
    "stealthnav_http_requests_total",
    "HTTP requests answered, by method, route (its path template) and status.",
    ("method", "route", "status"),
)
LATENCY = Histogram(
    "stealthnav_http_request_duration_seconds",
    "Time from a request's arrival to the end of its response, by method and route.",
    ("method", "route"),
    buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.15, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0),
)
BELIEF_STEPS = Counter(
    "stealthnav_belief_steps_total",
    "Belief steps asked for (an answer, a session's first pair, its weights, an undo).",
)
SPECULATION_HITS = Counter(
    "stealthnav_speculation_hits_total",
    "Belief steps answered by a result worked out while the annotator looked at the pair.",
)
SPECULATION_MISSES = Counter(
    "stealthnav_speculation_misses_total",
    "Belief steps of a session being speculated on that no speculated result answered.",
)
SPECULATIONS = Counter(
    "stealthnav_speculative_steps_total",
    "Belief steps started ahead of an answer (one per possible answer to a shown pair).",
)
BELIEF_WORKER_RESTARTS = Counter(
    "stealthnav_belief_worker_restarts_total",
    "Belief worker processes started in place of one that ended (killed, out of memory).",
)
BELIEF_QUEUE = Gauge(
    "stealthnav_belief_queue_depth",
    "Belief tasks queued or running in this process's belief workers.",
)

STUDY_FITS = Counter(
    "stealthnav_study_fits_total",
    "Studies' pooled fits finished, by kind (pooled: a study's weights; curve: a curve point).",
    ("kind",),
)
STUDY_FIT_SECONDS = Histogram(
    "stealthnav_study_fit_duration_seconds",
    "Time from a study fit's start to its result, by kind.",
    ("kind",),
    buckets=(0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
)
STUDY_FIT_CPU_SECONDS = Counter(
    "stealthnav_study_fit_cpu_seconds_total",
    "CPU seconds the studies' pooled fits took in the processes that ran them, by kind.",
    ("kind",),
)
STUDY_FIT_QUEUE = Gauge(
    "stealthnav_study_fit_queue_depth",
    "Studies' pooled fits queued or running in this process's fit pool.",
)

SERVICE = (REQUESTS, LATENCY, BELIEF_STEPS, SPECULATION_HITS, SPECULATION_MISSES, SPECULATIONS,
           BELIEF_WORKER_RESTARTS, BELIEF_QUEUE, STUDY_FITS, STUDY_FIT_SECONDS, STUDY_FIT_CPU_SECONDS,
           STUDY_FIT_QUEUE)  # fmt: skip
"""Every metric of the service, in the order ``/api/metrics`` lists them."""
