"""How refusals become HTTP responses: always ``{"detail": "..."}``, never a traceback.

- a body that does not fit the schema -> FastAPI's 422 list of fields (with a NaN or
  Infinity the client sent echoed as text, since JSON cannot carry it);
- ``ValueError`` from the core or a service (a point off the map, a malformed
  file, an unreachable goal) -> 400 with its one-sentence message;
- :class:`NotFoundError` -> 404, :class:`ConflictError` -> 409 (with its
  ``status`` word and a ``Retry-After`` header when it has them),
  :class:`UnauthorizedError` -> 401, :class:`PayloadTooLargeError` -> 413;
- a value the database cannot store (``DataError``: a NUL in a text on PostgreSQL, a
  number out of a column's range) -> 400;
- anything else is our bug: logged with its traceback, answered with a 500
  that says so and leaks nothing.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import pydantic
from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from sqlalchemy.exc import DataError
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.api.logs import REQUEST_ID_HEADER, current_request_id
from backend.services.errors import (
    ConflictError,
    NotFoundError,
    PayloadTooLargeError,
    UnauthorizedError,
)

log = logging.getLogger("stealthnav.api")


def _detail(exc: BaseException, fallback: str) -> str:
    text = str(exc).strip()
    if isinstance(exc, KeyError) and text.startswith("'"):
        text = text.strip("'\"")
    return text or fallback


def install_error_handlers(app: FastAPI) -> None:
    """Register the exception handlers on ``app``."""

    @app.exception_handler(NotFoundError)
    async def not_found(_request: Request, exc: NotFoundError) -> JSONResponse:
        return JSONResponse({"detail": _detail(exc, "Not found.")}, status_code=404)

    @app.exception_handler(ConflictError)
    async def conflict(_request: Request, exc: ConflictError) -> JSONResponse:
        # A client tells "nothing left" from "try again" by status, not by parsing the sentence.
        body: dict[str, str] = {"detail": _detail(exc, "Conflict.")}
        if exc.status is not None:
            body["status"] = exc.status
        headers = None if exc.retry_after is None else {"Retry-After": str(exc.retry_after)}
        return JSONResponse(body, status_code=409, headers=headers)

    @app.exception_handler(UnauthorizedError)
    async def unauthorized(_request: Request, exc: UnauthorizedError) -> JSONResponse:
        return JSONResponse(
            {"detail": _detail(exc, "A token is needed.")},
            status_code=401,
            headers={"WWW-Authenticate": "Bearer"},
        )

    @app.exception_handler(PayloadTooLargeError)
    async def too_large(_request: Request, exc: PayloadTooLargeError) -> JSONResponse:
        return JSONResponse({"detail": _detail(exc, "Too large.")}, status_code=413)

    @app.exception_handler(StarletteHTTPException)
    async def http_refusal(request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code == 400 and exc.detail == _FASTAPI_UNPARSABLE:
            # Not a JSON syntax error (that is a 422): bytes that are not UTF-8, or an
            # integer too long for Python to read.
            exc = StarletteHTTPException(400, _UNPARSABLE, exc.headers)
        return await http_exception_handler(request, exc)

    @app.exception_handler(RequestValidationError)
    async def unfit_body(_request: Request, exc: RequestValidationError) -> JSONResponse:
        # FastAPI's own 422 list, except that a NaN or Infinity the client sent is echoed back
        # as text: JSON cannot carry it, and failing to render it turned the 422 into a 400
        # that named no field.
        return JSONResponse({"detail": _json_safe(jsonable_encoder(exc.errors()))}, 422)

    @app.exception_handler(DataError)
    async def unstorable(_request: Request, exc: DataError) -> JSONResponse:
        # The database refused a value the client sent (a NUL character in a text on
        # PostgreSQL, a number out of a column's range); the transaction is rolled back.
        reason = str(exc.orig).strip().splitlines()[0].rstrip(".") if exc.orig else "refused"
        return JSONResponse(
            {"detail": f"The database cannot store a value of this request ({reason}); "
                       "remove NUL characters from texts and keep numbers in range."},
            status_code=400,
        )  # fmt: skip

    @app.exception_handler(pydantic.ValidationError)
    async def our_validation_bug(request: Request, exc: pydantic.ValidationError) -> JSONResponse:
        # A pydantic error outside request parsing is a model we built wrongly, not the client's.
        return _internal(request, exc)

    @app.exception_handler(ValueError)
    async def refused(request: Request, exc: ValueError) -> JSONResponse:
        return JSONResponse({"detail": _detail(exc, "The request was refused.")}, status_code=400)

    @app.exception_handler(Exception)
    async def internal(request: Request, exc: Exception) -> JSONResponse:
        return _internal(request, exc)


_FASTAPI_UNPARSABLE = "There was an error parsing the body"
_UNPARSABLE = (
    "The body could not be read as JSON: send UTF-8 text, with numbers of at most 4300 digits."
)


def _json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by its JSON5 spelling ("NaN", "Infinity")."""
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def _internal(request: Request, exc: BaseException) -> JSONResponse:
    log.error("unexpected error in %s %s", request.method, request.url.path, exc_info=exc)
    rid = current_request_id()
    return JSONResponse(
        {
            "detail": "The server failed on this request; the error has been logged"
            + (f" with request id {rid}." if rid else ".")
        },
        status_code=500,
        headers={REQUEST_ID_HEADER: rid} if rid else None,
    )
