"""Taichi functions of the WRC element: shape functions, locating axles, rail profile, contact.

All functions take ``S``, a compile-time namespace of the kernel's arrays (see
:mod:`tikwrc.kernels.newmark`), and the sample index ``b``; vectors are passed as the arrays themselves
(``S.x``, ``S.r``, …). Loops over axles are serial inside one sample, so the same code serves
one sample per CPU thread or per GPU thread.
"""

import taichi as ti

from tikwrc.kernels.layout import (
    AXF_DAMPING,
    AXF_DIRECTION,
    AXF_FORCE,
    AXF_KH,
    AXF_KHAT,
    AXF_SCHUR,
    AXF_STATIC,
    AXF_X0,
    AXI_DOF,
    AXI_LAW,
    AXI_MASSLESS,
    AXI_MOTION,
    AXS_ELEM,
    AXS_STATUS,
    AXW_EXT,
    AXW_EXT_N,
    AXW_F_PROFILE,
    AXW_FORCE,
    AXW_HISTORY,
    AXW_PIVOT,
    AXW_RATE2_N,
    AXW_RATE_N,
    AXW_SHIFT,
    AXW_STIFFNESS,
    CONTACT_HERTZ,
    COSINE_DIP,
    FLAT,
    IPAR_MOTION_STRIDE,
    IPAR_N_DEFECTS,
    IPAR_NAX,
    IPAR_NB,
    IPAR_NEL,
    IPAR_NGRID,
    IPAR_NSEGMENTS,
    IPAR_NTERMS,
    IPAR_PRECOND,
    IPAR_PROFILE_MODE,
    MOTION_A,
    MOTION_S,
    MOTION_T,
    MOTION_V,
    PAR_A0,
    PAR_A1,
    PAR_A2,
    PAR_A3,
    PAR_A4,
    PAR_A5,
    PAR_A6,
    PAR_A7,
    PAR_GRID_DX,
    PAR_GRID_X0,
    PAR_LENGTH,
    PAR_NEWTON_TOLERANCE,
    PAR_RAIL_START,
    PRECOND_SGS,
    PROFILE_SINES,
    RAMP,
    STEP,
    V_DIP,
)

PI = 3.141592653589793


@ti.func
def hermite(xi, length):
    """Paper Eq. 3: ``[N1, G1, N2, G2]`` at local coordinate ``xi`` (m) of an element."""
    s = xi / length
    return ti.Vector([1.0 - 3.0 * s * s + 2.0 * s * s * s, xi * (1.0 - s) * (1.0 - s),
                      3.0 * s * s - 2.0 * s * s * s, xi * (s * s - s)], dt=ti.f64)


@ti.func
def rail_profile(S: ti.template(), b, x):
    """Irregularity f(x) (m) of sample ``b``: the sum of its sine terms ``[a, 2π/λ, φ]``, or
    cubic Hermite on its grid of ``[f, df/dx]`` (clamped to the grid's ends)."""
    f = 0.0
    if S.ipar[IPAR_PROFILE_MODE] == PROFILE_SINES:
        for j in range(S.ipar[IPAR_NTERMS]):
            f += S.prof[b, j, 0] * ti.sin(S.prof[b, j, 1] * x + S.prof[b, j, 2])
    else:
        dx = S.par[PAR_GRID_DX]
        s = (x - S.par[PAR_GRID_X0]) / dx
        j = ti.min(ti.max(ti.cast(ti.floor(s), ti.i32), 0), S.ipar[IPAR_NGRID] - 2)
        t = ti.min(ti.max(s - j, 0.0), 1.0)
        t2 = t * t
        t3 = t2 * t
        f = ((2.0 * t3 - 3.0 * t2 + 1.0) * S.grid[b, j, 0] + (t3 - 2.0 * t2 + t) * dx * S.grid[b, j, 1]
             + (3.0 * t2 - 2.0 * t3) * S.grid[b, j + 1, 0] + (t3 - t2) * dx * S.grid[b, j + 1, 1])
    return f


