"""Types every schema shares: points in metres, the error body."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

Metres = Annotated[float, Field(allow_inf_nan=False)]
Point = Annotated[
    list[Metres],
    Field(
        min_length=2,
        max_length=2,
        description="[x, y] in metres in the map frame (origin = lower-left corner, y up).",
        examples=[[40.5, 200.5]],
    ),
]
NO_NUL = "^[^\\x00]*$"
"""The pattern of a text a database can store: PostgreSQL refuses NUL in text columns."""
NoNul = Field(pattern=NO_NUL)


class ErrorPublic(BaseModel):
    """Every error the API returns (422 validation errors list their fields instead)."""

    detail: str = Field(
        examples=["The start [900, 12] is off the map, which spans x 0..256 m and y 0..256 m."]
    )


class ConflictPublic(ErrorPublic):
    """A 409 a client may act on by its ``status``: nothing left to do, or try again."""

    status: Literal["complete", "busy"] | None = Field(
        None,
        description="'complete': nothing is left (do not retry); 'busy': the same request may "
        "succeed shortly (see the Retry-After header). Absent for other conflicts.",
        examples=["busy"],
    )


QUERY_CONFLICT: dict[int | str, dict[str, Any]] = {
    409: {
        "model": ConflictPublic,
        "description": "No pair to show: the session is complete (`status: complete`, do not "
        "retry), or busy with other writers (`status: busy`, with `Retry-After: 1`; ask again).",
        "headers": {
            "Retry-After": {
                "description": "Seconds to wait before asking again (only when busy).",
                "schema": {"type": "integer", "example": 1},
            }
        },
        "content": {
            "application/json": {
                "examples": {
                    "complete": {
                        "summary": "Every pair has been asked",
                        "value": {
                            "detail": "Session '9b1c2d3e' is complete: every pair of its 15 "
                            "candidates has been asked.",
                            "status": "complete",
                        },
                    },
                    "busy": {
                        "summary": "Other writers kept changing the session",
                        "value": {
                            "detail": "Session '9b1c2d3e' is busy; try again in a second.",
                            "status": "busy",
                        },
                    },
                }
            }
        },
    }
}
"""OpenAPI ``responses`` of the 409 of ``GET /api/sessions/{id}/query``."""


def error_responses(*codes: int) -> dict[int | str, dict[str, object]]:
    """OpenAPI ``responses`` for the error statuses of an endpoint."""
    meaning = {
        400: "The request is well-formed but the domain refuses it (the detail says why).",
        401: "The token is missing or wrong.",
        403: "This server's settings do not allow it (the detail says which and what to do).",
        404: "An id in the path names nothing.",
        409: "The request conflicts with what is stored (a stale or repeated answer).",
        413: "The upload is larger than the server accepts.",
    }
    return {code: {"model": ErrorPublic, "description": meaning[code]} for code in codes}
