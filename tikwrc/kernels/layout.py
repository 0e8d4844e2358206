"""Index constants shared by the Taichi kernels and the driver that fills their arrays.

Plain integers, no Taichi import: the driver (numpy) and the kernels (Taichi) agree on the
layout through this module alone.
"""

import numpy as np

#: the state and work vectors, each an array (batch, n_dof): displacement, velocity and
#: acceleration at t_n; the PCG iterate (u at t_{n+1}), residual, preconditioned residual,
#: direction and operator image; the structural residual of the predictor; scratch; and HHT-α's
#: carried term ``G_n = α/(1+α) (f_int,n − F_n)`` (zero for Newmark)
VECTORS = ("u", "v", "a", "x", "r", "z", "p", "q", "h", "t", "g")

# beam bands ``bkm`` (4, n_beam, 4): effective K̂ = K + cM M + cC C, then K, M and C (the
# implicit FE kernel folds Rayleigh's C into its K and M products; the explicit kernel and a
# modal bridge, whose bands are diagonal, read C from BAND_C)
BAND_KHAT, BAND_K, BAND_M, BAND_C = 0, 1, 2, 3

# vehicle CSR values ``vval`` (nnz, 4)
VV_KHAT, VV_K, VV_M, VV_C = 0, 1, 2, 3

# axle model ``axf`` (n_axles, 8) and ``axi`` (n_axles, 4): start x, kH (N/m; Hertz's C_H,
# N/m^1.5), moving force, the wheel's diagonal of the vehicle's K̂, the Schur term its sprung
# bodies give back, the static axle load on a rigid level rail (N), the direction of travel
# (+1 or −1) and the contact damper (N·s/m); the wheel's DOF, whether it is massless, its motion
# (a row of ``motion``), its contact law (tikwrc.base.registry.CONTACT_LAWS' codes) and the
# elimination chain's group its wheel couples to (−1: none). A row
# of eight doubles is one cache line: the per-axle loops stream these rows.
AXF_X0, AXF_KH, AXF_FORCE, AXF_KHAT, AXF_SCHUR, AXF_STATIC, AXF_DIRECTION, AXF_DAMPING = range(8)
N_AXF = 8
AXI_DOF, AXI_MASSLESS, AXI_MOTION, AXI_LAW, AXI_GROUP = 0, 1, 2, 3, 4
N_AXI = 5
# the motions ``motion`` (n_motions, segments, 4): per segment of uniform acceleration its start
# time (s), travel (m), speed (m/s) and acceleration (m/s²) (tikwrc.models.motion.Motion.table);
# a motion with fewer segments than the most is padded with segments that never start
MOTION_T, MOTION_S, MOTION_V, MOTION_A = 0, 1, 2, 3

# axle work ``axw`` (batch, n_axles, 8 or 14): shape row N0..N3, profile f, wheel pivot D,
# extension e, force F; where the run linearises its contact laws (the kernel's compile-time
# ``linearised``: a Hertz law or a damper) six more: the contact pass's linear spring ``F = −k (e − s)`` (k, s:
# the law's tangent and the damper folded in, see tikwrc.models.contact.linearise) and the
# damper's state — the extension, its rate and its rate's rate at t_n, and the step's
# ``h = a1 e_n + a4 ė_n + a5 ë_n``. (Linear undamped springs are kH, shift 0: the eight columns,
# one cache line per axle, are all the per-axle loops stream.)
AXW_F_PROFILE, AXW_PIVOT, AXW_EXT, AXW_FORCE = 4, 5, 6, 7
N_AXW_LINEAR = 8
AXW_STIFFNESS, AXW_SHIFT, AXW_EXT_N, AXW_RATE_N, AXW_RATE2_N, AXW_HISTORY = 8, 9, 10, 11, 12, 13
N_AXW = 14
# axle state ``axs`` (batch, n_axles, 3): element (-1 off the bridge), contact status, status at t_n
AXS_ELEM, AXS_STATUS, AXS_PREV = 0, 1, 2
N_AXS = 3

