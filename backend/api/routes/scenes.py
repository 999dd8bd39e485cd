"""Scenes: list, make a demo world, upload a file, summary, map image, visibility, a robot's
recorded drives, delete."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Query, Response, UploadFile
from fastapi.concurrency import run_in_threadpool

from backend.api.deps import AdminDep, DbDep, RuntimeDep, UploadDep
from backend.api.schemas.common import NO_NUL, error_responses
from backend.api.schemas.public import list_of
from backend.api.schemas.scenes import (
    PassabilityPublic,
    PassabilityRequest,
    RecordingPublic,
    SceneCreate,
    ScenePublic,
    VisibilityPublic,
    VisibilityRequest,
)
from backend.robot import FrameOffset
from backend.services import passability, recordings, scenes, visibility
from backend.services.errors import PayloadTooLargeError
from backend.services.passability import PassabilityView
from backend.services.recordings import RecordingView
from backend.services.scenes import OSM_RESOLUTION_RANGE, SceneView
from backend.services.visibility import VisibilityParams, VisibilityView
from backend.sight import SIGHT_DEFAULTS, SightParams

router = APIRouter(prefix="/scenes", tags=["scenes"])

PNG: dict[int | str, dict[str, Any]] = {
    200: {"content": {"image/png": {}}, "description": "A PNG image."}
}


@router.get("", response_model=list_of(ScenePublic), summary="Every scene")
def list_scenes(db: DbDep) -> list[SceneView]:
    return scenes.list_scenes(db)


@router.post(
    "",
    status_code=201,
    response_model=ScenePublic,
    summary="Make a scene of the built-in demo world (admin)",
    responses=error_responses(400, 401),
)
def create_scene(body: SceneCreate, db: DbDep, _admin: AdminDep) -> SceneView:
    return scenes.create_demo_scene(
        db,
        name=body.name,
        seed=body.demo.seed,
        size=body.demo.size,
        resolution=body.demo.resolution,
    )


UPLOAD_DESCRIPTION = """
Multipart, field `file`, one of:

- a native scene `.npz` (the keys API.md lists);
- a ROS bundle `.zip` (`scene.yaml` plus map_server masks);
- an OpenStreetMap extract, `.osm.pbf` or `.osm` (XML): its features are
  rasterised into the terrain classes at `resolution` metres per cell
  (form field or query parameter, 0.25..50, default 1.0; only OpenStreetMap
  uploads take it), and cells outside every mapped area take the class of
  the form field `background` (default `paved`; `grass` for the country).
  The scene's `attribution` is then
  `"© OpenStreetMap contributors"`; show it with the map (ODbL).

