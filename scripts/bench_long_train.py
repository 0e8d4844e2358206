"""The flagship benchmark: a locomotive and 100 loaded four-axle wagons (406 axles) over a 2 km
viaduct of 50 continuous 40 m spans with 0.5 m elements (8,002 bridge DOFs), 30 m/s, dt = 1 ms,
random FRA class 5 rail, the whole crossing.

    python scripts/bench_long_train.py [--reference-steps 2000] [--steps N]

Prints the total wall time, the time per step (median over the kernel launches, each a chunk of
steps), CG iterations and kernel launches per step, and the ratio against the scipy reference —
a sparse direct solve (splu) of the same coupled per-step system, run in this process on the
first ``--reference-steps`` steps — and checks that both give the same midspan displacement
history (max relative difference ≤ 1e-8). ``--steps`` shortens the crossing (for a quick look).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from tikwrc import runtime
from tikwrc.config.model import build
from tikwrc.config.scenario import scenario_from_dict
from tikwrc.solve.direct import simulate_direct
from tikwrc.solve.driver import simulate

SPANS = 50
SPAN = 40.0


def flagship_table() -> dict:
    return dict(
        name="bench: locomotive + 100 wagons over 2 km of continuous spans",
        speed=30.0,
        bridge=dict(spans=[SPAN] * SPANS, continuous=True, E=3.5e10, I=4.2, mass_per_length=15000.0,
                    elements_per_span=int(SPAN / 0.5), damping_ratio=0.01),
        track=dict(approach=1430.0, exit=1450.0),
        train=dict(name="freight", wagons=100, position=-2.0),
        irregularity=dict(kind="psd", psd="fra-5", seed=1),
        solver=dict(dt=0.001),
        output=dict(wheels=[0]),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference-steps", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=None, help="run only this many steps of the crossing")
    args = parser.parse_args()
    arch = runtime.init("cpu")
    started = time.perf_counter()
    model = build(scenario_from_dict(flagship_table()))
    built = time.perf_counter() - started
    system = model.system
    settings = model.settings if args.steps is None else dataclasses.replace(model.settings, steps=args.steps)
    print(f"model: {system.n_axles} axles, {system.n_beam} bridge DOFs, {system.n_dof} DOFs, "
          f"{settings.steps} steps of {settings.dt:g} s (built in {built:.1f} s)")

    started = time.perf_counter()
    history = simulate(system, settings, model.probes)[0]
    wall = time.perf_counter() - started
    chunk_rates = np.array([seconds / steps for steps, seconds in history.chunks[1:] or history.chunks])
    per_step = float(np.median(chunk_rates))
    launches = len(history.chunks) / settings.steps
    cg = history.cg_iterations[1:]
    print(f"taichi ({arch}): {wall:.1f} s wall for {settings.steps} steps; {1e3 * per_step:.4f} ms per step "
          f"(median over {len(history.chunks)} launches); CG iterations per step {cg.mean():.2f} (max {cg.max()}); "
          f"{launches:.5f} kernel launches per step; unconverged steps {int(history.cg_unconverged.sum())}")

    n_ref = min(args.reference_steps, settings.steps)
    reference_settings = dataclasses.replace(settings, steps=n_ref)
    started = time.perf_counter()
    direct = simulate_direct(system, reference_settings, model.probes)
    ref_per_step = (time.perf_counter() - started) / n_ref
    print(f"scipy reference (splu per contact pass): {1e3 * ref_per_step:.3f} ms per step over {n_ref} steps")
    print(f"ratio: tikwrc is {ref_per_step / per_step:.1f}x faster per step")
    a = history.displacement[:n_ref + 1, :]
    b = direct.displacement
    difference = np.max(np.abs(a - b)) / np.max(np.abs(b))
    verdict = "ok" if difference <= 1e-8 else "FAILED"
    print(f"same response: max relative difference of the midspan histories {difference:.2e} (<= 1e-8: {verdict})")
    ratio = ref_per_step / per_step
    print(f"targets (issue 16): wall <= 40 s: {_verdict(wall, 40.0, below=True)}; <= 0.35 ms per step: "
          f"{_verdict(1e3 * per_step, 0.35, below=True)}; >= 20x scipy: {_verdict(ratio, 20.0, below=False)}")


def _verdict(value: float, target: float, below: bool) -> str:
    """'met', or 'missed by N %' (how far ``value`` is from ``target``)."""
    if (value <= target) if below else (value >= target):
        return "met"
    return f"missed by {100.0 * abs(value - target) / target:.0f} %"


if __name__ == "__main__":
    main()