@ti.func
def rail_defects(S: ti.template(), x):
    """The rail defects' f (m) at ``x`` (tikwrc.models.defects): steps, ramps, cosine and V
    dips, tabulated local defects (linear between their points, found by bisection); a wheel
    flat's row is :func:`wheel_flat`'s."""
    f = 0.0
    for k in range(S.ipar[IPAR_N_DEFECTS]):
        kind = ti.cast(S.dft[k, 0], ti.i32)
        start = S.dft[k, 1]
        end = S.dft[k, 2]
        height = S.dft[k, 3]
        if kind == STEP:
            if x >= start:
                f += height
        elif kind == RAMP:
            f += height * ti.min(ti.max((x - start) / (end - start), 0.0), 1.0)
        elif kind != FLAT and x > start and x < end:
            s = (x - start) / (end - start)
            if kind == COSINE_DIP:
                f += height * 0.5 * (1.0 - ti.cos(2.0 * PI * s))
            elif kind == V_DIP:
                f += height * (1.0 - ti.abs(2.0 * s - 1.0))
            else:  # TABLE: the segment [lo, lo + 1] holding x
                lo = ti.cast(S.dft[k, 4], ti.i32)
                hi = ti.cast(S.dft[k, 5], ti.i32)
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if S.dft[mid, 0] <= x:
                        lo = mid
                    else:
                        hi = mid
                x0 = S.dft[lo, 0]
                f += S.dft[lo, 1] + (S.dft[hi, 1] - S.dft[lo, 1]) * (x - x0) / (S.dft[hi, 0] - x0)
    return f


@ti.func
def wheel_flat(S: ti.template(), w, x):
    """The dip (m) that axle ``w``'s wheel flat (its FLAT row of ``dft``) puts under it at
    ``x``: the rolled arc from the flat's centre brought into (−C/2, C/2],
    ``−(d/2)(1 + cos(2π s/ℓ))`` within ``ℓ/2``."""
    dip = 0.0
    for k in range(S.ipar[IPAR_N_DEFECTS]):
        if ti.cast(S.dft[k, 0], ti.i32) == FLAT and ti.cast(S.dft[k, 1], ti.i32) == w:
            length = S.dft[k, 2]
            c = S.dft[k, 4]
            arc = ti.abs(x - S.axf[w, AXF_X0]) - S.dft[k, 5]
            s = arc - c * ti.floor(arc / c)
            if s > 0.5 * c:
                s -= c
            if ti.abs(s) < 0.5 * length:
                dip = -0.5 * S.dft[k, 3] * (1.0 + ti.cos(2.0 * PI * s / length))
    return dip


@ti.func
def spring_stiffness(S: ti.template(), b, w):
    """Axle ``w``'s linear contact spring of this pass: kH, or where the run linearises its
    contact laws, the law's tangent with the damper folded in (:func:`linearise`)."""
    k = S.axf[w, AXF_KH]
    if ti.static(S.linearised):
        k = S.axw[b, w, AXW_STIFFNESS]
    return k


@ti.func
def spring_shift(S: ti.template(), b, w):
    """The shift ``s`` of that spring, ``F = −k (e − s)``: 0 for linear undamped springs."""
    shift = 0.0
    if ti.static(S.linearised):
        shift = S.axw[b, w, AXW_SHIFT]
    return shift


@ti.func
def axle_x(S: ti.template(), b, w, t):
    """x (m) of sample ``b``'s axle ``w`` at time ``t``: its start plus its direction times its
    motion's travel ``s_k + τ (v_k + a_k τ / 2)`` in the segment ``k`` that has started by ``t``
    (a bisection over the segments' start times; one segment: ``v t`` exactly). The samples of a
    batch share one set of motions or each has its own (a sweep's speeds)."""
    m = b * S.ipar[IPAR_MOTION_STRIDE] + S.axi[w, AXI_MOTION]
    lo = 0
    hi = S.ipar[IPAR_NSEGMENTS] - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if S.motion[m, mid, MOTION_T] <= t:
            lo = mid
        else:
            hi = mid - 1
    tau = t - S.motion[m, lo, MOTION_T]
    travel = S.motion[m, lo, MOTION_S] + tau * (S.motion[m, lo, MOTION_V] + 0.5 * S.motion[m, lo, MOTION_A] * tau)
    return S.axf[w, AXF_X0] + S.axf[w, AXF_DIRECTION] * travel


