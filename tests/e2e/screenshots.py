"""Screenshots of the pages for the README: ``python -m tests.e2e.screenshots [out_dir]``.

Starts its own server on the demo world, lets three annotators answer pairs through the API
(each preferring terrain by a fixed linear taste, so the curves look like real ones), then
photographs the labelling page, the dashboard, a session, the comparison and the planner in
headless Chromium at 1280 x 800, and the labelling page at 390 x 844; then a study of five
annotators (one answering at random) on the dashboard, and a study session's labelling page.
``--study`` takes only the study's pictures.
"""

from __future__ import annotations

import json
import sys
import tempfile
from functools import partial
from pathlib import Path
from typing import Any

import httpx

from .live_server import (
    CHROMIUM,
    CHROMIUM_ARGS,
    ROOT,
    LiveServer,
    admin_context,
    passable_mission,
    post_answer,
)

TASTES = {
    "traversability": {
        "road": 1.0,
        "grass": 0.5,
        "sand": 0.1,
        "tree_bush": -0.4,
        "rock": -0.5,
        "water": -1.0,
    },
    "concealment": {
        "tree_bush": 1.0,
        "building_sidewalk_wall_fence": 0.8,
        "rock": 0.3,
        "grass": -0.4,
        "road": -0.8,
    },
}


def labelled(
    api: httpx.Client,
    scene: dict[str, Any],
    annotator: str,
    mode: str,
    n: int,
    taste_scale: dict[str, float] | None = None,
) -> dict[str, Any]:
    """A session on ``scene`` whose ``n`` answers follow the mode's taste (optionally re-weighted)."""
    mission = passable_mission(api, scene)
    body: dict[str, Any] = {
        "scene_id": scene["id"], "annotator": annotator, "mode": mode,
        "start": mission["start"], "goal": mission["goal"],
    }  # fmt: skip
    if mode == "concealment":
        body["adversary"] = mission["adversary"]
    made = api.post("/api/sessions", json=body).raise_for_status().json()
    taste = {**TASTES[mode], **(taste_scale or {})}
    feats = {
        c["trajectory_id"]: c["features"]
        for c in api.get(f"/api/sessions/{made['id']}/export").json()["candidates"]
    }
    for _ in range(n):
        q = api.get(f"/api/sessions/{made['id']}/query").raise_for_status().json()
        ra, rb = (
            sum(taste.get(g, 0.0) * v for g, v in feats[q[s]["trajectory_id"]].items())
            for s in ("a", "b")
        )
        choice = "equal" if abs(ra - rb) < 0.02 else "a" if ra > rb else "b"
        post_answer(api, made, q["query_id"], choice)
    return made  # type: ignore[no-any-return]


def photograph(
    browser: Any,
    server: LiveServer,
    out: Path,
    path: str,
    name: str,
    ready: str,
    size: tuple[int, int] = (1280, 800),
    full: bool = False,
    admin: bool = False,
) -> None:
    """Open ``path`` in a fresh context, wait for ``ready``, and save ``out/page-<name>.png``."""
    ctx = (
        admin_context(browser, server, *size)
        if admin
        else browser.new_context(
            viewport={"width": size[0], "height": size[1]}, base_url=server.url
        )
    )
    page = ctx.new_page()
    page.goto(path)
    page.wait_for_selector(ready, state="attached", timeout=120_000)
    for y in range(0, 3000, 300):  # lazy thumbnails draw as they scroll into view
        page.evaluate(f"window.scrollTo(0, {y})")
        page.wait_for_timeout(60)
    page.evaluate("window.scrollTo(0, 0)")
    page.wait_for_timeout(2500)
    # viser's own notice about software WebGL (headless has no GPU) is not ours to show.
    for frame in page.frames[1:]:
        note = frame.get_by_text("Software WebGL rendering detected")
        if note.count():
            close = note.locator("xpath=ancestor::*[.//button][1]//button").first
            close.evaluate("b => b.click()")
    page.wait_for_timeout(300)
    page.screenshot(path=str(out / f"page-{name}.png"), full_page=full)
    ctx.close()
    print(f"wrote {out / f'page-{name}.png'}")


