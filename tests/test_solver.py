"""The PCG time stepper against the scipy direct solver, and Newmark's own properties."""

import numpy as np
import pytest
from helpers import EI41, L41, MIXED, SINE, TWO_MASS, model_of, observed_order, scenario_table, train_over_three_spans

from tikwrc.config.model import Model
from tikwrc.models.reference import static_midspan_deflection
from tikwrc.output.runner import run
from tikwrc.solve.direct import simulate_direct
from tikwrc.solve.driver import simulate


def _channels(h):
    """The solution (displacements, contact forces) and the accelerations of DOFs with mass.

    Wheel 3 is the massless sprung load: its acceleration enters no equation of motion and
    follows Newmark's marginally stable kinematic recurrence, so it is compared apart.
    """
    return {"deflection": h.displacement, "deck acceleration": h.acceleration,
            "wheel displacement": h.wheel_displacement, "wheel acceleration": h.wheel_acceleration[:, :3],
            "contact force": h.wheel_force}


@pytest.fixture(scope="module")
def mixed_model():
    return model_of(scenario_table(MIXED, dt=0.002, duration=1.5, irregularity=SINE,
                                   output=dict(probes=[6.25, 20.0], wheels=[0, 1, 2, 3])))


def test_pcg_matches_direct_solve_at_every_step(mixed_model):
    m = mixed_model
    cg = simulate(m.system, m.settings, m.probes)[0]
    direct = simulate_direct(m.system, m.settings, m.probes)
    assert cg.steps == direct.steps == m.settings.steps
    # the case exercises separation and re-contact (gap, short-wave sine): status changes in-step
    assert cg.separated.max() >= 1 and cg.contact_passes.max() >= 2
    np.testing.assert_array_equal(cg.contact_passes, direct.contact_passes)
    for name, values in _channels(cg).items():
        reference = _channels(direct)[name]
        scale = np.abs(reference).max(axis=0)
        worst = np.max(np.abs(values - reference) / scale)
        assert worst <= 1e-8, f"{name}: {worst:.2e}"  # measured 1e-11 (accelerations 2e-9)
    assert cg.first_separation_time == direct.first_separation_time
    massless = np.abs(cg.wheel_acceleration[:, 3] - direct.wheel_acceleration[:, 3])
    assert massless.max() <= 1e-6 * np.abs(direct.wheel_acceleration[:, 3]).max()  # measured 1.7e-8


def test_block_gauss_seidel_is_exact_for_single_wheel_vehicles(mixed_model):
    cg = simulate(mixed_model.system, mixed_model.settings, mixed_model.probes)[0]
    # no wheel–wheel coupling: the preconditioner is K̂⁻¹ and each solve takes one iteration
    assert cg.cg_iterations[1:].max() <= cg.contact_passes[1:].max()
    assert not cg.cg_unconverged.any()


def test_jacobi_needs_more_iterations_and_agrees(mixed_model):
    m = mixed_model
    import dataclasses

    sgs = simulate(m.system, m.settings, m.probes)[0]
    jacobi_settings = dataclasses.replace(m.settings, preconditioner="jacobi")
    jacobi = simulate(m.system, jacobi_settings, m.probes)[0]
    assert jacobi.cg_iterations.sum() > sgs.cg_iterations.sum()
    assert not jacobi.cg_unconverged.any()
    scale = np.abs(sgs.displacement).max()
    assert np.max(np.abs(jacobi.displacement - sgs.displacement)) <= 1e-8 * scale


def test_unconverged_cg_is_reported_not_hidden(mixed_model):
    import dataclasses

    m = dataclasses.replace(mixed_model, settings=dataclasses.replace(
        mixed_model.settings, preconditioner="jacobi", cg_max_iterations=1, cg_tolerance=1e-14))
    h = simulate(m.system, m.settings, m.probes)[0]
    assert h.cg_unconverged.sum() > 0
    from tikwrc.output.results import summarize

    summary = summarize(m, h, 0.0, "cg", "x64")
    assert summary["cg_unconverged_steps"] == int(h.cg_unconverged.sum()) > 0
    assert summary["cg_iterations_max"] <= summary["contact_passes_max"]


