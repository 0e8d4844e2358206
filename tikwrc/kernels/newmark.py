"""Taichi: the implicit Newmark-β (and HHT-α) step of one sample, whole, and the kernels' arrays.

A sample's step — locate the axles, predict, form the residual, resolve the contact status with
factorisations and PCG solves, update, record — runs serially (:func:`tikwrc.kernels.advance.advance`
runs the samples of a batch in parallel, a chunk of steps per launch). Histories go to the
preallocated ``hist`` array, which the driver copies out once per chunk.

HHT-α's ``M a_{n+1} + (1+α) f_{n+1} − α f_n = (1+α) F_{n+1} − α F_n`` (f the internal forces,
contact springs included), divided by 1+α, is Newmark's equation with M scaled by 1/(1+α) and
the load ``F_{n+1} + G_n``, ``G_n = α/(1+α) (f_n − F_n)``; from the step that reached ``t_n``,
``f_n − F_n = (−M a_n + α (f_{n−1} − F_{n−1}))/(1+α)``, so ``G_n = −α/(1+α)² M a_n + α/(1+α)
G_{n−1}``, carried from step to step with ``G_0 = −α/(1+α) M a_0`` (the initial equilibrium):
one more band product, of ``a_n``, folded into the predictor's loop.

Newmark (Bathe's constants) solves ``K̂ u_{n+1} = F_{n+1} + H`` with
``H = M(a0 u + a2 v + a3 a) + C(a1 u + a4 v + a5 a)``. From the predictor ``x0`` the residual
needs no separate H: ``K̂ x0 − H = K x0 + M s_M + C s_C`` with ``s_M = a0 (x0 − u) − a2 v − a3 a``
and ``s_C = a1 (x0 − u) − a4 v − a5 a``, which are ``a`` and ``v + dt a`` (:func:`predict`) — two
band products (the beam's Rayleigh C folded in),
where forming H and then ``K̂ x0`` would take three. Then ``a_{n+1} = a0 (u_{n+1} − u_n) −
a2 v_n − a3 a_n`` and ``v_{n+1} = v_n + a6 a_n + a7 a_{n+1}``.
"""

import taichi as ti

from tikwrc.kernels.band import band_row
from tikwrc.kernels.cg import pcg, structural_product
from tikwrc.kernels.chain import chain_windows
from tikwrc.kernels.contact import (
    add_contact_residual,
    add_moving_forces,
    advance_dampers,
    contact_forces,
    locate_axles,
    prepare_contacts,
    rail_under,
    update_contact_status,
    wheel_pivots,
)
from tikwrc.kernels.layout import (
    AXF_STATIC,
    AXI_DOF,
    AXS_PREV,
    AXS_STATUS,
    AXW_F_PROFILE,
    AXW_FORCE,
    BAND_C,
    BAND_K,
    BAND_M,
    BST_FIRST_SEPARATION,
    IPAR_CONTACT_MAX,
    IPAR_N_TRACK_ROWS,
    IPAR_NAX,
    IPAR_NB,
    IPAR_NPROBE,
    IPAR_NREC,
    IPAR_NV,
    IPAR_TRACK_CHANNEL,
    PAR_A0,
    PAR_A2,
    PAR_A3,
    PAR_A6,
    PAR_A7,
    PAR_DT,
    PAR_HHT_C,
    PAR_HHT_CM,
    PAR_MSCALE,
    PROBE_ACCELERATION,
    PROBE_DISPLACEMENT,
    STAT_CG_ITERATIONS,
    STAT_CG_UNCONVERGED,
    STAT_CONTACT_ITERATIONS,
    STAT_FORCE_MAX,
    STAT_FORCE_MAX_AXLE,
    STAT_FORCE_MIN,
    STAT_SEPARATED,
    STAT_UNLOADING,
    STAT_UNSETTLED,
    TRACK_STRIDE,
    VV_C,
    VV_K,
    VV_M,
    WHEEL_ACCELERATION,
    WHEEL_DISPLACEMENT,
    WHEEL_FORCE,
)
from tikwrc.kernels.layout import probe_channel as _probe_channel
from tikwrc.kernels.layout import statistic_channel as _statistic_channel
from tikwrc.kernels.layout import wheel_channel as _wheel_channel

