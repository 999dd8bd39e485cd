"""The pages in a real browser on a real server: labelling by keyboard, the dashboard, the planner.

Each test drives Debian's Chromium (headless) against ``stealthnav serve`` and checks what a
person relies on through the API: the answers stored are exactly the ones given.
"""

from __future__ import annotations

import re
from typing import Any
from urllib.parse import parse_qs, urlparse

import httpx
import numpy as np
import pytest

from backend.world.grid import Grid

from .live_server import LiveServer, admin_context, page_errors, passable_mission, post_answer

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.xdist_group("browser")]


def expect(locator: Any) -> Any:
    from playwright.sync_api import expect as pw_expect

    return pw_expect(locator)


def make_session(
    api: httpx.Client, scene: dict[str, Any], annotator: str, choices: list[str], **options: Any
) -> dict[str, Any]:
    """A traversability session on the demo scene answered with ``choices`` through the API
    (``options``: the learner's, e.g. ``features="thesis"``)."""
    mission = passable_mission(api, scene)
    body = {
        "scene_id": scene["id"],
        "annotator": annotator,
        "mode": "traversability",
        "start": mission["start"],
        "goal": mission["goal"],
        "n_candidates": 8,
        "seed": 3,
        **options,
    }
    made = api.post("/api/sessions", json=body).raise_for_status().json()
    for choice in choices:
        q = api.get(f"/api/sessions/{made['id']}/query").raise_for_status().json()
        post_answer(api, made, q["query_id"], choice)
    return made  # type: ignore[no-any-return]


def agreement_of(api: httpx.Client, first: str, second: str) -> tuple[int, int]:
    """(pairs answered alike, pairs both answered) of two sessions, skips left out.

    A pair is the same when its two trajectories are the same paths, whichever side each was on.
    """

    def preferences(session_id: str) -> dict[frozenset[tuple[float, ...]], object]:
        ex = api.get(f"/api/sessions/{session_id}/export").raise_for_status().json()
        path = {
            c["trajectory_id"]: tuple(x for p in c["points"] for x in p) for c in ex["candidates"]
        }
        shown = {q["query_id"]: (path[q["a"]], path[q["b"]]) for q in ex["queries"]}
        out: dict[frozenset[tuple[float, ...]], object] = {}
        for a in ex["answers"]:
            if a["choice"] == "skip":
                continue
            pa, pb = shown[a["query_id"]]
            out[frozenset((pa, pb))] = {"a": pa, "b": pb, "equal": "equal"}[a["choice"]]
        return out

    p1, p2 = preferences(first), preferences(second)
    shared = set(p1) & set(p2)
    return sum(p1[k] == p2[k] for k in shared), len(shared)


