"""One step of the flagship (bench_long_train.py's case) split by pass: each of the step's
passes run alone, many times, in a kernel of its own on the state reached after ``--warm``
steps of the crossing (by default 55 s in: the whole train on the bridge).

    python scripts/profile_step.py [--warm 55000] [--repeats 400] [--preconditioner chain]

With ``--preconditioner sgs`` the step is the iterated split's (two CG iterations a step); by
default the elimination chain's exact solve (one). Prints each pass's median time (over ``--rounds`` timings of ``--repeats`` calls), the passes
per step (from the CG iterations and contact passes of the warm-up), their sum, and the whole
step timed the same way, so that the parts can be checked against the whole; then the parts of
those passes timed alone (the factorisation over every row, as a step whose wheels span the
bridge refactorises it). The machine's speed drifts: compare figures of one run.
"""


import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import taichi as ti

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_long_train import flagship_table  # noqa: E402

from tikwrc import runtime  # noqa: E402
from tikwrc.config.model import build  # noqa: E402
from tikwrc.config.scenario import scenario_from_dict  # noqa: E402
from tikwrc.kernels import cg, chain, contact, newmark  # noqa: E402
from tikwrc.kernels import layout as L  # noqa: E402
from tikwrc.kernels.advance import NEWMARK, PACKS, advance, namespace, pack_arguments  # noqa: E402
from tikwrc.kernels.layout import IPAR_NB  # noqa: E402
from tikwrc.models.statics import initial_state  # noqa: E402
from tikwrc.solve.driver import KernelArrays  # noqa: E402
from tikwrc.solve.packing import build_arrays  # noqa: E402

ModelPack, VehiclesPack, AxlesPack, RailPack, StatePack, WorkPack, HistoryPack = PACKS.values()

#: the passes timed, by name, in the order of a step
PASSES = ("locate", "predictor", "contact residual", "factor+forward+backward", "forward+backward",
          "direction+operator", "iterate+residual update", "contact status", "final update", "record")
#: the passes of the elimination chain's step (its solve in four parts)
CHAIN_PASSES = ("locate", "predictor", "contact residual", "wheels eliminated", "factor + forward",
                "backward (+ iterate)", "wheels back-substituted", "contact status", "final update", "record")
#: the codes of :func:`one_pass` that time them
CHAIN_CODES = (0, 1, 2, 18, 19, 20, 21, 7, 8, 9)
#: parts of those passes, timed alone
COMPONENTS = ("band product (bridge rows)", "vehicle product", "contact operator", "precondition: vehicles first",
              "factor + forward (all rows)", "forward sweep", "backward sweep", "precondition: vehicles after")


@ti.func
def one_pass(S: ti.template(), b, which: ti.template(), t):
    if ti.static(which == 0):
        contact.locate_axles(S, b, t)
        if ti.static(S.chained):
            chain.chain_windows(S, b, t)
        contact.prepare_contacts(S, b)
    elif ti.static(which == 1):
        newmark.predictor_residual(S, b, False)
    elif ti.static(which == 2):
        contact.wheel_pivots(S, b)
        newmark.contact_residual(S, b, True, 0.0, 0.0)
    elif ti.static(which == 3):
        cg.precondition(S, b, True)
    elif ti.static(which == 4):
        cg.precondition(S, b, False)
    elif ti.static(which == 5):
        cg.direction_and_operator(S, b, 0.5, False)
    elif ti.static(which == 6):  # a step too short to move the state
        cg.take_step(S, b, 1e-30, False)
    elif ti.static(which == 7):
        contact.update_contact_status(S, b, S.x)
    elif ti.static(which == 8):
        contact.contact_forces(S, b)
        newmark.update_state(S, b)
    elif ti.static(which == 9):
        newmark.record(S, b, 0, t, 2, 1, 0, 0)
    elif ti.static(which == 10):  # the components of the passes above
        cg.narrow_direction_and_operator(S, b, 0.5, False)
    elif ti.static(which == 11):
        cg.vehicle_product(S, b, S.p, S.q)
    elif ti.static(which == 12):
        contact.add_contact_operator(S, b, S.p, S.q)
    elif ti.static(which == 13):
        cg.precondition_before(S, b, S.r, S.z)
    elif ti.static(which == 14):
        cg.narrow_factor_and_forward(S, b, S.z, 0, S.ipar[IPAR_NB] - 1)  # every row
    elif ti.static(which == 15):
        cg.forward(S, b, S.z)
    elif ti.static(which == 16):
        cg.backward(S, b, S.r, S.z)
    elif ti.static(which == 17):
        cg.precondition_after(S, b, S.r, S.z)
    elif ti.static(which == 18):  # the elimination chain's solve, part by part
        chain.chain_before(S, b, S.r, S.z)
    elif ti.static(which == 19):
        chain.chain_factor_and_forward(S, b, S.z)
    elif ti.static(which == 20):  # on scratch: the backward sweep adds to the iterate
        chain.chain_backward(S, b, S.t)
    elif ti.static(which == 21):
        chain.chain_after(S, b, S.t)


