"""Which scheme, on which bridge model: each scheme × {FE, modal} at the largest step that keeps
the peak midspan deflection and the peak contact force within 1 % of a converged reference.

    python scripts/bench_schemes.py [--case sprung_mass|train] [--repeats 3] [--tolerance 0.01]

Cases: the paper's §4.1.2 sprung mass (shipped ``sprung_mass``), and the paper's locomotive with
three carriages over three simply supported 20 m concrete spans (1 m elements) at 30 m/s. The
reference is Newmark on the FE bridge at a step small enough that halving it changes neither
quantity by more than 1e-4 (printed). The modal bridge takes the modes up to EN 1990 A2's
max(30 Hz, 1.5 f1, f3), or three times that with ``--modal-factor 3``.

For each scheme and model the step is searched down a ladder of ratio √2 from the largest
candidate (10 ms, or 0.99 × the stability limit for the explicit schemes) to the first that is
within tolerance on both quantities. Printed: the step, the number of steps, the wall time of
the crossing (median of ``--repeats``; the kernels compiled beforehand, the model built
outside it), and the ratio of that wall time to implicit Newmark on the FE bridge. Absolute
times are of this machine; the ratios are what carries over.
"""

from __future__ import annotations

import argparse
import copy
import math
import statistics
import time

import numpy as np

from tikwrc import runtime
from tikwrc.integrator import simulate
from tikwrc.modal import en1990_max_frequency
from tikwrc.model import build, build_beam_from
from tikwrc.scenario import ScenarioError, load_scenario, scenario_from_dict

SCHEMES = ("newmark", "hht", "zhai", "central_difference")
EXPLICIT = ("zhai", "central_difference")
LADDER_TOP = 0.01  # s
LADDER_RATIO = math.sqrt(2.0)
LADDER_BOTTOM = 1e-6  # s: below this, give up


def sprung_mass_table() -> dict:
    from tikwrc.cli import shipped_scenarios
    import tomllib

    with open(shipped_scenarios()["sprung_mass"], "rb") as handle:
        return tomllib.load(handle)


def train_table() -> dict:
    return dict(
        name="bench: paper locomotive + 3 carriages over 3 simply supported 20 m spans",
        speed=30.0,
        bridge=dict(spans=[20.0, 20.0, 20.0], E=3.5e10, I=4.2, mass_per_length=15000.0,
                    elements_per_span=20, damping_ratio=0.01),
        track=dict(approach=90.0, exit=100.0),
        train=dict(consist=[["paper-locomotive", 1], ["paper-carriage", 3]], position=-2.0),
        solver=dict(dt=0.001),
    )


CASES = {"sprung_mass": sprung_mass_table, "train": train_table}


def variant(table: dict, scheme: str, model: str, dt: float, modal_frequency: float) -> dict:
    t = copy.deepcopy(table)
    t["solver"] = dict(t.get("solver", {}), dt=dt, scheme=scheme)
    if scheme == "hht":
        t["solver"]["alpha"] = -0.05
    if model == "modal":
        t["bridge"] = dict(t["bridge"], model="modal", max_frequency=modal_frequency)
    return t


def peaks(history) -> tuple[float, float]:
    """Peak midspan deflection magnitude (m, over every span's midspan) and peak contact force (N)."""
    return float(np.max(np.abs(history.displacement))), float(np.max(history.force_max))


def crossing(table: dict, repeats: int = 1):
    """Build, compile (a 5-step run), then time the whole crossing ``repeats`` times."""
    model = build(scenario_from_dict(table))
    import dataclasses

    warm = dataclasses.replace(model.settings, steps=min(5, model.settings.steps))
    simulate(model.system, warm, model.probes)
    walls = []
    history = None
    for _ in range(repeats):
        started = time.perf_counter()
        history = simulate(model.system, model.settings, model.probes)[0]
        walls.append(time.perf_counter() - started)
    return model, history, statistics.median(walls)


