"""Taichi: the 3D crossing's step (a frame bridge, 3D vehicles, the WRC element per wheel,
vertical and lateral), a chunk of steps in one launch; the algorithm is
:mod:`tikwrc.solve.frame_kernels`'s.

Each step: the Newmark (or HHT-α) right-hand side from the CSRs of M and C; the wheels located
on their rail lines' elements (binary search, Hermite weights in both planes, the railhead's
twist term) and each wheel's two springs' rows gathered; then the contact passes, each a PCG on
the springs' forces ``((sK)⁻¹ + G A⁻¹ Gᵀ) λ = G A⁻¹ b − r`` from the last step's forces, whose
product applies ``A⁻¹`` exactly (one solve with the constant factor ``P A Pᵀ = L D Lᵀ``) and
whose preconditioner is that system built from the table of ``A⁻¹`` between the DOFs the
springs touch, kept within a window along the rails, in the banded order of the wheels along x,
factored (banded Cholesky) in each pass (a preconditioner kept for ten steps took twice the
iterations on the 5-span viaduct: the wheels move along the elements). A spring
out of contact keeps its row as the identity (the band's layout never changes).

Everything runs serially inside one single-iteration parallel loop (one sample; design.md §6).
Layout: :mod:`tikwrc.kernels.frame_layout`.
"""

from collections import namedtuple

import taichi as ti

from tikwrc.kernels.contact import hermite
from tikwrc.kernels.frame_layout import (
    ARGUMENTS,
    ARRAY_NAMES,
    CNT_FAILURE,
    CNT_ITERATIONS,
    CNT_PASSES,
    CNT_UNSETTLED,
    DW_RHS,
    DW_SOLVED,
    DW_TMP,
    DW_TRIAL_U,
    DW_VEC,
    FAIL_PCG,
    FAIL_PIVOT,
    FI_BAND,
    FI_DOF,
    FI_MAX_ITERATIONS,
    FI_MAX_PASSES,
    FI_WHEELS,
    FP_A0,
    FP_A1,
    FP_A2,
    FP_A3,
    FP_A4,
    FP_A5,
    FP_ALPHA,
    FP_DT,
    FP_GAMMA,
    FP_SCALE,
    FP_SPEED,
    FP_TOLERANCE,
    FP_WINDOW,
    MAT_C,
    MAT_K,
    MAT_M,
    SHAPES,
    SLOTS,
    SW_DIR,
    SW_LAM,
    SW_PROD,
    SW_PROF,
    SW_RES,
    SW_X,
    SW_Z,
)
from tikwrc.kernels.packs import fill_packs, pack_members, pack_types

#: one argument pack type per role of :data:`tikwrc.kernels.frame_layout.ARGUMENTS`
PACKS = pack_types(ARGUMENTS)
FrameModelPack, FrameStatePack, FrameWorkPack, FrameHistoryPack = PACKS.values()
Arrays = namedtuple("Arrays", ARRAY_NAMES)  # type: ignore[misc]


def namespace(packs) -> Arrays:
    """The kernel functions' ``S``: every array by name (called at compile time, inside the
    kernel's loop: :func:`tikwrc.kernels.packs.pack_members`)."""
    return Arrays(**pack_members(packs, ARGUMENTS, SHAPES))


def pack_arguments(arrays: dict) -> dict:
    """The kernel's argument packs (role -> pack) from its flat arrays by name."""
    return fill_packs(PACKS, ARGUMENTS, arrays)


@ti.func
def factor_solve(S: ti.template(), src: ti.template(), dst: ti.template()):
    """``dw[dst] = A⁻¹ dw[src]`` by the constant factor ``P A Pᵀ = L D Lᵀ``: permute, forward
    with the unit L, divide by D, backward with the unit Lᵀ (each by its rows: a row's sum
    gathers the values already known), permute back (through DW_TMP)."""
    n = S.fi[FI_DOF]
    for i in range(n):
        S.dw[DW_TMP, S.perm[i]] = S.dw[src, i]
    for i in range(n):
        s = S.dw[DW_TMP, i]
        for k in range(S.l_ptr[i], S.l_ptr[i + 1]):
            s -= S.l_val[k] * S.dw[DW_TMP, S.l_col[k]]
        S.dw[DW_TMP, i] = s
    for r in range(n):
        i = n - 1 - r
        s = S.dw[DW_TMP, i] / S.d[i]
        for k in range(S.lt_ptr[i], S.lt_ptr[i + 1]):
            s -= S.lt_val[k] * S.dw[DW_TMP, S.lt_col[k]]
        S.dw[DW_TMP, i] = s
    for i in range(n):
        S.dw[dst, i] = S.dw[DW_TMP, S.perm[i]]