def test_newmark_is_second_order_on_a_smooth_rail():
    """Two-mass vehicle on the rigid rail over a 20 m sine: a smooth forcing of a linear system."""
    order = observed_order([dict(position=-40.0, **TWO_MASS)], "wheel_displacement", window=1.4, duration=1.6,
                            irregularity=dict(kind="sines", amplitudes=[0.005], wavelengths=[20.0], phases=[0.0]),
                            track=dict(approach=45.0, exit=30.0))
    assert 1.8 <= order <= 2.2, order  # measured 2.000


def test_newmark_is_second_order_over_a_damped_bridge():
    """Sprung mass over the 4.1 beam with 2 % Rayleigh damping (which damps the high FE modes).

    Undamped, the moving point load keeps exciting FE modes with ω dt not small, and the
    observed order over dt = 4…0.5 ms is about 1.4: they are not yet in the asymptotic range.
    """
    bridge = dict(spans=[25.0], E=2.87e9, I=2.9, mass_per_length=2303.0, elements_per_span=40, damping_ratio=0.02)
    order = observed_order([dict(type="sprung_mass", position=0.0, mass=5750.0, contact_stiffness=1.595e6)],
                            "displacement", duration=0.8, bridge=bridge)
    assert 1.8 <= order <= 2.2, order  # measured 2.001


def test_two_forces_superpose():
    single_a = [dict(type="moving_force", position=0.0, force=40e3)]
    single_b = [dict(type="moving_force", position=-15.0, force=25e3)]
    both = single_a + single_b
    runs = [run(model_of(scenario_table(v, dt=0.002, duration=1.6))).history for v in (single_a, single_b, both)]
    total = runs[0].displacement + runs[1].displacement
    # the beam is linear and moving forces carry no dynamics of their own: exact to round-off
    # linear: equal to round-off accumulated over 800 steps (measured 1e-12 of the peak)
    np.testing.assert_allclose(runs[2].displacement, total, rtol=0, atol=1e-10 * np.abs(total).max())
    np.testing.assert_allclose(runs[2].acceleration, runs[0].acceleration + runs[1].acceleration,
                               rtol=0, atol=1e-8 * np.abs(runs[2].acceleration).max())


def test_vehicle_on_the_rigid_rail_starts_in_equilibrium():
    model = model_of(scenario_table([dict(position=-25.0, **TWO_MASS)], dt=0.002, duration=1.2,
                                    track=dict(approach=30.0, exit=30.0)))
    h = run(model).history
    on_rail = h.t < 25.0 / 27.78
    weight = (TWO_MASS["wheel_mass"] + TWO_MASS["body_mass"]) * 9.81
    # static equilibrium as the initial state: no start-up transient on the smooth rigid rail
    np.testing.assert_allclose(h.wheel_force[on_rail, 0], weight, rtol=1e-9)
    assert np.abs(h.wheel_acceleration[on_rail, 0]).max() < 1e-9


def test_quasi_static_reference_of_one_force():
    summary = run(model_of(scenario_table([dict(type="moving_force", position=0.0, force=56.4e3)]))).summary
    # the influence line at midspan is exact at nodes; the extreme is found between steps (the
    # load passes midspan at t = 0.44996 s, between the steps of 4.5 ms)
    assert summary["static_midspan_displacement"] == pytest.approx(static_midspan_deflection(L41, EI41, 56.4e3),
                                                                   rel=1e-9)
    assert summary["daf"] == pytest.approx(summary["midspan_displacement_min"] / summary["static_midspan_displacement"])


