"""Scenario tables for tests: the paper's 4.1 beam and small variations of it."""

from __future__ import annotations

import copy
from pathlib import Path

from tikwrc.config.model import Model, build
from tikwrc.config.scenario import scenario_from_dict

#: the shipped scenarios
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

#: the beam of the paper's section 4.1 (Yang & Wu): L = 25 m
BEAM_41 = dict(spans=[25.0], E=2.87e9, I=2.9, mass_per_length=2303.0, elements_per_span=40)
L41 = 25.0
EI41 = 2.87e9 * 2.9
M41 = 2303.0


def scenario_table(vehicles: list[dict], speed: float = 27.78, dt: float = 0.0045, duration: float | None = None,
                   bridge: dict | None = None, **sections) -> dict:
    """A raw scenario table on the 4.1 beam; ``sections`` replace whole tables (e.g. irregularity)."""
    table = dict(name="test", speed=speed, bridge=copy.deepcopy(bridge or BEAM_41), vehicles=copy.deepcopy(vehicles),
                 solver=dict(dt=dt))
    if duration is not None:
        table["solver"]["duration"] = duration
    for key, value in sections.items():
        if key == "solver":
            table["solver"].update(value)
        else:
            table[key] = value
    return table


def model_of(table: dict) -> Model:
    return build(scenario_from_dict(table))


TWO_MASS = dict(type="two_mass", wheel_mass=1000.0, body_mass=4000.0, suspension_stiffness=2e5,
                suspension_damping=1e3, contact_stiffness=1.595e6)
#: a vehicle of every kind, one dropped from a gap: separation included
MIXED = [
    dict(type="sprung_mass", position=0.0, mass=5750.0, contact_stiffness=1.595e6, initial_gap=0.004),
    dict(position=-5.0, **TWO_MASS),
    dict(type="moving_force", position=-10.0, force=20e3),
    dict(type="sprung_load", position=-12.0, force=30e3, contact_stiffness=1.595e6),
]
SINE = dict(kind="sines", amplitudes=[0.002], wavelengths=[2.5], phases=[0.3])


def observed_order(vehicles, channel, window=None, **table):
    """Slope of log(max error) against log(dt) as dt halves, against a run at dt/16 of the finest."""
    import numpy as np

    from tikwrc.output.runner import run

    dts = [0.004, 0.002, 0.001, 0.0005]
    fine_dt = dts[-1] / 16
    fine = getattr(run(model_of(scenario_table(vehicles, dt=fine_dt, **table))).history, channel)[:, 0]
    errors = []
    for dt in dts:
        h = run(model_of(scenario_table(vehicles, dt=dt, **table))).history
        keep = slice(None) if window is None else h.t < window
        coarse = getattr(h, channel)[:, 0]
        errors.append(np.max(np.abs(coarse - fine[::int(round(dt / fine_dt))])[keep]))
    return np.polyfit(np.log(dts), np.log(errors), 1)[0]


def mixed_model(bridge: dict | None = None, **solver) -> Model:
    """The vehicles of every kind on a sine, one dropped from a gap (separation included), on the
    4.1 beam or ``bridge``; ``solver`` keys added."""
    return model_of(scenario_table(MIXED, dt=0.002, duration=1.5, irregularity=SINE, solver=solver, bridge=bridge,
                                   output=dict(probes=[6.25, 20.0], wheels=[0, 1, 2, 3])))


def relative_difference(a, b) -> float:
    """``max |a − b| / max |b|``."""
    import numpy as np

    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def assert_pcg_matches_direct(model: Model, tolerance: float) -> None:
    """The Taichi PCG run and the scipy direct solve of ``model`` agree within ``tolerance``
    (relative) on displacements and contact forces, and separate at the same step, which they
    must do."""
    from tikwrc.solve.direct import simulate_direct
    from tikwrc.solve.driver import simulate

    pcg = simulate(model.system, model.settings, model.probes)[0]
    direct = simulate_direct(model.system, model.settings, model.probes)
    assert direct.first_separation_time is not None
    for name in ("displacement", "wheel_displacement", "wheel_force"):
        assert relative_difference(getattr(pcg, name), getattr(direct, name)) < tolerance, name
    assert pcg.first_separation_time == direct.first_separation_time


def pool_workers(pid: int) -> list[int]:
    """Pool worker processes of ``pid`` (spawned interpreters, not the resource tracker), from /proc."""
    import os

    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                parent = int(handle.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as handle:
                cmdline = handle.read()
        except OSError:
            continue
        if parent == pid and b"spawn_main" in cmdline:
            found.append(int(entry))
    return found


def train_over_three_spans(dt: float = 0.001, preconditioner: str = "sgs", duration: float = 2.2,
                           train: dict | None = None, solver: dict | None = None) -> Model:
    """A locomotive (two three-axle bogies) and two wagons — their wheels coupled through the
    sprung bodies — over three continuous 25 m spans on random FRA 5 rail; by default run until
    the train stands inside the bridge. ``train``, ``solver``: more keys of those tables."""
    table = scenario_table([], speed=30.0, dt=dt, duration=duration,
                           bridge=dict(spans=[25.0] * 3, continuous=True, E=3.5e10, I=4.2, mass_per_length=15000.0,
                                       elements_per_span=40, damping_ratio=0.01),
                           train=dict(name="freight", wagons=2, position=-1.0, **(train or {})),
                           track=dict(approach=50.0), irregularity=dict(kind="psd", psd="fra-5", seed=3),
                           output=dict(probes=[12.5, 37.5], wheels=[0, 5]),
                           solver=dict(preconditioner=preconditioner, **(solver or {})))
    return model_of(table)