# the history layout's arithmetic (tikwrc.kernels.layout, plain Python) compiled for the kernels
probe_channel = ti.func(_probe_channel)
wheel_channel = ti.func(_wheel_channel)
statistic_channel = ti.func(_statistic_channel)


@ti.func
def two_band_row(S: ti.template(), i, ki, k1, k2, k3, mi, m1, m2, m3, s1, s2, s3):
    """Row ``i`` of ``K k + M m`` by scatter over the lower bands: ``ki, mi`` this row's entries
    of k and m, ``k1…k3, m1…m3`` the three rows before; returns row i's lower-band sum and the
    partial sums of rows i−1, i−2, i−3 with row i's upper-band terms added (row i−3 is then
    complete)."""
    si = (S.bkm[BAND_K, i, 0] * ki + S.bkm[BAND_K, i, 1] * k1 + S.bkm[BAND_K, i, 2] * k2
          + S.bkm[BAND_K, i, 3] * k3 + S.bkm[BAND_M, i, 0] * mi + S.bkm[BAND_M, i, 1] * m1
          + S.bkm[BAND_M, i, 2] * m2 + S.bkm[BAND_M, i, 3] * m3)
    return (si, s1 + S.bkm[BAND_K, i, 1] * ki + S.bkm[BAND_M, i, 1] * mi,
            s2 + S.bkm[BAND_K, i, 2] * ki + S.bkm[BAND_M, i, 2] * mi,
            s3 + S.bkm[BAND_K, i, 3] * ki + S.bkm[BAND_M, i, 3] * mi)


@ti.func
def hht_carry(S: ti.template(), b, row, mass_times_a):
    """HHT-α's ``G_n = −α/(1+α)² (M a_n) + α/(1+α) G_{n−1}`` on one row, kept for the next
    step and returned (see the module docstring)."""
    g = -S.par[PAR_HHT_CM] * mass_times_a + S.par[PAR_HHT_C] * S.g[b, row]
    S.g[b, row] = g
    return g


#: the predictor's constants, read from ``par`` once per step
Predictor = ti.types.struct(dt=ti.f64, mass_scale=ti.f64)


@ti.func
def predict(S: ti.template(), b, i, constants, hht: ti.template()):
    """Row ``i``'s predictor ``x0 = u + dt v + dt²/2 a`` (stored in ``S.x``), its ``s_M`` (scaled
    by 1/(1+α) for HHT-α) and ``s_C``; returns those, ``a_n`` and the row's terms of the stopping
    test's norms of ``x0 − u`` and ``x0``. ``constants``: a :data:`Predictor`.

    With Newmark's constants (``a0 dt = a2``, ``a0 dt²/2 = a3 + 1``, ``a1 dt = a4 + 1``,
    ``a1 dt²/2 = a5 + dt``), ``s_M = a0 (x0 − u) − a2 v − a3 a`` is ``a`` and ``s_C`` is
    ``v + dt a``: computed so, without the cancellation of the terms of order v/dt."""
    dt = constants.dt
    u = S.u[b, i]
    v = S.v[b, i]
    a = S.a[b, i]
    x = u + dt * v + 0.5 * dt * dt * a
    S.x[b, i] = x
    w = S.dweight[i]
    s_m = a
    if ti.static(hht):
        s_m *= constants.mass_scale
    s_c = v + dt * a
    return x, s_m, s_c, a, w * (x - u) * (x - u), w * x * x


