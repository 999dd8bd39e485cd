"""The pages' record readers (``frontend/js/records.js``) on what the server really sends.

The JavaScript unit tests (``tests/js``, ``node --test``) hold small exact cases; this
runs the same functions, in Node, on a real session list and export of this server, so a
field the pages read under another name than the API's shows up here.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

RECORDS = Path(__file__).resolve().parents[2] / "frontend" / "js" / "records.js"

READ = """
import { readFileSync } from "node:fs";
import { agreement, annotatorModelRows, answersCsv, readExport, sessionRow, weightBars } from "%s";
const given = JSON.parse(readFileSync(process.argv[1], "utf8"));
const rec = readExport(given.export);
console.log(JSON.stringify({
  rows: given.sessions.map((s) => sessionRow(s, given.scenes)),
  candidates: [...rec.candidates.keys()],
  answers: rec.answers,
  history: rec.history.map((h) => h.n),
  csvLines: answersCsv(rec).trim().split("\\n").length,
  self: agreement(rec, rec),
  bars: weightBars(given.weights),
  model: annotatorModelRows(given.weights),
}));
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="Node.js runs the pages' code")
def test_the_pages_read_the_records_this_server_sends(
    client: TestClient,
    make_session: Callable[..., dict[str, Any]],
    label: Callable[..., list[Any]],
    admin: dict[str, str],
    tmp_path: Path,
) -> None:
    s = make_session(n_candidates=4, seed=11)
    label(client, s, ["a", "equal", "b"])
    export = client.get(f"/api/sessions/{s['id']}/export", headers=admin).json()
    sessions = client.get("/api/sessions", headers=admin).json()
    scenes = {sc["id"]: sc for sc in client.get("/api/scenes").json()}
    weights = client.get(f"/api/sessions/{s['id']}/weights").json()
    given = tmp_path / "records.json"
    given.write_text(json.dumps({"export": export, "sessions": sessions, "scenes": scenes,
                                 "weights": weights}))  # fmt: skip
    run = subprocess.run(
        ["node", "--input-type=module", "-e", READ % RECORDS.as_uri(), str(given)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)

    row = next(r for r in got["rows"] if r["id"] == s["id"])
    item = next(x for x in sessions if x["id"] == s["id"])
    assert row["annotator"] == "tester" and row["answers"] == 3
    assert row["scene"] == scenes[s["scene_id"]]["name"]
    assert row["convergence"] == item["convergence"] and row["median"] is not None
    assert got["candidates"] == [c["trajectory_id"] for c in export["candidates"]]
    ids = set(got["candidates"])
    for read, stored, query in zip(
        got["answers"], export["answers"], export["queries"], strict=False
    ):
        assert read["a_id"] in ids and read["b_id"] in ids and read["a_id"] != read["b_id"]
        assert (read["a_id"], read["b_id"]) == (query["a"], query["b"])
        assert read["seconds"] == pytest.approx(stored["response_ms"] / 1000)
    assert [a["choice"] for a in got["answers"]] == ["a", "equal", "b"]
    assert got["history"] == [1, 2, 3] and got["csvLines"] == 4
    assert got["self"] == {"both": 3, "same": 3, "fraction": 1}
    assert len(got["bars"]["categories"]) == len(weights["features"])
    assert row["learner"] == "metres · easy questions"
    model = {r["label"]: r["value"] for r in got["model"]}
    assert model["Rationality (β)"].endswith("(inferred)")
    assert model["Lapse (random clicks)"] == "10 %"
    assert model["Learner"] == row["learner"]


ZONES = RECORDS.with_name("zones.js")

READ_ROBOT = """
import { readFileSync } from "node:fs";
import { decodeZones, encodeZones, executionRows, keepoutField, recordingDemonstrations } from "%s";
const given = JSON.parse(readFileSync(process.argv[1], "utf8"));
const zones = given.costmap.keepout.map((z) => ({ name: z.name, polygon: z.polygon }));
console.log(JSON.stringify({
  recording: recordingDemonstrations(given.recording),
  rows: executionRows(given.plan.execution),
  field: keepoutField(decodeZones(encodeZones(zones)).zones),
}));
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="Node.js runs the pages' code")
def test_the_planner_reads_the_robot_records_this_server_sends(
    client: TestClient, scene_id: str, mission: dict[str, Any], tmp_path: Path
) -> None:
    """A recording's drives, a plan's path-following check and a costmap's zones, through the
    page's functions; the zones the page would send back are the ones the server keeps."""
    (x0, y0), (x1, y1) = mission["start"], mission["goal"]
    csv = "t,x,y\n" + "".join(
        f"{k},{x0 + (x1 - x0) * k / 80},{y0 + (y1 - y0) * k / 80}\n" for k in range(81)
    )
    recording = client.post(
        f"/api/scenes/{scene_id}/trajectories",
        files={"file": ("drive.csv", csv.encode())},
        data={"drive_seconds": "30"},
    ).json()
    zone = {"name": "pond", "polygon": [[x0 + 8, y0 - 3], [x0 + 14, y0 - 3], [x0 + 11, y0 + 4]]}
    body = {"scene_id": scene_id, "start": mission["start"], "goal": mission["goal"],
            "traversability": {"weights": {g: 0.0 for g in client.get(f"/api/scenes/{scene_id}").json()["groups"]}},
            "keepout": [zone], "simulate": True}  # fmt: skip
    plan = client.post("/api/plan", json=body).json()
    costmap = client.get(f"/api/costmaps/{plan['costmap_id']}").json()
    given = tmp_path / "robot.json"
    given.write_text(json.dumps({"recording": recording, "plan": plan, "costmap": costmap}))
    run = subprocess.run(
        ["node", "--input-type=module", "-e", READ_ROBOT % ZONES.as_uri(), str(given)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    assert got["recording"]["demonstrations"] == [t["points"] for t in recording["trajectories"]]
    assert got["recording"]["summary"].startswith("3 drives from csv: ")
    rows = {key: text for key, _, text in got["rows"]}
    assert rows["following"] == "reached the goal"
    assert rows["keepout-entries"] == (
        "none" if plan["execution"]["keepout_entries"] == 0 else
        f"{plan['execution']['keepout_entries']} (pond)"
    )  # fmt: skip
    assert got["field"] == [{"name": "pond", "polygon": zone["polygon"]}]
    again = client.post("/api/costmaps", json={**{k: body[k] for k in ("scene_id", "traversability")},
                                               "keepout": got["field"]})  # fmt: skip
    assert again.status_code == 201 and again.json()["keepout"] == costmap["keepout"]