def ladder(top: float):
    dt = top
    while dt >= LADDER_BOTTOM:
        yield dt
        dt /= LADDER_RATIO


def largest_accurate_step(table: dict, scheme: str, model: str, reference: tuple[float, float],
                          tolerance: float, modal_frequency: float):
    """The first step down the ladder whose peaks are within ``tolerance`` of ``reference``."""
    top = LADDER_TOP
    if scheme in EXPLICIT:
        probe = build(scenario_from_dict(variant(table, scheme, model, LADDER_BOTTOM, modal_frequency)))
        top = min(top, 0.99 * probe.stability.dt)
    for dt in ladder(top):
        try:
            m, history, _ = crossing(variant(table, scheme, model, dt, modal_frequency))
        except ScenarioError:
            continue  # e.g. a step longer than the run
        deflection, force = peaks(history)
        errors = (abs(deflection / reference[0] - 1.0), abs(force / reference[1] - 1.0))
        if max(errors) <= tolerance and not np.any(history.cg_unconverged):
            return dt, m, errors
    return None, None, None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=tuple(CASES), action="append", default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tolerance", type=float, default=0.01)
    parser.add_argument("--modal-factor", type=float, default=1.0,
                        help="modes up to this times EN 1990 A2's frequency")
    args = parser.parse_args()
    runtime.init("cpu")
    for case in args.case or list(CASES):
        table = CASES[case]()
        beam = build_beam_from(scenario_from_dict(table))
        modal_frequency = args.modal_factor * en1990_max_frequency(beam.frequencies(3))
        ref_dt = 1e-4
        _, fine, _ = crossing(variant(table, "newmark", "fe", ref_dt, modal_frequency))
        _, finer, _ = crossing(variant(table, "newmark", "fe", ref_dt / 2, modal_frequency))
        reference = peaks(finer)
        check = peaks(fine)
        print(f"\n{case}: {table['name']}")
        print(f"  reference: Newmark, FE bridge, dt = {ref_dt / 2:g} s: peak deflection {reference[0] * 1e3:.5f} mm, "
              f"peak contact force {reference[1] / 1e3:.4f} kN (dt = {ref_dt:g} s differs by "
              f"{abs(check[0] / reference[0] - 1):.1e}, {abs(check[1] / reference[1] - 1):.1e})")
        rows = []
        for model_kind in ("fe", "modal"):
            for scheme in SCHEMES:
                dt, m, errors = largest_accurate_step(table, scheme, model_kind, reference, args.tolerance,
                                                      modal_frequency)
                if dt is None:
                    rows.append((scheme, model_kind, None, None, None, None, None, None))
                    continue
                _, history, wall = crossing(variant(table, scheme, model_kind, dt, modal_frequency), args.repeats)
                modes = m.system.beam.n_modes if model_kind == "modal" else None
                cg = float(np.mean(history.cg_iterations[1:])) if scheme not in EXPLICIT else None
                rows.append((scheme, model_kind, modes, dt, m.settings.steps, wall, errors, cg))
        base = next(r[5] for r in rows if r[0] == "newmark" and r[1] == "fe")
        print(f"  {'scheme':20s} {'bridge':12s} {'dt (s)':>10s} {'steps':>8s} {'wall (s)':>9s} {'× Newmark FE':>12s}"
              f"  {'err defl':>8s} {'err force':>9s}  CG it/step")
        for scheme, kind, modes, dt, steps, wall, errors, cg in rows:
            label = f"modal ({modes})" if kind == "modal" else "FE"
            if dt is None:
                print(f"  {scheme:20s} {label:12s} no step down to {LADDER_BOTTOM:g} s is within tolerance")
                continue
            print(f"  {scheme:20s} {label:12s} {dt:10.3g} {steps:8d} {wall:9.3f} {base / wall:11.2f}×"
                  f"  {errors[0]:8.1e} {errors[1]:9.1e}  {'' if cg is None else f'{cg:.2f}'}")


if __name__ == "__main__":
    main()
