"""The Hermite beam against closed-form statics and dynamics."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from helpers import EI41, L41, M41

from tikwrc.models.beam import band_matvec, band_to_sparse, build_beam, element_mass, element_stiffness, hermite_shape
from tikwrc.models.reference import modal_frequencies, static_midspan_deflection


def _static(beam, load_vector):
    k = band_to_sparse(beam.stiffness_band()).tocsc()
    return spla.spsolve(k, load_vector)


def _point_load(beam, x, force):
    elem, shape = beam.shape_at(np.array([x]))
    f = np.zeros(beam.n_dof)
    f[beam.elem_dof[elem[0]] + np.arange(4)] -= force * shape[0]
    return f


def _deflection_at(beam, d, x):
    elem, shape = beam.shape_at(np.atleast_1d(x))
    return np.sum(shape * d[beam.elem_dof[elem][:, None] + np.arange(4)], axis=1)


def test_frequencies_match_simply_supported_series():
    beam = build_beam([L41], 2.87e9, 2.9, M41, 40)
    exact = modal_frequencies(L41, EI41, M41, 5) / (2 * np.pi)
    # Hermite elements with consistent mass converge as h^4; at 40 elements mode 5 is within 2e-5
    np.testing.assert_allclose(beam.frequencies(5), exact, rtol=2e-5)


def test_central_point_load_deflection_is_exact():
    beam = build_beam([L41], 2.87e9, 2.9, M41, 10)
    d = _static(beam, _point_load(beam, L41 / 2, 56.4e3))
    # a cubic Hermite element is exact for a point load at a node (the solution is cubic between loads)
    assert _deflection_at(beam, d, L41 / 2)[0] == pytest.approx(static_midspan_deflection(L41, EI41, 56.4e3), rel=1e-12)


def test_uniform_load_converges_as_h4_between_nodes():
    """Deflection at element mid-points under a uniform load: error ~ h^4 (Hermite interpolation)."""
    q = 1e4
    errors = []
    for n in (4, 8, 16, 32):
        beam = build_beam([L41], 2.87e9, 2.9, M41, n)
        f = np.zeros(beam.n_dof)
        l = beam.elem_length[0]
        consistent = q * np.array([l / 2, l * l / 12, l / 2, -l * l / 12])
        dofs = beam.elem_dof[:, None] + np.arange(4)
        np.add.at(f, dofs.ravel(), -np.tile(consistent, n))  # equal shapes (numpy 2.4.6 add.at bug)
        f[beam.constrained] = 0.0
        d = _static(beam, f)
        x = beam.elem_x0 + 0.5 * l
        exact = -q * x * (L41**3 - 2 * L41 * x**2 + x**3) / (24 * EI41)
        errors.append(np.max(np.abs(_deflection_at(beam, d, x) - exact)))
    slopes = np.diff(np.log(errors)) / np.diff(np.log([4, 8, 16, 32]))
    assert np.all((-slopes > 3.9) & (-slopes < 4.1)), slopes


def test_two_span_continuous_beam_under_unit_load():
    """Two equal continuous spans, unit load at mid first span: δ = 23 P L³ / (1536 EI) (three-moment equation)."""
    beam = build_beam([20.0, 20.0], 2e11, 0.01, 1000.0, 40, continuous=True)
    d = _static(beam, _point_load(beam, 10.0, 1.0))
    expected = -23.0 * 20.0**3 / (1536.0 * 2e11 * 0.01)
    assert _deflection_at(beam, d, 10.0)[0] == pytest.approx(expected, rel=1e-3)


def test_simply_supported_chain_spans_are_independent():
    beam = build_beam([20.0, 30.0], 2e11, 0.01, 1000.0, 20, continuous=False)
    d = _static(beam, _point_load(beam, 10.0, 1.0))
    # the loaded span deflects as a single simply supported span; the other stays straight
    assert _deflection_at(beam, d, 10.0)[0] == pytest.approx(static_midspan_deflection(20.0, 2e11 * 0.01, 1.0), rel=1e-10)
    assert np.max(np.abs(_deflection_at(beam, d, np.linspace(20.0, 50.0, 31)))) < 1e-18


def test_shape_functions_partition_and_interpolate_cubics():
    xi = np.linspace(0.0, 0.5, 7)
    n = hermite_shape(xi, 0.5)
    np.testing.assert_allclose(n[:, 0] + n[:, 2], 1.0, atol=1e-15)
    # a cubic v(x) = x^3 is reproduced exactly from its nodal values and slopes
    nodal = np.array([0.0, 0.0, 0.125, 0.75])
    np.testing.assert_allclose(n @ nodal, xi**3, atol=1e-15)


def test_band_storage_round_trip():
    beam = build_beam([7.0, 5.0], 2e11, 0.01, 500.0, 6, continuous=True)
    band = beam.mass_band()
    x = np.random.default_rng(0).standard_normal(beam.n_dof)
    np.testing.assert_allclose(band_matvec(band, x), band_to_sparse(band) @ x, rtol=1e-13, atol=1e-10)
    # element matrices are symmetric, stiffness has the two rigid-body modes
    ke = element_stiffness(1.0, 0.5)
    assert np.allclose(ke, ke.T) and np.allclose(element_mass(1.0, 0.5), element_mass(1.0, 0.5).T)
    assert np.allclose(ke @ np.array([1.0, 0.0, 1.0, 0.0]), 0.0)
    assert np.allclose(ke @ np.array([0.0, 1.0, 0.5, 1.0]), 0.0)


def test_shape_rows_on_the_beam_are_those_of_shape_at():
    """Beam.shape_on (the quasi-static sums' quick path for positions on the beam) gives
    shape_at's elements and support-masked rows to the bit: inside elements, on their
    boundaries, on the supports of three spans and at both ends."""
    beam = build_beam([20.0, 25.0, 20.0], 2.87e9, 2.9, M41, 8)
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(0.0, beam.length, 500), beam.elem_x0, [20.0, 45.0, beam.length]])
    elem, shape = beam.shape_on(x)
    expected_elem, expected_shape = beam.shape_at(x)
    assert np.array_equal(elem, expected_elem)
    assert np.array_equal(shape, expected_shape)
    assert np.count_nonzero(shape[np.isin(x, [0.0, 20.0, 45.0, beam.length])][:, [0, 2]]) == 0  # no deflection there
