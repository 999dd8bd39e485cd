"""Run every benchmark script (``benchmarks/bench_*.py``) and print its figures.

``python benchmarks/run.py`` runs them all; ``python benchmarks/run.py sight planning``
runs those whose file name contains one of the words. Each script prints its own
lines; copy them into ``benchmarks/RESULTS.md`` with the date and machine.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    scripts = sorted(HERE.glob("bench_*.py"))
    if argv:
        scripts = [s for s in scripts if any(w in s.stem for w in argv)]
    print(f"# {time.strftime('%Y-%m-%d')} · {platform.python_version()} · {os.cpu_count()} cores")
    failed = 0
    for script in scripts:
        print(f"\n## {script.stem}", flush=True)
        rc = subprocess.call([sys.executable, str(script)], cwd=HERE.parent)
        if rc:
            print(f"{script.stem} FAILED (exit {rc})")
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