# ---------------------------------------------------------------------- /label
def test_a_labelling_session_of_ten_answers_by_keyboard_only(
    page: Any, api_client: httpx.Client, page_errors: list[str]
) -> None:
    page.goto("/label")
    expect(page.locator("#annotator")).to_be_focused()
    # The page moves its default points to ones the server can plan on.
    page.wait_for_selector("body[data-points-ready='true']", state="attached")
    page.keyboard.type("Ada Keys")
    page.keyboard.press("Enter")
    page.wait_for_selector("body[data-first-pair='drawn']", timeout=120_000)
    session_id = parse_qs(urlparse(page.url).query)["session"][0]
    assert "token" not in page.url, "the session token must not stay in the address bar"

    # The help overlay opens on "?" and closes on Escape.
    page.keyboard.press("?")
    expect(page.locator("#help")).to_be_visible()
    expect(page.locator("#help")).to_contain_text("Undo the last answer")
    page.keyboard.press("Escape")
    expect(page.locator("#help")).to_be_hidden()
    # Space replays the 3D animation of this pair: the viewer starts its recording again.
    viewer = page.locator("#view3d-frame iframe")
    expect(viewer).to_have_attribute("src", re.compile(r"playbackPath=.*scene\.viser"))
    page.keyboard.press(" ")
    expect(viewer).to_have_attribute("src", re.compile(r"&replay=\d+$"))

    shown: list[str] = []

    def query_id() -> str:
        return page.get_attribute("body", "data-query-id")  # type: ignore[no-any-return]

    def press(*keys: str, n: int) -> None:
        before = query_id()
        shown.append(before)
        for key in keys:
            page.keyboard.press(key)
        expect(page.locator("#n-answers")).to_have_text(str(n))
        page.wait_for_function("q => document.body.dataset.queryId !== q", arg=before)

    press("1", n=1)
    press("2", n=2)
    press("ArrowLeft", n=3)
    press("3", n=4)
    press("s", n=5)
    # Undo the skip: the same pair comes back and is answered again.
    skipped = shown.pop()
    page.keyboard.press("z")
    expect(page.locator("#n-answers")).to_have_text("4")
    page.wait_for_function("q => document.body.dataset.queryId === q", arg=skipped)
    press("ArrowRight", n=5)
    # A double press counts once.
    press("1", "1", n=6)
    page.wait_for_timeout(700)
    expect(page.locator("#n-answers")).to_have_text("6")
    assert api_client.get(f"/api/sessions/{session_id}").json()["n_answers"] == 6

    # The connection drops while answering: the page says so, keeps the answer, sends it later.
    page.context.set_offline(True)
    before = query_id()
    shown.append(before)
    page.keyboard.press("2")
    notice = page.locator(".notice[data-key='connection']")
    expect(notice).to_contain_text("Connection lost")
    expect(notice).to_contain_text("Your answer is kept")
    page.wait_for_timeout(1200)
    page.context.set_offline(False)
    expect(page.locator("#n-answers")).to_have_text("7", timeout=30_000)
    expect(notice).to_contain_text("restored")
    page.wait_for_function("q => document.body.dataset.queryId !== q", arg=before)

    press("ArrowRight", n=8)
    press("3", n=9)
    press("1", n=10)

    export = api_client.get(f"/api/sessions/{session_id}/export").raise_for_status().json()
    assert export["session"]["annotator"] == "Ada Keys"
    assert [a["choice"] for a in export["answers"]] == [
        "a",
        "b",
        "a",
        "equal",
        "b",
        "a",
        "b",
        "b",
        "equal",
        "a",
    ]
    assert [a["query_id"] for a in export["answers"]] == shown
    assert shown[4] == skipped
    assert export["weights"]["n_answers"] == 10
    # The progress shows the learned weights: one bar per terrain group.
    n_features = len(export["session"]["feature_names"])  # the groups, and with metres "ungrouped"
    expect(page.locator("#weights-chart rect")).to_have_count(n_features)
    assert page_errors == []


# ---------------------------------------------------------------------- /admin
def test_the_dashboard_lists_a_session_and_draws_its_convergence(
    page: Any,
    live_server: LiveServer,
    api_client: httpx.Client,
    demo_scene: dict[str, Any],
    page_errors: list[str],
) -> None:
    # The thesis's learner: its belief is symmetric (w and -w alike a priori), so two sessions
    # of one seed ask the same second pair whichever side their first answer took.
    made = make_session(api_client, demo_scene, "Grace Admin", ["a", "b", "equal", "a", "skip"],
                        features="thesis")  # fmt: skip
    other = make_session(api_client, demo_scene, "Hal Second", ["a", "a"], features="thesis")
    measured = make_session(api_client, demo_scene, "Ida Default", ["a"])
    exports: list[str] = []
    page.on("request", lambda req: exports.append(req.url) if "/export" in req.url else None)
    page.goto("/admin")
    expect(page.locator("#gate")).to_be_visible()
    page.fill("#token", "not the token")
    page.keyboard.press("Enter")
    expect(page.locator(".notice.error")).to_contain_text("admin token is wrong")
    page.fill("#token", live_server.admin_token)
    page.keyboard.press("Enter")

    row = page.locator(f"#sessions-table tr[data-id='{made['id']}']")
    expect(row).to_contain_text("Grace Admin")
    expect(row.locator("td").nth(4)).to_have_text("5")
    # Convergence and median response time come with the list: no export per session.
    expect(row.locator(".conv")).to_contain_text("%")
    expect(row.locator("td").nth(7)).not_to_have_text("—")
    expect(row.locator("td").nth(8)).to_have_text("thesis · mutual information")
    default_row = page.locator(f"#sessions-table tr[data-id='{measured['id']}']")
    expect(default_row.locator("td").nth(8)).to_have_text("metres · easy questions")
    assert exports == []
    page.fill("#filter", "grace")
    expect(page.locator("#sessions-table tbody tr")).to_have_count(1)
    page.locator("th[data-col='answers'] button").click()
    expect(page.locator("th[data-col='answers']")).to_have_attribute("aria-sort", "descending")

    row.click()
    page.wait_for_selector("body[data-view='session']")
    n_features = len(made["feature_names"])
    expect(page.locator("#convergence-chart path.series")).to_have_count(n_features)
    expect(page.locator("#convergence-line path.series")).to_have_count(1)
    expect(page.locator("#final-weights rect")).to_have_count(n_features)
    # What the belief learned of the annotator, with the session's learner.
    model = page.locator("#annotator-model")
    expect(model.locator("[data-fact='Rationality (β)'] td")).to_have_text("20.0 (fixed)")
    expect(model.locator("[data-fact='Lapse (random clicks)'] td")).to_have_text("0 %")
    expect(model.locator("[data-fact='Learner'] td")).to_have_text("thesis · mutual information")
    expect(page.locator("#answers-table tbody tr")).to_have_count(5)
    expect(page.locator("#answers-table tbody tr").nth(2)).to_contain_text("about equal")
    page.wait_for_function(
        "() => { const i = document.querySelector('#previews img'); return i && i.complete && i.naturalWidth > 0; }",
        timeout=60_000,
    )
    with page.expect_download() as download:
        page.click("#export-csv")
    csv = download.value.path().read_text().splitlines()
    assert csv[0].startswith("index,query_id,choice")
    assert [line.split(",")[2] for line in csv[1:]] == ["a", "b", "equal", "a", "skip"]

    # The token is kept for the tab: a reload does not ask again.
    page.reload()
    page.wait_for_selector("body[data-view='session']")
    expect(page.locator("#gate")).to_be_hidden()

    # Two annotators compared: their weights side by side, and their agreement on the pairs both
    # were shown (same scene, points and seed: the same first pair, both answered "a", so the
    # same second pair too; which side each was shown on is random).
    page.click("text=← All sessions")
    for session in (made, other):
        page.locator(f"#sessions-table tr[data-id='{session['id']}'] input[type=checkbox]").check()
    page.click("#compare-button")
    expect(page.locator("#compare-chart rect")).to_have_count(2 * n_features)
    same, both = agreement_of(api_client, made["id"], other["id"])
    assert both >= 2
    expect(page.locator("#agreement tbody tr").first.locator("td").nth(1)).to_have_text(
        f"{round(100 * same / both)}% of {both}"
    )
    assert page_errors == []


