"""Taichi: the fused, matrix-free, block-preconditioned conjugate gradient of one Newmark step.

System ``K̂ x = r`` over [beam | vehicle] DOFs. The preconditioner (design.md §6) splits it into

(a) the beam with every wheel DOF: a wheel couples only to the 4 DOFs of its element, so
    eliminating it adds the rank-one term ``(kH − kH²/D_w) N Nᵀ`` to the beam and keeps the
    half-bandwidth 3; the band is factorised exactly (LDLᵀ) once per contact pass;
(b) each vehicle's sprung bodies: small dense blocks, inverted once per run;

combined as a symmetric block Gauss–Seidel sweep (b)→(a)→(b) whose wheel pivots ``D_w`` also
subtract what the sprung bodies give back (the diagonal of ``K̂_ws K̂_ss⁻¹ K̂_sw``): (a) is then
the Schur complement of the sprung bodies up to its wheel–wheel off-diagonal terms, the only
thing left to the iterations. Block Jacobi is kept for comparison.

Every loop is serial within a sample (design.md §6: on this CPU the parallel axis is the
batch). The loops are written for that: the band recurrences keep their last three rows in
registers (read back from memory, each row waits on the previous row's store), band products
are scatter loops that touch each coefficient once, and vector updates, dot products and the
stopping test's norms ride along in the loops that produce their operands.
"""

import taichi as ti

from tikwrc.kernels.band import (
    refactorised_rows,
    wide_add_pair,
    wide_backward,
    wide_clear_rows,
    wide_factor_and_forward,
    wide_forward,
    wide_product,
)
from tikwrc.kernels.chain import chain_solve, narrow_clear_rows, narrow_wheel_terms
from tikwrc.kernels.contact import add_contact_operator, scatter_under, spring_stiffness, wheel_with_rail
from tikwrc.kernels.layout import (
    AXI_DOF,
    AXS_ELEM,
    AXS_STATUS,
    AXW_PIVOT,
    BAND_KHAT,
    IPAR_CG_MAX,
    IPAR_EXACT_PRECOND,
    IPAR_NAX,
    IPAR_NB,
    IPAR_NV,
    IPAR_PRECOND,
    PAR_CG_TOL,
    PRECOND_SGS,
    VV_KHAT,
)

#: relative round-off floor of the stopping test (a vehicle at rest has a zero increment)
ROUND_OFF = 1e-14


@ti.func
def band_scatter(S: ti.template(), band, src: ti.template(), dst: ti.template(), b):
    """``dst = A src`` over the beam rows for the symmetric lower band ``S.bkm[band]``;
    returns ``srcᵀ A src``. Row i adds its lower part and hands ``A(i, i−k) src_i`` to the three
    rows above, whose sums (and src values) wait in registers until complete."""
    nb = S.ipar[IPAR_NB]
    energy = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    x1 = 0.0
    x2 = 0.0
    x3 = 0.0
    for i in range(nb):
        xi = src[b, i]
        c1 = S.bkm[band, i, 1]
        c2 = S.bkm[band, i, 2]
        c3 = S.bkm[band, i, 3]
        si = S.bkm[band, i, 0] * xi + c1 * x1 + c2 * x2 + c3 * x3
        s1 += c1 * xi
        s2 += c2 * xi
        s3 += c3 * xi
        if i >= 3:
            dst[b, i - 3] = s3
            energy += s3 * x3
        s3 = s2
        s2 = s1
        s1 = si
        x3 = x2
        x2 = x1
        x1 = xi
    for k in ti.static(range(3)):  # flush the last three rows (fewer when nb < 3)
        row = nb - 3 + k
        value = s3 if k == 0 else (s2 if k == 1 else s1)
        x_row = x3 if k == 0 else (x2 if k == 1 else x1)
        if row >= 0:
            dst[b, row] = value
            energy += value * x_row
    return energy


@ti.func
def vehicle_product(S: ti.template(), b, src: ti.template(), dst: ti.template()):
    """``dst = K̂_v src`` over the vehicle rows (CSR); returns ``srcᵀ K̂_v src``."""
    nb = S.ipar[IPAR_NB]
    energy = 0.0
    for r in range(S.ipar[IPAR_NV]):
        s = 0.0
        for j in range(S.vptr[r], S.vptr[r + 1]):
            s += S.vval[j, VV_KHAT] * src[b, S.vcol[j]]
        dst[b, nb + r] = s
        energy += s * src[b, nb + r]
    return energy