def test_brent_minima_find_each_functions_minimum_side_by_side():
    from tikwrc.models.statics import brent_minima

    centre = np.array([0.3, 0.7, 0.5, 0.0, 0.25])
    calls = []

    def f(t):  # a parabola, a kink, a quartic, a monotone line (minimum at the end), a cosine
        calls.append(t.copy())
        return np.array([(t[0] - centre[0]) ** 2 + 1.0, 2.0 * abs(t[1] - centre[1]) - 3.0, (t[2] - centre[2]) ** 4,
                         t[3] + 0.1, -np.cos(2.0 * np.pi * (t[4] - centre[4]))])

    lo, hi = np.zeros(5), np.ones(5)
    found = brent_minima(f, lo, hi, np.full(5, 1e-10))
    # each abscissa within its tolerance plus √ε times its distance from lo: the kink's and
    # the line's values off by their slope times that (first order), the smooth ones' by its
    # square (second order: round-off)
    reach = 1e-10 + np.sqrt(np.finfo(float).eps) * centre
    error = found - np.array([1.0, -3.0, 0.0, 0.1, -1.0])
    assert np.all(error >= -1e-15), error  # never below the true minimum (but round-off)
    assert error[1] <= 2.0 * reach[1] and error[3] <= 1.0 * reach[3], error
    assert np.all(error[[0, 2, 4]] <= 1e-15), error
    # each search, alone or side by side, is scipy's fminbound on its function: the same value
    # after as many evaluations (the cosine's 10 against golden section's 45)
    from scipy.optimize import fminbound

    for i in range(5):
        calls.clear()
        alone = brent_minima(lambda t, i=i: f(np.full(5, t[0]))[i:i + 1], lo[:1], hi[:1], np.full(1, 1e-10))
        evaluations = len(calls)
        _, value, _, count = fminbound(lambda x, i=i: f(np.full(5, x))[i], 0.0, 1.0, xtol=1e-10, full_output=True)
        assert (found[i], alone[0], evaluations) == (value, value, count), i


def test_rayleigh_damping_gives_the_requested_ratio():
    """Free vibration after a force has crossed a 2 %-damped span decays at ζ = 0.02 (log decrement)."""
    bridge = dict(spans=[25.0], E=2.87e9, I=2.9, mass_per_length=2303.0, elements_per_span=20, damping_ratio=0.02)
    model = model_of(scenario_table([dict(type="moving_force", position=0.0, force=56.4e3)], dt=0.002, duration=4.0,
                                    bridge=bridge, track=dict(approach=30.0, exit=120.0)))
    h = run(model).history
    free = h.t > 25.0 / 27.78 + 0.1
    y = h.displacement[free, 0]
    peaks = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    amplitudes = y[peaks]
    cycles = len(amplitudes) - 1
    zeta = np.log(amplitudes[0] / amplitudes[-1]) / (2 * np.pi * cycles)
    # midspan free vibration is mode 1 (mode 2 has a node there; mode 3 is 1/81 as flexible and
    # damped faster); Newmark adds no numerical damping
    assert zeta == pytest.approx(0.02, rel=0.03), zeta


def test_multi_span_chain_reports_every_span():
    bridge = dict(spans=[20.0, 30.0], E=2.87e9, I=2.9, mass_per_length=2303.0, elements_per_span=20)
    summary = run(model_of(scenario_table([dict(type="moving_force", position=0.0, force=50e3)], speed=20.0,
                                          dt=0.005, bridge=bridge))).summary
    spans = summary["spans"]
    assert [s["span"] for s in spans] == [1, 2] and [s["midspan_x"] for s in spans] == [10.0, 35.0]
    # each simply supported span's quasi-static extreme is its own P L³ / 48 EI (the force passes
    # both midspans exactly at a step: 10 m and 35 m at 20 m/s, dt = 5 ms)
    for s, length in zip(spans, (20.0, 30.0)):
        assert s["static_midspan_displacement"] == pytest.approx(static_midspan_deflection(length, EI41, 50e3), rel=1e-9)
        assert s["daf"] > 1.0
    assert summary["daf"] == spans[0]["daf"]


def _train_partly_on_the_bridge(dt: float) -> Model:
    """The train over three spans, run until it stands inside the bridge: rows before its last
    wheel and after its first are refactorised in part. With the iterated split (block
    Gauss–Seidel), whose iterations these tests count (test_chain: the exact chain's)."""
    return train_over_three_spans(dt, preconditioner="sgs")


@pytest.fixture(scope="module")
def train_partly_on_the_bridge():
    return _train_partly_on_the_bridge(0.001)


def _worst(history, reference, name: str) -> float:
    values, expected = getattr(history, name), getattr(reference, name)
    return float(np.max(np.abs(values - expected)) / np.abs(expected).max())


