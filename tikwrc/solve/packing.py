"""The kernels' arrays as numpy, packed from a coupled system, the settings, the probes and the
rail profiles of a batch (layout: :mod:`tikwrc.kernels.layout`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from tikwrc.base.registry import PRECOND_SGS, PRECONDITIONERS, SCHEMES
from tikwrc.kernels import layout as L
from tikwrc.models.bridge import is_wide
from tikwrc.models.chain import Chains, vehicle_chains
from tikwrc.models.irregularity import GridProfile, Profile, SineProfile
from tikwrc.models.modal import is_modal
from tikwrc.models.settings import SolverSettings
from tikwrc.models.statics import InitialState
from tikwrc.models.system import CoupledSystem, PreconditionerBlocks, preconditioner_blocks
from tikwrc.solve.recording import Probes


def _vehicle_csr(system: CoupledSystem, a0: float, a1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR pattern of the vehicle blocks with values [K̂, K, M, C] (global column indices)."""
    k, m, c = system.vehicle_matrices()
    n_v = system.n_vehicle_dof
    if n_v == 0:
        return np.zeros(1, np.int32), np.zeros(1, np.int32), np.zeros((1, 4))
    pattern = (abs(k) + abs(m) + abs(c)).tocsr()
    pattern.eliminate_zeros()
    pattern.sort_indices()
    rows = np.repeat(np.arange(n_v), np.diff(pattern.indptr))
    cols = pattern.indices
    values = np.zeros((len(cols), 4))
    for j, mat in enumerate((k + a0 * m + a1 * c, k, m, c)):
        if len(cols):
            values[:, j] = np.asarray(mat.tocsr()[rows, cols]).ravel()
    return pattern.indptr.astype(np.int32), (cols + system.n_beam).astype(np.int32), values