@ti.func
def structural_product(S: ti.template(), b, src: ti.template(), dst: ti.template()):
    """``dst = K̂_s src`` (beam band and vehicle blocks, no contact); returns ``srcᵀ dst``."""
    energy = 0.0
    if ti.static(S.wide):
        energy = wide_product(S, BAND_KHAT, src, dst, b)
    else:
        energy = band_scatter(S, BAND_KHAT, src, dst, b)
    return energy + vehicle_product(S, b, src, dst)


@ti.func
def direction_and_operator(S: ti.template(), b, beta, first):
    """``p ← z + β p`` (``p ← z`` when ``first``), ``q = K̂ p``; returns ``pᵀ K̂ p``.

    The direction is updated row by row inside the scatter loop of the band product, which uses
    only row i's value at step i.
    """
    energy = 0.0
    if ti.static(S.wide):
        for i in range(S.ipar[IPAR_NB] + S.ipar[IPAR_NV]):
            S.p[b, i] = S.z[b, i] if first else S.z[b, i] + beta * S.p[b, i]
        energy = wide_product(S, BAND_KHAT, S.p, S.q, b)
    else:
        energy = narrow_direction_and_operator(S, b, beta, first)
    energy += vehicle_product(S, b, S.p, S.q)
    return energy + add_contact_operator(S, b, S.p, S.q)


@ti.func
def narrow_direction_and_operator(S: ti.template(), b, beta, first):
    """:func:`direction_and_operator`'s direction and band product on the beam's band."""
    nb = S.ipar[IPAR_NB]
    n = nb + S.ipar[IPAR_NV]
    for i in range(nb, n):
        S.p[b, i] = S.z[b, i] if first else S.z[b, i] + beta * S.p[b, i]
    energy = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    x1 = 0.0
    x2 = 0.0
    x3 = 0.0
    for i in range(nb):
        xi = S.z[b, i] if first else S.z[b, i] + beta * S.p[b, i]
        S.p[b, i] = xi
        c1 = S.bkm[BAND_KHAT, i, 1]
        c2 = S.bkm[BAND_KHAT, i, 2]
        c3 = S.bkm[BAND_KHAT, i, 3]
        si = S.bkm[BAND_KHAT, i, 0] * xi + c1 * x1 + c2 * x2 + c3 * x3
        s1 += c1 * xi
        s2 += c2 * xi
        s3 += c3 * xi
        if i >= 3:
            S.q[b, i - 3] = s3
            energy += s3 * x3
        s3 = s2
        s2 = s1
        s1 = si
        x3 = x2
        x2 = x1
        x1 = xi
    for k in ti.static(range(3)):
        row = nb - 3 + k
        value = s3 if k == 0 else (s2 if k == 1 else s1)
        x_row = x3 if k == 0 else (x2 if k == 1 else x1)
        if row >= 0:
            S.q[b, row] = value
            energy += value * x_row
    return energy


@ti.func
def factor_and_forward(S: ti.template(), b, rhs: ti.template()):
    """LDLᵀ of the beam band with the wheels eliminated, and the forward sweep ``L y = rhs``
    (in place) in the same pass. ``fac[i, k]`` holds L(i, i−k), ``dinv[i]`` 1/D(i).

    The recurrence carries the last three rows' L, 1/D and y in registers (measured 30 → 13 ns
    per DOF for the factorisation and both sweeps).
    """
    nb = S.ipar[IPAR_NB]
    lo = nb  # the first and last rows the wheels' terms touch (the band is refactorised from there)
    hi = -1
    # the wheels' terms go into ``delta``, zero but at the rows they touch (reset below), so the
    # factorisation reads the constant band and the delta instead of a full copy of the band
    if ti.static(not S.modal and not S.wide):
        lo, hi = narrow_wheel_terms(S, b)
    else:
        for w in range(S.ipar[IPAR_NAX]):
            e = S.axs[b, w, AXS_ELEM]
            if S.axi[w, AXI_DOF] >= 0 and S.axs[b, w, AXS_STATUS] == 1 and e >= 0:
                kh = spring_stiffness(S, b, w)
                weight = kh - kh * kh / S.axw[b, w, AXW_PIVOT]
                if ti.static(S.modal):  # the diagonal of weight φφᵀ: the modal block is diagonal
                    lo = 0
                    hi = nb - 1
                    for j in range(nb):
                        S.delta[b, j, 0] = S.delta[b, j, 0] + weight * S.psi[b, w, j] * S.psi[b, w, j]
                else:
                    first, last = wide_add_pair(S, b, w, e, weight, S.delta)
                    lo = ti.min(lo, first)
                    hi = ti.max(hi, last)
    start, settled_after = refactorised_rows(S, b, lo, hi)
    if ti.static(S.wide):
        wide_factor_and_forward(S, b, rhs, S.delta, start, settled_after)
    else:
        narrow_factor_and_forward(S, b, rhs, start, settled_after)
    if ti.static(S.modal):
        for j in range(nb):
            S.delta[b, j, 0] = 0.0
    else:
        for w in range(S.ipar[IPAR_NAX]):
            e = S.axs[b, w, AXS_ELEM]
            if e >= 0:
                if ti.static(S.wide):
                    wide_clear_rows(S, b, e, S.delta)
                else:
                    narrow_clear_rows(S, b, e, False)


