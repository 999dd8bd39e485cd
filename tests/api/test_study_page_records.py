"""The dashboard's study readers (``frontend/js/study.js``) on what this server really sends.

The JavaScript unit tests (``tests/js/study.test.mjs``) hold small exact cases; this runs the
same functions, in Node, on a real study's summary, pooled weights, agreement and curve, so a
field the study view reads under another name than the API's shows up here (the browser test
shows it too, but only among the slow tests).
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

STUDY_JS = Path(__file__).resolve().parents[2] / "frontend" / "js" / "study.js"

READ = """
import { readFileSync } from "node:fs";
import { agreementMatrix, annotatorRows, conditionProgress, curveSeries, pooledBars, studyProgress } from "%s";
const g = JSON.parse(readFileSync(process.argv[1], "utf8"));
const rows = annotatorRows(g.study, g.weights, g.agreement);
const names = rows.map((r) => r.annotator);
console.log(JSON.stringify({
  rows,
  conditions: conditionProgress(rows, g.study.conditions, g.study.target_answers),
  matrix: agreementMatrix(g.agreement.pairs, names),
  study: studyProgress(g.study),
  curves: Object.fromEntries(Object.entries(g.curve.conditions).map(([c, pts]) => [c, curveSeries(pts, g.curve.features)])),
  bars: pooledBars(g.weights),
}));
"""

TARGET = 6


def label(client: TestClient, inv: dict[str, Any], admin: dict[str, str], careful: bool) -> None:
    """Answer TARGET pairs: by one fixed ranking of the candidates, or always the left one."""
    sid = inv["session_id"]
    export = client.get(f"/api/sessions/{sid}/export", headers=admin).json()
    index = {c["trajectory_id"]: c["index"] for c in export["candidates"]}
    for _ in range(TARGET):
        q = client.get(f"/api/sessions/{sid}/query").json()
        a, b = index[q["a"]["trajectory_id"]], index[q["b"]["trajectory_id"]]
        choice = ("a" if a < b else "b") if careful else "a"
        r = client.post(
            f"/api/sessions/{sid}/answers",
            json={"query_id": q["query_id"], "choice": choice},
            headers={"X-Session-Token": inv["token"]},
        )
        assert r.status_code == 201, r.text


@pytest.mark.skipif(shutil.which("node") is None, reason="Node.js runs the pages' code")
def test_the_study_view_reads_the_records_this_server_sends(
    client: TestClient,
    scene_id: str,
    mission: dict[str, list[float]],
    admin: dict[str, str],
    tmp_path: Path,
) -> None:
    body = {
        "name": "page records", "scene_id": scene_id, "mode": "traversability",
        "start": mission["start"], "goal": mission["goal"], "n_candidates": 4,
        "target_answers": TARGET, "repeats": 2, "seed": 3,
        "conditions": [{"name": "mi", "acquisition": "mutual_information"},
                       {"name": "random", "acquisition": "random"}],
    }  # fmt: skip
    made = client.post("/api/studies", json=body, headers=admin)
    assert made.status_code == 201, made.text
    sid = made.json()["id"]
    invited = client.post(
        f"/api/studies/{sid}/invitations",
        json={"annotators": ["ann", "ben", "cat"]},
        headers=admin,
    ).json()
    for inv in invited[:2]:
        label(client, inv, admin, careful=inv["annotator"] == "ann")
    # cat is invited but has not answered yet.
    given = {
        name: client.get(f"/api/studies/{sid}{path}", headers=admin).json()
        for name, path in [("study", ""), ("weights", "/weights"), ("agreement", "/agreement"),
                           ("curve", "/curve")]
    }  # fmt: skip
    records = tmp_path / "study.json"
    records.write_text(json.dumps(given))
    run = subprocess.run(
        ["node", "--input-type=module", "-e", READ % STUDY_JS.as_uri(), str(records)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)

    weights, agreement = given["weights"], given["agreement"]
    rows = {r["annotator"]: r for r in got["rows"]}
    assert list(rows) == ["ann", "ben", "cat"]
    assert {n: r["condition"] for n, r in rows.items()} == {i["annotator"]: i["condition"]
                                                            for i in invited}  # fmt: skip
    for name in ("ann", "ben"):
        assert rows[name]["answers"] == TARGET and rows[name]["progress"]["fraction"] == 1
        assert rows[name]["reliability"] == weights["annotators"][name]["reliability"]
        assert rows[name]["consistency"] == agreement["consistency"][name]
    # Always the left one: every mirrored repeat answered the other way, and flagged for it.
    assert rows["ben"]["consistency"] == 0
    assert any("Inconsistent" in reason for reason in rows["ben"]["reasons"])
    assert rows["cat"]["answers"] == 0 and rows["cat"]["reliability"] is None
    assert rows["cat"]["reasons"] == []

    assert [c["name"] for c in got["conditions"]] == ["mi", "random"]
    assert sum(c["answers"] for c in got["conditions"]) == given["study"]["n_answers"]
    assert got["study"] == {"done": 2 * TARGET, "target": 3 * TARGET, "fraction": 2 / 3}

    # ann and ben saw the same four candidates: the matrix holds the API's pair.
    (pair,) = [p for p in agreement["pairs"] if {p["a"], p["b"]} == {"ann", "ben"}]
    cell = got["matrix"][0][1]
    assert cell == got["matrix"][1][0] and cell["shared"] == pair["n_shared"] > 0
    assert cell["fraction"] == pair["agreement"]
    assert got["matrix"][0][0] is None

    for condition, points in given["curve"]["conditions"].items():
        series = got["curves"][condition]
        assert series["x"] == [p["n_answers"] for p in points]
        assert [s["name"] for s in series["series"]] == given["curve"]["features"]
    assert got["bars"]["values"] == [weights["mean"][f] for f in weights["features"]]
