"""Sweep throughput: speeds per second of a speed sweep run one by one, with neighbouring speeds
batched in one kernel, and on 2 local processes, all in this run; and that all give the same rows.

    python scripts/bench_sweep.py [--speeds 20:27:1] [--scenario montecarlo_fra] [--rounds 3]

Every configuration runs the same speeds into a folder of its own from a cold start of its own:
the process pool's start-up (spawning, importing, loading the compiled kernels) is part of its
time, as it is for a user. The configurations take turns, round after round (:mod:`bench_turns`);
prints each one's median wall time, speeds/s and the ratio to one by one (issue 16's target for a
batch of 4 on 2 cores: ≥ 1.8×).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from bench_turns import take_turns

from tikwrc import runtime
from tikwrc.config.model import build
from tikwrc.config.scenario import load_scenario, resolve_scenario
from tikwrc.studies.sweep import SweepPlan, grid, run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", default="20:27:1", metavar="START:STOP:STEP", help="m/s")
    parser.add_argument("--scenario", default="montecarlo_fra")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    runtime.init("cpu")
    path = resolve_scenario(args.scenario).resolve()
    scenario = load_scenario(path)
    model = build(scenario)
    speeds = tuple(float(v) for v in grid(*(float(p) for p in args.speeds.split(":"))))
    spans = len(scenario.bridge.spans)
    print(f"{scenario.name}: {model.system.n_axles} axles, {model.system.n_dof} DOFs, {len(speeds)} speeds "
          f"({speeds[0]:g} … {speeds[-1]:g} m/s) per configuration")
    root = Path(tempfile.mkdtemp(prefix="tikwrc-bench-sweep-"))
    try:
        warm = SweepPlan(scenario=str(path), overrides=(), speeds=speeds[:2])
        run_sweep(warm, root / "warm", spans, batch=2, scenario=scenario)  # compile / load once

        def run(k: int, workers: int, batch: int) -> str:
            out = root / f"r{k}-w{workers}-b{batch}"
            plan = SweepPlan(scenario=str(path), overrides=(), speeds=speeds)
            run_sweep(plan, out, spans, workers=workers, batch=batch, scenario=scenario)
            return (out / "sweep.csv").read_text()

        take_turns(run, args.rounds, len(speeds), "speeds")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
