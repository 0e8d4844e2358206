"""Monte Carlo throughput: samples per second of the shipped study, run one by one, batched in
one process, and batched on 2 local processes, all in this run; and that all give the same rows.

    python scripts/bench_montecarlo.py [--samples 24] [--scenario montecarlo_fra] [--rounds 3]

Every configuration runs the same samples 0 … N-1 of the study (seed 2026) from a cold start
of its own: the process pool's start-up (spawning, importing, loading the compiled kernels)
is part of its time, as it is for a user. The configurations take turns, round after round
(:mod:`bench_turns`); prints each one's median wall time, samples/s and the ratio to one by one.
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
from tikwrc.studies.montecarlo import Study, run_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=24)
    parser.add_argument("--scenario", default="montecarlo_fra")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    runtime.init("cpu")
    path = resolve_scenario(args.scenario).resolve()
    model = build(load_scenario(path))
    study = Study(scenario=str(path), overrides=(), seed=model.scenario.irregularity.seed, samples=args.samples)
    print(f"{model.scenario.name}: {model.system.n_axles} axles, {model.system.n_dof} DOFs, "
          f"{model.settings.steps} steps per sample, {args.samples} samples per configuration")
    root = Path(tempfile.mkdtemp(prefix="tikwrc-bench-mc-"))
    try:
        run_study(Study(study.scenario, (), study.seed, 2), model, root / "warm", batch=2)  # compile / load once

        def run(k: int, workers: int, batch: int) -> str:
            out = root / f"r{k}-w{workers}-b{batch}"
            run_study(study, model, out, workers=workers, batch=batch)
            return (out / "samples.csv").read_text()

        take_turns(run, args.rounds, args.samples, "samples")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
