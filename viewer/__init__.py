"""The viser 3D scenes of Stealthnav: each query over the terrain, replayed, and a live view.

- :mod:`viewer.terrain`: the ground as a decimated heightmap mesh coloured per vertex;
- :mod:`viewer.objects`: trees, buildings, walls, towers raised to their height as boxes;
- :mod:`viewer.scene`: a query's scene (A blue, B pink, start, goal, adversary, the
  replay of two robots) and its recording;
- :mod:`viewer.recording`: the disk cache of recordings, and reading one back;
- :mod:`viewer.live`: the live loopback viewer of ``stealthnav serve``;
- :mod:`viewer.pair`: a pair of candidates for offline scenes (``render-query``).
"""

from viewer.live import LiveViewer, start_live_viewer
from viewer.recording import RecordingCache, read_recording
from viewer.scene import A_COLOR, B_COLOR, QueryScene, build_query_scene, record_query_scene

__all__ = [
    "A_COLOR",
    "B_COLOR",
    "LiveViewer",
    "QueryScene",
    "RecordingCache",
    "build_query_scene",
    "read_recording",
    "record_query_scene",
    "start_live_viewer",
]