# the parameter blocks: the driver fills each from one dict of named entries
# (:func:`parameter_block`); the kernels read them by the index constants below, which follow
# the names' order (a test checks that they do)
#: float parameters ``par``: time step (s), Bathe's a0 … a7, the PCG tolerance, the end (m) of
#: the line of elements the wheels ride (the bridge's length; a modelled track's end), a tabulated profile's first
#: abscissa and spacing (m), HHT-α's 1/(1+α) (``mass_scale``), α/(1+α) (``hht_c``) and
#: α/(1+α)² (``hht_cm``) — 1, 0, 0 for Newmark — Zhai's ψ, φ, and the Newton test of a Hertz
#: law (relative to the axle's static load), and where that line of elements starts (m; 0 on a
#: bridge, before it on a modelled track)
PARAMETERS = ("dt", "a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7", "cg_tolerance", "length", "grid_x0", "grid_dx", "mass_scale", "hht_c", "hht_cm", "psi", "phi",
              "newton_tolerance", "rail_start")
(PAR_DT, PAR_A0, PAR_A1, PAR_A2, PAR_A3, PAR_A4, PAR_A5, PAR_A6, PAR_A7, PAR_CG_TOL, PAR_LENGTH, PAR_GRID_X0, PAR_GRID_DX, PAR_MSCALE, PAR_HHT_C,
 PAR_HHT_CM, PAR_PSI, PAR_PHI, PAR_NEWTON_TOLERANCE, PAR_RAIL_START) = range(len(PARAMETERS))
N_PAR = len(PARAMETERS)

#: integer parameters ``ipar``: bridge DOFs, vehicle DOFs, axles, elements, probes, recorded
#: wheels, profile terms, the PCG and contact-pass limits, the preconditioner, whether the
#: banded preconditioner is exact, the profile's kind, a grid's points, the motions' segments,
#: the rows of local defects (rail defects and wheel flats), the track probes' rows (after the
#: bridge probes' in ``pn``/``pdof``) and their first history channel, the rows of ``motion``
#: from one sample's motions to the next's (0: the batch's samples share one set), and the
#: sprung groups of the exact elimination chain (tikwrc.models.chain; 0: none, the iterated
#: preconditioner)
INT_PARAMETERS = ("n_bridge", "n_vehicle", "n_axles", "n_elements", "n_probes", "n_recorded", "n_terms",
                  "cg_max_iterations", "contact_max_iterations", "preconditioner", "exact_preconditioner",
                  "profile_kind", "grid_points", "motion_segments", "n_defects", "n_track_rows", "track_channel",
                  "motion_stride", "n_groups")
(IPAR_NB, IPAR_NV, IPAR_NAX, IPAR_NEL, IPAR_NPROBE, IPAR_NREC, IPAR_NTERMS, IPAR_CG_MAX,
 IPAR_CONTACT_MAX, IPAR_PRECOND, IPAR_EXACT_PRECOND, IPAR_PROFILE_MODE, IPAR_NGRID,
 IPAR_NSEGMENTS, IPAR_N_DEFECTS, IPAR_N_TRACK_ROWS, IPAR_TRACK_CHANNEL, IPAR_MOTION_STRIDE,
 IPAR_N_GROUPS) = range(len(INT_PARAMETERS))
N_IPAR = len(INT_PARAMETERS)
from tikwrc.base.registry import CONTACT_HERTZ, PRECOND_CHAIN, PRECOND_JACOBI, PRECOND_SGS  # noqa: E402,F401  (the kernels read them here)

# the elimination chain (tikwrc.models.chain, tikwrc.kernels.chain): per group ``gint`` (G, 7):
# its two DOFs (−1 pads), the range [first, last) of its wheels' axles (−1, −1: a body no wheel
# touches), whether the next group follows it in its vehicle's chain (a hand-over), the
# nearest groups with wheels after and before it in its chain (−1: none). Per sample and group
# ``gwork`` (B, G, 29): its block of K̂ (00, 10, 11; a pad's 11 is 1) and K̂ between the next
# group's DOFs and its own (i0 j0, i0 j1, i1 j0, i1 j1) — the same in every sample —, then this
# step's: the rows its wheels span, after which row it joins and leaves the front (−1: before
# the first), its wheels' terms of its block, and its factors: 1/D of each DOF, L between them,
# L of the four front rows to each DOF and L of the next group's DOFs to its own. Each row's
# coupling to the group of the wheels on it (the wheels' elimination), then its L to the group
# in the front when it was eliminated, are columns CH_COUPLING … of ``delta`` (B, nb + 4, 8).
GI_DOF0, GI_DOF1, GI_AXLE_LO, GI_AXLE_HI, GI_FOLLOWING, GI_NEXT_WHEELS, GI_PREV_WHEELS = range(7)
N_GI = 7
(GW_PIVOT, GW_COUPLING, GW_START, GW_END, GW_JOIN, GW_LEAVE, GW_DELTA, GW_DINV0, GW_L10, GW_DINV1,
 GW_ROWS0, GW_ROWS1, GW_NEXT) = 0, 3, 7, 8, 9, 10, 11, 14, 15, 16, 17, 21, 25