@ti.func
def locate_axles(S: ti.template(), b, t):
    """Element, support-masked shape row and rail profile of every axle at time ``t``.

    Axles move one way, so each one's element pointer walks from where it was (up for a train
    running towards +x, down for one running towards −x).
    """
    n_el = S.ipar[IPAR_NEL]
    length = S.par[PAR_LENGTH]
    for w in range(S.ipar[IPAR_NAX]):
        x = axle_x(S, b, w, t)
        e = -1
        for k in ti.static(range(4)):
            S.axw[b, w, k] = 0.0
        if x >= S.par[PAR_RAIL_START] and x <= length:
            e = ti.max(S.axs[b, w, AXS_ELEM], 0)
            while e < n_el - 1 and x >= S.egeo[e + 1, 0]:
                e += 1
            while e > 0 and x < S.egeo[e, 0]:
                e -= 1
            le = S.egeo[e, 1]
            xi = ti.min(ti.max(x - S.egeo[e, 0], 0.0), le)
            shape = hermite(xi, le)
            if ti.static(S.modal):  # φ_j(x) of every mode (the modes vanish at the supports)
                for j in range(S.ipar[IPAR_NB]):
                    S.psi[b, w, j] = (shape[0] * S.phi[S.edof[e, 0], j] + shape[1] * S.phi[S.edof[e, 1], j]
                                      + shape[2] * S.phi[S.edof[e, 2], j] + shape[3] * S.phi[S.edof[e, 3], j])
            else:
                for k in ti.static(range(4)):
                    S.axw[b, w, k] = shape[k] * S.free[S.edof[e, k]]
        S.axs[b, w, AXS_ELEM] = e
        f = rail_profile(S, b, x)
        if ti.static(S.defects):
            f += rail_defects(S, x) + wheel_flat(S, w, x)
        S.axw[b, w, AXW_F_PROFILE] = f


@ti.func
def rail_under(S: ti.template(), b, w, vec: ti.template()):
    """``N·d`` of vector ``vec`` under axle ``w`` (0 on the rigid rail)."""
    r = 0.0
    e = S.axs[b, w, AXS_ELEM]
    if e >= 0:
        if ti.static(S.modal):
            for j in range(S.ipar[IPAR_NB]):
                r += S.psi[b, w, j] * vec[b, j]
        else:
            for k in ti.static(range(4)):
                r += S.axw[b, w, k] * vec[b, S.edof[e, k]]
    return r


@ti.func
def wheel_with_rail(S: ti.template(), b, w, dof, vec: ti.template()):
    """``vec`` at wheel ``w``'s DOF plus, in contact, its spring's pull ``k Nᵀ vec`` of the rail
    under it: a wheel's back-substitution after the band's solve, before its pivot."""
    tw = vec[b, dof]
    if S.axs[b, w, AXS_STATUS] == 1:
        tw += spring_stiffness(S, b, w) * rail_under(S, b, w, vec)
    return tw


@ti.func
def scatter_under(S: ti.template(), b, w, value, dst: ti.template()):
    """``dst += value N`` on the bridge DOFs under axle ``w`` (``N``: its element's shape row,
    or every mode's ``φ_j(x)`` on a modal bridge; nothing on the rigid rail)."""
    e = S.axs[b, w, AXS_ELEM]
    if e >= 0:
        if ti.static(S.modal):
            for j in range(S.ipar[IPAR_NB]):
                dst[b, j] = dst[b, j] + value * S.psi[b, w, j]
        else:
            for k in ti.static(range(4)):
                row = S.edof[e, k]
                dst[b, row] = dst[b, row] + value * S.axw[b, w, k]


#: the depth (m) at which a Hertz spring's tangent is taken when it is not compressed
#: (tikwrc.models.contact.TANGENT_FLOOR_DEPTH)
TANGENT_FLOOR_DEPTH = 1e-9


@ti.func
def spring_force(S: ti.template(), w, ext):
    """Axle ``w``'s spring force (N, compression positive; no damper) at extension ``ext`` (m):
    ``−kH e``, or Hertz's ``C_H δ^(3/2)``, ``δ = max(−e, 0)`` (tikwrc.models.contact)."""
    force = -S.axf[w, AXF_KH] * ext
    if S.axi[w, AXI_LAW] == CONTACT_HERTZ:
        depth = ti.max(-ext, 0.0)
        force = S.axf[w, AXF_KH] * depth * ti.sqrt(depth)
    return force


@ti.func
def law_force(S: ti.template(), b, w, ext):
    """The spring's force with the contact damper's ``c (h − a1 e)`` (Newmark's ``ė = a1 e − h``)."""
    force = spring_force(S, w, ext)
    damping = S.axf[w, AXF_DAMPING]
    if damping > 0.0:
        force += damping * (S.axw[b, w, AXW_HISTORY] - S.par[PAR_A1] * ext)
    return force


