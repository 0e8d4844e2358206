"""The 3D benchmark: the Boyne case (the locomotive's front axle 60 m into the span, both cars on
it), and viaducts of 5, 10 and 25 representative truss spans
under the flagship freight train (the paper's locomotive and 100 wagons, 406 axles, 812 wheels)
on two rails out of phase, its front axle 10 m before the viaduct's end (the whole train on the
2 km viaduct; the shorter ones carry what fits, the rest on the rigid approach), each stepped by
the Taichi kernel (tikwrc.solve.frame_kernels) and by the scipy reference (splu per contact
pass, tikwrc.solve.frame_direct) in the same process.

    python scripts/bench_3d.py [--steps 60] [--reference-steps 30] [--spans 5 10 25]

Prints per case the DOFs, the kernel's time per step (median of three runs, its launches
alone), its PCG iterations per step and preconditioner, the reference's time per step (median
over blocks of ten steps) and the ratio (issue 15's target: >= 10x), that the two agree to
1e-8 over the reference's steps, and the kernel's step growth with the number of spans (linear
scaling: at most doubling with the length, +-20 %).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tikwrc import runtime
from tikwrc.config.frame_scenario import load_any_model
from tikwrc.solve.frame_direct import simulate_frame_direct
from tikwrc.solve.frame_kernels import simulate_frame_kernels

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "boyne_viaduct.toml"


def reference_per_step(model, steps: int) -> tuple[float, object]:
    """Median seconds per step of the scipy reference over blocks of ten steps (each longer run
    adds ten steps; the static state, common to all, cancels), and its longest run."""
    times, history = [], None
    for block in range(steps // 10 + 1):
        started = time.perf_counter()
        history = simulate_frame_direct(model.system, model.dt, 10 * (block + 1))
        times.append(time.perf_counter() - started)
    return float(np.median(np.diff(times) / 10.0)), history


def kernel_per_step(model, steps: int) -> tuple[float, object, object]:
    """Median over three runs of the kernel's seconds per step (its launches alone), the last
    run's history and setup."""
    rates = []
    for _ in range(3):
        history, setup = simulate_frame_kernels(model.system, model.dt, steps)
        rates.append(setup.kernel_seconds / setup.kernel_steps)
    return float(np.median(rates)), history, setup


def report(label: str, model, steps: int, reference_steps: int) -> float:
    """Time the case both ways and print its line; returns the kernel's seconds per step."""
    kernel, history, setup = kernel_per_step(model, steps)
    reference, direct = reference_per_step(model, reference_steps)
    n = len(direct.t)
    agree = float(np.max(np.max(np.abs(history.u[:n] - direct.u), axis=1) / np.max(np.abs(direct.u), axis=1)))
    window = "the whole bridge" if not np.isfinite(setup.window) else f"{setup.window:g} m"
    on_bridge = int(np.sum((model.system.wheel_x0 >= model.start) & (model.system.wheel_x0 <= model.start + model.length)))
    print(f"{label}: {model.frame.n_dof:,} frame + {model.system.n_dof - model.frame.n_dof:,} vehicle DOFs, "
          f"{model.system.n_wheels} wheels ({on_bridge} on the bridge)")
    print(f"  kernel {1e3 * kernel:.3f} ms per step, {history.iterations[1:].mean():.2f} PCG iterations per step, "
          f"{history.passes[1:].mean():.2f} contact passes; preconditioner over {window} (band {setup.band}), "
          f"set up in {setup.factor_seconds + setup.table_seconds:.2f} s")
    print(f"  scipy reference {1e3 * reference:.2f} ms per step: kernel x{reference / kernel:.1f} "
          f"(target >= 10x: {'met' if reference / kernel >= 10 else 'missed'}); agree to {agree:.1e} "
          f"over {n - 1} steps (bound 1e-8)")
    return kernel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--reference-steps", type=int, default=30)
    parser.add_argument("--spans", type=int, nargs="+", default=[5, 10, 25])
    args = parser.parse_args()
    runtime.init("cpu")
    boyne = load_any_model(SCENARIO, ("train.position=60.0",))  # both cars on the truss
    simulate_frame_kernels(boyne.system, boyne.dt, 2)  # compile (or load) the kernel first
    report("Boyne (1 span, locomotive + carriage on it)", boyne, args.steps, args.reference_steps)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for spans in args.spans:
            structure = Path(folder) / f"viaduct_{spans}.toml"
            subprocess.run([sys.executable, str(ROOT / "scripts" / "boyne_truss.py"), "--out", str(structure),
                            "--spans", str(spans)], check=True, capture_output=True)
            length = load_any_model(SCENARIO, (f'bridge.path="{structure}"', "solver.duration=0.1")).length
            model = load_any_model(SCENARIO, (f'bridge.path="{structure}"', 'train.name="freight"', "train.wagons=100",
                                              f"train.position={length - 10.0}", "solver.duration=1.0"))
            seconds = report(f"{spans} spans ({model.length:.0f} m), the flagship freight train", model, args.steps,
                             args.reference_steps)
            rows.append((spans, seconds))
    for (s0, t0), (s1, t1) in zip(rows, rows[1:]):
        growth = (t1 / t0) / (s1 / s0)
        print(f"scaling {s0} -> {s1} spans: the kernel's step x{t1 / t0:.2f} for x{s1 / s0:.1f} the length "
              f"({growth:.2f} of linear; target <= 1.2: {'met' if growth <= 1.2 else 'missed'})")


if __name__ == "__main__":
    main()
