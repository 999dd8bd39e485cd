"""README's "Deploying" section against the code it describes: its parts, files, commands, metrics.

An operator deploys from that section alone, so each part must be there (the
package, the image and the compose file, the proxy rule, backups, metrics,
logs), every file and command it names must exist, and its list of metrics must
be the one ``/api/metrics`` serves.
"""

from __future__ import annotations

import re
from pathlib import Path

from backend.cli import build_parser
from backend.services import metrics

ROOT = Path(__file__).resolve().parent.parent
PARTS = ("The package", "The image and the compose file", "The proxy rule",
         "Backups, dumps and restores", "Metrics", "Logs")  # fmt: skip


def _section(text: str, title: str, level: str) -> str:
    """The text under ``level title`` up to the next heading of that level or above."""
    match = re.search(rf"^{level} {re.escape(title)}\n(.*?)(?=^#{{1,{len(level)}}} |\Z)", text,
                      flags=re.M | re.S)  # fmt: skip
    assert match is not None, f"README has no '{level} {title}'"
    return match.group(1)


def test_the_deploying_section_has_every_part_and_names_only_files_that_exist() -> None:
    deploying = _section((ROOT / "README.md").read_text(), "Deploying", "##")
    for part in PARTS:
        assert _section(deploying, part, "###").strip(), part
    named = set(re.findall(r"`((?:deploy/|tests/|benchmarks/)[\w./-]+|Dockerfile|"
                           r"docker-compose\.yml|setup\.py)`", deploying))  # fmt: skip
    assert {"Dockerfile", "docker-compose.yml", "deploy/nginx.conf"} <= named
    assert [n for n in named if not (ROOT / n).exists()] == []


def test_the_commands_it_gives_are_the_command_lines_own() -> None:
    deploying = _section((ROOT / "README.md").read_text(), "Deploying", "##")
    parser = build_parser()
    commands = set(parser._subparsers._group_actions[0].choices)  # type: ignore[union-attr]
    used = set(re.findall(r"`stealthnav ([a-z][\w-]*)", deploying))
    assert {"serve", "backup", "dump", "restore"} <= used
    assert used <= commands, used - commands


def test_its_metrics_are_every_metric_the_service_serves() -> None:
    section = _section((ROOT / "README.md").read_text(), "Metrics", "###")
    listed = set(re.findall(r"stealthnav_[a-z_]+", section))
    # "`_misses_total`" after a family names its sibling of the same stem.
    for stem, tail in re.findall(
        r"`(stealthnav_[a-z_]+?)_[a-z]+_total`\s+and\s+`_([a-z_]+)`", section
    ):
        listed.add(f"{stem}_{tail}")
    served = {m.name for m in metrics.SERVICE}
    assert served - listed == set(), "metrics served but not in README's list"
    assert listed - served == set(), "metrics in README's list the service does not serve"