def studied(
    api: httpx.Client, scene: dict[str, Any], annotators: dict[str, bool], n: int
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """A traversability study of two conditions whose annotators answer ``n`` pairs each.

    ``annotators`` maps a name to whether they are careless (clicking A or B at random). The
    others are the simulated studies' people (``stealthnav simulate-study``'s): each judges the
    two whole paths by length and terrain under the taste's costs, with noise of their own.
    """

    from backend.cli import SimulatedAnnotator, load_world_arg
    from backend.learning.alignment import unit_weights
    from backend.learning.expert import weights_vector

    world = load_world_arg("demo")  # the server's own demo world, as a scene of it
    if world.fingerprint != scene.get("fingerprint"):
        raise RuntimeError("The server's scene is not the default demo world.")
    mission = passable_mission(api, scene)
    study = (
        api.post(
            "/api/studies",
            json={
                "name": "Hill crossing",
                "scene_id": scene["id"],
                "mode": "traversability",
                "start": mission["start"],
                "goal": mission["goal"],
                "n_candidates": 15,
                "target_answers": n,
                "conditions": [
                    {"name": "mi", "acquisition": "mutual_information"},
                    {"name": "random", "acquisition": "random"},
                ],
            },  # fmt: skip
        )
        .raise_for_status()
        .json()
    )
    invited = (
        api.post(f"/api/studies/{study['id']}/invitations", json={"annotators": list(annotators)})
        .raise_for_status()
        .json()
    )
    taste = unit_weights(
        weights_vector(TASTES["traversability"], world.group_names), "traversability"
    )
    people = [
        SimulatedAnnotator.make(
            world,
            mission["start"],
            mission["goal"],
            taste,
            inv,
            careless=annotators[inv["annotator"]],
            seed=k,
        )  # fmt: skip
        for k, inv in enumerate(invited)
    ]
    for _ in range(n):  # one answer from each in turn, as people working side by side would
        for person in people:
            person.answer_one(api)
    return study, invited


def study_pictures(browser: Any, server: LiveServer, api: httpx.Client, out: Path) -> None:
    """The dashboard's view of a study of five annotators (one careless, 20 answers each), and
    a study session's labelling page."""
    scene = api.get("/api/scenes").raise_for_status().json()[0]
    people = {
        "Ana Lima": False,
        "Ben Ode": False,
        "Cy Park": False,
        "Dee Fox": False,
        "Cal Ruiz": True,
    }
    study, _ = studied(api, scene, people, 20)
    shot = partial(photograph, browser, server, out)
    shot(
        f"/admin#/study/{study['id']}",
        "admin-study",
        "body[data-curve-drawn]",
        admin=True,
        full=True,
    )
    late = (
        api.post(f"/api/studies/{study['id']}/invitations", json={"annotators": ["Eve Late"]})
        .raise_for_status()
        .json()[0]
    )
    shot(late["url"], "label-study", "body[data-first-pair='drawn']")


def main(out: Path) -> None:
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp)) as server,
        server.client() as api,
    ):
        scene = api.get("/api/scenes").raise_for_status().json()[0]
        dana = labelled(api, scene, "Dana Ruiz", "traversability", 14)
        labelled(api, scene, "Lee Chen", "traversability", 10, {"grass": 0.9, "water": -0.6})
        sam = labelled(api, scene, "Sam Okafor", "concealment", 9)
        fresh = labelled(api, scene, "Ada Keys", "concealment", 3)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)

            shot = partial(photograph, browser, server, out)
            label = f"/label?session={fresh['id']}&token={fresh['token']}"
            shot(label, "label", "body[data-first-pair='drawn']")
            shot(label, "label-phone", "body[data-first-pair='drawn']", size=(390, 844), full=True)
            shot("/admin", "admin", "body[data-listed]", admin=True)
            shot(
                f"/admin#/session/{dana['id']}",
                "admin-session",
                "#previews img",
                admin=True,
                full=True,
            )
            ids = ",".join(
                s["id"] for s in api.get("/api/sessions").json() if s["mode"] == "traversability"
            )
            shot(f"/admin#/compare/{ids}", "admin-compare", "#agreement", admin=True)

            ctx = admin_context(browser, server, 1280, 800)
            page = ctx.new_page()
            plan_url = f"/plan?traversability={dana['id']}&concealment={sam['id']}"
            page.goto(plan_url)
            page.wait_for_selector("body[data-ready='true']")
            page.wait_for_selector("body[data-points-ready='true']")
            # A keep-out zone across the middle of plan A's path, kept in the address as the
            # page does; then both plans again, around it.
            page.click("#compare-toggle")
            with page.expect_response(lambda r: r.url.endswith("/api/plan")) as reply:
                page.click("#plan-button")
            first = reply.value.json()["path"]
            cx, cy = first[len(first) // 2]
            zone = [round(v, 2) for dx, dy in ((-9, -7), (8, -9), (11, 4), (1, 10), (-10, 6))
                    for v in (cx + dx, cy + dy)]  # fmt: skip
            page.goto(f"{plan_url}&keepout={json.dumps([['nesting birds', *zone]])}")
            page.wait_for_selector("body[data-ready='true']")
            page.click("#compare-toggle")
            page.check("#simulate")
            page.click("#plan-button")
            page.wait_for_function(
                "document.querySelectorAll('#metrics thead th').length == 4", timeout=120_000
            )
            page.wait_for_timeout(1500)
            page.screenshot(path=str(out / "page-plan.png"))
            print(f"wrote {out / 'page-plan.png'}")
            ctx.close()
            study_pictures(browser, server, api, out)
            browser.close()


def main_study(out: Path) -> None:
    """Only the study's pictures (``--study``), on a server of their own."""
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp)) as server,
        server.client() as api,
        sync_playwright() as p,
    ):
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        study_pictures(browser, server, api, out)
        browser.close()


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--study"]
    target = Path(args[0]) if args else ROOT / "docs" / "images"
    (main_study if "--study" in sys.argv[1:] else main)(target)
