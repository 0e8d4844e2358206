"""The 3D crossing on the Taichi kernel (issue 15 item 5: tikwrc.kernels.frame3d,
tikwrc.solve.frame_kernels) against scipy's direct solve of the same steps
(tikwrc.solve.frame_direct): every DOF at every step, the contact statuses, passes and forces,
and PCG's iterations; its preconditioner's table against a dense inverse."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from test_crossing3d import _wheelset, girder

from tikwrc.config.frame_scenario import load_any_model
from tikwrc.models.crossing3d import FrameCrossing
from tikwrc.solve.frame_direct import simulate_frame_direct, step_matrix
from tikwrc.solve.frame_kernels import PcgSettings, coupling_dofs, influence_table, simulate_frame_kernels

#: the issue's bound: PCG's u against the direct solve's, relative to the step's largest |u|
BOUND = 1e-8


@pytest.fixture(scope="module")
def boyne():
    """The Boyne case (representative truss, locomotive and carriage, rails out of phase)."""
    return load_any_model("scenarios/boyne_viaduct.toml", ())


def _relative(kernel, direct) -> float:
    """The largest difference of u over the steps, each relative to the step's largest |u|."""
    return float(np.max(np.max(np.abs(kernel.u - direct.u), axis=1) / np.max(np.abs(direct.u), axis=1)))


def _same_contacts(kernel, direct) -> None:
    assert np.array_equal(kernel.in_contact, direct.in_contact)
    assert np.array_equal(kernel.passes, direct.passes)
    assert np.array_equal(kernel.unsettled, direct.unsettled)
    scale = np.max(np.abs(direct.contact_force))
    assert np.max(np.abs(kernel.contact_force - direct.contact_force)) <= BOUND * scale
    assert np.max(np.abs(kernel.lateral_force - direct.lateral_force)) <= BOUND * scale


@pytest.mark.parametrize("alpha", [0.0, -0.1])
def test_the_kernel_steps_the_boyne_case_as_the_direct_solve(boyne, alpha):
    """0.4 s of the Boyne case (200 steps of 2 ms, the train entering the truss), by Newmark
    and by HHT-α (α = −0.1): u equals the direct solve's to 1e-8 of the step's largest |u|
    at every step (measured ≤ 4e-12), the contact statuses, passes and forces too; the
    preconditioner holds the whole truss (the exact capacitance), so PCG takes one iteration a
    step."""
    steps = 200
    kernel, setup = simulate_frame_kernels(boyne.system, boyne.dt, steps, alpha=alpha)
    direct = simulate_frame_direct(boyne.system, boyne.dt, steps, alpha=alpha)
    assert _relative(kernel, direct) <= BOUND
    _same_contacts(kernel, direct)
    assert not np.isfinite(setup.window) and setup.band == 2 * boyne.system.n_wheels - 1
    assert np.all(kernel.iterations[1:] == 1)


def test_a_local_preconditioner_leaves_the_far_coupling_to_pcg(boyne):
    """The same case with the preconditioner coupling only springs within 3 m of each other (a
    bogie's wheels): PCG then takes more than one iteration a step (measured 3), and u still
    equals the direct solve's to 1e-8 at every step."""
    steps = 100
    kernel, setup = simulate_frame_kernels(boyne.system, boyne.dt, steps, settings=PcgSettings(window=3.0))
    direct = simulate_frame_direct(boyne.system, boyne.dt, steps)
    assert setup.window == 3.0 and setup.band < 2 * boyne.system.n_wheels - 1
    assert _relative(kernel, direct) <= BOUND
    _same_contacts(kernel, direct)
    assert kernel.iterations[1:].min() >= 2 and kernel.iterations.max() <= 12