@ti.func
def narrow_factor_and_forward(S: ti.template(), b, rhs: ti.template(), start, settled_after):
    """:func:`factor_and_forward`'s LDLᵀ and forward sweep on the beam's band (half-bandwidth
    3), the last three rows in registers, refactorising only the rows that change, as
    :func:`tikwrc.kernels.band.wide_factor_and_forward` does for a wide band
    (:func:`tikwrc.kernels.band.refactorised_rows`): before ``start`` the forward sweep alone
    runs; from there on every row is refactorised, and past ``settled_after``, once three rows in
    a row come out the same to the bit, the forward sweep alone runs again. The factor is exactly
    the full factorisation's: a bridge longer than the train is refactorised under the train and
    for the few tens of metres ahead in which the wheels' change dies out.
    """
    nb = S.ipar[IPAR_NB]
    same = 0
    # rows i-1, i-2, i-3: 1/D, L(i-1, i-2), L(i-1, i-3), L(i-2, i-3), y; the first rows see
    # zeros above them (the band holds no coupling to rows before the first)
    d1 = 0.0
    d2 = 0.0
    d3 = 0.0
    p11 = 0.0
    p12 = 0.0
    p21 = 0.0
    y1 = 0.0
    y2 = 0.0
    y3 = 0.0
    for i in range(nb):
        y = 0.0
        if i < start or same >= 3:
            y = (rhs[b, i] - S.fac[b, i, 3] * y3 - S.fac[b, i, 2] * y2) - S.fac[b, i, 1] * y1
        else:
            if i == start and i > 0:  # the rows above, as the last factorisation left them
                d1 = S.dinv[b, i - 1]
                p11 = S.fac[b, i - 1, 1]
                p12 = S.fac[b, i - 1, 2]
                if i > 1:
                    d2 = S.dinv[b, i - 2]
                    p21 = S.fac[b, i - 2, 1]
                if i > 2:
                    d3 = S.dinv[b, i - 3]
            u3 = S.bkm[BAND_KHAT, i, 3] + S.delta[b, i, 3]
            u2 = S.bkm[BAND_KHAT, i, 2] + S.delta[b, i, 2] - p21 * u3
            u1 = S.bkm[BAND_KHAT, i, 1] + S.delta[b, i, 1] - p12 * u3 - p11 * u2
            l3 = u3 * d3
            l2 = u2 * d2
            l1 = u1 * d1
            di = 1.0 / (S.bkm[BAND_KHAT, i, 0] + S.delta[b, i, 0] - l3 * u3 - l2 * u2 - l1 * u1)
            if i > settled_after:
                if (l1 == S.fac[b, i, 1] and l2 == S.fac[b, i, 2] and l3 == S.fac[b, i, 3]
                        and di == S.dinv[b, i]):
                    same += 1
                else:
                    same = 0
            S.fac[b, i, 1] = l1
            S.fac[b, i, 2] = l2
            S.fac[b, i, 3] = l3
            S.dinv[b, i] = di
            y = (rhs[b, i] - l3 * y3 - l2 * y2) - l1 * y1
            d3 = d2
            d2 = d1
            d1 = di
            p21 = p11
            p12 = l2
            p11 = l1
        rhs[b, i] = y
        y3 = y2
        y2 = y1
        y1 = y


@ti.func
def forward(S: ti.template(), b, vec: ti.template()):
    """``L y = vec`` over the beam DOFs, in place; the last three y in registers."""
    y1 = 0.0
    y2 = 0.0
    y3 = 0.0
    for i in range(S.ipar[IPAR_NB]):
        y = (vec[b, i] - S.fac[b, i, 3] * y3 - S.fac[b, i, 2] * y2) - S.fac[b, i, 1] * y1
        vec[b, i] = y
        y3 = y2
        y2 = y1
        y1 = y