def test_a_train_with_bogies_steps_as_the_direct_solve(train_partly_on_the_bridge):
    """Two CG iterations every step (the first leaves the bogies' coupling), to CG's tolerance
    (the accelerations, a second difference of the displacements, agree to 9e-9)."""
    m = train_partly_on_the_bridge
    cg = simulate(m.system, m.settings, m.probes)[0]
    direct = simulate_direct(m.system, m.settings, m.probes)
    assert np.all(cg.cg_iterations[1:] == 2) and not cg.cg_unconverged.any()
    for name in ("displacement", "wheel_displacement", "wheel_force"):
        assert _worst(cg, direct, name) <= 1e-8, name  # measured 2e-10, 1.7e-11, 1.5e-9


def test_at_twice_the_step_a_third_of_the_steps_take_three_iterations():
    """The contraction estimate sends those on; the solution agrees with the direct solve, its
    derivatives to what the tolerance leaves at this step (the wheels' forces 1.1e-8, the
    accelerations 1.3e-7)."""
    m = _train_partly_on_the_bridge(0.002)
    cg = simulate(m.system, m.settings, m.probes)[0]
    direct = simulate_direct(m.system, m.settings, m.probes)
    iterations = np.bincount(cg.cg_iterations[1:], minlength=5)
    assert iterations[2] > 0 and iterations[3] > 0 and iterations[4:].sum() == 0 and not cg.cg_unconverged.any()
    for name in ("displacement", "wheel_displacement"):
        assert _worst(cg, direct, name) <= 1e-8, name  # measured 2.4e-9, 2.4e-10


def test_the_band_refactorised_in_part_is_the_full_factorisation(train_partly_on_the_bridge):
    """After the crossing's last step the kernel's L and 1/D of K̂ with the wheels eliminated
    (refactorised each step only from the first row that changes to where the change dies out)
    are those of a Cholesky factorisation of that whole matrix."""
    from tikwrc.kernels import layout as L
    from tikwrc.kernels.advance import NEWMARK, advance, pack_arguments
    from tikwrc.models.statics import initial_state
    from tikwrc.solve.driver import KernelArrays
    from tikwrc.solve.packing import build_arrays

    m = train_partly_on_the_bridge
    system, steps = m.system, m.settings.steps
    arrays = build_arrays(system, m.settings, m.probes, [system.profile], [initial_state(system)], chunk=steps)
    device = KernelArrays(arrays, "x64")
    advance(**pack_arguments(device.arrays), step0=0, n_steps=steps, spread=False, scheme=NEWMARK, modal=False,
            effects=False, linearised=False, defects=False, wide=0, chained=False)
    nb = system.n_beam
    axs, axw, axf, axi = device.read("axs")[0], device.read("axw")[0], device.read("axf"), device.read("axi")
    on_bridge = (axi[:, L.AXI_DOF] >= 0) & (axs[:, L.AXS_STATUS] == 1) & (axs[:, L.AXS_ELEM] >= 0)
    assert on_bridge.sum() == system.n_axles  # the whole train on the bridge
    band = device.read("bkm")[L.BAND_KHAT]
    matrix = np.diag(band[:, 0])
    for k in (1, 2, 3):
        matrix += np.diag(band[k:, k], -k) + np.diag(band[k:, k], k)
    for w in np.flatnonzero(on_bridge):
        kh = axf[w, L.AXF_KH]
        weight = kh - kh * kh / axw[w, L.AXW_PIVOT]
        dofs = device.read("edof")[axs[w, L.AXS_ELEM]]
        matrix[np.ix_(dofs, dofs)] += weight * np.outer(axw[w, :4], axw[w, :4])
    cholesky = np.linalg.cholesky(matrix)
    pivot = np.diag(cholesky)
    lower = cholesky / pivot
    fac, dinv = device.read("fac")[0], device.read("dinv")[0]
    assert np.max(np.abs(dinv[:nb] * pivot ** 2 - 1.0)) <= 1e-10
    for k in (1, 2, 3):
        assert np.max(np.abs(fac[k:nb, k] - np.diag(lower, -k))) <= 1e-10, k
    # and it was refactorised in part: the rows ahead of the train kept from the last steps
    assert device.read("bst")[0, L.BST_FACTOR_FROM] > 0 and device.read("bst")[0, L.BST_FACTOR_TO] < nb - 1
