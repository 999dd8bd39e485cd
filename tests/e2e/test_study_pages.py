"""A study run through the pages in a real browser on a real server.

The admin makes a study on the dashboard and invites three annotators; each labels by keyboard
through their own link (seeing the study's name and their own progress, nothing of the others);
the dashboard then shows progress, reliability and agreement as the API computes them, and its
CSV export holds every answer with its times.
"""

from __future__ import annotations

import csv
import io
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlparse

import httpx
import pytest

from .live_server import LiveServer, admin_context, page_errors, passable_mission, post_answer

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.xdist_group("browser")]

TARGET = 6
"""Answers each annotator gives: a handful keeps the test short (two of them repeats)."""

TASTE = {"road": 1.0, "grass": 0.5, "sand": 0.1, "tree_bush": -0.4, "rock": -0.5, "water": -1.0}
"""How the careful annotators judge (a linear taste over the demo world's groups)."""


def expect(locator: Any) -> Any:
    from playwright.sync_api import expect as pw_expect

    return pw_expect(locator)


Chooser = Callable[[dict[str, float], dict[str, float], int], str]
"""An annotator: the features of A and of B, and how many answers came before -> a choice."""


def careful(a: dict[str, float], b: dict[str, float], _: int) -> str:
    """The trajectory the taste prefers (about equal when they are nearly the same)."""
    ra, rb = (sum(TASTE.get(g, 0.0) * v for g, v in f.items()) for f in (a, b))
    return "equal" if abs(ra - rb) < 0.02 else "a" if ra > rb else "b"


def careless(_a: dict[str, float], _b: dict[str, float], i: int) -> str:
    """An annotator who does not look: A, B, A, B, ..."""
    return "ab"[i % 2]


KEYS = {"a": "1", "b": "2", "equal": "3"}

LOW_RELIABILITY, LOW_CONSISTENCY = 0.5, 0.6
"""Where the dashboard flags an annotator (frontend/js/study.js)."""

DOUBLE_PRESS_S = 0.6
"""The label page counts the same key twice within half a second once (a bounce): a person
answering A twice in a row presses it a moment apart."""


def label_through_link(
    browser: Any,
    live_server: LiveServer,
    api: httpx.Client,
    link: str,
    choose: Chooser,
    others: list[str],
) -> list[tuple[str, str]]:
    """Open an invitation link in a fresh browser and answer TARGET pairs by keyboard.

    Returns the (query_id, choice) answered. A narrow window keeps the 3D view folded (as on a
    tablet), so the test does not pay for a WebGL viewer per pair.
    """
    context = browser.new_context(viewport={"width": 880, "height": 900}, base_url=live_server.url)
    context.set_default_timeout(30_000)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        page.goto(link)
        page.wait_for_selector("body[data-first-pair='drawn']", timeout=60_000)
        session_id = parse_qs(urlparse(page.url).query)["session"][0]
        assert "token" not in page.url, "the session token must not stay in the address bar"
        summary = api.get(f"/api/sessions/{session_id}").raise_for_status().json()
        study = summary["study"]
        features = {
            c["trajectory_id"]: c["features"]
            for c in api.get(f"/api/sessions/{session_id}/export")
            .raise_for_status()
            .json()["candidates"]
        }
        expect(page.locator("#study-name")).to_have_text(study["name"])
        expect(page.locator("#n-target")).to_have_text(f" / {TARGET}")
        answered: list[tuple[str, str]] = []
        pressed = 0.0
        for i in range(TARGET):
            expect(page.locator("#n-answers")).to_have_text(str(i))
            query_id = page.get_attribute("body", "data-query-id")
            q = api.get(f"/api/sessions/{session_id}/query").raise_for_status().json()
            assert q["query_id"] == query_id, "the page shows the session's current pair"
            choice = choose(features[q["a"]["trajectory_id"]], features[q["b"]["trajectory_id"]], i)
            if answered and answered[-1][1] == choice:
                time.sleep(max(0.0, pressed + DOUBLE_PRESS_S - time.monotonic()))
            page.keyboard.press(KEYS[choice])
            pressed = time.monotonic()
            answered.append((query_id, choice))
            if i + 1 < TARGET:
                page.wait_for_function("q => document.body.dataset.queryId !== q", arg=query_id)
        # The target reached, the study's session is over, whatever its own belief says.
        expect(page.locator("#done")).to_be_visible()
        expect(page.locator("#done-text")).to_contain_text(study["name"])
        expect(page.locator("#done-more")).to_be_hidden()
        # Blind: nothing on the page names another annotator.
        text = page.inner_text("body")
        for name in others:
            assert name not in text, f"the label page of a study shows {name!r}"
    finally:
        context.close()
    assert errors == []
    return answered


