"""The paper's 3D case (issue 15 item 6): the shipped ``boyne_viaduct`` scenario, its commands
and the refusals of a frame scenario's bad keys."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import SCENARIOS

from tikwrc.cli import main
from tikwrc.config.frame_model import build_frame_model
from tikwrc.config.frame_scenario import frame_scenario_from_dict, load_any_model, load_any_scenario
from tikwrc.config.scenario import ScenarioError, load_scenario_data
from tikwrc.output.frame_outputs import run_frame

SMOOTH = ("irregularity.left.amplitudes=[0.0]", "irregularity.right.amplitudes=[0.0]")


def _run(*overrides: str):
    model = load_any_model(SCENARIOS / "boyne_viaduct.toml", ("solver.dt=0.005",) + overrides)
    return model, run_frame(model)


@pytest.fixture(scope="module")
def irregular():
    return _run()


def test_the_boyne_crossing_lies_in_the_papers_figure_frames(irregular):
    """§4.3 at dt = 5 ms (these peaks agree with runs at 2, 1 and 0.5 ms to 0.02 mm): the midspan
    deflection (Fig. 25, 0 … −35 mm; measured −32.5 mm) and the front wheel on rail A (Fig. 26,
    +10 … −80 mm; measured −33.1 … +9.9 mm) inside the paper's frames; the locomotive rolls
    (±0.011 rad) and sways −20.3 … +21.1 mm (Fig. 28's frame is ±20 mm). The front wheel's
    contact force on the bridge does not converge in dt (70–167 kN at 5 ms, 63–171 at 2, 40–165
    at 1, 52–174 kN at 0.5 ms, against Fig. 27's 50 … 170 kN frame): its extremes are the
    wheel's ringing on the stringers, which bend between the cross girders; the README says so."""
    model, result = irregular
    frame, system, h = model.frame, model.system, result.history
    assert frame.n_dof == 714 and result.summary["bridge_model"] == "frame"
    midspan = h.u[:, frame.free_index()[6 * model.probes[0] + 1]]
    assert -0.035 < midspan.min() < -0.030 and midspan.max() < 0.001
    wheel = h.u[:, system.wheel_dof[0]]
    assert -0.080 < wheel.min() and wheel.max() < 0.010
    first = system.vehicle_first[0]
    names = system.vehicles[0].dof_names
    roll = h.u[:, first + names.index("body roll")]
    assert 0.005 < np.max(np.abs(roll)) < 0.02


def test_the_boyne_crossing_on_smooth_rails_never_rolls():
    """The same run on smooth rails: the span is symmetric about its centre plane, the train
    too, and no body rolls or sways (|roll|, |lateral| < 1e-12; measured 1e-15)."""
    model, result = _run(*SMOOTH)
    h, system = result.history, model.system
    for first, vehicle in zip(system.vehicle_first, system.vehicles):
        for name in ("body roll", "body lateral"):
            assert np.max(np.abs(h.u[:, first + vehicle.dof_names.index(name)])) < 1e-12


def test_the_commands_take_a_frame_scenario(tmp_path):
    """validate, modes and run on the shipped scenario: the modes labelled by their motion, the
    outputs written with the 3D columns."""
    runner = CliRunner()
    result = runner.invoke(main, ["validate", "boyne_viaduct"])
    assert result.exit_code == 0, result.output
    assert "3.140 (vertical)" in result.output and "774" in result.output
    result = runner.invoke(main, ["modes", "boyne_viaduct", "--count", "6", "--out", str(tmp_path / "modes")])
    assert result.exit_code == 0, result.output
    assert "lateral" in result.output and "torsional" in result.output
    assert (tmp_path / "modes" / "mode_shapes.png").stat().st_size > 10_000
    rows = np.genfromtxt(tmp_path / "modes" / "modes.csv", delimiter=",", names=True)
    assert rows["frequency_hz"][2] == pytest.approx(3.14, rel=5e-3)
    out = tmp_path / "run"
    result = runner.invoke(main, ["run", "boyne_viaduct", "--out", str(out), "--set", "solver.dt=0.01", "--set",
                                  "solver.duration=1.0", "--set", "output.probes=[221, [40.385, 10.0, -2.75]]"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 100 and summary["bridge_model"] == "frame"
    header = (out / "history.csv").read_text().splitlines()[0].split(",")
    for column in ("node221_uy", "node16_uy", "wheel0l_force", "wheel0r_lateral_force", "vehicle0_body_roll", "vehicle1_body_lateral"):
        assert column in header
    assert (out / "history.png").exists()
    result = runner.invoke(main, ["check", "boyne_viaduct", "--max-speed", "200", "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "3D crossing" in result.output


@pytest.mark.parametrize("override, words", [
    ('vehicles=[{type = "two_mass", position = 0.0, wheel_mass = 1.0, body_mass = 1.0, suspension_stiffness = 1.0, '
     'suspension_damping = 0.0, contact_stiffness = 1.0}]', 'vehicles.0.type: a frame bridge .* carries cars'),
    ('solver.preconditioner="jacobi"', "solver.preconditioner: the 3D kernel's preconditioner is the contact springs' own"),
    ('bridge.path="nowhere.toml"', "bridge.path: no such file"),
    ('bridge.spans=[10.0]', "bridge.spans: not a key of a frame bridge"),
    ('output.probes=[999]', r"output.probes\[0\]: no node 999"),
    ('output.probes=[[40.0, 0.0, -0.8]]', r"output.probes\[0\]: no node within 0.01 m of \[40.0, 0.0, -0.8\]: the "
                                          r"nearest is node 221, 0.385 m away"),
    ('solver.scheme="zhai"', "solver.scheme: the 3D crossing steps with Newmark's average acceleration"),
    ('solver.dt=5e-6', r"solver.duration: the 3D run keeps every DOF at every step: 1,340,001 steps × 774 DOFs would "
                       r"take 7.7 GiB"),
    ('irregularity.left.kind="psd"', "irregularity.left.psd: give one of psd"),
    ('acceleration=1.0', "acceleration: the 3D crossing runs at constant speed"),
])
def test_bad_frame_scenarios_are_refused_naming_the_key(override, words):
    with pytest.raises(ScenarioError, match=words):
        scenario = load_any_scenario(SCENARIOS / "boyne_viaduct.toml", (override,))
        build_frame_model(scenario)  # type: ignore[arg-type]


def test_the_python_api_runs_a_frame_scenario():
    """``tikwrc.run`` on the Boyne scenario gives the 3D result, its columns history.csv's."""
    import tikwrc

    result = tikwrc.run("boyne_viaduct", {"solver.dt": 0.01, "solver.duration": 0.5})
    assert result.summary["steps"] == 50 and result.summary["bridge_model"] == "frame"
    columns = result.columns
    assert len(columns["t"]) == 51 and "wheel0l_force" in columns
    assert columns["wheel0l_force"][0] == pytest.approx(result.history.contact_force[0, 0])


def test_the_deck_twist_is_the_change_of_cant_over_three_metres(irregular):
    """On the Boyne frame, the left rail line lowered by a x (L − x) (its nodes' uy and rz; the
    supported ends stay), the right one still: the deck twist is the largest change of that cant
    over 3 m along the rails (every 0.5 m), times 1.435 m / the rails' 1.6 m (EN 1990 A2.4.4.2.2's
    twist on the standard gauge; 1e-12: the Hermite rail interpolates a quadratic exactly)."""
    from tikwrc.output.frame_outputs import deck_twist

    model, _ = irregular
    frame = model.frame
    a, length = 1e-6, model.length
    u = np.zeros((1, model.system.n_dof))
    index = frame.free_index()
    for node in frame.rail_lines[0].nodes:
        x = frame.coordinates[node, 0]
        for dof, value in ((1, -a * x * (length - x)), (5, -a * (length - 2 * x))):
            if index[6 * node + dof] >= 0:
                u[0, index[6 * node + dof]] = value
    grid = np.arange(0.0, length - 3.0 + 1e-9, 0.5)

    def cant(x):
        return -a * x * (length - x)

    expected = np.max(np.abs(cant(grid + 3.0) - cant(grid))) * 1.435 / 1.6
    assert deck_twist(model, u)[0] == pytest.approx(expected, rel=1e-12)


def test_the_truss_under_the_train_at_rest_is_the_frames_static_solve(irregular):
    """The train standing on the Boyne truss (static state at t = 2.5 s): the frame's part of the
    coupled static solve equals the frame's own static solve (tikwrc.models.frame) under the
    wheels' contact forces spread on the rail lines by their shape functions (1e-8)."""
    from tikwrc.solve.frame_direct import _forces, static_state

    model, _ = irregular
    system, frame = model.system, model.frame
    u, status = static_state(system, 2.5)
    vertical, lateral = _forces(system, u, system.contact_rows(2.5), status)
    loads = np.zeros(6 * frame.n_nodes)
    x = system.wheel_positions(2.5)
    for side, line in enumerate(frame.rail_lines):
        wheels = np.flatnonzero(system.wheel_side == side)
        dofs, w_vertical, w_lateral = frame.rail_coupling(line, x[wheels])
        np.add.at(loads, dofs, -vertical[wheels, None] * w_vertical + lateral[wheels, None] * w_lateral)
    alone = frame.static_solution(loads.reshape(-1, 6)).reshape(-1)[frame.free]
    bridge = u[:system.n_bridge]
    assert np.max(np.abs(alone - bridge)) <= 1e-8 * np.max(np.abs(bridge))


def test_a_cross_level_splits_the_one_profile_between_the_rails():
    """``[irregularity]`` none and ``[irregularity.cross_level]`` 20 mm sin(2πx/40): the rails are
    the shipped scenario's ±10 mm out of phase, to round-off (f ± c/2)."""
    shipped = load_any_model(SCENARIOS / "boyne_viaduct.toml")
    data, source = load_scenario_data(SCENARIOS / "boyne_viaduct.toml")
    data["irregularity"] = {"kind": "none", "cross_level": {"kind": "sines", "amplitudes": [0.02],
                                                           "wavelengths": [40.0]}}
    split = build_frame_model(frame_scenario_from_dict(data, source))
    x = np.linspace(-20.0, 120.0, 301)
    for side in (0, 1):
        np.testing.assert_allclose(split.system.profiles[side](x), shipped.system.profiles[side](x), atol=1e-15)
    data["irregularity"] = {"left": {"kind": "none"}, "right": {"kind": "none"},
                            "cross_level": {"kind": "none"}}
    with pytest.raises(ScenarioError, match="irregularity.cross_level: a cross level splits"):
        frame_scenario_from_dict(data, source)


def test_the_papers_500_steps_run_with_hht_alpha():
    """The paper's own step, 13.4 ms (500 steps over 6.7 s): Newmark's average acceleration
    diverges once a wheel leaves the rail (the guard stops it, a displacement past its bound);
    HHT-α (α = −0.1) damps the contact's ringing and runs: the midspan peak within 0.1 mm of the
    converged −32.50 mm (measured −32.50), and the front wheel's contact force on the bridge
    inside Fig. 27's 50 … 170 kN frame (measured 78 … 154 kN)."""
    model, result = _run("solver.dt=0.0134")
    assert result.history.divergence is not None and "displacement reached" in result.history.divergence
    model, result = _run("solver.dt=0.0134", 'solver.scheme="hht"', "solver.alpha=-0.1")
    h = result.history
    assert h.divergence is None and len(h.t) == 501
    midspan = h.u[:, model.frame.free_index()[6 * model.probes[0] + 1]]
    assert midspan.min() == pytest.approx(-0.03250, abs=1e-4)
    on = (h.x[:, 0] >= model.start) & (h.x[:, 0] <= model.start + model.length)
    assert 50e3 < h.contact_force[on, 0].min() and h.contact_force[on, 0].max() < 170e3


def test_a_speed_sweep_of_the_3d_crossing_is_its_runs(tmp_path):
    """``tikwrc sweep`` on the frame scenario (HHT-α −0.1 at 10 ms, two speeds, two workers):
    each row is the single run at its speed (the same numbers to the bit), the table resumes
    without running again, and the plot is written."""
    overrides = ("solver.dt=0.01", 'solver.scheme="hht"', "solver.alpha=-0.1")
    args = ["sweep", "boyne_viaduct", "--speed", "18:22:4", "--workers", "2", "--out", str(tmp_path)]
    for o in overrides:
        args += ["--set", o]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    table = (tmp_path / "sweep.csv").read_text()
    rows = np.genfromtxt(tmp_path / "sweep.csv", delimiter=",", names=True)
    for row in rows:
        data, source = load_scenario_data(SCENARIOS / "boyne_viaduct.toml", overrides + (f"speed={float(row['speed'])!r}",))
        scenario = frame_scenario_from_dict(data, source, overrides)
        # each speed until its last axle leaves the bridge, as a sweep runs it
        scenario = dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, duration=None))
        summary = run_frame(build_frame_model(scenario)).summary
        assert row["midspan_displacement_min"] == summary["probes"][0]["uy_min"]
        assert row["contact_force_max"] == summary["contact_force_max"]
        assert row["steps"] == summary["steps"]
    assert (tmp_path / "sweep.png").exists()
    result = CliRunner().invoke(main, args + ["--resume"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "sweep.csv").read_text() == table


def test_the_python_api_sweeps_a_frame_scenario(tmp_path):
    """``tikwrc.sweep`` on the Boyne scenario: sweep.csv's 3D columns, one row per speed."""
    import tikwrc

    table = tikwrc.sweep("boyne_viaduct", [20.0], tmp_path, {"solver.dt": 0.01, "solver.scheme": "hht",
                                                              "solver.alpha": -0.1})
    assert list(table["speed"]) == [20.0] and table["midspan_displacement_min"][0] < -0.03
    assert "body_roll_max_abs" in table