@ti.func
def predictor_residual(S: ti.template(), b, hht: ti.template()):
    """``x = x0 = u + dt v + dt²/2 a`` and ``h = F − (K x0 + M s_M + C s_C)``, the structural
    residual of the predictor (vehicle loads and moving forces in F; no contact yet). Returns the
    stopping test's norms of ``x0 − u`` and ``x0``.

    On the beam rows, ``K (x0 + β s_C) + M (s_M + α s_C)`` is one scatter loop over both bands
    with the predictor computed row by row inside it. For HHT-α (``hht``) ``s_M`` is scaled by
    1/(1+α) and ``G_n`` added, its ``M a_n`` accumulated in the same loop.
    """
    nb = S.ipar[IPAR_NB]
    n = nb + S.ipar[IPAR_NV]
    constants = Predictor(dt=S.par[PAR_DT], mass_scale=S.par[PAR_MSCALE])
    increment2 = 0.0
    total2 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    k1 = 0.0
    k2 = 0.0
    k3 = 0.0
    m1 = 0.0
    m2 = 0.0
    m3 = 0.0
    g1 = 0.0  # the same scatter for M a_n (HHT only)
    g2 = 0.0
    g3 = 0.0
    c1 = 0.0
    c2 = 0.0
    c3 = 0.0
    if ti.static(S.modal):  # diagonal K, M, C (BAND_C) on the modal coordinates
        for i in range(nb):
            x, s_m, s_c, a, d_increment2, d_total2 = predict(S, b, i, constants, hht)
            increment2 += d_increment2
            total2 += d_total2
            value = -(S.bkm[BAND_K, i, 0] * x + S.bkm[BAND_M, i, 0] * s_m + S.bkm[BAND_C, i, 0] * s_c)
            if ti.static(hht):
                value += hht_carry(S, b, i, S.bkm[BAND_M, i, 0] * a)
            S.h[b, i] = value
            S.r[b, i] = value
            S.z[b, i] = value
    elif ti.static(S.wide):  # a wide band: its C stored (a track's dampers), three products
        for i in range(nb):
            x, s_m, s_c, a, d_increment2, d_total2 = predict(S, b, i, constants, hht)
            increment2 += d_increment2
            total2 += d_total2
            S.t[b, i] = s_m
            S.q[b, i] = s_c
        for i in range(nb):
            value = -(band_row(S, BAND_K, b, i, S.x) + band_row(S, BAND_M, b, i, S.t)
                      + band_row(S, BAND_C, b, i, S.q))
            if ti.static(hht):
                value += hht_carry(S, b, i, band_row(S, BAND_M, b, i, S.a))
            S.h[b, i] = value
            S.r[b, i] = value
            S.z[b, i] = value
    else:
        for i in range(nb):
            x, s_m, s_c, a, d_increment2, d_total2 = predict(S, b, i, constants, hht)
            increment2 += d_increment2
            total2 += d_total2
            ki = x + S.rayleigh[i, 1] * s_c    # what K multiplies
            mi = s_m + S.rayleigh[i, 0] * s_c  # what M multiplies
            si, s1, s2, s3 = two_band_row(S, i, ki, k1, k2, k3, mi, m1, m2, m3, s1, s2, s3)
            gi = 0.0
            if ti.static(hht):
                gi = (S.bkm[BAND_M, i, 0] * a + S.bkm[BAND_M, i, 1] * c1 + S.bkm[BAND_M, i, 2] * c2
                      + S.bkm[BAND_M, i, 3] * c3)
                g1 += S.bkm[BAND_M, i, 1] * a
                g2 += S.bkm[BAND_M, i, 2] * a
                g3 += S.bkm[BAND_M, i, 3] * a
            if i >= 3:  # h, and the first pass's r and preconditioner input z, all the same here
                value = -s3
                if ti.static(hht):
                    value += hht_carry(S, b, i - 3, g3)
                S.h[b, i - 3] = value
                S.r[b, i - 3] = value
                S.z[b, i - 3] = value
            s3 = s2
            s2 = s1
            s1 = si
            k3 = k2
            k2 = k1
            k1 = ki
            m3 = m2
            m2 = m1
            m1 = mi
            if ti.static(hht):
                g3 = g2
                g2 = g1
                g1 = gi
                c3 = c2
                c2 = c1
                c1 = a
        for k in ti.static(range(3)):
            row = nb - 3 + k
            if row >= 0:
                value = -(s3 if k == 0 else (s2 if k == 1 else s1))
                if ti.static(hht):
                    value += hht_carry(S, b, row, g3 if k == 0 else (g2 if k == 1 else g1))
                S.h[b, row] = value
                S.r[b, row] = value
                S.z[b, row] = value
    for i in range(nb, n):
        x, s_m, s_c, a, d_increment2, d_total2 = predict(S, b, i, constants, hht)
        increment2 += d_increment2
        total2 += d_total2
        S.t[b, i] = s_m
        S.q[b, i] = s_c
    for r in range(S.ipar[IPAR_NV]):  # vehicle rows: F − (K x0 + M s_M + C s_C)
        total = S.load[nb + r]
        mass_times_a = 0.0
        for j in range(S.vptr[r], S.vptr[r + 1]):
            c = S.vcol[j]
            total -= S.vval[j, VV_K] * S.x[b, c] + S.vval[j, VV_M] * S.t[b, c] + S.vval[j, VV_C] * S.q[b, c]
            if ti.static(hht):
                mass_times_a += S.vval[j, VV_M] * S.a[b, c]
        if ti.static(hht):
            total += hht_carry(S, b, nb + r, mass_times_a)
        S.h[b, nb + r] = total
        S.r[b, nb + r] = total
    add_moving_forces(S, b, (S.h, S.r, S.z))
    return increment2, total2


