"""The kernel interface binds by name: the kernel's signature, its argument packs, the arrays the
driver fills and the parameter blocks all follow tikwrc.kernels.layout's tables."""

import dataclasses
import inspect

import numpy as np
import pytest
from helpers import TWO_MASS, model_of, scenario_table

from tikwrc.kernels import layout as L
from tikwrc.models.statics import initial_state
from tikwrc.solve.packing import build_arrays
from tikwrc.solve.recording import History, default_probes

SCALARS = ["step0", "n_steps", "spread", "scheme", "modal", "effects", "linearised", "defects", "wide", "chained"]


def test_the_kernel_signature_is_the_layouts_roles_then_its_scalars():
    from tikwrc.kernels.advance import PACKS, advance
    from tikwrc.kernels.packs import DTYPES

    parameters = inspect.signature(advance).parameters
    assert list(parameters) == list(L.ARGUMENTS) + SCALARS
    for role, members in L.ARGUMENTS.items():
        pack = parameters[role].annotation
        assert pack is PACKS[role]
        assert list(pack.members) == list(members), role
        for name, (dtype, _) in members.items():  # every array flat: its shape in ipar
            assert pack.members[name].dtype == DTYPES[dtype], name
            assert pack.members[name].ndim == 1, name


def test_the_arrays_travel_flat_with_their_shapes_after_the_integer_parameters():
    """KernelArrays passes each array flat (a view of the host array on the CPU) and appends
    the shapes to ipar, where the kernels' FlatArray reads its strides."""
    from tikwrc.kernels.packs import MAX_RANK, dims_entry
    from tikwrc.solve.driver import KernelArrays

    model = model_of(scenario_table([dict(TWO_MASS, position=0.0)], dt=5e-6, duration=1e-4))
    system = model.system
    arrays = build_arrays(system, model.settings, default_probes(system), [system.profile],
                          [initial_state(system)], chunk=10)
    device = KernelArrays(arrays, "x64")
    ipar = device.arrays["ipar"]
    assert np.array_equal(ipar[:L.N_IPAR], arrays["ipar"])
    assert ipar.shape == (L.N_IPAR + MAX_RANK * len(L.ARRAY_NAMES),)
    for name in L.ARRAY_NAMES:
        shape = arrays[name].shape
        start = dims_entry(L.ARGUMENTS, L.SHAPES, name, 0)
        assert tuple(ipar[start:start + len(shape)]) == shape, name
        assert device.arrays[name].ndim == 1, name
        if name != "ipar":  # ipar comes back with the shapes
            assert device.read(name).shape == shape, name
    assert np.shares_memory(device.arrays["u"], device.read("u"))