@ti.kernel
def repeat(model: ModelPack, vehicles: VehiclesPack, axles: AxlesPack, rail: RailPack, state: StatePack,
           work: WorkPack, history: HistoryPack, which: ti.template(), repeats: ti.i32, t: ti.f64,
           chained: ti.template()):
    for b in range(1):  # as in advance: the sample the parallel loop's index
        S = ti.static(namespace((model, vehicles, axles, rail, state, work, history), False, False, False, False, 0,
                                chained))
        for _k in range(repeats):
            one_pass(S, b, which, t)


def median_seconds(call, repeats: int, rounds: int) -> float:
    call(1)
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        call(repeats)
        times.append((time.perf_counter() - started) / repeats)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warm", type=int, default=55000)
    parser.add_argument("--repeats", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--preconditioner", choices=("chain", "sgs"), default="chain")
    args = parser.parse_args()
    runtime.init("cpu")
    model = build(scenario_from_dict(flagship_table()))
    system = model.system
    settings = dataclasses.replace(model.settings, steps=args.warm, preconditioner=args.preconditioner)
    profiles = [system.profile]
    arrays = build_arrays(system, settings, model.probes, profiles, [initial_state(system)], chunk=max(args.warm, 200))
    device = KernelArrays(arrays, "x64")
    packs = pack_arguments(device.arrays)
    chained = bool(arrays["ipar"][L.IPAR_N_GROUPS] > 0)
    launch = dict(spread=False, scheme=NEWMARK, modal=False, effects=False, linearised=False, defects=False, wide=0,
                  chained=chained)
    advance(**packs, step0=0, n_steps=args.warm, **launch)
    hist = device.read("hist")[0, :args.warm].copy()
    stats = L.history_columns(*model.probes.counts())
    iterations = float(np.mean(hist[:, stats["cg_iterations"]]))
    passes = float(np.mean(hist[:, stats["contact_passes"]]))
    t = args.warm * settings.dt
    print(f"flagship: {system.n_dof} DOFs ({system.n_beam} bridge), {system.n_axles} axles; after {args.warm} "
          f"steps: {iterations:.2f} CG iterations and {passes:.2f} contact passes per step")

    clock = [args.warm]

    def whole(n):  # the crossing goes on from where it stands
        advance(**packs, step0=clock[0], n_steps=n, **launch)
        clock[0] += n

    before = median_seconds(whole, 200, args.rounds)
    # the passes run on this state; Newmark's update, repeated, moves it: put it back afterwards
    state = {name: device.read(name).copy() for name in ("u", "v", "a")}
    print(f"whole step before the passes: {1e6 * before:.1f} us")
    per_step = {"locate": 1, "predictor": 1, "contact residual": passes, "factor+forward+backward": passes,
                "forward+backward": iterations - passes, "direction+operator": iterations,
                "iterate+residual update": iterations, "contact status": passes, "final update": 1, "record": 1}
    per_step.update({name: passes for name in CHAIN_PASSES[3:7]})
    names, codes = (CHAIN_PASSES, CHAIN_CODES) if chained else (PASSES, range(len(PASSES)))
    total = 0.0
    print(f"{'pass':<26}{'us per call':>12}{'per step':>10}{'us per step':>13}")
    for which, name in zip(codes, names):
        seconds = median_seconds(lambda n, w=which: repeat(**packs, which=w, repeats=n, t=t, chained=chained),
                                 args.repeats, args.rounds)
        share = per_step[name] * seconds
        total += share
        print(f"{name:<26}{1e6 * seconds:>12.1f}{per_step[name]:>10.2f}{1e6 * share:>13.1f}")
    for name, values in state.items():
        device.write(name, values)
    step = median_seconds(whole, 200, args.rounds)
    print(f"{'sum of the passes':<48}{1e6 * total:>13.1f}")
    print(f"{'the whole step (advance)':<48}{1e6 * step:>13.1f}")
    if chained:  # the split's components are not the chain's
        return
    print(f"components{'':<16}{'us per call':>12}")
    for which, name in enumerate(COMPONENTS, start=len(PASSES)):
        seconds = median_seconds(lambda n, w=which: repeat(**packs, which=w, repeats=n, t=t, chained=chained),
                                 args.repeats, args.rounds)
        print(f"  {name:<24}{1e6 * seconds:>12.1f}")


if __name__ == "__main__":
    main()
