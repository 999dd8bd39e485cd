"""Request logs: a request id on every response and every log line, one line per request.

:class:`RequestLog` takes the ``X-Request-ID`` header a proxy sends (nginx's
``$request_id``), or makes one, keeps it in a context variable for the
request's whole life (its threads included), returns it on the response and
writes one line per request: method, path, route, status, milliseconds. It also
counts the request and its latency (:mod:`backend.services.metrics`).

The formatters put the id of the request a line was logged in on every line:
:class:`JsonLogFormatter` (one JSON object a line, what ``stealthnav serve``
writes by default) or :class:`TextLogFormatter` (for people at a terminal).
"""

from __future__ import annotations

import contextvars
import json
import logging
import re
import time
import uuid
from datetime import UTC, datetime
from typing import Any

from backend.services import metrics

access_log = logging.getLogger("stealthnav.access")

REQUEST_ID_HEADER = "X-Request-ID"
_ACCEPTED_ID = re.compile(r"[A-Za-z0-9._:@/+=-]{1,128}")
"""What a request id from outside may be (anything else is replaced by one made here)."""

_request_id: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "stealthnav_request_id", default=None
)


def current_request_id() -> str | None:
    """The id of the request being served in this context, or None outside a request."""
    return _request_id.get()


def request_id_of(headers: list[tuple[bytes, bytes]]) -> str:
    """The id a request names in its ``X-Request-ID`` header, when acceptable, or a new one.

    >>> request_id_of([(b"x-request-id", b"abc-123")])
    'abc-123'
    >>> len(request_id_of([(b"x-request-id", b"no spaces please")]))
    32
    """
    for name, value in headers:
        if name.lower() == b"x-request-id":
            given = value.decode("latin-1")
            if _ACCEPTED_ID.fullmatch(given):
                return given
    return uuid.uuid4().hex


def route_of(scope: dict[str, Any]) -> str:
    """The path template a request matched (few distinct values, fit for a metric's label).

    The matched route knows its template below the prefixes of the routers that include
    it (``/sessions/{session_id}``); the prefixes are what the path has before that.
    """
    path = str(scope.get("path", ""))
    route = scope.get("route")
    template = getattr(route, "path_format", None)
    if isinstance(template, str):
        filled = template
        params = scope.get("path_params") or {}
        for name, convertor in getattr(route, "param_convertors", {}).items():
            if name in params:
                filled = filled.replace("{" + name + "}", convertor.to_string(params[name]))
        prefix = path[: len(path) - len(filled)] if path.endswith(filled) else ""
        return prefix + template
    if path.startswith("/static/"):
        return "/static"
    return "unmatched"


class RequestLog:
    """The request id, one log line and the metrics of every HTTP request (pure ASGI, cheap)."""

    def __init__(self, app: Any, *, log_lines: bool = True) -> None:
        self.app = app
        self.log_lines = log_lines

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        rid = request_id_of(scope.get("headers") or [])
        # Each request runs in a task of its own, so the value does not outlive it.
        _request_id.set(rid)
        header = (REQUEST_ID_HEADER.lower().encode(), rid.encode("latin-1"))
        status = [500]

        async def send_with_id(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                status[0] = message["status"]
                headers = [h for h in message.get("headers", []) if h[0].lower() != header[0]]
                message = {**message, "headers": [*headers, header]}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            seconds = time.perf_counter() - start
            method = str(scope.get("method", "-"))
            route = route_of(scope)
            metrics.REQUESTS.inc(method=method, route=route, status=str(status[0]))
            metrics.LATENCY.observe(seconds, method=method, route=route)
            if self.log_lines:
                path = scope.get("path", "")
                if scope.get("query_string"):
                    path += "?" + scope["query_string"].decode("latin-1")
                client = scope.get("client")
                access_log.info(
                    "%s %s %d %.1f ms",
                    method,
                    path,
                    status[0],
                    seconds * 1000.0,
                    extra={
                        "http": {
                            "method": method,
                            "path": path,
                            "route": route,
                            "status": status[0],
                            "duration_ms": round(seconds * 1000.0, 2),
                            "client": client[0] if client else None,
                        }
                    },
                )


class JsonLogFormatter(logging.Formatter):
    """One JSON object a line: time, level, logger, message, request id, and a request's fields.

    >>> record = logging.LogRecord("stealthnav", logging.INFO, __file__, 1, "up %d", (1,), None)
    >>> json.loads(JsonLogFormatter().format(record))["message"]
    'up 1'
    """

    def format(self, record: logging.LogRecord) -> str:
        line: dict[str, Any] = {
            "time": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        rid = current_request_id()
        if rid is not None:
            line["request_id"] = rid
        http = getattr(record, "http", None)
        if isinstance(http, dict):
            line.update(http)
        if record.exc_info:
            line["exception"] = self.formatException(record.exc_info)
        return json.dumps(line, default=str)


class TextLogFormatter(logging.Formatter):
    """``time level logger: message [request id]``, for reading at a terminal."""

    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s: %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        rid = current_request_id()
        return f"{text} [{rid}]" if rid is not None else text