def test_a_flat_array_is_indexed_in_its_shape():
    """A kernel reading a flat 3-D array through FlatArray sees numpy's element (i, j, k)."""
    import taichi as ti

    from tikwrc.kernels.packs import FlatArray, array_dims

    shape = (3, 5, 7)
    values = np.arange(np.prod(shape), dtype=np.float64).reshape(shape) * 0.5
    dims = array_dims({"r": {"values": ("f64", 3)}}, {"values": shape}).reshape(-1)
    picks = np.array([[0, 0, 0], [2, 4, 6], [1, 3, 2], [2, 0, 5]], dtype=np.int32)
    out = np.zeros(len(picks))

    @ti.kernel
    def pick(flat: ti.types.ndarray(dtype=ti.f64, ndim=1), table: ti.types.ndarray(dtype=ti.i32, ndim=1),
             at: ti.types.ndarray(dtype=ti.i32, ndim=2), result: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for _ in range(1):
            views = ti.static((FlatArray(flat, table, 0, 3),))  # ti.static takes a namespace's tuple
            for n in range(at.shape[0]):
                result[n] = views[0][at[n, 0], at[n, 1], at[n, 2]] + views[0].shape[2]

    pick(values.reshape(-1), dims, picks, out)
    assert out.tolist() == [values[tuple(p)] + shape[2] for p in picks]

    @ti.kernel
    def pick_static(flat: ti.types.ndarray(dtype=ti.f64, ndim=1), table: ti.types.ndarray(dtype=ti.i32, ndim=1),
                    at: ti.types.ndarray(dtype=ti.i32, ndim=2), result: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for _ in range(1):  # the last two extents known when compiled: constant strides (35, 7)
            views = ti.static((FlatArray(flat, table, 0, 3, (None, 5, 7)),))
            for n in range(at.shape[0]):
                result[n] = views[0][at[n, 0], at[n, 1], at[n, 2]]

    pick_static(values.reshape(-1), dims, picks, out)
    assert out.tolist() == [values[tuple(p)] for p in picks]


@pytest.mark.parametrize("wide, linearised, chained", [(0, False, False), (0, True, True), (13, False, False)])
def test_a_packing_that_disagrees_with_the_compiled_extents_is_refused(wide, linearised, chained):
    """Each kernel variant is compiled for its tables' columns (layout.static_extents); the
    driver's arrays are held to them, and an array of another shape is refused by name."""
    from tikwrc.kernels.packs import check_extents

    width = wide + 1 if wide else 4
    arrays = {"bkm": np.zeros((4, 30, width)), "fac": np.zeros((2, 30 + width - 1, width)),
              "delta": np.zeros((2, 34, L.N_DELTA_CHAINED) if chained else (2, 30, width)),
              "axw": np.zeros((2, 6, L.N_AXW if linearised else L.N_AXW_LINEAR)), "axs": np.zeros((2, 6, L.N_AXS)),
              "axi": np.zeros((6, L.N_AXI)), "axf": np.zeros((6, L.N_AXF)), "gwork": np.zeros((2, 1, L.N_GW)),
              "gint": np.zeros((1, L.N_GI)), "edof": np.zeros((15, 4)), "egeo": np.zeros((15, 2)),
              "rayleigh": np.zeros((30, 2)), "vval": np.zeros((9, 4)), "bst": np.zeros((2, L.N_BST))}
    static = L.static_extents(wide, linearised, chained)
    check_extents(arrays, static)
    arrays["axw"] = np.zeros((2, 6, L.N_AXW_LINEAR if linearised else L.N_AXW))
    with pytest.raises(ValueError, match=r"kernel array axw: shape \(2, 6,"):
        check_extents(arrays, static)


@pytest.mark.parametrize("scheme", ["newmark", "zhai"])
def test_the_driver_fills_every_array_of_the_table_with_its_dtype_and_rank(scheme):
    model = model_of(scenario_table([dict(TWO_MASS, position=0.0)], dt=5e-6, duration=1e-4,
                                    solver=dict(scheme=scheme)))
    system = model.system
    probes = default_probes(system)
    arrays = build_arrays(system, model.settings, probes, [system.profile], [initial_state(system)], chunk=10)
    assert sorted(arrays) == sorted(L.ARRAY_NAMES)
    for members in L.ARGUMENTS.values():
        for name, (dtype, ndim) in members.items():
            assert arrays[name].dtype == (np.int32 if dtype == L.I32 else np.float64), name
            assert arrays[name].ndim == ndim, name
    # Zhai's previous acceleration is a full state vector only where Zhai's scheme reads it
    assert arrays["a_previous"].shape == ((1, system.n_dof) if scheme == "zhai" else (1, 1))
    parameters = dict(zip(L.PARAMETERS, arrays["par"]))
    assert parameters["dt"] == model.settings.dt
    # the motion's one segment: from t = 0 and no travel, at the speed, without acceleration
    assert arrays["motion"].tolist() == [[[0.0, 0.0, system.speed, 0.0]]]
    assert dict(zip(L.INT_PARAMETERS, arrays["ipar"]))["n_axles"] == system.n_axles


def test_the_index_constants_follow_the_names():
    for prefix, names, spelled in (("PAR_", L.PARAMETERS, {"cg_tolerance": "CG_TOL", "mass_scale": "MSCALE"}),
                                   ("IPAR_", L.INT_PARAMETERS, {
                                       "n_bridge": "NB", "n_vehicle": "NV", "n_axles": "NAX", "n_elements": "NEL",
                                       "n_probes": "NPROBE", "n_recorded": "NREC", "n_terms": "NTERMS",
                                       "cg_max_iterations": "CG_MAX", "contact_max_iterations": "CONTACT_MAX",
                                       "preconditioner": "PRECOND", "exact_preconditioner": "EXACT_PRECOND",
                                       "profile_kind": "PROFILE_MODE", "grid_points": "NGRID",
                                       "motion_segments": "NSEGMENTS"}),
                                   ("STAT_", L.STATISTICS, {"contact_passes": "CONTACT_ITERATIONS"})):
        for index, name in enumerate(names):
            assert getattr(L, prefix + spelled.get(name, name.upper())) == index, name


def test_a_parameter_block_refuses_a_missing_or_unknown_name():
    values = dict.fromkeys(L.PARAMETERS, 1.0)
    assert L.parameter_block(values, L.PARAMETERS, np.float64).shape == (L.N_PAR,)
    with pytest.raises(ValueError, match=r"missing \['dt'\]"):
        L.parameter_block({k: v for k, v in values.items() if k != "dt"}, L.PARAMETERS, np.float64)
    with pytest.raises(ValueError, match=r"unknown \['dtt'\]"):
        L.parameter_block(dict(values, dtt=1.0), L.PARAMETERS, np.float64)


def test_the_history_columns_cover_every_channel_once_and_name_history_fields():
    n_probes, n_wheels = 3, 2
    columns = L.history_columns(n_probes, n_wheels)
    used = np.zeros(L.history_channels(n_probes, n_wheels), dtype=int)
    for column in columns.values():
        used[column] += 1
    assert np.all(used == 1)
    assert set(columns) <= {f.name for f in dataclasses.fields(History)}
    assert len(range(L.history_channels(n_probes, n_wheels))[columns["wheel_force"]]) == n_wheels


def test_the_kernels_give_the_same_histories_on_numpy_arrays_and_on_taichi_ndarrays(monkeypatch):
    """On a CPU backend the kernels work on the numpy arrays in place; a GPU gets Taichi
    ndarrays. Both paths, run here on the CPU, give bit-identical histories."""
    from helpers import SCENARIOS

    import tikwrc.solve.driver as driver
    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario
    from tikwrc.solve.driver import simulate

    model = build(load_scenario(SCENARIOS / "two_mass_irregular.toml"))
    on_numpy = simulate(model.system, model.settings, model.probes)[0]
    monkeypatch.setattr(driver, "HOST_ARCHES", ())
    on_ndarrays = simulate(model.system, model.settings, model.probes)[0]
    for name in ("displacement", "acceleration", "wheel_force", "cg_iterations", "separated"):
        assert np.array_equal(getattr(on_numpy, name), getattr(on_ndarrays, name)), name
    assert on_numpy.first_separation_time == on_ndarrays.first_separation_time