N_GW = 29
N_GW_STATIC = 7
CH_COUPLING, CH_L = 4, 6
N_DELTA_CHAINED = 8

# rail profile: a sum of sines ``prof`` (batch, terms, 3) or a grid ``grid`` (batch, points, 2);
# the local defects ``dft`` (n + points, 6: a row per rail defect and per wheel flat, then the
# tabulated defects' points), shared by the batch (tikwrc.models.defects.Defects.kernel_table)
PROFILE_SINES, PROFILE_GRID = 0, 1
from tikwrc.models.beam import BANDWIDTH as BEAM_BANDWIDTH  # noqa: E402
from tikwrc.models.defects import COSINE_DIP, FLAT, RAMP, STEP, TABLE, V_DIP  # noqa: E402,F401  (the kernels read them here)

# per-sample scalars ``bst`` (batch, 4): the time of the first separation (−1: none yet); the
# first and last rows of the wide band that the last factorisation's wheel terms touched
# (tikwrc.kernels.band; before the first, 0 and the last row: all of it); the sample's own
# step count, after which its launches leave it as it is (a sweep's batch runs to its longest)
BST_FIRST_SEPARATION, BST_FACTOR_FROM, BST_FACTOR_TO, BST_END = 0, 1, 2, 3
N_BST = 4
#: ``BST_END`` of a sample that runs for as many steps as it is launched for
NO_END = 2 ** 31 - 1

# the history ``hist`` (batch, chunk, channels): per probe, then per recorded wheel, then the
# per-step statistics; the channels' names are :class:`tikwrc.solve.recording.History`'s fields
# (the unloading is the largest 1 − F/Q0 over the axles with a static load Q0 > 0; the last, the
# axle that carries the largest force, the first of equals)
PROBE_CHANNELS = ("displacement", "acceleration")
PROBE_DISPLACEMENT, PROBE_ACCELERATION = range(len(PROBE_CHANNELS))
PROBE_STRIDE = len(PROBE_CHANNELS)
WHEEL_CHANNELS = ("wheel_displacement", "wheel_acceleration", "wheel_force")
WHEEL_DISPLACEMENT, WHEEL_ACCELERATION, WHEEL_FORCE = range(len(WHEEL_CHANNELS))
WHEEL_STRIDE = len(WHEEL_CHANNELS)
STATISTICS = ("force_min", "force_max", "separated", "cg_iterations", "contact_passes", "unsettled",
              "cg_unconverged", "unloading", "force_max_axle")
(STAT_FORCE_MIN, STAT_FORCE_MAX, STAT_SEPARATED, STAT_CG_ITERATIONS, STAT_CONTACT_ITERATIONS,
 STAT_UNSETTLED, STAT_CG_UNCONVERGED, STAT_UNLOADING, STAT_FORCE_MAX_AXLE) = range(len(STATISTICS))
N_STATS = len(STATISTICS)


#: load-effect probes, after the statistics: the bending moment (N·m) at each moment probe, then
#: the shear force (N) at each shear probe (written by tikwrc.kernels.effects through ``emap``)
EFFECT_CHANNELS = ("moment", "shear")
EFFECT_MOMENT, EFFECT_SHEAR = range(len(EFFECT_CHANNELS))


def probe_channel(probe, channel):
    """Channel of probe ``probe``'s ``channel`` (a PROBE_ index). Plain arithmetic, which
    :mod:`tikwrc.kernels.newmark` compiles for the kernels."""
    return PROBE_STRIDE * probe + channel


def wheel_channel(n_probes, wheel, channel):
    """Channel of recorded wheel ``wheel``'s ``channel`` (a WHEEL_ index)."""
    return PROBE_STRIDE * n_probes + WHEEL_STRIDE * wheel + channel


def statistic_channel(n_probes, n_recorded, statistic):
    """Channel of per-step statistic ``statistic`` (a STAT_ index)."""
    return PROBE_STRIDE * n_probes + WHEEL_STRIDE * n_recorded + statistic