@ti.func
def contact_residual(S: ti.template(), b, first_pass, increment2, total2):
    """``r = F + H − K̂ x`` for the current contact status, with the beam rows of ``z`` set to
    it (the preconditioner's input): on the first pass the contact springs at the predictor
    added to ``r = z = h``; after a status change, ``h − K̂_s (x − x0)`` and the springs, and the
    stopping test's norms of the current iterate. Returns those norms."""
    nb = S.ipar[IPAR_NB]
    n = nb + S.ipar[IPAR_NV]
    if first_pass:  # r = z = h already (written by predictor_residual)
        add_contact_residual(S, b, S.x, (S.r, S.z))
    else:
        dt = S.par[PAR_DT]
        increment2 = 0.0
        total2 = 0.0
        for i in range(n):
            x = S.x[b, i]
            u = S.u[b, i]
            S.t[b, i] = x - (u + dt * S.v[b, i] + 0.5 * dt * dt * S.a[b, i])
            w = S.dweight[i]
            increment2 += w * (x - u) * (x - u)
            total2 += w * x * x
        structural_product(S, b, S.t, S.q)
        for i in range(n):
            S.r[b, i] = S.h[b, i] - S.q[b, i]
        add_contact_residual(S, b, S.x, (S.r,))
        for i in range(nb):
            S.z[b, i] = S.r[b, i]
    return increment2, total2


@ti.func
def record(S: ti.template(), b, s, t, cg_iterations, passes, unsettled, unconverged):
    """Write step ``s`` of sample ``b`` into ``hist``: probes, recorded wheels, statistics."""
    n_probe = S.ipar[IPAR_NPROBE]
    for p in range(n_probe):
        disp = 0.0
        acc = 0.0
        if ti.static(S.modal):  # pn holds φ_j(x_p) of every mode
            for j in range(S.ipar[IPAR_NB]):
                disp += S.pn[p, j] * S.u[b, j]
                acc += S.pn[p, j] * S.a[b, j]
        else:
            for k in ti.static(range(4)):
                disp += S.pn[p, k] * S.u[b, S.pdof[p, k]]
                acc += S.pn[p, k] * S.a[b, S.pdof[p, k]]
        S.hist[b, s, probe_channel(p, PROBE_DISPLACEMENT)] = disp
        S.hist[b, s, probe_channel(p, PROBE_ACCELERATION)] = acc
    if ti.static(S.wide):  # a modelled track's probe rows: displacement and velocity
        for r in range(S.ipar[IPAR_N_TRACK_ROWS]):
            row = n_probe + r
            disp = 0.0
            vel = 0.0
            for k in ti.static(range(4)):
                disp += S.pn[row, k] * S.u[b, S.pdof[row, k]]
                vel += S.pn[row, k] * S.v[b, S.pdof[row, k]]
            S.hist[b, s, S.ipar[IPAR_TRACK_CHANNEL] + TRACK_STRIDE * r] = disp
            S.hist[b, s, S.ipar[IPAR_TRACK_CHANNEL] + TRACK_STRIDE * r + 1] = vel
    n_rec = S.ipar[IPAR_NREC]
    for j in range(n_rec):
        w = S.rec[j]
        dof = S.axi[w, AXI_DOF]
        disp = 0.0
        acc = 0.0
        if dof >= 0:
            disp = S.u[b, dof]
            acc = S.a[b, dof]
        else:  # a moving force rides on the rail: report the rail under it
            disp = rail_under(S, b, w, S.u) + S.axw[b, w, AXW_F_PROFILE]
            acc = rail_under(S, b, w, S.a)
        S.hist[b, s, wheel_channel(n_probe, j, WHEEL_DISPLACEMENT)] = disp
        S.hist[b, s, wheel_channel(n_probe, j, WHEEL_ACCELERATION)] = acc
        S.hist[b, s, wheel_channel(n_probe, j, WHEEL_FORCE)] = S.axw[b, w, AXW_FORCE]
    force_min = 1e300
    force_max = -1e300
    loaded_most = 0
    unloading = -1e300
    separated = 0
    for w in range(S.ipar[IPAR_NAX]):
        force = S.axw[b, w, AXW_FORCE]
        force_min = ti.min(force_min, force)
        if force > force_max:
            loaded_most = w
        force_max = ti.max(force_max, force)
        static = S.axf[w, AXF_STATIC]
        if static > 0.0:
            unloading = ti.max(unloading, 1.0 - force / static)
        if S.axi[w, AXI_DOF] >= 0 and S.axs[b, w, AXS_STATUS] == 0:
            separated += 1
            if S.axs[b, w, AXS_PREV] == 1 and S.bst[b, BST_FIRST_SEPARATION] < 0.0:
                S.bst[b, BST_FIRST_SEPARATION] = t
    stats = statistic_channel(n_probe, n_rec, 0)
    S.hist[b, s, stats + STAT_FORCE_MIN] = force_min
    S.hist[b, s, stats + STAT_FORCE_MAX] = force_max
    S.hist[b, s, stats + STAT_SEPARATED] = separated
    S.hist[b, s, stats + STAT_CG_ITERATIONS] = cg_iterations
    S.hist[b, s, stats + STAT_CONTACT_ITERATIONS] = passes
    S.hist[b, s, stats + STAT_UNSETTLED] = unsettled
    S.hist[b, s, stats + STAT_CG_UNCONVERGED] = unconverged
    S.hist[b, s, stats + STAT_UNLOADING] = unloading
    S.hist[b, s, stats + STAT_FORCE_MAX_AXLE] = loaded_most


