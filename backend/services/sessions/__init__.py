"""Labelling sessions, one module per job.

- :mod:`~.tokens`: the session token, kept as a hash;
- :mod:`~.candidates`: a session's candidate trajectories, cached;
- :mod:`~.state`: a session as read at one moment, and where its next pair goes;
- :mod:`~.belief`: the typed belief steps and speculation asked of the belief pool;
- :mod:`~.labelling`: the use cases of an annotator (create, query, answer, undo, weights);
- :mod:`~.admin`: the dashboard's (summary, list, export, delete);
- :mod:`~.pairs`: a query's pair with its world, for the 3D views;
- :mod:`~.views`: the frozen views all of them return (the API's schemas are built from them).

The SQL is the store's (:class:`backend.store.repositories.SessionRepository`).
"""

from backend.services.sessions.admin import (
    delete_session,
    describe_session,
    export_session,
    list_sessions,
)
from backend.services.sessions.labelling import (
    DEFAULT_BATCH_SIZE,
    MAX_BATCH_SIZE,
    MAX_CANDIDATES,
    answer_query,
    create_session,
    current_query,
    learner_options,
    session_weight_vector,
    session_weights,
    undo_last_answer,
)
from backend.services.sessions.pairs import (
    QueryPair,
    describe_query,
    get_query_pair,
    latest_query_pair,
)
from backend.services.sessions.state import get_session
from backend.services.sessions.tokens import check_session_token

__all__ = [
    "DEFAULT_BATCH_SIZE",
    "MAX_BATCH_SIZE",
    "MAX_CANDIDATES",
    "QueryPair",
    "answer_query",
    "check_session_token",
    "create_session",
    "current_query",
    "delete_session",
    "describe_query",
    "describe_session",
    "export_session",
    "get_query_pair",
    "get_session",
    "latest_query_pair",
    "learner_options",
    "list_sessions",
    "session_weight_vector",
    "session_weights",
    "undo_last_answer",
]
