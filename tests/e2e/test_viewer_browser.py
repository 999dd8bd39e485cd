"""The annotator's 3D view in a real headless Chromium: a query's scene plays and is drawn.

Opens ``/viewer?playbackPath=/api/queries/{id}/scene.viser`` for a real query of
a real ``stealthnav serve`` (software WebGL, SwiftShader), waits until the
canvas shows the scene and checks the screenshot: the terrain's colours fill
much of it and both trajectories, blue A and pink B, are visible.
"""

from __future__ import annotations

import io
import time
from collections.abc import Callable
from typing import Any

import httpx
import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from viewer.scene import A_COLOR, B_COLOR

# With the other browser tests, on their test process's server and Chromium (make test uses
# loadgroup): elsewhere it started a server and a browser of its own.
pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.xdist_group("browser")]


def colour_pixels(image: NDArray[np.uint8], colour: tuple[int, int, int], tol: int = 36) -> int:
    """How many pixels lie within ``tol`` of ``colour`` in every channel."""
    return int((np.abs(image.astype(np.int16) - np.array(colour)) <= tol).all(axis=-1).sum())


def ground_share(image: NDArray[np.uint8]) -> float:
    """Share of pixels in the demo terrain's greens (grass, trees, bushes)."""
    rgb = image.astype(np.int16)
    green = (rgb[..., 1] > rgb[..., 0] + 12) & (rgb[..., 1] > rgb[..., 2] + 12)
    return float(green.mean())


@pytest.fixture(scope="module")
def concealment_query(
    api_client: httpx.Client, demo_scene: dict[str, Any], open_query: Callable[..., dict[str, Any]]
) -> dict[str, Any]:
    w, h, res = demo_scene["width"], demo_scene["height"], demo_scene["resolution"]
    ox, oy = demo_scene["origin"]
    body = {
        "scene_id": demo_scene["id"],
        "annotator": "viewer-browser",
        "mode": "concealment",
        "start": [ox + 0.14 * w * res, oy + 0.16 * h * res],
        "goal": [ox + 0.84 * w * res, oy + 0.8 * h * res],
        "adversary": [ox + 0.5 * w * res, oy + 0.55 * h * res],
        "n_candidates": 6,
    }
    return open_query(api_client, demo_scene, body)


def test_the_viewer_plays_a_query_scene_with_terrain_and_both_trajectories(
    page: Any, page_errors: list[str], concealment_query: dict[str, Any]
) -> None:
    scene_path = f"/api/queries/{concealment_query['query_id']}/scene.viser"
    page.goto(f"/viewer?playbackPath={scene_path}")
    page.wait_for_selector("canvas")
    # Software WebGL draws a frame every second or so: poll until the scene is on the canvas.
    deadline = time.monotonic() + 90
    while True:
        shot = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"))
        counts = (colour_pixels(shot, A_COLOR), colour_pixels(shot, B_COLOR), ground_share(shot))
        colours = len(np.unique(shot.reshape(-1, 3), axis=0))
        drawn = counts[0] >= 300 and counts[1] >= 300 and counts[2] >= 0.15 and colours > 5000
        if drawn or time.monotonic() > deadline:
            break
        time.sleep(1.0)
    a_pixels, b_pixels, ground = counts
    assert ground >= 0.15, f"the terrain covers only {ground:.1%} of the view"
    assert a_pixels >= 300, f"trajectory A (blue) shows on {a_pixels} pixels"
    assert b_pixels >= 300, f"trajectory B (pink) shows on {b_pixels} pixels"
    # Not an empty viewer (which has under a thousand colours): a shaded, lit scene.
    assert colours > 5000
    assert page_errors == []