@ti.func
def product(S: ti.template(), matrix, src: ti.template(), i):
    """Row i of CSR ``matrix`` (MAT_*) times the state vector ``src``."""
    value = 0.0
    for k in range(S.mat_ptr[matrix, i], S.mat_ptr[matrix, i + 1]):
        value += S.mat_val[k] * src[S.mat_col[k]]
    return value


@ti.func
def product_dw(S: ti.template(), matrix, src: ti.template(), i):
    """Row i of CSR ``matrix`` (MAT_*) times ``dw[src]``."""
    value = 0.0
    for k in range(S.mat_ptr[matrix, i], S.mat_ptr[matrix, i + 1]):
        value += S.mat_val[k] * S.dw[src, S.mat_col[k]]
    return value


@ti.func
def table_entry(S: ti.template(), q, p):
    """``A⁻¹`` between table DOFs q and p (0 outside q's row window or where either is none)."""
    value = 0.0
    if q >= 0 and p >= 0:
        if p >= S.t_lo[q] and p < S.t_hi[q]:
            value = S.t_val[S.t_off[q] + p - S.t_lo[q]]
    return value


@ti.func
def locate(S: ti.template(), s, t):
    """Each wheel's two springs' rows at time t: ``c_dof``, ``c_tab`` (table index, −1: none)
    and ``c_w`` over SLOTS slots (the vehicle's DOF first, then the rail element's), the rails'
    profiles ``c_prof`` (chunk row s) and x ``c_x``."""
    speed = S.fp[FP_SPEED]
    for w in range(S.fi[FI_WHEELS]):
        x = S.w_x0[w] + speed * t
        line = S.w_line[w]
        count = S.line_n[line]
        for kind in ti.static(range(2)):
            c = 2 * w + kind
            S.sw[SW_X, c] = x
            S.sw[SW_PROF, c] = S.prof[s, w, kind]
            S.c_dof[c, 0] = S.w_dof[w, kind]
            S.c_tab[c, 0] = S.w_tab[w, kind]
            S.c_w[c, 0] = 1.0
            for k in ti.static(range(1, SLOTS)):
                S.c_dof[c, k] = 0
                S.c_tab[c, k] = -1
                S.c_w[c, k] = 0.0
        if x >= S.line_x[line, 0] and x <= S.line_x[line, count - 1]:
            lo = 0
            hi = count - 1
            while hi - lo > 1:  # the element k with line_x[k] <= x < line_x[k + 1]
                mid = (lo + hi) // 2
                if S.line_x[line, mid] <= x:
                    lo = mid
                else:
                    hi = mid
            length = S.line_x[line, lo + 1] - S.line_x[line, lo]
            local = ti.min(ti.max(x - S.line_x[line, lo], 0.0), length)
            xi = local / length
            shape = hermite(local, length)
            head = S.line_head[line]
            lateral = ti.Vector([shape[0], -shape[1], shape[2], -shape[3], head * (1.0 - xi), head * xi])
            for k in ti.static(range(4)):
                dof = S.e_dof[line, lo, k]
                if dof >= 0:
                    S.c_dof[2 * w, 1 + k] = dof
                    S.c_tab[2 * w, 1 + k] = S.e_tab[line, lo, k]
                    S.c_w[2 * w, 1 + k] = -shape[k]
            for k in ti.static(range(6)):
                dof = S.e_dof[line, lo, 4 + k]
                if dof >= 0:
                    S.c_dof[2 * w + 1, 1 + k] = dof
                    S.c_tab[2 * w + 1, 1 + k] = S.e_tab[line, lo, 4 + k]
                    S.c_w[2 * w + 1, 1 + k] = -lateral[k]


@ti.func
def row_dot(S: ti.template(), c, src: ti.template()):
    """Spring c's row of G times ``dw[src]``."""
    value = 0.0
    for k in range(SLOTS):
        value += S.c_w[c, k] * S.dw[src, S.c_dof[c, k]]
    return value


@ti.func
def extension(S: ti.template(), c, src: ti.template()):
    """Spring c's ``G u − r`` for u = ``dw[src]``."""
    return row_dot(S, c, src) - S.sw[SW_PROF, c]


