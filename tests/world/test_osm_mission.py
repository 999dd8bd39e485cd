"""A whole concealment session on a real place: Helsinki from OpenStreetMap.

Visibility from an adversary in the streets, candidates, a simulated expert
labelling 30 queries, a concealment costmap from what was learned and a
mission planned on it that keeps to the shadows of the buildings.
OpenStreetMap data © OpenStreetMap contributors (ODbL).
"""

from __future__ import annotations

import numpy as np
import pytest

from backend.learning import SimulatedExpert, alignment, make_candidates, simulate_session
from backend.planning import build_costmap, path_metrics, plan_path
from backend.sight import visibility
from backend.world.osm import import_osm

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def city(helsinki_pbf):
    # 2 m cells keep the session quick; the extract is about 1 km x 1.7 km.
    return import_osm(helsinki_pbf, resolution=2.0)


def _nearest(world, point, classes):
    """The centre [x, y] of the cell of one of ``classes`` nearest ``point``."""
    mask = np.isin(world.labels, [world.class_index(c) for c in classes])
    rows, cols = np.nonzero(mask)
    xs, ys = world.grid.cell_to_world(rows, cols)
    k = np.argmin((xs - point[0]) ** 2 + (ys - point[1]) ** 2)
    return [float(xs[k]), float(ys[k])]


def _ends_of_view(world, vis, adversary):
    """The two visible road cells, 40 m or more from the adversary, farthest apart."""
    rows, cols = np.nonzero(vis.visible & (world.labels == world.class_index("road")))
    xs, ys = world.grid.cell_to_world(rows, cols)
    far = np.hypot(xs - adversary[0], ys - adversary[1]) >= 40
    pts = np.stack([xs[far], ys[far]], 1)
    pts = pts[:: max(1, len(pts) // 400)]
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    i, j = np.unravel_index(np.argmax(d), d.shape)
    return pts[i].tolist(), pts[j].tolist()


def concealment_session(city):
    """The whole session on ``city``: the adversary's view, 30 answers, the two missions.

    One home for the steps, which the test below checks and ``osm_pictures.py`` draws.
    """
    x_min, x_max, y_min, y_max = city.grid.extent
    cx, cy = (x_min + x_max) / 2, (y_min + y_max) / 2
    adversary = _nearest(city, (cx, cy - 250), ["road"])
    vis = visibility(city, adversary)
    g = list(city.group_names).index("building_sidewalk_wall_fence")

    # A mission along the adversary's street: from one end of what it sees to the other.
    start, goal = _ends_of_view(city, vis, adversary)
    candidates = make_candidates(city, start, goal, k=15, seed=3, mode="concealment", gamma=vis)

    # The expert values buildings (and a little trees) as concealers, nothing else.
    truth = np.zeros(city.n_groups)
    truth[g] = 0.9
    truth[list(city.group_names).index("tree_bush")] = 0.4
    truth /= np.linalg.norm(truth)
    expert = SimulatedExpert(truth, beta=30.0, mode="concealment", seed=1)
    record = simulate_session(candidates.features, expert, queries=30, seed=2)
    learned = record.belief.mean

    # Plan with the learned weights: concealed versus the plain shortest route.
    conceal = build_costmap(city, concealment=learned, gamma=vis.gamma, context="conceal")
    fast = build_costmap(city, traversability=np.ones(city.n_groups), context="traverse")
    hidden = plan_path(conceal, start, goal)
    direct = plan_path(fast, start, goal)
    return {
        "adversary": adversary,
        "vis": vis,
        "concealer": g,
        "candidates": candidates,
        "truth": truth,
        "record": record,
        "learned": learned,
        "hidden": hidden,
        "direct": direct,
        "m_hidden": path_metrics(city, hidden.cells, costmap=conceal, visible=vis.visible),
        "m_direct": path_metrics(city, direct.cells, costmap=fast, visible=vis.visible),
    }


def test_a_concealment_session_on_helsinki(city):
    s = concealment_session(city)
    vis, g = s["vis"], s["concealer"]
    seen = float(np.mean(vis.visible))
    # Among buildings an adversary sees its streets, not the city.
    assert 0.005 < seen < 0.3
    assert vis.gamma[..., g].mean() > 0.5  # most of the city is hidden by buildings
    assert len(s["candidates"].trajectories) >= 10, s["candidates"].message
    assert len(s["record"].answers) == 30
    learned = s["learned"]
    assert np.argmax(learned) == g
    m_hidden, m_direct = s["m_hidden"], s["m_direct"]
    assert m_hidden["failure"] is None and m_direct["failure"] is None
    # The concealed mission keeps to building shadows: far less of it in sight...
    assert m_hidden["unconcealed_fraction"] < 0.5 * m_direct["unconcealed_fraction"] + 1e-9
    # ...at the price of a longer, but not absurd, drive.
    assert m_direct["length_m"] <= m_hidden["length_m"] < 3 * m_direct["length_m"]
    assert alignment(learned, s["truth"], "concealment") > 0.8