@ti.func
def linearise(S: ti.template(), b, w, ext):
    """The contact pass's linear spring ``F = −k (e − s)`` of axle ``w``, tangent to its law
    at extension ``ext`` (tikwrc.models.contact.linearise): ``k`` into ``AXW_STIFFNESS``, ``s``
    into ``AXW_SHIFT``. The linear undamped spring is ``kH`` and ``s = 0`` exactly."""
    damping = S.axf[w, AXF_DAMPING]
    hertz = S.axi[w, AXI_LAW] == CONTACT_HERTZ
    stiffness = S.axf[w, AXF_KH]
    if hertz:
        stiffness = 1.5 * S.axf[w, AXF_KH] * ti.sqrt(ti.max(-ext, TANGENT_FLOOR_DEPTH))
    stiffness += S.par[PAR_A1] * damping
    shift = 0.0
    if hertz:
        shift = ext + law_force(S, b, w, ext) / stiffness
    elif damping > 0.0:
        shift = damping * S.axw[b, w, AXW_HISTORY] / stiffness
    S.axw[b, w, AXW_STIFFNESS] = stiffness
    S.axw[b, w, AXW_SHIFT] = shift


@ti.func
def prepare_contacts(S: ti.template(), b):
    """At the start of a step: each damper's ``h = a1 e_n + a4 ė_n + a5 ë_n``, and every
    wheel's linear spring tangent to its law at its extension at t_n (the first Newton iterate);
    nothing when every spring is linear and undamped (kH)."""
    if ti.static(S.linearised):
        for w in range(S.ipar[IPAR_NAX]):
            if S.axi[w, AXI_DOF] >= 0:
                if S.axf[w, AXF_DAMPING] > 0.0:
                    S.axw[b, w, AXW_HISTORY] = (S.par[PAR_A1] * S.axw[b, w, AXW_EXT_N]
                                                + S.par[PAR_A4] * S.axw[b, w, AXW_RATE_N]
                                                + S.par[PAR_A5] * S.axw[b, w, AXW_RATE2_N])
                linearise(S, b, w, S.axw[b, w, AXW_EXT])


@ti.func
def advance_dampers(S: ti.template(), b):
    """At the end of a step: Newmark's update of each damped wheel's extension state,
    ``ë_{n+1} = a0 (e_{n+1} − e_n) − a2 ė_n − a3 ë_n``, ``ė_{n+1} = ė_n + a6 ë_n + a7 ë_{n+1}``."""
    if ti.static(S.linearised):
        for w in range(S.ipar[IPAR_NAX]):
            if S.axi[w, AXI_DOF] >= 0 and S.axf[w, AXF_DAMPING] > 0.0:
                ext = S.axw[b, w, AXW_EXT]
                rate = S.axw[b, w, AXW_RATE_N]
                rate2 = S.axw[b, w, AXW_RATE2_N]
                rate2_new = (S.par[PAR_A0] * (ext - S.axw[b, w, AXW_EXT_N]) - S.par[PAR_A2] * rate
                             - S.par[PAR_A3] * rate2)
                S.axw[b, w, AXW_RATE_N] = rate + S.par[PAR_A6] * rate2 + S.par[PAR_A7] * rate2_new
                S.axw[b, w, AXW_RATE2_N] = rate2_new
                S.axw[b, w, AXW_EXT_N] = ext


@ti.func
def wheel_pivots(S: ti.template(), b):
    """Each wheel's pivot in preconditioner block (a): its diagonal of K̂ (vehicle terms plus its
    contact pass's spring k when in contact), less the Schur term of its sprung bodies (block
    Gauss–Seidel only)."""
    given_back = 1.0
    if S.ipar[IPAR_PRECOND] != PRECOND_SGS:
        given_back = 0.0
    for w in range(S.ipar[IPAR_NAX]):
        if S.axi[w, AXI_DOF] >= 0:
            S.axw[b, w, AXW_PIVOT] = (S.axf[w, AXF_KHAT] - given_back * S.axf[w, AXF_SCHUR]
                                      + spring_stiffness(S, b, w) * S.axs[b, w, AXS_STATUS])


@ti.func
def add_contact_operator(S: ti.template(), b, src: ti.template(), dst: ti.template()):
    """``dst += Σ k b bᵀ src`` over wheels in contact, ``b = [−N, +1]`` (rigid rail: ``[+1]``),
    ``k`` each one's linear spring of this contact pass.

    Returns ``Σ k (bᵀ src)²``, the contact part of ``srcᵀ K̂ src``.
    """
    energy = 0.0
    for w in range(S.ipar[IPAR_NAX]):
        dof = S.axi[w, AXI_DOF]
        if dof >= 0 and S.axs[b, w, AXS_STATUS] == 1:
            kh = spring_stiffness(S, b, w)
            stretch = src[b, dof] - rail_under(S, b, w, src)
            dst[b, dof] = dst[b, dof] + kh * stretch
            energy += kh * stretch * stretch
            scatter_under(S, b, w, -kh * stretch, dst)
    return energy