def effect_channel(n_probes: int, n_recorded: int, n_moments: int, quantity: int, probe: int) -> int:
    """Channel of load-effect probe ``probe`` of ``quantity`` (an EFFECT_ index)."""
    return statistic_channel(n_probes, n_recorded, N_STATS) + quantity * n_moments + probe


#: a track probe row's channels: the weighted sum of its DOFs' displacements and velocities
TRACK_CHANNELS = ("track_displacement", "track_velocity")
TRACK_STRIDE = len(TRACK_CHANNELS)


def history_channels(n_probes: int, n_recorded: int, n_moments: int = 0, n_shears: int = 0,
                     n_track_rows: int = 0) -> int:
    """Channels per step: displacement and acceleration per probe, displacement, acceleration
    and contact force per recorded wheel, the per-step statistics, then the moment and shear
    probes, then displacement and velocity per track probe row."""
    return statistic_channel(n_probes, n_recorded, N_STATS) + n_moments + n_shears + TRACK_STRIDE * n_track_rows


def history_columns(n_probes: int, n_recorded: int, n_moments: int = 0, n_shears: int = 0,
                    n_track_rows: int = 0) -> dict[str, slice | int]:
    """Each history field's columns of ``hist``: a strided slice for the probe, wheel and track
    channels, one column for a statistic, a slice for each load effect's probes."""
    track0 = history_channels(n_probes, n_recorded, n_moments, n_shears)
    columns: dict[str, slice | int] = {
        "moment": slice(effect_channel(n_probes, n_recorded, n_moments, EFFECT_MOMENT, 0),
                        effect_channel(n_probes, n_recorded, n_moments, EFFECT_SHEAR, 0)),
        "shear": slice(effect_channel(n_probes, n_recorded, n_moments, EFFECT_SHEAR, 0),
                       effect_channel(n_probes, n_recorded, n_moments, EFFECT_SHEAR, n_shears))}
    for k, name in enumerate(TRACK_CHANNELS):
        columns[name] = slice(track0 + k, track0 + TRACK_STRIDE * n_track_rows, TRACK_STRIDE)
    for k, name in enumerate(PROBE_CHANNELS):
        columns[name] = slice(probe_channel(0, k), probe_channel(n_probes, 0), PROBE_STRIDE)
    for k, name in enumerate(WHEEL_CHANNELS):
        columns[name] = slice(wheel_channel(n_probes, 0, k), wheel_channel(n_probes, n_recorded, 0),
                              WHEEL_STRIDE)
    for k, name in enumerate(STATISTICS):
        columns[name] = statistic_channel(n_probes, n_recorded, k)
    return columns


def parameter_block(values: dict, names: tuple[str, ...], dtype) -> np.ndarray:
    """The parameter array whose entry ``i`` is ``values[names[i]]``; every name given once."""
    missing = [n for n in names if n not in values]
    unknown = [n for n in values if n not in names]
    if missing or unknown:
        raise ValueError(f"parameter block: missing {missing}, unknown {unknown}")
    return np.array([values[n] for n in names], dtype=dtype)