@ti.func
def backward(S: ti.template(), b, src: ti.template(), vec: ti.template()):
    """``D Lᵀ x = y`` over the beam DOFs, in place; the last three x in registers. Returns
    ``Σ K̂_ii x_i²`` and ``Σ src_i x_i`` over the beam rows. ``fac`` has three zero rows past the
    last, so the reads beyond the end are in bounds and zero."""
    nb = S.ipar[IPAR_NB]
    z1 = 0.0
    z2 = 0.0
    z3 = 0.0
    zz = 0.0
    rz = 0.0
    for j in range(nb):
        i = nb - 1 - j
        z = (vec[b, i] * S.dinv[b, i] - S.fac[b, i + 3, 3] * z3 - S.fac[b, i + 2, 2] * z2) \
            - S.fac[b, i + 1, 1] * z1
        vec[b, i] = z
        zz += S.dweight[i] * z * z
        rz += src[b, i] * z
        z3 = z2
        z2 = z1
        z1 = z
    return zz, rz


@ti.func
def precondition_before(S: ti.template(), b, src: ti.template(), dst: ti.template()):
    """First half of ``dst = P⁻¹ src``: the sprung solve (kept in ``S.t``), the wheels'
    right-hand sides, and the wheels eliminated into the beam's right-hand side, which the
    caller has already copied into ``dst``."""
    nb = S.ipar[IPAR_NB]
    sgs = S.ipar[IPAR_PRECOND] == PRECOND_SGS
    for r in range(S.ipar[IPAR_NV]):  # (b) first: y_s = K̂_ss⁻¹ r_s (zero on wheel rows)
        s = 0.0
        for j in range(S.sptr[r], S.sptr[r + 1]):
            s += S.sval[j] * src[b, S.scol[j]]
        S.t[b, nb + r] = s
        dst[b, nb + r] = 0.0  # the sprung rows' zeros for precondition_after's K̂_sw z_w
    for w in range(S.ipar[IPAR_NAX]):
        dof = S.axi[w, AXI_DOF]
        if dof >= 0:
            tw = src[b, dof]
            if sgs:  # t_w = r_w − K̂_ws y_s
                r = dof - nb
                for j in range(S.vptr[r], S.vptr[r + 1]):
                    tw -= S.vval[j, VV_KHAT] * S.t[b, S.vcol[j]]
            dst[b, dof] = tw
            if S.axs[b, w, AXS_STATUS] == 1:
                scatter_under(S, b, w, spring_stiffness(S, b, w) / S.axw[b, w, AXW_PIVOT] * tw, dst)


@ti.func
def precondition_after(S: ti.template(), b, src: ti.template(), dst: ti.template()):
    """Second half of ``dst = P⁻¹ src``, after the band solve: back-substitute the wheels, then
    (b) again with the wheels' push: ``z_s = K̂_ss⁻¹ (r_s − K̂_sw z_w)`` (Jacobi: ``y_s``).
    Returns ``Σ K̂_ii z_i²`` and ``Σ src_i z_i`` over the vehicle rows."""
    nb = S.ipar[IPAR_NB]
    for w in range(S.ipar[IPAR_NAX]):
        dof = S.axi[w, AXI_DOF]
        if dof >= 0:
            dst[b, dof] = wheel_with_rail(S, b, w, dof, dst) / S.axw[b, w, AXW_PIVOT]
    if S.ipar[IPAR_PRECOND] == PRECOND_SGS:
        for r in range(S.ipar[IPAR_NV]):
            s = 0.0
            if S.vwheel[r] < 0:  # K̂_sw z_w: the sprung rows of dst are zeros (precondition_before)
                s = src[b, nb + r]
                for j in range(S.vptr[r], S.vptr[r + 1]):
                    s -= S.vval[j, VV_KHAT] * dst[b, S.vcol[j]]
            S.q[b, nb + r] = s
        for r in range(S.ipar[IPAR_NV]):
            if S.vwheel[r] < 0:
                s = 0.0
                for j in range(S.sptr[r], S.sptr[r + 1]):
                    s += S.sval[j] * S.q[b, S.scol[j]]
                dst[b, nb + r] = s
    else:
        for r in range(S.ipar[IPAR_NV]):
            if S.vwheel[r] < 0:
                dst[b, nb + r] = S.t[b, nb + r]
    zz = 0.0
    rz = 0.0
    for r in range(S.ipar[IPAR_NV]):
        z = dst[b, nb + r]
        zz += S.dweight[nb + r] * z * z
        rz += src[b, nb + r] * z
    return zz, rz