# ---------------------------------------------------------------------- /plan
def test_the_planner_draws_a_path_with_its_metrics(
    page: Any, demo_scene: dict[str, Any], page_errors: list[str]
) -> None:
    refused: list[str] = []
    page.on(
        "response", lambda r: refused.append(f"{r.status} {r.url}") if r.status >= 400 else None
    )
    plans: list[str] = []
    page.on("request", lambda r: plans.append(r.url) if r.url.endswith("/api/plan") else None)
    page.goto("/plan")
    page.wait_for_selector("body[data-ready='true']")
    page.wait_for_selector("body[data-points-ready='true']")
    # The default points were placed by asking the passability check, not by probing plans.
    assert plans == [] and refused == []
    # A click on the map places the start there: two cells east of the suggested start.
    w, hgt, res = demo_scene["width"], demo_scene["height"], demo_scene["resolution"]
    ox, oy = demo_scene["origin"]
    x0 = float(page.input_value("#plan-start-x")) + 2 * res
    y0 = float(page.input_value("#plan-start-y"))
    box = page.locator(".result-a canvas").bounding_box()
    fx, fy = (x0 - ox) / (w * res), 1 - (y0 - oy) / (hgt * res)  # from the top-left corner
    page.mouse.click(box["x"] + fx * box["width"], box["y"] + fy * box["height"])
    assert abs(float(page.input_value("#plan-start-x")) - x0) <= res
    assert abs(float(page.input_value("#plan-start-y")) - y0) <= res
    # The picker moved on to the goal.
    expect(page.locator("input[name='plan-place'][value='goal']")).to_be_checked()

    page.click("#plan-button")
    page.wait_for_selector("body[data-planned]", timeout=60_000)
    metrics = page.locator("#metrics")
    expect(metrics.locator("tr[data-metric='length'] td").first).to_have_text(
        re.compile(r"^\d+ m$|km$")
    )
    expect(metrics.locator("tr[data-metric='unconcealed'] td").first).to_have_text(
        re.compile(r"%$")
    )
    expect(metrics.locator("tr[data-metric='cost'] td").first).to_have_text(re.compile(r"^\d"))
    npy = page.locator(".result-a .downloads a", has_text="NPY").get_attribute("href")
    assert page.request.get(npy).body()[:6] == b"\x93NUMPY"

    # A second plan (conceal) beside the first.
    page.click("#compare-toggle")
    page.click("#plan-button")
    expect(metrics.locator("thead th")).to_have_count(4)
    expect(metrics.locator("tr[data-metric='length'] td").nth(1)).to_have_text(
        re.compile(r"\d+ m$|km$")
    )
    expect(page.locator(".result-b .downloads a", has_text="ROS zip")).to_be_visible()
    assert page_errors == []