def mass_factors(band_m: np.ndarray, constrained: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LDLᵀ of the beam's mass band (supports given a unit diagonal) in the kernel's layout:
    ``fac[i, k] = L(i, i−k)`` with three zero rows past the end, and ``1/D``."""
    from scipy.linalg import cholesky_banded

    band = band_m.copy()
    band[constrained, 0] = 1.0
    n, width = band.shape
    used = min(width, n)  # a modal bridge of fewer than four modes has fewer bands
    packed = np.zeros((used, n))  # LAPACK lower storage: ab[k, j] = M[j + k, j]
    for k in range(used):
        packed[k, :n - k] = band[k:, k]
    lower = cholesky_banded(packed, lower=True)
    diagonal = lower[0]
    fac = np.zeros((n + 3, width))
    for k in range(1, used):
        # L(j + k, j) = chol(j + k, j) / chol(j, j), stored at row j + k
        fac[k:n, k] = lower[k, :n - k] / diagonal[:n - k]
    return fac, 1.0 / diagonal ** 2


def vehicle_mass_inverse(system: CoupledSystem) -> sp.csr_matrix:
    """Block-diagonal M⁻¹ of the vehicles (each vehicle's mass matrix inverted whole)."""
    blocks = [np.linalg.inv(v.mass) for v in system.vehicles if v.n_dof > 0]
    if not blocks:
        return sp.csr_matrix((0, 0))
    inverse = sp.block_diag(blocks, format="csr")
    inverse.eliminate_zeros()
    inverse.sort_indices()
    return inverse


def _pad(a: np.ndarray, dtype) -> np.ndarray:
    """Taichi ndarrays cannot be empty: give an empty table one dummy row."""
    a = np.ascontiguousarray(a, dtype=dtype)
    if a.shape[0] == 0:
        a = np.zeros((1,) + a.shape[1:], dtype=dtype)
    return a


def build_arrays(system: CoupledSystem, settings: SolverSettings, probes: Probes,
                 profiles: Sequence[Profile], states: Sequence[InitialState],
                 chunk: int, effects: bool = False,
                 moving: Sequence[CoupledSystem] | None = None,
                 ends: Sequence[int] | None = None) -> dict[str, np.ndarray]:
    """Every kernel array as numpy, for a batch of ``len(profiles)`` samples; with ``effects``
    the element matrices (of the FE beam: a modal bridge's too) and the load effects' extremes.
    ``moving``: each sample's system where their motions differ (a sweep's speeds: the same
    model otherwise); None: every sample moves as ``system``. ``ends``: each sample's step
    count, past which the kernel leaves it as it is (None: each runs every step launched)."""
    beam = system.bridge
    nb, n = system.n_beam, system.n_dof
    batch = len(profiles)
    dt = settings.dt
    scheme = settings.newmark
    a0, a1, a2, a3, a4, a5, a6, a7 = scheme.constants(dt)
    # K̂'s mass coefficient: a0 for Newmark, a0/(1+α) for HHT-α (its equation divided by 1+α)
    a0_mass = a0 * scheme.mass_scale
    modal = is_modal(beam)
    # Rayleigh's (α, β), numbers or per DOF: the FE kernels fold C = α M + β K into their K and M products (ralpha, rbeta); a modal
    # bridge's kernels read its damping from band C instead
    band_k, band_m, band_c = beam.stiffness_band(), beam.mass_band(), beam.damping_band(system.rayleigh)
    band_khat = band_k + a0_mass * band_m + a1 * band_c

    vptr, vcol, vval = _vehicle_csr(system, a0_mass, a1)
    blocks = preconditioner_blocks(system, a0_mass, a1)
    wide = is_wide(beam)
    chains = elimination_chains(system, settings, a0_mass, a1, blocks)
    precondition = PRECONDITIONERS[_preconditioner_name(settings, chains)].code
    sprung = blocks.sprung_inverse
    sprung.sort_indices()
    vwheel = np.full(max(system.n_vehicle_dof, 1), -1, dtype=np.int32)
    wheel_axles = np.flatnonzero(system.is_wheel)
    vwheel[system.axle_dof[wheel_axles] - nb] = wheel_axles

    kv, mv, cv = system.vehicle_matrices()
    khat_v = (kv + a0_mass * mv + a1 * cv).diagonal() if system.n_vehicle_dof else np.zeros(0)
    diag = np.concatenate([band_khat[:, 0], khat_v])
    # a wheel's contact spring under its static load (kH; Hertz's tangent there), its damper folded in
    spring = system.axle_stiffness + a1 * system.axle_damping
    diag[system.axle_dof[wheel_axles]] += spring[wheel_axles]
    dweight = np.maximum(diag, 0.0)

    axle_khat = np.where(system.is_wheel, diag[np.maximum(system.axle_dof, 0)] - spring, 0.0)
    # the chain eliminates each wheel with its own diagonal: nothing given back
    wheel_schur = np.zeros(system.n_axles) if chains is not None else blocks.wheel_schur
    axf = np.stack([system.axle_x0, system.axle_kh, system.axle_force, axle_khat, wheel_schur,
                    system.axle_static_load, system.axle_direction, system.axle_damping],
                   axis=-1).reshape(system.n_axles, L.N_AXF)
    dft = system.defects.kernel_table()
    linearised = system.nonlinear_contact or system.damped_contact
    axle_group = chains.axle_group if chains is not None else np.full(system.n_axles, -1)
    axi = np.stack([system.axle_dof, system.axle_massless.astype(int), system.axle_motion, system.axle_law,
                    axle_group], axis=-1).reshape(system.n_axles, L.N_AXI)
    if moving is not None and (len(moving) != batch or any(len(m.motions) != len(system.motions) for m in moving)):
        raise ValueError("a batch's own motions: one system a sample, each with the model's number of motions")
    motion = _motion_table([system] if moving is None else moving)

    _, p_dofs, p_shape = beam.deck_coupling(probes.x)
    # the line of elements the wheels ride: the bridge, or a modelled track from its start to its end
    rail_start, rail_end = (float(beam.elem_x0[0]), float(beam.elem_x0[-1] + beam.elem_length[-1])) if wide \
        else (0.0, beam.length)
    mode, n_terms, prof, grid, grid_x0, grid_dx = _profile_tables(profiles)
    counts = probes.counts()  # the history's channels: probes, wheels, load effects, track rows

    hht_c = scheme.alpha / (1.0 + scheme.alpha)
    par = L.parameter_block(dict(
        dt=dt, a0=a0, a1=a1, a2=a2, a3=a3, a4=a4, a5=a5, a6=a6, a7=a7,
        cg_tolerance=settings.cg_tolerance, length=rail_end, grid_x0=grid_x0, grid_dx=grid_dx,
        mass_scale=scheme.mass_scale, hht_c=hht_c, hht_cm=hht_c * scheme.mass_scale, psi=settings.psi,
        phi=settings.phi, newton_tolerance=settings.newton_tolerance, rail_start=rail_start), L.PARAMETERS, np.float64)
    ipar = L.parameter_block(dict(
        n_bridge=nb, n_vehicle=system.n_vehicle_dof, n_axles=system.n_axles, n_elements=beam.n_elements,
        n_probes=len(probes.x), n_recorded=len(probes.wheels), n_terms=n_terms,
        cg_max_iterations=settings.cg_max_iterations, contact_max_iterations=settings.contact_max_iterations,
        preconditioner=precondition,
        # the modal block is not exact
        exact_preconditioner=int(chains is not None or (blocks.exact and precondition == PRECOND_SGS and not modal)),
        profile_kind=mode, grid_points=grid.shape[1], motion_segments=motion.shape[1],
        n_defects=len(system.defects.rail) + len(system.defects.flats), n_track_rows=counts[4],
        track_channel=L.history_channels(*counts[:4]),
        motion_stride=0 if moving is None else len(system.motions),
        n_groups=0 if chains is None else chains.n_groups), L.INT_PARAMETERS, np.int32)

    vectors = {name: np.zeros((batch, n)) for name in L.VECTORS}
    axs = np.zeros((batch, system.n_axles, L.N_AXS), dtype=np.int32)
    elem0, _, _ = beam.locate(system.axle_positions(0.0))
    mass = system.structural_matrices()[1] if hht_c != 0.0 else None
    axw = np.zeros((batch, system.n_axles, L.N_AXW if linearised else L.N_AXW_LINEAR))
    _, _, contact_rows = system.contact_terms(0.0, np.zeros(system.n_axles, dtype=bool))
    x_start = system.axle_positions(0.0)
    local = system.local_defects(0.0)
    for i, state in enumerate(states):
        vectors["u"][i], vectors["v"][i], vectors["a"][i] = state.u, state.v, state.a
        # the extensions at t = 0 (a Hertz law's first Newton iterate; a damper's e_0, at rest)
        ext = np.where(system.is_wheel, contact_rows @ state.u - profiles[i](x_start) - local, 0.0)
        axw[i, :, L.AXW_EXT] = ext
        if linearised:
            axw[i, :, L.AXW_EXT_N] = ext
        if mass is not None:  # HHT's G_0 = α/(1+α) (f_int,0 − F_0) = −α/(1+α) M a_0
            vectors["g"][i] = -hht_c * (mass @ state.a)
        axs[i, :, L.AXS_ELEM] = elem0
        axs[i, :, L.AXS_STATUS] = state.in_contact
        axs[i, :, L.AXS_PREV] = state.in_contact
    bst = np.zeros((batch, L.N_BST))
    bst[:, L.BST_FIRST_SEPARATION] = -1.0
    bst[:, L.BST_FACTOR_FROM], bst[:, L.BST_FACTOR_TO] = 0.0, nb  # the first factorisation: every row
    bst[:, L.BST_END] = L.NO_END if ends is None else ends
    n_ch = L.history_channels(*counts)
    if (len(probes.moment_ends) or len(probes.shear_ends)) and not effects:
        raise ValueError("moment and shear probes are recovered with the load effects (effects=True)")
    width = band_k.shape[1]  # half-bandwidth + 1
    fac, dinv = np.zeros((batch, nb + width - 1, width)), np.zeros((batch, nb))
    if SCHEMES[settings.scheme].explicit:  # fac/dinv hold M's factors; the sprung CSR holds the vehicles' M⁻¹
        mass_fac, mass_dinv = mass_factors(band_m, beam.constrained)
        fac[:], dinv[:] = mass_fac, mass_dinv
        sprung = vehicle_mass_inverse(system)
    return dict(
        par=par, ipar=ipar, bkm=np.stack([band_khat, band_k, band_m, band_c]), free=beam.free,
        egeo=np.stack([beam.elem_x0, beam.elem_length], axis=-1), edof=beam.element_dofs.astype(np.int32),
        rayleigh=np.zeros((nb, 2)) if modal or wide else
        np.column_stack([np.broadcast_to(system.rayleigh[0], (nb,)), np.broadcast_to(system.rayleigh[1], (nb,))]),
        vptr=_pad(vptr, np.int32), vcol=_pad(vcol, np.int32), vval=_pad(vval, float), vwheel=vwheel,
        sptr=_pad(sprung.indptr if system.n_vehicle_dof else np.zeros(1), np.int32),
        scol=_pad(sprung.indices + nb, np.int32), sval=_pad(sprung.data, float),
        load=system.vehicle_loads(), dweight=dweight, axf=axf, axi=axi.astype(np.int32), motion=motion,
        pn=p_shape if probes.track is None else np.concatenate([p_shape, probes.track.weights]),
        pdof=_pad(np.zeros((len(probes.x), 4)) if modal else p_dofs if probes.track is None
                  else np.concatenate([p_dofs, probes.track.dofs]), np.int32),
        rec=_pad(probes.wheels, np.int32),
        prof=prof, grid=grid, dft=dft, fac=fac, dinv=dinv,
        delta=np.zeros((batch, nb + 4, L.N_DELTA_CHAINED) if chains is not None else (batch, nb, width)),
        axw=axw, axs=axs,
        bst=bst, hist=np.zeros((batch, chunk, n_ch)), **vectors,
        a_previous=np.zeros((batch, n) if settings.scheme == "zhai" else (1, 1)),
        phi=beam.shapes if is_modal(beam) else np.zeros((1, 1)),
        psi=np.zeros((batch, system.n_axles, nb) if modal else (1, 1, 1)),
        **_effect_arrays(beam.fe, batch, effects, probes),
        **_chain_arrays(chains, system, batch),
    )


def elimination_chains(system: CoupledSystem, settings: SolverSettings, a0_mass: float, a1: float,
                       blocks: PreconditionerBlocks) -> Chains | None:
    """The vehicles' elimination chain where the run asks for it (tikwrc.models.chain), an
    implicit scheme solves the steps on the FE beam's band and the split is not already exact
    (``blocks``: single-wheel vehicles); None where it does not hold."""
    if (settings.preconditioner != "chain" or SCHEMES[settings.scheme].explicit or blocks.exact
            or is_modal(system.bridge) or is_wide(system.bridge)):
        return None
    found = vehicle_chains(system, a0_mass, a1)
    return None if isinstance(found, str) else found


def _preconditioner_name(settings: SolverSettings, chains: Chains | None) -> str:
    """The preconditioner the kernel runs: the split (sgs) where the chain was asked for but
    does not hold."""
    return "sgs" if settings.preconditioner == "chain" and chains is None else settings.preconditioner


def kernel_preconditioner(arrays: dict[str, np.ndarray], settings: SolverSettings) -> str | None:
    """What the kernel's steps run on, read from its arrays (:func:`build_arrays`): "chain",
    "sgs" or "jacobi"; None for an explicit scheme, which solves no system."""
    if SCHEMES[settings.scheme].explicit:
        return None
    code = int(arrays["ipar"][L.IPAR_PRECOND])
    return next(name for name, choice in PRECONDITIONERS.items() if choice.code == code)


def _chain_arrays(chains: Chains | None, system: CoupledSystem, batch: int) -> dict[str, np.ndarray]:
    """The elimination chain's arrays (tikwrc.kernels.layout); stand-ins without one."""
    if chains is None:
        return dict(gint=np.zeros((1, L.N_GI), dtype=np.int32), gwork=np.zeros((batch, 1, L.N_GW)))
    gwork = np.zeros((batch, chains.n_groups, L.N_GW))
    gwork[:, :, :L.N_GW_STATIC] = chains.value_table()
    return dict(gint=chains.int_table().astype(np.int32), gwork=gwork)


def _effect_map(beam, probes: Probes) -> np.ndarray:
    """``emap`` (n_el, 2 ends, 2): the history channel of each element end's moment and shear
    probe, -1 where there is none."""
    emap = np.full((beam.n_elements, 2, 2), -1, dtype=np.int32)
    for quantity, ends in ((L.EFFECT_MOMENT, probes.moment_ends), (L.EFFECT_SHEAR, probes.shear_ends)):
        for k, (e, end) in enumerate(ends):
            emap[e, end, quantity] = L.effect_channel(len(probes.x), len(probes.wheels), len(probes.moment_ends),
                                                      quantity, k)
    return emap


def _effect_arrays(beam, batch: int, effects: bool, probes: Probes) -> dict[str, np.ndarray]:
    """The load effects' arrays (see :mod:`tikwrc.kernels.effects`): the element stiffness and
    mass matrices, the elements' nodal loads, the extremes (moment, shear, rotation, reaction
    max/min at both ends, starting at ∓1e300), the probes' channels; stand-ins without load
    effects."""
    if not effects:
        return dict(emat=np.zeros((2, 1, 1, 1)), eload=np.zeros((1, 1, 1)),
                    env=np.zeros((1, 1, 1, 1)), kfac=np.zeros((1, 1)), efree=np.zeros(1),
                    wfe=np.zeros((1, 1)), emap=np.full((1, 2, 2), -1, dtype=np.int32))
    from tikwrc.models.beam import element_lumped_mass, element_mass, element_stiffness

    mass = element_lumped_mass if beam.lumped_mass else element_mass
    env = np.empty((batch, beam.n_elements, 2, 8))
    env[..., 0::2], env[..., 1::2] = -1e300, 1e300
    kfac, kdinv = mass_factors(beam.stiffness_band(), beam.constrained)  # any band's LDLᵀ: here K's
    kfac[:beam.n_dof, 0] = kdinv  # (column 0 of L's rows is free: the kernel reads 1/D there)
    return dict(emat=np.stack([element_stiffness(beam.elem_ei, beam.elem_length), mass(beam.elem_mass, beam.elem_length)]),
                eload=np.zeros((batch, beam.n_elements, 4)), env=env, kfac=kfac,
                efree=beam.free.astype(float), wfe=np.zeros((batch, beam.n_dof)), emap=_effect_map(beam, probes))


def _motion_table(systems: Sequence[CoupledSystem]) -> np.ndarray:
    """The motions' segments (n_motions × len(systems), most segments, 4), each system's motions
    in turn, a shorter motion padded with segments that start at 1e300 s (never reached; finite,
    since fast math may assume no infinities) repeating its last."""
    tables = [m.table() for system in systems for m in system.motions]
    n = max(len(t) for t in tables)
    out = np.empty((len(tables), n, 4))
    for i, table in enumerate(tables):
        out[i, :len(table)] = table
        out[i, len(table):] = table[-1]
        out[i, len(table):, L.MOTION_T] = 1e300
    return out


def _profile_tables(profiles: Sequence[Profile]) -> tuple[int, int, np.ndarray, np.ndarray, float, float]:
    """Kernel tables of a batch's rail profiles: all sums of sines, or all grids of one shape."""
    batch = len(profiles)
    sines = [p for p in profiles if isinstance(p, SineProfile)]
    if len(sines) == batch:
        n_terms = max(p.n_terms for p in sines)
        prof = np.zeros((batch, max(n_terms, 1), 3))
        for i, p in enumerate(sines):
            prof[i, :p.n_terms] = p.terms()
        return L.PROFILE_SINES, n_terms, prof, np.zeros((batch, 2, 2)), 0.0, 1.0
    grids = [p for p in profiles if isinstance(p, GridProfile)]
    if len(grids) != batch:
        raise ValueError("a batch mixes tabulated and sine profiles")
    first = grids[0]
    for g in grids[1:]:
        if (g.x0, g.dx, len(g.f)) != (first.x0, first.dx, len(first.f)):
            raise ValueError("the profiles of a batch must share one grid")
    grid = np.stack([p.table() for p in grids])
    return L.PROFILE_GRID, 0, np.zeros((batch, 1, 3)), grid, first.x0, first.dx
