"""Types every schema shares: points in metres, the error body."""

from __future__ import annotations

from typing import Annotated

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
Mode = Annotated[
    str,
    Field(
        pattern="^(traversability|concealment)$",
        description="What the weights are about: getting there fast and safely, or unseen.",
        examples=["traversability"],
    ),
]


class ErrorPublic(BaseModel):
    """Every error the API returns (422 validation errors list their fields instead)."""

    detail: str = Field(
        examples=["The start [900, 12] is off the map, which spans x 0..256 m and y 0..256 m."]
    )


def error_responses(*codes: int) -> dict[int | str, dict[str, object]]:
    """OpenAPI ``responses`` for the error statuses of an endpoint."""
    meaning = {
        400: "The request is well-formed but the domain refuses it (the detail says why).",
        401: "The token is missing or wrong.",
        404: "An id in the path names nothing.",
        409: "The request conflicts with what is stored (a stale or repeated answer).",
        413: "The upload is larger than the server accepts.",
    }
    return {code: {"model": ErrorPublic, "description": meaning[code]} for code in codes}