@ti.func
def add_springs(S: ti.template(), dst: ti.template(), src: ti.template(), factor):
    """``dw[dst] += factor Gᵀ sw[src]`` over the springs of the trial status."""
    for c in range(2 * S.fi[FI_WHEELS]):
        if S.trial[c // 2] != 0:
            for k in range(SLOTS):
                row = S.c_dof[c, k]
                S.dw[dst, row] = S.dw[dst, row] + factor * S.c_w[c, k] * S.sw[src, c]


@ti.func
def build_preconditioner(S: ti.template()):
    """The springs' capacitance from the table for the trial status ``S.trial``, in the band
    ``S.cap`` (row i, k = i − j), factored in place (banded Cholesky); a pivot that is not
    positive sets the failure code."""
    n_c = 2 * S.fi[FI_WHEELS]
    band = S.fi[FI_BAND]
    window = S.fp[FP_WINDOW]
    scale = S.fp[FP_SCALE]
    failure = 0
    for i in range(n_c):
        active_i = S.trial[i // 2]
        for k in range(band + 1):
            j = i - k
            value = 0.0
            if j >= 0:
                if active_i != 0 and S.trial[j // 2] != 0:
                    if ti.abs(S.sw[SW_X, i] - S.sw[SW_X, j]) <= window:
                        # the vehicle's DOF (slot 0) and the rail's (the others) are in separate
                        # blocks of A: no cross terms
                        value = S.c_w[i, 0] * S.c_w[j, 0] * table_entry(S, S.c_tab[i, 0], S.c_tab[j, 0])
                        # the rail's: row q of the table reaches every DOF of spring j's
                        # element (the table's reach is the window + two elements)
                        for a in range(1, SLOTS):
                            wa = S.c_w[i, a]
                            q = S.c_tab[i, a]
                            if wa != 0.0 and q >= 0:
                                row = S.t_off[q] - S.t_lo[q]
                                for b in range(1, SLOTS):
                                    p = S.c_tab[j, b]
                                    if p >= 0:
                                        value += wa * S.c_w[j, b] * S.t_val[row + p]
                    if k == 0:
                        value += 1.0 / (scale * S.c_k[i])
                elif k == 0:
                    value = 1.0
            S.cap[i, k] = value
    for i in range(n_c):
        for kk in range(ti.min(band, i)):
            k = ti.min(band, i) - kk
            j = i - k
            s = S.cap[i, k]
            for m in range(ti.max(i - band, 0), j):
                s -= S.cap[i, i - m] * S.cap[j, j - m]
            S.cap[i, k] = s / S.cap[j, 0]
        s = S.cap[i, 0]
        for m in range(ti.max(i - band, 0), i):
            s -= S.cap[i, i - m] ** 2
        if s > 0.0:
            S.cap[i, 0] = ti.sqrt(s)
        else:
            S.cap[i, 0] = 1.0
            failure = FAIL_PIVOT
    return failure


@ti.func
def apply_preconditioner(S: ti.template()):
    """``S.z = P⁻¹ S.res`` by the banded Cholesky factor in ``S.cap``."""
    n_c = 2 * S.fi[FI_WHEELS]
    band = S.fi[FI_BAND]
    for i in range(n_c):
        s = S.sw[SW_RES, i]
        for k in range(1, ti.min(band, i) + 1):
            s -= S.cap[i, k] * S.sw[SW_Z, i - k]
        S.sw[SW_Z, i] = s / S.cap[i, 0]
    for r in range(n_c):
        i = n_c - 1 - r
        s = S.sw[SW_Z, i]
        for k in range(1, ti.min(band, n_c - 1 - i) + 1):
            s -= S.cap[i + k, k] * S.sw[SW_Z, i + k]
        S.sw[SW_Z, i] = s / S.cap[i, 0]


@ti.func
def springs_pass(S: ti.template(), s):
    """One contact pass for the trial status ``S.trial``: PCG on the springs' forces λ from
    their last values (the springs now out of contact at 0), its first iterate ``u = A⁻¹ (b −
    Gᵀ λ)`` and each iteration one solve, u updated with λ; the residual is the springs'
    ``G u − r − λ / (sK)``, PCG stops when its norm is ``tolerance`` times the springs'
    extensions'. ``S.dw[DW_TRIAL_U]`` holds the pass's u. Returns
    the failure code (0: none); counts the iterations."""
    n = S.fi[FI_DOF]
    n_w = S.fi[FI_WHEELS]
    n_c = 2 * n_w
    scale = S.fp[FP_SCALE]
    failure = 0
    for i in range(n):
        S.dw[DW_VEC, i] = S.dw[DW_RHS, i]
    for c in range(n_c):
        if S.trial[c // 2] == 0:
            S.sw[SW_LAM, c] = 0.0
    add_springs(S, DW_VEC, SW_LAM, -1.0)
    factor_solve(S, DW_VEC, DW_TRIAL_U)
    reference = 0.0
    residual = 0.0
    for c in range(n_c):
        S.sw[SW_RES, c] = 0.0
        if S.trial[c // 2] != 0:
            e = extension(S, c, DW_TRIAL_U)
            S.sw[SW_RES, c] = e - S.sw[SW_LAM, c] / (scale * S.c_k[c])
            reference += e ** 2
            residual += S.sw[SW_RES, c] ** 2
    stop = S.fp[FP_TOLERANCE] ** 2 * reference
    if residual > stop:
        failure = build_preconditioner(S)
    if residual > stop and failure == 0:
        apply_preconditioner(S)
        rz = 0.0
        for c in range(n_c):
            S.sw[SW_DIR, c] = S.sw[SW_Z, c]
            rz += S.sw[SW_RES, c] * S.sw[SW_Z, c]
        converged = 0
        iteration = 0
        while iteration < S.fi[FI_MAX_ITERATIONS] and converged == 0:
            iteration += 1
            for i in range(n):
                S.dw[DW_VEC, i] = 0.0
            add_springs(S, DW_VEC, SW_DIR, 1.0)
            factor_solve(S, DW_VEC, DW_SOLVED)
            curvature = 0.0
            for c in range(n_c):
                image = 0.0
                if S.trial[c // 2] != 0:
                    image = S.sw[SW_DIR, c] / (scale * S.c_k[c]) + row_dot(S, c, DW_SOLVED)
                S.sw[SW_PROD, c] = image
                curvature += S.sw[SW_DIR, c] * image
            step = rz / curvature
            residual = 0.0
            for c in range(n_c):
                S.sw[SW_LAM, c] = S.sw[SW_LAM, c] + step * S.sw[SW_DIR, c]
                S.sw[SW_RES, c] = S.sw[SW_RES, c] - step * S.sw[SW_PROD, c]
                residual += S.sw[SW_RES, c] ** 2
            for i in range(n):
                S.dw[DW_TRIAL_U, i] = S.dw[DW_TRIAL_U, i] - step * S.dw[DW_SOLVED, i]
            if residual <= stop:
                converged = 1
            else:
                apply_preconditioner(S)
                rz_new = 0.0
                for c in range(n_c):
                    rz_new += S.sw[SW_RES, c] * S.sw[SW_Z, c]
                beta = rz_new / rz
                rz = rz_new
                for c in range(n_c):
                    S.sw[SW_DIR, c] = S.sw[SW_Z, c] + beta * S.sw[SW_DIR, c]
        S.cnt[s, CNT_ITERATIONS] = S.cnt[s, CNT_ITERATIONS] + iteration
        if converged == 0:
            failure = FAIL_PCG
    return failure


@ti.func
def settle(S: ti.template(), s):
    """The step's contact passes from the last status (``S.status``), as the direct solver's
    (:func:`tikwrc.solve.frame_direct.simulate_frame_direct`): a status that comes back ends
    them with the union of the cycle's statuses solved once more (unsettled), as does the pass
    limit."""
    n_w = S.fi[FI_WHEELS]
    max_passes = S.fi[FI_MAX_PASSES]
    for w in range(n_w):
        S.trial[w] = S.status[w]
    seen = 0
    passes = 0
    done = 0
    union = 0  # the cycle's union is being solved
    failure = 0
    while done == 0:
        passes += 1
        code = springs_pass(S, s)
        if code != 0:
            failure = code
        if union == 1:
            done = 1
        else:
            same = 1
            for w in range(n_w):
                S.new[w] = 1 if extension(S, 2 * w, DW_TRIAL_U) < 0.0 else 0
                if S.new[w] != S.trial[w]:
                    same = 0
            if same == 1:
                done = 1
            else:
                for w in range(n_w):
                    S.seen[seen, w] = S.trial[w]
                seen += 1
                repeat = -1
                for k in range(seen):
                    if repeat < 0:
                        equal = 1
                        for w in range(n_w):
                            if S.seen[k, w] != S.new[w]:
                                equal = 0
                        if equal == 1:
                            repeat = k
                if repeat >= 0:
                    for w in range(n_w):
                        either = S.new[w]
                        for k in range(repeat, seen):
                            either = either | S.seen[k, w]
                        S.trial[w] = either
                    S.cnt[s, CNT_UNSETTLED] = 1
                    union = 1
                elif passes >= max_passes:
                    S.cnt[s, CNT_UNSETTLED] = 1
                    done = 1
                else:
                    for w in range(n_w):
                        S.trial[w] = S.new[w]
    S.cnt[s, CNT_PASSES] = passes
    if failure != 0:
        S.cnt[s, CNT_FAILURE] = failure


@ti.func
def internal_forces(S: ti.template()):
    """HHT-α's ``f = K u + C v + Gᵀ K (G u − r)`` (the springs in contact) into ``S.fint``."""
    n = S.fi[FI_DOF]
    for i in range(n):
        S.fint[i] = product(S, MAT_K, S.u, i) + product(S, MAT_C, S.v, i)
    for c in range(2 * S.fi[FI_WHEELS]):
        if S.status[c // 2] != 0:
            force = S.c_k[c] * extension(S, c, DW_TRIAL_U)
            for k in range(SLOTS):
                row = S.c_dof[c, k]
                S.fint[row] = S.fint[row] + S.c_w[c, k] * force


@ti.func
def frame_step(S: ti.template(), s, step_index, hht: ti.template()):
    """Advance to ``(step_index + 1) dt``, recorded as chunk row s."""
    n = S.fi[FI_DOF]
    a0, a1, a2 = S.fp[FP_A0], S.fp[FP_A1], S.fp[FP_A2]
    a3, a4, a5 = S.fp[FP_A3], S.fp[FP_A4], S.fp[FP_A5]
    scale = S.fp[FP_SCALE]
    dt = S.fp[FP_DT]
    gamma = S.fp[FP_GAMMA]
    t = (step_index + 1) * dt
    for k in ti.static(range(4)):
        S.cnt[s, k] = 0
    for i in range(n):  # the predictors, M's in DW_VEC, C's in DW_SOLVED
        S.dw[DW_VEC, i] = a0 * S.u[i] + a2 * S.v[i] + a3 * S.a[i]
        S.dw[DW_SOLVED, i] = scale * (a1 * S.u[i] + a4 * S.v[i] + a5 * S.a[i])
    for i in range(n):
        b = S.loads[i] + product_dw(S, MAT_M, DW_VEC, i) + product_dw(S, MAT_C, DW_SOLVED, i)
        if ti.static(hht):
            b += S.fp[FP_ALPHA] * S.fint[i]
        S.dw[DW_RHS, i] = b
    locate(S, s, t)
    settle(S, s)
    for w in range(S.fi[FI_WHEELS]):
        S.status[w] = S.trial[w]
    for i in range(n):
        new_a = a0 * (S.dw[DW_TRIAL_U, i] - S.u[i]) - a2 * S.v[i] - a3 * S.a[i]
        S.v[i] = S.v[i] + (dt * ((1.0 - gamma) * S.a[i] + gamma * new_a))
        S.u[i] = S.dw[DW_TRIAL_U, i]
        S.a[i] = new_a
        S.h_u[s, i] = S.u[i]
    for w in range(S.fi[FI_WHEELS]):
        vertical = 0.0
        lateral = 0.0
        if S.status[w] != 0:
            vertical = -S.c_k[2 * w] * extension(S, 2 * w, DW_TRIAL_U)
            lateral = S.c_k[2 * w + 1] * extension(S, 2 * w + 1, DW_TRIAL_U)
        S.h_force[s, w, 0] = vertical
        S.h_force[s, w, 1] = lateral
        S.h_contact[s, w] = S.status[w]
    if ti.static(hht):
        internal_forces(S)


@ti.kernel
def frame_advance(model: FrameModelPack, state: FrameStatePack, work: FrameWorkPack, history: FrameHistoryPack,
                  step0: ti.i32, n_steps: ti.i32, hht: ti.template()):
    """``n_steps`` steps, the first ending at ``(step0 + 1) dt``; ``hht`` compiles HHT-α's
    carried internal forces in (Newmark pays nothing for them). Each array flat, its shape in
    ``fi`` (:mod:`tikwrc.kernels.packs`)."""
    for _ in range(1):
        S = ti.static(namespace((model, state, work, history)))
        for s in range(n_steps):
            frame_step(S, s, step0 + s, hht)


__all__ = ["PACKS", "frame_advance", "pack_arguments"]