@ti.func
def newmark_step(S: ti.template(), b, s, t, hht: ti.template()):
    """Advance sample ``b`` from ``t − dt`` to ``t``; record it as chunk row ``s``."""
    locate_axles(S, b, t)
    if ti.static(S.chained):
        chain_windows(S, b, t)
    prepare_contacts(S, b)
    increment2, total2 = predictor_residual(S, b, hht)
    for w in range(S.ipar[IPAR_NAX]):
        S.axs[b, w, AXS_PREV] = S.axs[b, w, AXS_STATUS]
    passes = 0
    cg_iterations = 0
    unconverged = 0
    unsettled = 1
    while passes < S.ipar[IPAR_CONTACT_MAX]:
        wheel_pivots(S, b)
        increment2, total2 = contact_residual(S, b, passes == 0, increment2, total2)
        passes += 1
        iterations, converged = pcg(S, b, increment2, total2)
        cg_iterations += iterations
        if converged == 0:
            unconverged = 1
        if update_contact_status(S, b, S.x) == 0:
            unsettled = 0
            break
    contact_forces(S, b)
    advance_dampers(S, b)
    update_state(S, b)
    record(S, b, s, t, cg_iterations, passes, unsettled, unconverged)


@ti.func
def update_state(S: ti.template(), b):
    """Newmark's update to the solved step: ``a_{n+1} = a0 (x − u_n) − a2 v_n − a3 a_n``,
    ``v_{n+1} = v_n + a6 a_n + a7 a_{n+1}``, ``u_{n+1} = x``."""
    a0, a2, a3, a6, a7 = S.par[PAR_A0], S.par[PAR_A2], S.par[PAR_A3], S.par[PAR_A6], S.par[PAR_A7]
    for i in range(S.ipar[IPAR_NB] + S.ipar[IPAR_NV]):
        a_new = a0 * (S.x[b, i] - S.u[b, i]) - a2 * S.v[b, i] - a3 * S.a[b, i]
        S.v[b, i] = S.v[b, i] + (a6 * S.a[b, i] + a7 * a_new)
        S.a[b, i] = a_new
        S.u[b, i] = S.x[b, i]


__all__ = ["newmark_step"]
