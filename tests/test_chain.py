"""The elimination chain (tikwrc.models.chain, tikwrc.kernels.chain): each vehicle's sprung
groups found and ordered, and the kernel's one-iteration step the exact solve of the step's
matrix — checked against that matrix assembled from the kernel's own arrays, and the crossing
against the direct reference."""

import numpy as np
import pytest
import scipy.sparse as sp
from helpers import model_of, scenario_table, train_over_three_spans

from tikwrc.kernels import layout as L
from tikwrc.models.chain import vehicle_chains
from tikwrc.solve.direct import simulate_direct
from tikwrc.solve.driver import simulate
from tikwrc.solve.packing import kernel_preconditioner


def _train(preconditioner: str = "chain", duration: float = 2.2):
    """test_solver's train over three spans, with the elimination chain."""
    return train_over_three_spans(preconditioner=preconditioner, duration=duration)


@pytest.fixture(scope="module")
def train():
    return _train()


def test_each_car_is_its_rear_bogie_its_body_and_its_front_bogie(train):
    system = train.system
    a0, a1, *_ = train.settings.newmark.constants(train.settings.dt)
    chains = vehicle_chains(system, a0, a1)
    assert not isinstance(chains, str)
    assert chains.n_groups == 3 * len(system.vehicles)
    names = [v.dof_names[d] for v in system.vehicles for d in range(v.n_dof)]  # by vehicle DOF
    order = [([names[d - system.n_beam] for d in dofs if d >= 0], tuple(axles), bool(following))
             for dofs, axles, following in zip(chains.dofs, chains.axles, chains.following)]
    # the last vehicle (the rear wagon) first, along +x: its rear bogie, its body, its front bogie
    assert order[0][0] == ["bogie 2 bounce", "bogie 2 pitch"] and order[0][2]
    assert order[1][0] == ["body bounce", "body pitch"] and order[1][1] == (-1, -1) and order[1][2]
    assert order[2][0] == ["bogie 1 bounce", "bogie 1 pitch"] and not order[2][2]
    # the locomotive's three-axle bogies (pitch does not touch the middle axle) are one group each
    assert order[-1][1][1] - order[-1][1][0] == 3 and order[-3][1][1] - order[-3][1][0] == 3
    assert all(len(set(range(*axles))) in (0, 2, 3) for _, axles, _ in order)
    assert np.all(chains.axle_group >= 0)  # every wheel eliminated into its bogie


def test_the_chain_is_refused_where_vehicles_move_apart(train):
    from tikwrc.models.motion import constant
    from tikwrc.models.system import couple

    system = train.system
    a0, a1, *_ = train.settings.newmark.constants(train.settings.dt)
    two = couple(system.bridge, system.vehicles[:2], [0.0, -30.0], speed=[constant(30.0), constant(20.0)])
    assert vehicle_chains(two, a0, a1) == "vehicles with motions of their own"


def _kernel_after(model):
    """The kernel run over the model's steps; its arrays."""
    from tikwrc.kernels.advance import NEWMARK, advance, pack_arguments
    from tikwrc.models.statics import initial_state
    from tikwrc.solve.driver import KernelArrays
    from tikwrc.solve.packing import build_arrays

    system, steps = model.system, model.settings.steps
    arrays = build_arrays(system, model.settings, model.probes, [system.profile], [initial_state(system)], chunk=steps)
    assert arrays["ipar"][L.IPAR_N_GROUPS] == 3 * len(system.vehicles)
    assert arrays["ipar"][L.IPAR_PRECOND] == L.PRECOND_CHAIN
    device = KernelArrays(arrays, "x64")
    advance(**pack_arguments(device.arrays), step0=0, n_steps=steps, spread=False, scheme=NEWMARK, modal=False,
            effects=False, linearised=False, defects=False, wide=0, chained=True)
    return device


def _step_matrix(device, system) -> sp.csc_matrix:
    """K̂ of the last contact pass, assembled from the kernel's arrays: the band, the vehicles'
    rows and each wheel in contact's spring ``kH b bᵀ``, ``b = [−N, +1]``."""
    nb, n = system.n_beam, system.n_dof
    band = device.read("bkm")[L.BAND_KHAT]
    rows, cols, values = [np.arange(nb)], [np.arange(nb)], [band[:, 0]]
    for k in (1, 2, 3):
        i = np.arange(k, nb)
        rows += [i, i - k]
        cols += [i - k, i]
        values += [band[k:, k], band[k:, k]]
    vptr, vcol, vval = device.read("vptr"), device.read("vcol"), device.read("vval")
    for r in range(system.n_vehicle_dof):
        span = slice(vptr[r], vptr[r + 1])
        rows.append(np.full(vptr[r + 1] - vptr[r], nb + r))
        cols.append(vcol[span])
        values.append(vval[span, L.VV_KHAT])
    axs, axw, axf, axi, edof = (device.read("axs")[0], device.read("axw")[0], device.read("axf"), device.read("axi"),
                                device.read("edof"))
    for w in range(system.n_axles):
        dof = axi[w, L.AXI_DOF]
        if dof >= 0 and axs[w, L.AXS_STATUS] == 1:
            b = np.zeros(n)
            b[dof] = 1.0
            if axs[w, L.AXS_ELEM] >= 0:
                b[edof[axs[w, L.AXS_ELEM]]] -= axw[w, :4]
            touched = np.flatnonzero(b)
            r, c = np.meshgrid(touched, touched, indexing="ij")
            rows.append(r.ravel())
            cols.append(c.ravel())
            values.append((axf[w, L.AXF_KH] * np.outer(b[touched], b[touched])).ravel())
    return sp.csc_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


