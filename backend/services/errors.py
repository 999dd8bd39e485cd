"""The refusals a service can give, each mapped to one HTTP status by the API.

A ``ValueError`` from the core or a service (a point off the map, a malformed
file, an unreachable goal...) is a domain refusal: 400. The classes here are
the other outcomes a client can cause.
"""

from __future__ import annotations

from typing import TypeVar

Row = TypeVar("Row")


class NotFoundError(Exception):
    """An id that names nothing (404)."""


class ConflictError(Exception):
    """A request that conflicts with what is stored: a stale or repeated answer (409).

    ``status`` (when set) is a word a client can branch on, sent beside the detail;
    ``retry_after`` (seconds, when set) says the same request may succeed later.
    """

    status: str | None = None
    retry_after: int | None = None


class SessionCompleteError(ConflictError):
    """Every pair of a labelling session's candidates has been asked: nothing left to show."""

    status = "complete"


class SessionBusyError(ConflictError):
    """Other writers kept changing the session meanwhile: the same request again shortly."""

    status = "busy"
    retry_after = 1


class UnauthorizedError(Exception):
    """A missing or wrong token (401)."""


class ForbiddenError(Exception):
    """Something this server's settings keep from the caller, whoever they are (403)."""


class PayloadTooLargeError(ValueError):
    """An upload over the configured size limit (413)."""


def found(row: Row | None, missing: str) -> Row:
    """``row``, or :class:`NotFoundError` saying ``missing`` when a repository found none."""
    if row is None:
        raise NotFoundError(missing)
    return row
