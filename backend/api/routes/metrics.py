"""``GET /api/metrics``: this process's counters in Prometheus's text format."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import PlainTextResponse

from backend.api.deps import RuntimeDep
from backend.services import metrics

router = APIRouter(prefix="/metrics", tags=["health"])


@router.get(
    "",
    summary="Metrics (Prometheus text format)",
    response_class=PlainTextResponse,
    responses={200: {"content": {metrics.CONTENT_TYPE: {}}}},
)
def metrics_text(runtime: RuntimeDep) -> PlainTextResponse:
    """Requests by route and status, latencies, belief steps, speculation, the belief queue, the study fits."""
    metrics.BELIEF_QUEUE.set(runtime.beliefs.queue_depth())
    fits = runtime.fits.state()
    metrics.STUDY_FIT_QUEUE.set(fits.running + fits.queued)
    return PlainTextResponse(metrics.render(metrics.SERVICE), media_type=metrics.CONTENT_TYPE)
