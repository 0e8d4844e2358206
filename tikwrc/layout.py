"""Index constants shared by the Taichi kernels and the driver that fills their arrays.

Plain integers, no Taichi import: the driver (numpy) and the kernels (Taichi) agree on the
layout through this module alone.
"""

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

# axle model ``axf`` (n_axles, 6) and ``axi`` (n_axles, 2): start x, kH, moving force, the
# wheel's diagonal of the vehicle's K̂, the Schur term its sprung bodies give back, and the
# static axle load on a rigid level rail (N)
AXF_X0, AXF_KH, AXF_FORCE, AXF_KHAT, AXF_SCHUR, AXF_STATIC = 0, 1, 2, 3, 4, 5
AXI_DOF, AXI_MASSLESS = 0, 1

# axle work ``axw`` (batch, n_axles, 8): shape row N0..N3, profile f, wheel pivot D, extension e, force F
AXW_F_PROFILE, AXW_PIVOT, AXW_EXT, AXW_FORCE = 4, 5, 6, 7
N_AXW = 8
# axle state ``axs`` (batch, n_axles, 3): element (-1 off the bridge), contact status, status at t_n
AXS_ELEM, AXS_STATUS, AXS_PREV = 0, 1, 2
N_AXS = 3

# float parameters ``par``
# (PAR_ALPHA, PAR_BETA: Rayleigh's; PAR_MSCALE = 1/(1+α_HHT), PAR_HHT_C = α/(1+α),
# PAR_HHT_CM = α/(1+α)²: HHT-α's, 1, 0, 0 for Newmark)
# (PAR_PSI, PAR_PHI: Zhai's ψ, φ)
(PAR_DT, PAR_SPEED, PAR_A0, PAR_A1, PAR_A2, PAR_A3, PAR_A4, PAR_A5, PAR_A6, PAR_A7,
 PAR_ALPHA, PAR_BETA, PAR_CG_TOL, PAR_LENGTH, PAR_GRID_X0, PAR_GRID_DX, PAR_MSCALE, PAR_HHT_C,
 PAR_HHT_CM, PAR_PSI, PAR_PHI) = range(21)
N_PAR = 21

# integer parameters ``ipar``
(IPAR_NB, IPAR_NV, IPAR_NAX, IPAR_NEL, IPAR_NPROBE, IPAR_NREC, IPAR_NTERMS, IPAR_CG_MAX,
 IPAR_CONTACT_MAX, IPAR_PRECOND, IPAR_EXACT_PRECOND, IPAR_PROFILE_MODE, IPAR_NGRID) = range(13)
N_IPAR = 13
PRECOND_SGS, PRECOND_JACOBI = 0, 1
# rail profile: a sum of sines ``prof`` (batch, terms, 3) or a grid ``grid`` (batch, points, 2)
PROFILE_SINES, PROFILE_GRID = 0, 1

# per-sample scalars ``bst`` (batch, 4)
BST_FIRST_SEPARATION = 0
N_BST = 4

# per-step statistics appended after the probe and wheel channels of ``hist``
# (the unloading is the largest 1 − F/Q0 over the axles with a static load Q0 > 0)
(STAT_FORCE_MIN, STAT_FORCE_MAX, STAT_SEPARATED, STAT_CG_ITERATIONS, STAT_CONTACT_ITERATIONS,
 STAT_UNSETTLED, STAT_CG_UNCONVERGED, STAT_UNLOADING) = range(8)
N_STATS = 8


def history_channels(n_probes: int, n_recorded: int) -> int:
    """Channels per step: displacement and acceleration per probe, displacement, acceleration
    and contact force per recorded wheel, then the per-step statistics."""
    return 2 * n_probes + 3 * n_recorded + N_STATS