def test_the_planner_offers_the_stored_ioc_fits_of_the_scene(
    page: Any, api_client: httpx.Client, demo_scene: dict[str, Any], page_errors: list[str]
) -> None:
    # A demonstration along a path the server planned, fitted through the API (not this page).
    mission = passable_mission(api_client, demo_scene)
    neutral = {g: 0.0 for g in demo_scene["groups"]}
    planned = api_client.post(
        "/api/plan",
        json={"scene_id": demo_scene["id"], "start": mission["start"], "goal": mission["goal"],
              "traversability": {"weights": neutral}},
    ).raise_for_status().json()  # fmt: skip
    fit = api_client.post(
        "/api/ioc",
        json={"scene_id": demo_scene["id"], "mode": "traversability",
              "demonstrations": [planned["path"]]},
        timeout=120,
    ).raise_for_status().json()  # fmt: skip
    page.goto("/plan")
    page.wait_for_selector("body[data-ready='true']")
    page.select_option("#a-traversability-source", "ioc")
    # The newest stored fit of the scene is offered and chosen.
    expect(page.locator("#a-traversability-ioc")).to_have_value(fit["id"])
    assert page_errors == []


# ---------------------------------------------------------------------- layout
def test_pages_fit_a_phone_and_show_keyboard_focus(
    browser: Any, live_server: LiveServer, api_client: httpx.Client, demo_scene: dict[str, Any]
) -> None:
    made = make_session(api_client, demo_scene, "Phone", [])
    context = admin_context(browser, live_server, 390, 844)
    page = context.new_page()
    errors = page_errors(page)
    try:
        for path, ready in [
            ("/label", "#scene option"),
            (f"/label?session={made['id']}&token={made['token']}", "body[data-first-pair='drawn']"),
            ("/admin", "#sessions-table tbody tr"),
            (f"/admin#/session/{made['id']}", "body[data-view='session']"),
            ("/plan", "body[data-ready='true']"),
        ]:
            page.goto(path)
            page.wait_for_selector(ready, state="attached", timeout=60_000)
            overflow = page.evaluate("document.documentElement.scrollWidth - window.innerWidth")
            assert overflow <= 0, f"{path} is {overflow} px wider than a 390 px phone"
        # Keyboard focus is visible: the focused control gets a ring.
        page.keyboard.press("Tab")
        page.keyboard.press("Tab")
        ring = page.evaluate("getComputedStyle(document.activeElement).boxShadow")
        assert ring and ring != "none"
    finally:
        context.close()
    assert errors == []


# ---------------------------------------------------------------------- the map's coordinates
def test_the_map_draws_points_where_the_grid_puts_them(page: Any) -> None:
    """The page's metres -> image pixel conversion is the grid's, both ways, on odd grids."""
    rng = np.random.default_rng(7)
    page.goto("/static/css/base.css")
    cases = []
    for height, width, res, origin in [
        (8, 8, 1.0, (0.0, 0.0)),
        (37, 61, 0.5, (-12.5, 300.25)),
        (256, 128, 2.0, (1000.0, -40.0)),
    ]:
        grid = Grid(height, width, res, origin)
        x_min, x_max, y_min, y_max = grid.extent
        pts = np.column_stack([rng.uniform(x_min, x_max, 20), rng.uniform(y_min, y_max, 20)])
        u, v = grid.world_to_pixel(pts[:, 0], pts[:, 1])
        cases.append(
            {
                "scene": {
                    "width": width,
                    "height": height,
                    "resolution": res,
                    "origin": list(origin),
                },
                "points": pts.tolist(),
                "expected": np.column_stack([u, v]).tolist(),
            }
        )
    result = page.evaluate(
        """async (cases) => {
            const { MapFrame } = await import('/static/js/mapview.js');
            return cases.map((c) => {
                const f = new MapFrame(c.scene);
                return { pixels: c.points.map((p) => f.toPixel(p)), back: c.points.map((p) => f.toWorld(f.toPixel(p))) };
            });
        }""",
        cases,
    )
    for case, got in zip(cases, result, strict=True):
        np.testing.assert_allclose(got["pixels"], case["expected"], atol=1e-9)
        np.testing.assert_allclose(got["back"], case["points"], atol=1e-9)
