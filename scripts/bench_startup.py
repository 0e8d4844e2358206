"""Start-up: the wall time of ``tikwrc --verbose run sprung_mass`` (200 steps, plots included)
with Taichi's offline cache warm, as a user starts it, and the time split it prints; against
the same command with tikwrc's Taichi front-end shortcuts off (``TIKWRC_TAICHI_PATCH=0``), run
alternately in this run.

    python scripts/bench_startup.py [--runs 5] [--scenario sprung_mass]

Prints each configuration's median wall time, the ratio, and the median of each phase.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_SECONDS = 2.0


def one_run(scenario: str, out: Path, patched: bool) -> tuple[float, dict[str, float]]:
    """Wall time (s) of one process and the phases its ``--verbose`` line names."""
    env = dict(os.environ, TIKWRC_TAICHI_PATCH="1" if patched else "0")
    command = [sys.executable, "-m", "tikwrc", "--verbose", "run", scenario, "--out", str(out)]  # as `tikwrc` runs
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - started
    line = next(text for text in done.stdout.splitlines() if text.strip().startswith("time:"))
    phases = {name.strip(): float(value) for name, value in re.findall(r"([A-Za-z ]+?) ([0-9.]+) s[,;]", line)}
    return wall, phases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--scenario", default="sprung_mass")
    args = parser.parse_args()
    walls: dict[bool, list[float]] = {True: [], False: []}
    phases: dict[bool, list[dict[str, float]]] = {True: [], False: []}
    with tempfile.TemporaryDirectory() as folder:
        one_run(args.scenario, Path(folder) / "warm-up", True)  # the offline cache warm
        for k in range(args.runs):
            for patched in (False, True):
                wall, split = one_run(args.scenario, Path(folder) / f"run{k}", patched)
                walls[patched].append(wall)
                phases[patched].append(split)
    for patched, label in ((False, "Taichi as shipped (TIKWRC_TAICHI_PATCH=0)"), (True, "tikwrc's shortcuts on")):
        names = phases[patched][0]
        split = ", ".join(f"{name} {statistics.median(p.get(name, 0.0) for p in phases[patched]):.2f} s"
                          for name in names)
        print(f"{label}: median {statistics.median(walls[patched]):.2f} s wall over {args.runs} runs "
              f"({', '.join(f'{w:.2f}' for w in walls[patched])}); {split}")
    ratio = statistics.median(walls[True]) / statistics.median(walls[False])
    print(f"ratio: {ratio:.2f} of Taichi as shipped")
    best = statistics.median(walls[True])
    print(f"target: warm start <= {TARGET_SECONDS:g} s: {'met' if best <= TARGET_SECONDS else 'missed'} "
          f"({best:.2f} s)")


if __name__ == "__main__":
    main()
