"""Labelling sessions: create, the query to show, answers, undo, weights, export, delete."""

from __future__ import annotations

from fastapi import APIRouter, Response

from backend.api.deps import AdminDep, DbDep, IsAdminDep, SessionTokenDep, SettingsDep
from backend.api.schemas.common import QUERY_CONFLICT, error_responses
from backend.api.schemas.public import list_of
from backend.api.schemas.sessions import (
    AnswerCreate,
    AnswerPublic,
    QueryPublic,
    SessionCreate,
    SessionCreated,
    SessionExport,
    SessionListItem,
    SessionPublic,
    SessionWeightsPublic,
    UndoPublic,
)
from backend.services import sessions, studies
from backend.services.errors import ForbiddenError
from backend.services.sessions.views import (
    AnswerView,
    CreatedSessionView,
    QueryView,
    SessionDetailView,
    SessionExportView,
    SessionListItemView,
    SessionWeightsView,
    UndoView,
)

router = APIRouter(prefix="/sessions", tags=["sessions"])


@router.post(
    "",
    status_code=201,
    response_model=SessionCreated,
    summary="Start a labelling session (makes the candidates and returns the session token)",
    description="Anyone may start a session of their own while the server's `open_enrolment` "
    "setting is on (the default); with it off, only the admin token may (403 otherwise), and "
    "annotators label through a study's invitations. The learner is the best measured one "
    "unless `features`, `user_model`, `acquisition` or `batch` say otherwise; a bad setting is "
    "a 400 naming it. The session keeps its learner (`learner` in the reply), and its belief is "
    "rebuilt with it from the answers after a restart.",
    responses=error_responses(400, 401, 403, 404),
)
def create_session(
    body: SessionCreate, db: DbDep, settings: SettingsDep, is_admin: IsAdminDep
) -> CreatedSessionView:
    if not settings.open_enrolment and not is_admin:
        raise ForbiddenError(
            "This server does not let annotators start sessions of their own (open enrolment "
            "is off); open the invitation link you were given, or ask the admin for one."
        )
    learner = sessions.learner_options(
        features=body.features,
        user_model=body.user_model,
        acquisition=body.acquisition,
        batch=body.batch,
        batch_size=body.batch_size,
    )
    return sessions.create_session(
        db,
        scene_id=body.scene_id,
        annotator=body.annotator,
        mode=body.mode,
        start=body.start,
        goal=body.goal,
        adversary=body.adversary,
        n_candidates=body.n_candidates,
        learner=learner,
        seed=body.seed,
        trajectories=body.trajectories,
    )


@router.get(
    "",
    response_model=list_of(SessionListItem),
    summary="Every session, newest first (admin)",
    description="Each summary also carries `convergence` (after the latest answer, null "
    "before the first), `last_activity` (ISO time of the latest answer, else of creation) and "
    "`median_response_ms` (null when no answer has a response time), read from stored rows.",
    responses=error_responses(401),
)
def list_sessions(db: DbDep, _admin: AdminDep) -> list[SessionListItemView]:
    return sessions.list_sessions(db)


@router.get(
    "/{session_id}",
    response_model=SessionPublic,
    summary="A session's summary (with its study's name and this annotator's progress)",
    responses=error_responses(404),
)
def get_session(session_id: str, db: DbDep) -> SessionDetailView:
    return sessions.describe_session(db, session_id)


@router.get(
    "/{session_id}/query",
    response_model=QueryPublic,
    summary="The pair to show now (the same until it is answered)",
    description="Asking again before answering returns the same pair. A 409 carries "
    "`status`: `complete` when every pair has been asked (nothing more to show), `busy` when "
    "other writers kept changing the session (ask again after `Retry-After` seconds).",
    responses={**error_responses(404), **QUERY_CONFLICT},
)
def get_query(session_id: str, db: DbDep) -> QueryView:
    return sessions.current_query(db, session_id)


@router.post(
    "/{session_id}/answers",
    status_code=201,
    response_model=AnswerPublic,
    summary="Answer the current query (idempotent: the same answer again -> 200)",
    responses={
        200: {
            "model": AnswerPublic,
            "description": "This query was already answered with this choice.",
        },
        **error_responses(401, 404, 409),
    },
)
def post_answer(
    session_id: str, body: AnswerCreate, db: DbDep, token: SessionTokenDep, response: Response
) -> AnswerView:
    out, created, in_study = sessions.answer_query(
        db, session_id, query_id=body.query_id, choice=body.choice, token=token
    )
    if created and in_study:
        studies.answer_stored(db, session_id)  # a study's fits start now, not on the next read
    elif not created:
        response.status_code = 200
    return out


@router.delete(
    "/{session_id}/answers/last",
    response_model=UndoPublic,
    summary="Undo the last answer (its query becomes the current one again)",
    responses=error_responses(401, 404, 409),
)
def undo_answer(session_id: str, db: DbDep, token: SessionTokenDep) -> UndoView:
    sessions.check_session_token(sessions.get_session(db, session_id), token)
    undone = sessions.undo_last_answer(db, session_id)
    studies.answer_stored(db, session_id)
    return undone


@router.get(
    "/{session_id}/weights",
    response_model=SessionWeightsPublic,
    summary="The learned weights after every stored answer",
    description="Beside the weights: what the belief learned of the annotator (`beta`, the "
    "rationality; `lapse`; `equal_margin`), the weights a costmap of the session is built "
    "with (`costmap_weights`), the groups no candidate could inform (`uninformed_groups`) "
    "and the session's `learner`.",
    responses=error_responses(404),
)
def get_weights(session_id: str, db: DbDep) -> SessionWeightsView:
    return sessions.session_weights(db, session_id)


@router.get(
    "/{session_id}/export",
    response_model=SessionExport,
    summary="The whole record of a session (admin)",
    responses=error_responses(401, 404),
)
def export_session(session_id: str, db: DbDep, _admin: AdminDep) -> SessionExportView:
    return sessions.export_session(db, session_id)


@router.delete(
    "/{session_id}",
    status_code=204,
    response_class=Response,
    summary="Delete a session and its answers (admin)",
    responses=error_responses(401, 404),
)
def delete_session(session_id: str, db: DbDep, _admin: AdminDep) -> Response:
    sessions.delete_session(db, session_id)
    return Response(status_code=204)
