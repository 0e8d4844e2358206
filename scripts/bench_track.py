"""The track benchmark: the shipped freight train (a locomotive and 50 loaded wagons, 206 axles)
over the 24-span viaduct at 90 km/h on random FRA class 5 rail, on the rigid rail and on Zhai's
ballasted track laid over the whole line (730 m before the viaduct, 840 m of it, 800 m after).

    python scripts/bench_track.py [--steps 300] [--reference-steps 30] [--elements-per-bay 4]

Runs, in this process, ``--steps`` steps of the crossing on the rigid rail (the baseline) and on
the ballasted track with the Taichi kernels, then ``--reference-steps`` of the ballasted run with
the scipy reference (a sparse LU of the whole coupled system per contact pass). Prints the DOF
counts, the half-bandwidth, the time per step (median over the kernel launches), CG iterations
and contact passes per step, the ratios, and checks that the kernels and the reference give the
same midspan history (max relative difference ≤ 1e-8). Targets (issue 13): the ballasted step
≤ 2× the rigid one, ≥ 10× the reference.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from tikwrc import runtime
from tikwrc.config.model import build
from tikwrc.config.scenario import load_scenario
from tikwrc.solve.direct import simulate_direct
from tikwrc.solve.driver import simulate

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "freight_viaduct.toml"


def timed(model, steps: int):
    """The kernels' history of ``steps`` steps and its median time per step (s)."""
    settings = dataclasses.replace(model.settings, steps=steps)
    history = simulate(model.system, settings, model.probes)[0]
    rates = np.array([seconds / n for n, seconds in history.chunks[1:] or history.chunks])
    return history, float(np.median(rates))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--reference-steps", type=int, default=30)
    parser.add_argument("--elements-per-bay", type=int, default=4, help="rail elements between two sleepers")
    args = parser.parse_args()
    arch = runtime.init("cpu")
    runs = {}
    track = ['track.model="ballasted"', f"track.elements_per_bay={args.elements_per_bay}"]
    for name, overrides in (("rigid rail", []), ("ballasted track", track)):
        model = build(load_scenario(SCENARIO, overrides))
        history, per_step = timed(model, args.steps)
        bridge = model.system.bridge
        runs[name] = (model, history, per_step)
        print(f"{name}: {model.system.n_dof:,} DOFs ({model.system.n_beam:,} bridge and track), half-bandwidth "
              f"{getattr(bridge, 'half_bandwidth', 3)}; taichi ({arch}) {1e3 * per_step:.3f} ms per step over "
              f"{args.steps} steps; CG iterations per step {history.cg_iterations[1:].mean():.2f}, contact passes "
              f"{history.contact_passes[1:].mean():.2f}")
    rigid, per_step = runs["rigid rail"][2], runs["ballasted track"][2]
    print(f"ratio: the ballasted step is {per_step / rigid:.1f}x the rigid-rail step")

    model, history, _ = runs["ballasted track"]
    n_ref = min(args.reference_steps, args.steps)
    started = time.perf_counter()
    direct = simulate_direct(model.system, dataclasses.replace(model.settings, steps=n_ref), model.probes)
    reference = (time.perf_counter() - started) / n_ref
    print(f"scipy reference on the ballasted track (splu per contact pass): {1e3 * reference:.1f} ms per step "
          f"over {n_ref} steps")
    print(f"ratio: tikwrc is {reference / per_step:.1f}x faster per step on the ballasted track")
    a, b = history.displacement[:n_ref + 1], direct.displacement
    difference = float(np.max(np.abs(a - b)) / np.max(np.abs(b)))
    print(f"same response: max relative difference of the midspan histories {difference:.2e} "
          f"(<= 1e-8: {'ok' if difference <= 1e-8 else 'FAILED'})")
    print(f"targets: ballasted <= 2x rigid: {'met' if per_step <= 2 * rigid else 'missed'}; >= 10x scipy: "
          f"{'met' if reference / per_step >= 10 else 'missed'}")


if __name__ == "__main__":
    main()