@ti.func
def precondition(S: ti.template(), b, fresh):
    """``z = P⁻¹ r`` (the beam rows of ``z`` already hold ``r``); with ``fresh``, factorise the
    band first, its forward sweep doing this solve's. Returns ``Σ K̂_ii z²`` and ``r·z``. Uses
    ``S.t`` and ``S.q`` as scratch. One call site, so Taichi's front end transforms it once."""
    precondition_before(S, b, S.r, S.z)
    if fresh:
        factor_and_forward(S, b, S.z)
    elif ti.static(S.wide):
        wide_forward(S, b, S.z)
    else:
        forward(S, b, S.z)
    zz_b = 0.0
    rz_b = 0.0
    if ti.static(S.wide):
        zz_b, rz_b = wide_backward(S, b, S.r, S.z)
    else:
        zz_b, rz_b = backward(S, b, S.r, S.z)
    zz_v, rz_v = precondition_after(S, b, S.r, S.z)
    return zz_b + zz_v, rz_b + rz_v


@ti.func
def small_enough(S: ti.template(), error2, increment2, total2):
    """The stopping test ``‖e‖ ≤ tol ‖x − u_n‖ + 1e-14 ‖x‖`` in the norm ``Σ K̂_ii v_i²``.

    The error is measured against the step's increment, not the displacement: the
    displacement carries the vehicles' static sag, next to which a poor predictor would pass.
    """
    return ti.sqrt(error2) <= S.par[PAR_CG_TOL] * ti.sqrt(increment2) + ROUND_OFF * ti.sqrt(total2)


@ti.func
def take_step(S: ti.template(), b, step, exact):
    """CG's step ``x ← x + step p`` and, unless ``exact``, ``r ← r − step q`` with the beam rows
    of the next P⁻¹ input, in one loop (the residual's update wasted where the stopping test
    then passes); returns the stopping test's norms of ``x − u_n`` and ``x``."""
    increment2 = 0.0
    total2 = 0.0
    for i in range(S.ipar[IPAR_NB] + S.ipar[IPAR_NV]):
        x = S.x[b, i] + step * S.p[b, i]
        S.x[b, i] = x
        dx = x - S.u[b, i]
        w = S.dweight[i]
        increment2 += w * dx * dx
        total2 += w * x * x
        if not exact:
            r = S.r[b, i] - step * S.q[b, i]
            S.r[b, i] = r
            S.z[b, i] = r
    return increment2, total2


@ti.func
def pcg(S: ti.template(), b, increment2, total2):
    """Factorise, then CG on ``K̂ x = rhs`` from the iterate ``S.x`` with its residual ``S.r``
    already formed (and the beam rows of ``S.z`` set to it); ``increment2``, ``total2``: the
    stopping test's norms of ``x − u_n`` and ``x``. Returns (iterations, converged).

    ``z = P⁻¹ r`` is the error of the iterate to within the wheel–wheel coupling the
    preconditioner leaves out: the stopping test is on it (the residual itself can be tiny while
    the error is not: the beam's stiffness hides smooth error modes). From the second iteration
    on, the new iterate's error is estimated from the contraction just observed,
    ``‖z_k‖ ‖z_k‖/‖z_{k−1}‖``, and the check's preconditioner application skipped when that
    estimate passes (block Gauss–Seidel only, whose contraction is steady). When nothing couples
    two wheels, P is K̂⁻¹ and one iteration is the direct solution; with the elimination chain
    (``S.chained``) the step is that direct solution, whatever couples the wheels.
    """
    iterations = 1
    converged = 1
    if ti.static(S.chained):  # the direct solve (tikwrc.kernels.chain): one iteration, exact
        chain_solve(S, b)
    else:
        iterations, converged = iterate(S, b, increment2, total2)
    return iterations, converged


@ti.func
def iterate(S: ti.template(), b, increment2, total2):
    """:func:`pcg`'s iterations (the block Gauss–Seidel or Jacobi preconditioner)."""
    exact = S.ipar[IPAR_EXACT_PRECOND] == 1
    estimate = S.ipar[IPAR_PRECOND] == PRECOND_SGS
    iterations = 0
    converged = 0
    zz_previous = 0.0
    rz = 0.0
    beta = 0.0
    step = 0.0
    while True:
        zz, rz_new = precondition(S, b, iterations == 0)
        if small_enough(S, zz, increment2, total2):
            converged = 1
            break
        if iterations >= S.ipar[IPAR_CG_MAX]:
            break
        if iterations > 0:
            beta = rz_new / rz
        rz = rz_new
        pq = direction_and_operator(S, b, beta, iterations == 0)
        if pq <= 0.0:
            break  # loss of positive definiteness: reported as not converged
        step = rz / pq
        increment2, total2 = take_step(S, b, step, exact)
        iterations += 1
        if exact:
            converged = 1
            break
        if estimate and iterations >= 2 and small_enough(S, zz * zz / zz_previous, increment2, total2):
            converged = 1
            break
        zz_previous = zz
    return iterations, converged