@ti.func
def add_contact_residual(S: ti.template(), b, x: ti.template(), dsts: ti.template()):
    """``dst += F b`` for each array ``dst`` of the tuple ``dsts`` over wheels in contact,
    ``F = −k (e − s)`` (``e = bᵀx − f``) the contact pass's linear spring: it pushes the wheel up
    and the beam down (paper Eqs. 14–15). Each force is computed once for all of ``dsts``."""
    for w in range(S.ipar[IPAR_NAX]):
        dof = S.axi[w, AXI_DOF]
        if dof >= 0 and S.axs[b, w, AXS_STATUS] == 1:
            force = -spring_stiffness(S, b, w) * (x[b, dof] - rail_under(S, b, w, x) - S.axw[b, w, AXW_F_PROFILE]
                                                  - spring_shift(S, b, w))
            for dst in ti.static(dsts):
                dst[b, dof] = dst[b, dof] + force
                scatter_under(S, b, w, -force, dst)


@ti.func
def add_moving_forces(S: ti.template(), b, dsts: ti.template()):
    """``dst −= P N`` for each array ``dst`` of the tuple ``dsts`` on the beam under every moving
    force (nothing on the rigid rail)."""
    for w in range(S.ipar[IPAR_NAX]):
        if S.axi[w, AXI_DOF] < 0:
            for dst in ti.static(dsts):
                scatter_under(S, b, w, -S.axf[w, AXF_FORCE], dst)


@ti.func
def update_contact_status(S: ti.template(), b, x: ti.template()):
    """Extension ``e = u_w − N·d − f`` of every wheel for ``x``; contact where ``e < 0`` and its
    law's force (with the damper) is compressive (a massless wheel never separates). A Hertz
    wheel that stayed in contact is tested against the linear spring that gave ``x`` (Newton:
    the law's force there and the spring's agree to the tolerance, relative to the static load)
    and linearised anew at ``e``. Returns how many wheels changed status or missed the test."""
    changed = 0
    for w in range(S.ipar[IPAR_NAX]):
        dof = S.axi[w, AXI_DOF]
        if dof >= 0:
            ext = x[b, dof] - rail_under(S, b, w, x) - S.axw[b, w, AXW_F_PROFILE]
            S.axw[b, w, AXW_EXT] = ext
            status = 0
            if ext < 0.0:
                status = 1
                if ti.static(S.linearised):
                    if S.axf[w, AXF_DAMPING] > 0.0 and law_force(S, b, w, ext) <= 0.0:
                        status = 0
            if S.axi[w, AXI_MASSLESS] == 1:
                status = 1
            if ti.static(S.linearised):
                if S.axi[w, AXI_LAW] == CONTACT_HERTZ:
                    if status == 1 and S.axs[b, w, AXS_STATUS] == 1:
                        linear = -spring_stiffness(S, b, w) * (ext - spring_shift(S, b, w))
                        scale = ti.max(S.axf[w, AXF_STATIC], 1.0)
                        if ti.abs(law_force(S, b, w, ext) - linear) > S.par[PAR_NEWTON_TOLERANCE] * scale:
                            changed += 1
                    linearise(S, b, w, ext)
            if status != S.axs[b, w, AXS_STATUS]:
                changed += 1
                S.axs[b, w, AXS_STATUS] = status
    return changed


@ti.func
def contact_forces(S: ti.template(), b):
    """Contact force of every axle (N, compression positive): its law's (with the damper) in
    contact, 0 when separated, ``P`` for a moving force."""
    for w in range(S.ipar[IPAR_NAX]):
        force = S.axf[w, AXF_FORCE]
        if S.axi[w, AXI_DOF] >= 0:
            force = 0.0
            if S.axs[b, w, AXS_STATUS] == 1:
                if ti.static(S.linearised):
                    force = law_force(S, b, w, S.axw[b, w, AXW_EXT])
                else:
                    force = -S.axf[w, AXF_KH] * S.axw[b, w, AXW_EXT]
        S.axw[b, w, AXW_FORCE] = force