# the kernel's arrays by role: role -> {name: (dtype, ndim)}. One table: the argument packs
# of :func:`tikwrc.kernels.advance.advance`, the arrays the driver fills and the kernel functions'
# namespace all come from it. Shapes (batch B, bridge DOFs nb, all DOFs n, axles A):
#   model: par, ipar; bridge bands bkm (4, nb, w + 1: half-bandwidth w, 3 on a beam), free-DOF
#     mask, element (x0, l) and DOFs (n_el, 4), Rayleigh's α and β per bridge DOF (rayleigh (nb, 2): C = α M + β K row by row), the FE
#     modes phi of a modal bridge, the loads and the stopping test's weights (n);
#     probe shape rows pn, their DOFs pdof (n_probes, 4), the recorded wheels rec
#   vehicles: the vehicle rows' CSR [K̂, K, M, C] (vptr, vcol, vval), wheel axle of a vehicle
#     row (vwheel), the sprung bodies' inverse (or the explicit schemes' M⁻¹) as CSR (s*), the
#     elimination chain's groups (gint; one unused row without a chain)
#   axles: axf (A, 8), axi (A, 5), the motions (n_motions, segments, 4)
#   rail: a sum of sines prof (B, terms, 3) or a grid (B, points, 2); the defects and their points dft (n + points, 6)
#   state: u, v, a (B, n); HHT-α's carried term g; Zhai's previous acceleration a_previous
#     ((B, n) for Zhai, else (1, 1)); axle state axs (B, A, 3); per-sample scalars bst
#   work: the PCG vectors and scratch, the banded factors (fac, dinv) and contact
#     corrections (delta), axle work axw (B, A, 8 or 14), a modal bridge's φ at the axles psi,
#     the chain's group work gwork (B, G, 29) (a stand-in without a chain)
#   history: hist; the load effects' extremes env (B, n_el, 2, 4) (see tikwrc.kernels.effects)
#   (with load effects: the element matrices emat (2: K, M; n_el, 4, 4), the FE beam's stiffness LDLᵀ
#   kfac (n_fe + 3, 4: L, 1/D in column 0) and free mask efree, the history channel of each element
#   end's moment and shear emap (n_el, 2 ends, 2; -1: not a probe) in model, the elements' nodal loads
#   eload (B, n_el, 4) and the static deflection wfe (B, n_fe) in work; else stand-ins)
F64, I32 = "f64", "i32"
ARGUMENTS: dict[str, dict[str, tuple[str, int]]] = {
    "model": {"par": (F64, 1), "ipar": (I32, 1), "bkm": (F64, 3), "free": (F64, 1), "egeo": (F64, 2),
              "edof": (I32, 2), "rayleigh": (F64, 2), "emat": (F64, 4),
              "kfac": (F64, 2), "efree": (F64, 1), "emap": (I32, 3),
              "phi": (F64, 2), "load": (F64, 1), "dweight": (F64, 1),
              "pn": (F64, 2), "pdof": (I32, 2), "rec": (I32, 1)},
    "vehicles": {"vptr": (I32, 1), "vcol": (I32, 1), "vval": (F64, 2), "vwheel": (I32, 1),
                 "sptr": (I32, 1), "scol": (I32, 1), "sval": (F64, 1), "gint": (I32, 2)},
    "axles": {"axf": (F64, 2), "axi": (I32, 2), "motion": (F64, 3)},
    "rail": {"prof": (F64, 3), "grid": (F64, 3), "dft": (F64, 2)},
    "state": {"u": (F64, 2), "v": (F64, 2), "a": (F64, 2), "g": (F64, 2), "a_previous": (F64, 2),
              "axs": (I32, 3), "bst": (F64, 2)},
    "work": {"x": (F64, 2), "r": (F64, 2), "z": (F64, 2), "p": (F64, 2), "q": (F64, 2), "h": (F64, 2),
             "t": (F64, 2), "fac": (F64, 3), "dinv": (F64, 2), "delta": (F64, 3), "axw": (F64, 3),
             "psi": (F64, 3), "eload": (F64, 3), "wfe": (F64, 2), "gwork": (F64, 3)},
    "history": {"hist": (F64, 3), "env": (F64, 4)},
}


def static_extents(wide: int, linearised: bool, chained: bool) -> dict[str, tuple[int | None, ...]]:
    """The extents of the tables that a kernel variant knows when it is compiled (None: read at
    run time; see :class:`tikwrc.kernels.packs.FlatArray`): the bands' width (``wide`` + 1, or
    the beam's 4), the axles' and groups' columns. The driver holds the arrays to them
    (:func:`tikwrc.kernels.packs.check_extents`)."""
    width = wide + 1 if wide else BEAM_BANDWIDTH + 1
    return {"bkm": (4, None, width), "fac": (None, None, width),
            "delta": (None, None, N_DELTA_CHAINED if chained else width),
            "axw": (None, None, N_AXW if linearised else N_AXW_LINEAR), "axs": (None, None, N_AXS),
            "axi": (None, N_AXI), "axf": (None, N_AXF), "gwork": (None, None, N_GW), "gint": (None, N_GI),
            "edof": (None, 4), "egeo": (None, 2), "rayleigh": (None, 2), "vval": (None, 4), "bst": (None, N_BST)}


#: every array's name, role by role
ARRAY_NAMES = tuple(name for members in ARGUMENTS.values() for name in members)
#: the arrays' shapes (tikwrc.kernels.packs: the kernel takes every array flat) follow the
#: integer parameters in ``ipar``
SHAPES = ("ipar", len(INT_PARAMETERS))