def test_a_wheel_that_leaves_the_frame_lands_as_in_the_direct_solve():
    """A 1.5 t wheelset at 10 m/s flies off a 1 mm step down the left rail onto a flexible
    girder (the step at x = 3 m of its 10 m, the left rail also 1 mm to the left): the kernel's
    run has the same contact statuses at every step (the left wheel off for over 100 steps, its
    lateral spring slack; the right one bounces too on the soft girder), the same passes and
    unsettled steps, and u and the forces of the direct solve to 1e-8."""
    mass, kh, speed, dt, step_x, depth = 1500.0, 1e9, 10.0, 2e-5, 3.0, 1e-3
    frame = girder(10.0, 10, 3.0e10, 0.02, 2000.0)
    system = FrameCrossing(frame, (_wheelset(mass, kh),), np.array([2.9]), speed,
                           profiles=(lambda x: np.where(np.asarray(x) < step_x, 0.0, -depth),
                                     lambda x: np.zeros(np.shape(x))),
                           alignments=(lambda x: np.full(np.shape(x), -1e-3), lambda x: np.zeros(np.shape(x))))
    steps = int(round(0.03 / dt))
    kernel, _ = simulate_frame_kernels(system, dt, steps)
    direct = simulate_frame_direct(system, dt, steps)
    off = ~direct.in_contact[:, 0]
    assert off.sum() > 100
    assert _relative(kernel, direct) <= BOUND
    _same_contacts(kernel, direct)
    assert np.all(kernel.lateral_force[off, 0] == 0.0)


def test_the_whole_truss_table_is_the_inverse_of_the_step_matrix(boyne):
    """The preconditioner's table over the Boyne truss (81 m: one cut holds it whole) equals
    the dense inverse of the step's constant matrix A = a0 M + K + a1 C between the DOFs the
    springs touch, to 1e-10 of its largest entry; a vehicle's block is its own inverse."""
    base = step_matrix(boyne.system, boyne.dt, 0.0).tocsc()
    dofs, x, block = coupling_dofs(boyne.system)
    table = influence_table(boyne.system, base, dofs, x, block, float("inf")).toarray()
    inverse = np.linalg.inv(base.toarray())[np.ix_(dofs, dofs)]
    inverse[block[:, None] != block[None, :]] = 0.0  # A is block diagonal: no frame–vehicle terms
    assert np.max(np.abs(table - inverse)) <= 1e-10 * np.max(np.abs(inverse))


def test_the_boyne_run_reports_the_kernels_iterations(tmp_path):
    """``tikwrc.run`` of the Boyne case on the kernel (the default solver) writes PCG's
    iterations a step and the preconditioner into summary.json; ``solver="direct"`` runs the
    reference, with none, and the same peaks to 1e-8."""
    import tikwrc

    brief = {"solver.duration": 0.4}
    kernel = tikwrc.run("scenarios/boyne_viaduct.toml", brief, out=tmp_path / "cg")
    direct = tikwrc.run("scenarios/boyne_viaduct.toml", brief, solver="direct")
    written = json.loads((tmp_path / "cg" / "summary.json").read_text())
    assert written["solver"] == "cg" and written["pcg_iterations_mean"] == 1.0 and written["pcg_iterations_max"] == 1
    assert written["kernel"]["preconditioner_window"] is None and written["kernel"]["seconds_per_step"] > 0.0
    assert direct.summary["solver"] == "direct" and direct.summary["pcg_iterations_mean"] is None
    for key in ("contact_force_min", "contact_force_max", "lateral_force_max"):
        assert kernel.summary[key] == pytest.approx(direct.summary[key], rel=BOUND)
    assert kernel.summary["probes"][0]["uy_min"] == pytest.approx(direct.summary["probes"][0]["uy_min"], rel=BOUND)


def test_a_singular_constant_part_is_refused_before_the_run(boyne):
    """A step matrix that is not positive definite (a negative mass) is refused with a clear
    error before any step, not a kernel's NaNs."""
    from tikwrc.solve.frame_direct import FrameSolveError
    from tikwrc.solve.frame_kernels import factor_arrays

    m, k, _ = boyne.system.matrices()
    base = (k - 1e9 * m).tocsc()
    factor = spla.splu(base, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    with pytest.raises(FrameSolveError, match="not symmetric positive definite"):
        factor_arrays(factor)