@pytest.mark.parametrize("duration, where", [(0.5, "entering"), (2.2, "on the bridge"), (3.4, "leaving")])
def test_the_step_solves_its_matrix_exactly(duration, where):
    """The last step's solve z = K̂⁻¹ r (``z`` as the kernel leaves it, ``r`` its right-hand
    side) against K̂ from the kernel's own arrays: its residual at round-off (measured 1.6e-16
    … 8.9e-16 of r) — the locomotive's rear bogie still on the approach, the train on the bridge,
    the front wagon past its end; and only the rows under the train refactorised."""
    model = _train(duration=duration)
    system = model.system
    device = _kernel_after(model)
    z, r = device.read("z")[0], device.read("r")[0]
    residual = _step_matrix(device, system) @ z - r
    assert np.abs(residual).max() <= 1e-12 * np.abs(r).max(), where
    x = system.axle_positions(duration)
    on = (x >= 0.0) & (x <= system.bridge.length)
    assert 0 < on.sum() < system.n_axles if where != "on the bridge" else on.all()
    if where == "on the bridge":
        nb = system.n_beam
        assert device.read("bst")[0, L.BST_FACTOR_FROM] > 0 and device.read("bst")[0, L.BST_FACTOR_TO] < nb - 1


def _assert_steps_as_the_direct_solve(model) -> None:
    """One iteration every contact pass, the passes and the histories the direct reference's
    (midspans, wheels, forces to 1e-8 of their largest)."""
    history = simulate(model.system, model.settings, model.probes)[0]
    direct = simulate_direct(model.system, model.settings, model.probes)
    assert history.preconditioner == "chain" and direct.preconditioner is None  # what the summaries say
    assert np.all(history.cg_iterations[1:] == history.contact_passes[1:]) and not history.cg_unconverged.any()
    assert np.array_equal(history.contact_passes, direct.contact_passes)
    for name in ("displacement", "wheel_displacement", "wheel_force"):
        worst = np.max(np.abs(getattr(history, name) - getattr(direct, name))) / np.abs(getattr(direct, name)).max()
        assert worst <= 1e-8, name


def test_a_train_steps_as_the_direct_solve_in_one_iteration(train):
    """Every contact pass one iteration, the crossing the direct reference's (measured: midspans
    3.1e-11, wheels 2.6e-12, forces 8.4e-12 — the iterated split's 2e-10, 1.7e-11, 1.5e-9)."""
    _assert_steps_as_the_direct_solve(train)


def test_the_iterated_split_is_kept_where_the_chain_does_not_hold():
    """A modal bridge: the kernel keeps block Gauss–Seidel (its code in ipar, no groups)."""
    from tikwrc.models.statics import initial_state
    from tikwrc.solve.packing import build_arrays

    modal = model_of(dict(scenario_table([], speed=30.0, dt=0.001, duration=0.1,
                                         bridge=dict(spans=[25.0], E=3.5e10, I=4.2, mass_per_length=15000.0,
                                                     elements_per_span=40, model="modal", modes=8),
                                         train=dict(name="freight", wagons=1, position=-1.0),
                                         track=dict(approach=50.0))))
    system = modal.system
    arrays = build_arrays(system, modal.settings, modal.probes, [system.profile], [initial_state(system)], chunk=2)
    assert arrays["ipar"][L.IPAR_N_GROUPS] == 0 and arrays["ipar"][L.IPAR_PRECOND] == L.PRECOND_SGS
    assert kernel_preconditioner(arrays, modal.settings) == "sgs"  # the summary says so


@pytest.mark.parametrize("train_keys, solver_keys", [({}, dict(scheme="hht", alpha=-0.1)),
                                                     (dict(contact_law="hertz", wheel_radius=0.46), {})],
                         ids=["hht", "hertz"])
def test_the_chain_steps_as_the_direct_solve_under_hht_and_hertz(train_keys, solver_keys):
    """HHT-α's scaled mass and a Hertz law's Newton passes (each pass refactorised with the
    laws' tangents) through the same exact solve: one iteration a pass, the direct reference's
    crossing (measured over 1.5 s: HHT-α 2.5e-10, 2.5e-11, 2.2e-11; Hertz 3e-11, 3.3e-12, 1.3e-11,
    the split's 7.6e-10, 1e-10, 7.9e-9)."""
    _assert_steps_as_the_direct_solve(train_over_three_spans(preconditioner="chain", duration=1.5, train=train_keys,
                                                             solver=solver_keys))


def test_the_summary_says_what_the_kernel_ran():
    """summary.json's ``preconditioner``, carried by the kernel's history from its own arrays:
    the chain on a train; none for the direct reference."""
    from tikwrc.output.runner import run

    short = _train(duration=0.05)
    assert run(short).summary["preconditioner"] == "chain"
    assert run(short, solver="direct").summary["preconditioner"] is None