def test_a_study_made_labelled_and_read_on_the_pages(
    browser: Any,
    live_server: LiveServer,
    api_client: httpx.Client,
    demo_scene: dict[str, Any],
) -> None:
    context = admin_context(browser, live_server)
    context.set_default_timeout(30_000)
    page = context.new_page()
    errors = page_errors(page)
    try:
        # ------------------------------------------------ the admin makes the study
        page.goto("/admin")
        page.click("#studies-link")
        page.wait_for_selector("body[data-studies-listed]")
        page.click("#new-study")
        page.wait_for_selector("body[data-points-ready='true']", state="attached")
        page.fill("#study-name", "Browser study")
        page.fill("#study-candidates", "8")
        page.fill("#study-target", str(TARGET))
        page.fill("#study-conditions .condition-name", "mi")
        page.locator("#study-conditions .condition-acquisition").first.select_option(
            "mutual_information"
        )
        page.click("#add-condition")
        page.locator("#study-conditions .condition-name").nth(1).fill("random")
        page.locator("#study-conditions .condition-acquisition").nth(1).select_option("random")
        page.click("#create-study")
        page.wait_for_selector("body[data-view='study']", timeout=60_000)
        page.wait_for_selector("body[data-study-drawn='0']")
        study_id = urlparse(page.url).fragment.split("/")[-1]
        study = api_client.get(f"/api/studies/{study_id}").raise_for_status().json()
        assert study["name"] == "Browser study"
        assert [(c["name"], c["acquisition"], c["feature_kind"]) for c in study["conditions"]] == [
            ("mi", "mutual_information", "metres"),
            ("random", "random", "metres"),
        ]

        # ------------------------------------------------ three invitations
        names = ["Ana Lima", "Ben Ode", "Cal Ruiz"]
        page.fill("#invite-names", "\n".join(names))
        page.click("#invite-button")
        links = page.locator("#invite-links .invite-link")
        expect(links).to_have_count(3)
        link_of = {
            links.nth(i).get_attribute("data-annotator"): links.nth(i).input_value()
            for i in range(3)
        }
        assert sorted(link_of) == names
        assert all(re.search(r"/label\?session=[^&]+&token=.+", u) for u in link_of.values())

        # ------------------------------------------------ each labels through their link
        given: dict[str, list[tuple[str, str]]] = {}
        for name in names:
            pick = careless if name == "Cal Ruiz" else careful
            given[name] = label_through_link(
                browser,
                live_server,
                api_client,
                link_of[name],
                pick,
                [n for n in names if n != name],
            )

        # ------------------------------------------------ the dashboard reads it back
        page.click("#study-refresh")
        page.wait_for_selector(f"body[data-study-drawn='{3 * TARGET}']")
        weights = api_client.get(f"/api/studies/{study_id}/weights").raise_for_status().json()
        agreement = api_client.get(f"/api/studies/{study_id}/agreement").raise_for_status().json()
        rows = page.locator("#annotator-progress tbody tr")
        expect(rows).to_have_count(3)
        for name in names:
            row = page.locator(f"#annotator-progress tr[data-annotator='{name}']")
            expect(row.locator(".answers-cell")).to_contain_text(f"{TARGET} / {TARGET}")
            r = weights["annotators"][name]["reliability"]
            expect(row.locator(".reliability [role=meter]")).to_have_attribute(
                "aria-valuenow", str(round(100 * r))
            )
            # Flagged, with the reason in words, exactly when reliability or consistency is low.
            c = agreement["consistency"][name]
            low_r, low_c = r < LOW_RELIABILITY, c is not None and c < LOW_CONSISTENCY
            flag = page.locator(f"#study-flags li[data-annotator='{name}']")
            expect(flag).to_have_count(1 if low_r or low_c else 0)
            if low_r:
                expect(flag).to_contain_text("Low reliability")
            if low_c:
                expect(flag).to_contain_text("Inconsistent")
        # Conditions in balance: two in the first, one in the second.
        expect(page.locator("#condition-progress tr[data-condition='mi'] td").nth(2)).to_have_text(
            "2"
        )
        expect(
            page.locator("#condition-progress tr[data-condition='random'] td").nth(2)
        ).to_have_text("1")
        alpha = agreement["krippendorff_alpha"]
        expect(page.locator("#study-alpha b")).to_have_text(
            "—" if alpha is None else f"{alpha:.2f}"
        )
        expect(page.locator("#study-agreement tbody tr")).to_have_count(3)
        # The matrix is the API's: each cell the share of shared pairs answered alike.
        order = {name: i for i, name in enumerate(names)}
        for pair in agreement["pairs"]:
            cell = page.locator(f"#study-agreement tr[data-annotator='{pair['a']}'] td").nth(
                order[pair["b"]]
            )
            if pair["n_shared"]:
                share = round(100 * pair["agreement"])
                expect(cell).to_have_text(f"{share}% of {pair['n_shared']}")
            else:
                expect(cell).to_have_attribute("data-shared", "0")
        expect(page.locator("#pooled-weights rect")).to_have_count(len(weights["features"]))
        # A learning curve per condition (drawn after the rest): one line per group.
        page.wait_for_selector(f"body[data-curve-drawn='{3 * TARGET}']")
        for condition in ("mi", "random"):
            expect(
                page.locator(f".condition-curve[data-condition='{condition}'] path.series")
            ).to_have_count(len(weights["features"]))

        # The costmap of the pooled model, as the robot would plan on it.
        page.wait_for_function(
            "() => { const i = document.querySelector('#study-costmap img');"
            " return i && i.complete && i.naturalWidth > 0; }",
            timeout=60_000,
        )

        # ------------------------------------------------ every answer in the CSV, with its times
        with page.expect_download() as download:
            page.click("#study-export-csv")
        table = list(csv.DictReader(io.StringIO(download.value.path().read_text())))
        assert len(table) == 3 * TARGET
        for name in names:
            mine = [r for r in table if r["annotator"] == name]
            assert [(r["query"], r["choice"]) for r in mine] == given[name]
            for r in mine:
                assert r["study"] == study_id or r["study"] == "Browser study"
                assert r["shown_at"] and r["answered_at"]
                assert float(r["response_ms"]) > 0

        # ------------------------------------------------ the same study on a phone
        page.set_viewport_size({"width": 390, "height": 844})
        page.reload()
        page.wait_for_selector(f"body[data-study-drawn='{3 * TARGET}']")
        overflow = page.evaluate("document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 0, f"the study view is {overflow} px wider than a 390 px phone"

        # ------------------------------------------------ and deleted, after asking
        page.click("#study-delete")
        expect(page.locator("#confirm-delete")).to_contain_text("Delete this study?")
        page.click("#confirm-delete button[value='delete']")
        page.wait_for_selector("body[data-view='studies']")
        assert api_client.get(f"/api/studies/{study_id}").status_code == 404
        expect(page.locator(f"#studies-table tr[data-id='{study_id}']")).to_have_count(0)
    finally:
        context.close()
    assert errors == []


BUSY = (6, 20)
"""A busier study's annotators and answers each: its pooled fit takes a second or more."""


def test_the_study_page_says_while_the_pooled_weights_are_being_updated(
    browser: Any,
    live_server: LiveServer,
    api_client: httpx.Client,
    demo_scene: dict[str, Any],
    tmp_path: Path,
) -> None:
    mission = passable_mission(api_client, demo_scene)
    study = api_client.post("/api/studies", json={
        "name": "Busy study", "scene_id": demo_scene["id"], "mode": "traversability",
        "start": mission["start"], "goal": mission["goal"], "n_candidates": 8,
        "target_answers": BUSY[1], "repeats": 0}).raise_for_status().json()  # fmt: skip
    invited = (
        api_client.post(
            f"/api/studies/{study['id']}/invitations",
            json={"annotators": [f"annotator {k}" for k in range(BUSY[0])]},
        )
        .raise_for_status()
        .json()
    )
    sessions = [{"id": inv["session_id"], "token": inv["token"]} for inv in invited]

    def answer(session: dict[str, Any], n: int) -> None:
        for i in range(n):
            q = api_client.get(f"/api/sessions/{session['id']}/query").raise_for_status().json()
            post_answer(api_client, session, q["query_id"], "b" if i % 3 == 0 else "a")

    for s in sessions[:-1]:
        answer(s, BUSY[1])
    answer(sessions[-1], BUSY[1] - 1)
    total = BUSY[0] * BUSY[1]
    context = admin_context(browser, live_server)
    context.set_default_timeout(60_000)
    page = context.new_page()
    errors = page_errors(page)
    try:
        page.goto(f"/admin#/study/{study['id']}")
        page.wait_for_selector(f"body[data-study-drawn='{total - 1}']")
        expect(page.locator("#pooled-weights rect")).to_have_count(len(study["features"]))
        # One more answer starts a refit; the dashboard, asked now, says so, and keeps the
        # weights of the answers before drawn until the new ones come.
        answer(sessions[-1], 1)
        page.click("#study-refresh")
        page.wait_for_selector(f"body[data-pooled-updating='{total}']")
        note = page.locator("#pooled-note")
        expect(note).to_be_visible()
        expect(note).to_contain_text(f"Updating the pooled weights to {total} answers...")
        expect(page.locator("#pooled-weights rect")).to_have_count(len(study["features"]))
        page.screenshot(path=str(tmp_path / "study-updating.png"), full_page=True)
        page.wait_for_selector(f"body[data-study-drawn='{total}']")
        expect(note).to_be_hidden()
        assert page.get_attribute("body", "data-pooled-updating") is None
        page.screenshot(path=str(tmp_path / "study-updated.png"), full_page=True)
        weights = api_client.get(f"/api/studies/{study['id']}/weights").raise_for_status().json()
        assert weights["n_answers"] == total
        expect(page.locator("#pooled-weights svg")).to_have_attribute(
            "aria-label", f"Pooled weights of {BUSY[0]} annotators, {total} answers"
        )
    finally:
        context.close()
    assert errors == []
