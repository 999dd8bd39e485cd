"""Studies (admin): create, list, invite annotators, the pooled weights, agreement, exports."""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Query, Response
from fastapi.concurrency import run_in_threadpool

from backend.api.deps import AdminDep, DbDep
from backend.api.schemas.common import error_responses
from backend.api.schemas.public import list_of
from backend.api.schemas.studies import (
    AgreementPublic,
    CurvePublic,
    FitStatusPublic,
    InvitationCreate,
    InvitationPublic,
    PooledWeightsPublic,
    StudyCreate,
    StudyExport,
    StudyPublic,
)
from backend.services import sessions, studies
from backend.services.studies import (
    CSV_COLUMNS,
    AgreementView,
    CurveView,
    FitStatusView,
    InvitationView,
    PooledWeightsView,
    StudyExportView,
    StudyView,
)

router = APIRouter(prefix="/studies", tags=["studies"])


@router.post(
    "",
    status_code=201,
    response_model=StudyPublic,
    summary="Make a study: one task for many annotators, its candidates made once (admin)",
    responses=error_responses(400, 401, 404),
)
def create_study(body: StudyCreate, db: DbDep, _admin: AdminDep) -> StudyView:
    return studies.create_study(
        db,
        name=body.name,
        scene_id=body.scene_id,
        mode=body.mode,
        start=body.start,
        goal=body.goal,
        adversary=body.adversary,
        n_candidates=body.n_candidates,
        target_answers=body.target_answers,
        repeats=body.repeats,
        conditions=[
            (
                c.name,
                sessions.learner_options(
                    features=c.features,
                    user_model=c.user_model,
                    acquisition=c.acquisition,
                    batch=c.batch,
                    batch_size=c.batch_size,
                ),
            )
            for c in body.conditions
        ],
        seed=body.seed,
        trajectories=body.trajectories,
    )


@router.get(
    "",
    response_model=list_of(StudyPublic),
    summary="Every study, newest first (admin)",
    responses=error_responses(401),
)
def list_studies(db: DbDep, _admin: AdminDep) -> list[StudyView]:
    return studies.list_studies(db)


@router.get(
    "/{study_id}",
    response_model=StudyPublic,
    summary="A study's summary: conditions, annotators, answers per condition, progress (admin)",
    responses=error_responses(401, 404),
)
def get_study(study_id: str, db: DbDep, _admin: AdminDep) -> StudyView:
    return studies.describe_study(db, study_id)


@router.post(
    "/{study_id}/invitations",
    status_code=201,
    response_model=list_of(InvitationPublic),
    summary="Invite annotators: one labelling session and link each, conditions in balance (admin)",
    description="Each annotator gets the condition with the fewest annotators so far (ties: the "
    "earlier condition). The token is returned only here; an annotator already invited -> 409.",
    responses=error_responses(400, 401, 404, 409),
)
def invite(
    study_id: str, body: InvitationCreate, db: DbDep, _admin: AdminDep
) -> list[InvitationView]:
    return studies.invite(db, study_id, body.annotators)


@router.get(
    "/{study_id}/weights",
    response_model=PooledWeightsPublic,
    summary="The pooled model of every annotator's answers, with each one's reliability (admin)",
    responses=error_responses(401, 404),
)
async def get_weights(study_id: str, db: DbDep, _admin: AdminDep) -> PooledWeightsView:
    # The fit runs in the fit pool; this request awaits it holding neither the event loop
    # nor a worker thread (the database is read in the thread pool, as a plain route does).
    pending = await run_in_threadpool(studies.pending_weights, db, study_id)
    model = await asyncio.wrap_future(pending.fit)
    return await run_in_threadpool(studies.weights_view, db, pending, model)


@router.get(
    "/{study_id}/weights/status",
    response_model=FitStatusPublic,
    summary="Whether the pooled weights of every answer are fitted yet (admin)",
    description="Answers at once. While a fit of the answers stored now runs, `ready` is false "
    "and `message` says so; GET .../weights then answers when it ends.",
    responses=error_responses(401, 404),
)
def get_weights_status(study_id: str, db: DbDep, _admin: AdminDep) -> FitStatusView:
    return studies.fit_status(db, study_id)


@router.get(
    "/{study_id}/agreement",
    response_model=AgreementPublic,
    summary="Krippendorff's alpha, pairwise agreement and each annotator's consistency (admin)",
    responses=error_responses(401, 404),
)
def get_agreement(study_id: str, db: DbDep, _admin: AdminDep) -> AgreementView:
    return studies.study_agreement(db, study_id)


@router.get(
    "/{study_id}/curve",
    response_model=CurvePublic,
    summary="The pooled model's weights over answers, per condition (admin)",
    responses=error_responses(401, 404),
)
async def get_curve(
    study_id: str,
    db: DbDep,
    _admin: AdminDep,
    every: Annotated[
        int | None,
        Query(
            ge=1,
            le=1000,
            description="A point after every this many answers (default: ~20 "
            "points per condition).",
        ),
    ] = None,
) -> CurveView:
    pending = await run_in_threadpool(studies.pending_curve, db, study_id, every=every)
    models = {
        condition: list(await asyncio.gather(*(asyncio.wrap_future(f) for f in fits)))
        for condition, fits in pending.fits.items()
    }
    return studies.curve_view(pending, models)


@router.get(
    "/{study_id}/answers.csv",
    response_class=Response,
    summary="Every answer, one row each, with its times (admin)",
    description="Columns: " + ", ".join(f"`{c}`" for c in CSV_COLUMNS) + ". Times are ISO 8601 "
    "UTC; `trajectories` is 'A;B', the indices in the study's shared candidate set; `repeat` "
    "marks a pair asked again (mirrored).",
    responses={
        200: {"content": {"text/csv": {}}, "description": "The answers as CSV."},
        **error_responses(401, 404),
    },
)
def answers_csv(study_id: str, db: DbDep, _admin: AdminDep) -> Response:
    text = studies.answers_csv(db, study_id)
    return Response(
        text,
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="study-{study_id}-answers.csv"'},
    )


@router.get(
    "/{study_id}/export",
    response_model=StudyExport,
    summary="The whole record of a study: candidates, every answer, the pooled model (admin)",
    responses=error_responses(401, 404),
)
def export_study(study_id: str, db: DbDep, _admin: AdminDep) -> StudyExportView:
    return studies.export_study(db, study_id)


@router.delete(
    "/{study_id}",
    status_code=204,
    response_class=Response,
    summary="Delete a study with its invitations and their sessions (admin)",
    responses=error_responses(401, 404),
)
def delete_study(study_id: str, db: DbDep, _admin: AdminDep) -> Response:
    studies.delete_study(db, study_id)
    return Response(status_code=204)