An optional form field `name` names the scene (default: the file's name).
A malformed file -> 400 saying what is wrong with it (naming the uploaded
file); nothing half-made is kept. A file over the server's limit -> 413.
A server whose `uploads_admin_only` setting is on takes uploads only with the
admin token (401 otherwise).
"""


@router.post(
    "/upload",
    status_code=201,
    response_model=ScenePublic,
    summary="Upload a native .npz scene, a ROS bundle .zip or an OpenStreetMap .osm.pbf / .osm",
    description=UPLOAD_DESCRIPTION,
    responses=error_responses(400, 401, 413),
)
async def upload_scene(
    db: DbDep,
    runtime: RuntimeDep,
    _uploader: UploadDep,
    file: Annotated[
        UploadFile,
        File(description="A native .npz, a ROS bundle .zip, or an OpenStreetMap .osm.pbf / .osm."),
    ],
    name: Annotated[str, Form(max_length=200, pattern=NO_NUL)] = "",
    resolution: Annotated[
        float | None,
        Form(
            ge=OSM_RESOLUTION_RANGE[0],
            le=OSM_RESOLUTION_RANGE[1],
            allow_inf_nan=False,
            description="Metres per cell for an OpenStreetMap upload (default 1.0).",
            examples=[2.0],
        ),
    ] = None,
    background: Annotated[
        str | None,
        Form(
            max_length=60,
            pattern=NO_NUL,
            description="An OpenStreetMap upload's class for cells outside every mapped area "
            "(default paved).",
            examples=["grass"],
        ),
    ] = None,
    resolution_query: Annotated[
        float | None,
        Query(
            alias="resolution",
            ge=OSM_RESOLUTION_RANGE[0],
            le=OSM_RESOLUTION_RANGE[1],
            allow_inf_nan=False,
            description="The same as the form field `resolution`, as a query parameter.",
        ),
    ] = None,
) -> SceneView:
    # The app refuses bodies far over the limit before reading them (BodySizeGuard);
    # this counts the file itself.
    limit = runtime.settings.max_upload_bytes
    filename = file.filename or "upload"
    if resolution is not None and resolution_query is not None and resolution != resolution_query:
        raise ValueError(
            f"The form says resolution {resolution:g} and the query {resolution_query:g}; "
            "give it once."
        )
    cell_size = resolution if resolution is not None else resolution_query

    def store() -> SceneView:
        with runtime.data.temporary(suffix=".upload") as tmp:
            with open(tmp, "wb") as out:
                copied = 0
                for chunk in _chunks(file, limit, "crop or downsample the scene"):
                    copied += len(chunk)
                    out.write(chunk)
            if copied == 0:
                raise ValueError(
                    f"'{filename}' is empty; upload a .npz scene, a ROS bundle .zip "
                    "or an OpenStreetMap .osm.pbf."
                )
            return scenes.import_scene_file(
                db,
                path=tmp,
                filename=filename,
                name=name,
                resolution=cell_size,
                background=background,
            )

    return await run_in_threadpool(store)


def _chunks(file: UploadFile, limit: int, remedy: str) -> Iterator[bytes]:
    """The uploaded file in pieces, refused (413, saying ``remedy``) once past ``limit`` bytes."""
    copied = 0
    while chunk := file.file.read(1024 * 1024):
        copied += len(chunk)
        if copied > limit:
            raise PayloadTooLargeError(
                f"The file is larger than the {limit / 1e6:g} MB this server accepts; {remedy}."
            )
        yield chunk


TRAJECTORIES_DESCRIPTION = """
Multipart, field `file`, one of: a ROS 1 `.bag`; a ROS 2 bag's `.db3` or `.mcap`,
or a `.zip` of its folder; a `.csv` with a header naming `x` and `y` (metres, map
frame; optional `t` seconds and `trajectory` to hold several); a `.geojson` of
LineStrings in map metres. Poses come from `nav_msgs/Path` (its last message),
`nav_msgs/Odometry`, `geometry_msgs/PoseStamped` or
`geometry_msgs/PoseWithCovarianceStamped` messages of `topic`, or of the only
topic holding them.

Poses in the map frame (`map_frame`, default `map`) are taken as they are; poses
in another frame need where that frame sits in the map: `offset_x`, `offset_y`
(metres) and `offset_yaw` (radians), applied to `offset_frame` (default: any
frame that is not the map's). Each trajectory is resampled to the scene's cells;
its `points` (cell centres) can be given to `POST /api/ioc` as a demonstration or
to `POST /api/sessions` as a candidate. `drive_seconds` cuts each trajectory
into drives of that many seconds (the thesis's IOC took ten 30-second drives).

Nothing is stored. A file that is not a recording, a bag with several pose topics
and none chosen, an empty or unknown topic, a frame the offset does not cover, or
poses off the map -> 400 saying what was found. A file over the server's limit -> 413.
"""


@router.post(
    "/{scene_id}/trajectories",
    status_code=201,
    response_model=RecordingPublic,
    summary="Read a robot's recorded drives (ROS bag, CSV, GeoJSON) onto the scene's grid",
    description=TRAJECTORIES_DESCRIPTION,
    responses=error_responses(400, 401, 404, 413),
)
async def upload_trajectories(
    scene_id: str,
    db: DbDep,
    runtime: RuntimeDep,
    _uploader: UploadDep,
    file: Annotated[
        UploadFile,
        File(description="A .bag, .db3, .mcap, .zip of a bag folder, .csv or .geojson."),
    ],
    topic: Annotated[
        str | None,
        Form(
            max_length=300,
            pattern=NO_NUL,
            description="The bag topic to read (default: the only one holding poses).",
            examples=["/odom"],
        ),
    ] = None,
    offset_x: Annotated[
        float | None, Form(allow_inf_nan=False, description="Metres: the frame's x in the map.")
    ] = None,
    offset_y: Annotated[
        float | None, Form(allow_inf_nan=False, description="Metres: the frame's y in the map.")
    ] = None,
    offset_yaw: Annotated[
        float | None,
        Form(allow_inf_nan=False, description="Radians, counter-clockwise: the frame's heading."),
    ] = None,
    offset_frame: Annotated[
        str | None,
        Form(
            max_length=300,
            pattern=NO_NUL,
            description="The frame the offset applies to (default: any but the map's).",
            examples=["odom"],
        ),
    ] = None,
    map_frame: Annotated[
        str,
        Form(
            min_length=1,
            max_length=300,
            pattern=NO_NUL,
            description="The name of the scene's frame in the recording.",
        ),
    ] = "map",
    drive_seconds: Annotated[
        float | None,
        Form(
            gt=0,
            le=86_400,
            allow_inf_nan=False,
            description="Cut each trajectory into drives of this many seconds (by its stamps).",
            examples=[30.0],
        ),
    ] = None,
) -> RecordingView:
    limit = runtime.settings.max_upload_bytes
    filename = file.filename or "upload"
    offset = None
    if (offset_x, offset_y, offset_yaw, offset_frame) != (None, None, None, None):
        offset = FrameOffset(offset_x or 0.0, offset_y or 0.0, offset_yaw or 0.0, offset_frame)

    def read() -> RecordingView:
        data = b"".join(_chunks(file, limit, "crop the recording to the drives you need"))
        if not data:
            raise ValueError(
                f"'{filename}' is empty; upload a ROS bag, a CSV with x,y columns or a GeoJSON "
                "file of LineStrings."
            )
        return recordings.read_recording(
            db,
            scene_id,
            data=data,
            filename=filename,
            topic=topic or None,
            offset=offset,
            map_frame=map_frame,
            drive_seconds=drive_seconds,
        )

    return await run_in_threadpool(read)


@router.get(
    "/{scene_id}",
    response_model=ScenePublic,
    summary="A scene's summary",
    responses=error_responses(404),
)
def get_scene(scene_id: str, db: DbDep) -> SceneView:
    return scenes.describe_scene(db, scene_id)


@router.get(
    "/{scene_id}/map.png",
    response_class=Response,
    summary="The terrain in its class colours",
    responses={**PNG, **error_responses(404)},
)
def map_png(scene_id: str, db: DbDep) -> Response:
    return Response(scenes.map_png(db, scene_id), media_type="image/png")


@router.post(
    "/{scene_id}/visibility",
    response_model=VisibilityPublic,
    summary="What an adversary at a point sees",
    responses=error_responses(400, 404),
)
def post_visibility(scene_id: str, body: VisibilityRequest, db: DbDep) -> VisibilityView:
    return visibility.scene_visibility(db, scene_id, body.params())


@router.post(
    "/{scene_id}/check",
    response_model=PassabilityPublic,
    summary="May the robot stand at these points? (a question: 200 either way)",
    description="The checks session creation and planning make on a start and a goal: "
    "off the map, inside an obstacle, within the robot's inscribed radius of one. "
    "`ok` is true when every point passes; `problems` names each point that does not, "
    "with the sentence planning would refuse it with. `connect` pairs are also planned over "
    "the obstacles alone (an unreachable pair is a problem named `from->to`). "
    "Ask before `POST /api/plan` or "
    "`POST /api/sessions` to place default points without provoking a 400.",
    responses=error_responses(404),
)
def check_points(scene_id: str, body: PassabilityRequest, db: DbDep) -> PassabilityView:
    return passability.check_points(
        db,
        scene_id=scene_id,
        points=body.points,
        inflation=None if body.inflation is None else body.inflation.params(),
        connect=body.connect,
    )


@router.get(
    "/{scene_id}/visibility.png",
    response_class=Response,
    summary="The visible cells tinted over the terrain (the image of POST .../visibility)",
    responses={**PNG, **error_responses(400, 404)},
)
def visibility_png(
    scene_id: str,
    db: DbDep,
    x: Annotated[float, Query(allow_inf_nan=False, description="Adversary x, metres.")],
    y: Annotated[float, Query(allow_inf_nan=False, description="Adversary y, metres.")],
    eye_height: Annotated[
        float, Query(ge=0, le=1000, allow_inf_nan=False)
    ] = SIGHT_DEFAULTS.eye_height,
    target_height: Annotated[
        float, Query(ge=0, le=1000, allow_inf_nan=False)
    ] = SIGHT_DEFAULTS.target_height,
    exclusion_radius: Annotated[
        float, Query(ge=0, le=100000, allow_inf_nan=False)
    ] = SIGHT_DEFAULTS.exclusion_radius,
) -> Response:
    params = VisibilityParams(
        adversary=(x, y), sight=SightParams(eye_height, target_height, exclusion_radius)
    )
    return Response(visibility.visibility_png(db, scene_id, params), media_type="image/png")


@router.delete(
    "/{scene_id}",
    status_code=204,
    response_class=Response,
    summary="Delete a scene and everything made on it (admin)",
    responses=error_responses(401, 404),
)
def delete_scene(scene_id: str, db: DbDep, _admin: AdminDep) -> Response:
    scenes.delete_scene(db, scene_id)
    return Response(status_code=204)
