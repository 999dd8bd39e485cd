"""Page benchmark: how soon the first pair is drawn in a real browser, and what each page weighs.

Starts ``stealthnav serve`` on the 256 x 256 demo world, makes a labelling session through the
API, opens its labelling page in headless Chromium and reads the page's own performance mark
``first-pair-drawn`` (milliseconds after navigation start). The baseline, measured in the same
run and browser, is loading a page with no script at all (the server's not-found page of a
static file), so the ratio says what our page costs above the browser's own floor. Page weight
is the decoded size of each page's own JS + CSS, as the browser received it.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.common import verdict  # noqa: E402
from tests.e2e.live_server import CHROMIUM, CHROMIUM_ARGS, LiveServer, passable_mission  # noqa: E402

FIRST_PAIR_LIMIT_S = 2.0
PAGE_WEIGHT_LIMIT_KB = 300.0
REPEAT = 5

OWN_BYTES = """() => performance.getEntriesByType('resource')
  .filter(e => new URL(e.name).pathname.startsWith('/static/') && /\\.(js|css)$/.test(new URL(e.name).pathname))
  .reduce((n, e) => n + e.decodedBodySize, 0)"""


def main() -> int:
    if not CHROMIUM.exists():
        print(f"bench_pages: skipped, no Chromium at {CHROMIUM}")
        return 0
    from playwright.sync_api import sync_playwright

    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp)) as server,
        server.client() as api,
    ):
        scene = api.get("/api/scenes").raise_for_status().json()[0]
        mission = passable_mission(api, scene)
        body = {
            "scene_id": scene["id"],
            "annotator": "bench",
            "mode": "traversability",
            "start": mission["start"],
            "goal": mission["goal"],
        }
        session = api.post("/api/sessions", json=body).raise_for_status().json()
        label_url = f"/label?session={session['id']}&token={session['token']}"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
            first, floor, weights = [], [], {}
            for i in range(REPEAT + 1):
                # A fresh context each time: nothing cached, as for a new annotator.
                ctx = browser.new_context(
                    viewport={"width": 1280, "height": 800}, base_url=server.url
                )
                page = ctx.new_page()
                page.goto("/static/no-such-page")
                floor_ms = page.evaluate(
                    "performance.getEntriesByType('navigation')[0].loadEventEnd"
                )
                page.goto(label_url)
                page.wait_for_selector("body[data-first-pair='drawn']", timeout=60_000)
                drawn_ms = page.evaluate(
                    "performance.getEntriesByName('first-pair-drawn')[0].startTime"
                )
                if i:  # the first round warms the server's caches
                    first.append(drawn_ms / 1000)
                    floor.append(floor_ms / 1000)
                ctx.close()
            for name in ("label", "admin", "plan"):
                ctx = browser.new_context(base_url=server.url)
                page = ctx.new_page()
                page.goto(f"/{name}", wait_until="networkidle")
                weights[name] = page.evaluate(OWN_BYTES) / 1024
                ctx.close()
            browser.close()
    t = statistics.median(first)
    base = statistics.median(floor)
    print(
        f"first pair drawn (256 demo world, median of {REPEAT}): {t:.2f} s "
        f"(target <= {FIRST_PAIR_LIMIT_S:g} s) {verdict(t, FIRST_PAIR_LIMIT_S)}; "
        f"baseline script-free page {base:.2f} s, ratio {t / base:.1f}x"
    )
    for name, kb in weights.items():
        print(
            f"/{name} own JS + CSS: {kb:.0f} KB (target <= {PAGE_WEIGHT_LIMIT_KB:g} KB) {verdict(kb, PAGE_WEIGHT_LIMIT_KB)}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
