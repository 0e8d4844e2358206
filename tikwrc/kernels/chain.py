"""Taichi: the exact solve of a Newmark step's ``K̂ x = r`` on a train, by the elimination chain.

The order (tikwrc.models.chain): every wheel first, into its element's four rows and the DOFs
of its sprung group (a bogie's bounce and pitch, or a body's); then the beam rows in order, one
sprung group at a time in the factorisation's front, joining it before the first row its wheels
touch and leaving it after the last (a body, which no wheel touches, joins as its rear bogie
leaves and leaves as its front bogie joins: a hand-over). The front is right-looking: the four
rows i … i+3 not yet eliminated (``A``, their Schur-updated lower entries; ``f``, their pending
right-hand sides), their coupling to the group's two DOFs (``c``), the group's block (``G``) and
its pending right-hand side (``y``), all in registers; eliminating row i updates them and
brings in row i+4. A group leaves by eliminating its two DOFs, which updates the four rows and
the next group's block. The factors: the band's ``fac``/``dinv`` as the narrow band keeps them,
each row's L to the group (``chain[b, i, CH_L:]``), and per group its pivots and L (``gwork``).

Without the chain the preconditioner leaves the wheel–wheel coupling through the sprung bodies
to the CG iterations (:mod:`tikwrc.kernels.cg`); with it the solve is the direct one, a step's
contact pass one iteration. As the narrow band's factorisation, this one redoes only the rows
that change (:func:`tikwrc.kernels.band.refactorised_rows`): before them and once the rows past
the train come out the same to the bit, the forward sweep alone runs, on the stored factors.
"""

import taichi as ti

from tikwrc.kernels.band import refactorised_rows
from tikwrc.kernels.contact import axle_x, scatter_under, spring_stiffness, wheel_with_rail
from tikwrc.kernels.layout import (
    AXI_DOF,
    AXI_GROUP,
    AXS_ELEM,
    AXS_STATUS,
    AXW_PIVOT,
    BAND_KHAT,
    CH_COUPLING,
    CH_L,
    GI_AXLE_HI,
    GI_AXLE_LO,
    GI_DOF0,
    GI_DOF1,
    GI_FOLLOWING,
    GI_NEXT_WHEELS,
    GI_PREV_WHEELS,
    GW_COUPLING,
    GW_DELTA,
    GW_DINV0,
    GW_DINV1,
    GW_END,
    GW_JOIN,
    GW_L10,
    GW_LEAVE,
    GW_NEXT,
    GW_PIVOT,
    GW_ROWS0,
    GW_ROWS1,
    GW_START,
    IPAR_N_GROUPS,
    IPAR_NAX,
    IPAR_NB,
    IPAR_NV,
    PAR_RAIL_START,
    VV_KHAT,
)

Front = ti.types.matrix(4, 4, ti.f64)
Rows = ti.types.vector(4, ti.f64)
Coupling = ti.types.matrix(4, 2, ti.f64)
Block = ti.types.matrix(2, 2, ti.f64)
Pair = ti.types.vector(2, ti.f64)


@ti.func
def narrow_wheel_terms(S: ti.template(), b):
    """Each wheel in contact's term ``(kH − kH²/D_w) N Nᵀ`` added to ``delta`` at its element's
    rows (the narrow band); returns the first and last rows touched (``nb, −1``: none)."""
    lo = S.ipar[IPAR_NB]
    hi = -1
    for w in range(S.ipar[IPAR_NAX]):
        e = S.axs[b, w, AXS_ELEM]
        if S.axi[w, AXI_DOF] >= 0 and S.axs[b, w, AXS_STATUS] == 1 and e >= 0:
            kh = spring_stiffness(S, b, w)
            weight = kh - kh * kh / S.axw[b, w, AXW_PIVOT]
            d = S.edof[e, 0]
            lo = ti.min(lo, d)
            hi = ti.max(hi, d + 3)
            for p in ti.static(range(4)):
                for q in ti.static(range(p + 1)):
                    term = weight * S.axw[b, w, p] * S.axw[b, w, q]
                    S.delta[b, d + p, p - q] = S.delta[b, d + p, p - q] + term
    return lo, hi


@ti.func
def narrow_clear_rows(S: ti.template(), b, e, chained: ti.template()):
    """Zero ``delta`` (and with ``chained``, the rows' coupling to their group) at element
    ``e``'s rows."""
    d = S.edof[e, 0]
    for p in ti.static(range(4)):
        for k in ti.static(range(4)):
            S.delta[b, d + p, k] = 0.0
        if ti.static(chained):
            for k in ti.static(range(2)):
                S.delta[b, d + p, CH_COUPLING + k] = 0.0


@ti.func
def group_is_head(S: ti.template(), g):
    """Whether group ``g`` starts its vehicle's chain (joins the front on its own)."""
    head = 1
    if g > 0:
        if S.gint[g - 1, GI_FOLLOWING] == 1:
            head = 0
    return head


@ti.func
def chain_windows(S: ti.template(), b, t):
    """Where each group joins and leaves the front this step (after which row; −1: before the
    first): a group with wheels spans its wheels' rows (a wheel before the bridge counts as row
    −1, one past it as nb), a body spans the gap between its bogies. Run after the axles are
    located (:func:`tikwrc.kernels.contact.locate_axles`)."""
    nb = S.ipar[IPAR_NB]
    n_groups = S.ipar[IPAR_N_GROUPS]
    for g in range(n_groups):
        first_axle = S.gint[g, GI_AXLE_LO]
        if first_axle >= 0:
            first = nb
            last = -1
            for w in range(first_axle, S.gint[g, GI_AXLE_HI]):
                e = S.axs[b, w, AXS_ELEM]
                r0 = nb
                r1 = nb
                if e >= 0:
                    r0 = S.edof[e, 0]
                    r1 = r0 + 3
                elif axle_x(S, b, w, t) < S.par[PAR_RAIL_START]:
                    r0 = -1
                    r1 = -1
                first = ti.min(first, r0)
                last = ti.max(last, r1)
            S.gwork[b, g, GW_START] = first
            S.gwork[b, g, GW_END] = last
    for g in range(n_groups):
        leave = 0
        own = 0
        if S.gint[g, GI_AXLE_LO] >= 0:
            leave = ti.cast(S.gwork[b, g, GW_END], ti.i32)
            own = ti.cast(S.gwork[b, g, GW_START], ti.i32) - 1
        else:
            after = S.gint[g, GI_NEXT_WHEELS]
            if after >= 0:
                leave = ti.cast(S.gwork[b, after, GW_START], ti.i32) - 1
            else:
                leave = ti.cast(S.gwork[b, S.gint[g, GI_PREV_WHEELS], GW_END], ti.i32)
            own = leave
        leave = ti.min(ti.max(leave, -1), nb - 1)
        join = ti.min(ti.max(own, -1), nb - 1)
        if group_is_head(S, g) == 0:
            join = ti.cast(S.gwork[b, g - 1, GW_LEAVE], ti.i32)
        S.gwork[b, g, GW_JOIN] = join
        S.gwork[b, g, GW_LEAVE] = leave


@ti.func
def chain_rows(S: ti.template(), b, lo, hi):
    """``lo … hi`` widened to the bridge rows over which a group is in the front."""
    nb = S.ipar[IPAR_NB]
    for g in range(S.ipar[IPAR_N_GROUPS]):
        join = ti.cast(S.gwork[b, g, GW_JOIN], ti.i32)
        leave = ti.cast(S.gwork[b, g, GW_LEAVE], ti.i32)
        if join <= nb - 2 and leave >= 0:
            lo = ti.min(lo, join + 1)
            hi = ti.max(hi, leave)
    return lo, hi


@ti.func
def chain_before(S: ti.template(), b, src: ti.template(), dst: ti.template()):
    """The wheels eliminated: ``dst``'s wheel rows hold their right-hand sides ``r_w``, the
    beam rows (a copy of ``src``'s) gain ``kH N r_w / D_w``, each group's rows ``r_s − Σ K̂_sw
    r_w / D_w``; each row's coupling to its wheels' group (``kH N K̂_ws / D_w``) goes to
    ``chain`` and each group's block terms (``−Σ K̂_sw K̂_ws / D_w``) to ``gwork``."""
    for g in range(S.ipar[IPAR_N_GROUPS]):  # each group's block terms and right-hand side, from zero and r_s
        for k in ti.static(range(3)):
            S.gwork[b, g, GW_DELTA + k] = 0.0
        dst[b, S.gint[g, GI_DOF0]] = src[b, S.gint[g, GI_DOF0]]
        if S.gint[g, GI_DOF1] >= 0:
            dst[b, S.gint[g, GI_DOF1]] = src[b, S.gint[g, GI_DOF1]]
    for w in range(S.ipar[IPAR_NAX]):
        dof = S.axi[w, AXI_DOF]
        if dof >= 0:
            tw = src[b, dof]
            dst[b, dof] = tw
            inverse = 1.0 / S.axw[b, w, AXW_PIVOT]
            g = S.axi[w, AXI_GROUP]
            coupling = Pair(0.0)
            if g >= 0:  # the wheel's terms of its group's block and right-hand side
                coupling = wheel_coupling(S, dof, g)
                k0 = coupling[0]
                k1 = coupling[1]
                pushed_s = tw * inverse
                S.gwork[b, g, GW_DELTA] = S.gwork[b, g, GW_DELTA] - k0 * k0 * inverse
                S.gwork[b, g, GW_DELTA + 1] = S.gwork[b, g, GW_DELTA + 1] - k1 * k0 * inverse
                S.gwork[b, g, GW_DELTA + 2] = S.gwork[b, g, GW_DELTA + 2] - k1 * k1 * inverse
                d0 = S.gint[g, GI_DOF0]
                dst[b, d0] = dst[b, d0] - k0 * pushed_s
                d1 = S.gint[g, GI_DOF1]
                if d1 >= 0:
                    dst[b, d1] = dst[b, d1] - k1 * pushed_s
            e = S.axs[b, w, AXS_ELEM]
            if S.axs[b, w, AXS_STATUS] == 1 and e >= 0:
                pushed = spring_stiffness(S, b, w) / S.axw[b, w, AXW_PIVOT]
                scatter_under(S, b, w, pushed * tw, dst)
                if g >= 0:
                    d = S.edof[e, 0]
                    for p in ti.static(range(4)):
                        for k in ti.static(range(2)):
                            row = d + p
                            S.delta[b, row, CH_COUPLING + k] = (S.delta[b, row, CH_COUPLING + k]
                                                                + pushed * S.axw[b, w, p] * coupling[k])


@ti.func
def wheel_coupling(S: ti.template(), dof, g):
    """K̂ between the wheel at DOF ``dof`` and group ``g``'s two DOFs (its vehicle CSR row)."""
    d0 = S.gint[g, GI_DOF0]
    d1 = S.gint[g, GI_DOF1]
    k0 = 0.0
    k1 = 0.0
    r = dof - S.ipar[IPAR_NB]
    for j in range(S.vptr[r], S.vptr[r + 1]):
        col = S.vcol[j]
        if col == d0:
            k0 += S.vval[j, VV_KHAT]
        elif col == d1:
            k1 += S.vval[j, VV_KHAT]
    return Pair([k0, k1])


@ti.func
def band_entry(S: ti.template(), b, nb, i, k):
    """``A(i, i − k)`` of the beam's band with the wheels' terms (0 past the last row)."""
    value = 0.0
    if i < nb:
        value = S.bkm[BAND_KHAT, i, k] + S.delta[b, i, k]
    return value


@ti.func
def group_block(S: ti.template(), b, g):
    """Group ``g``'s block of the matrix with the wheels eliminated (a pad's 11 is 1)."""
    return Block([[S.gwork[b, g, GW_PIVOT] + S.gwork[b, g, GW_DELTA], 0.0],
                  [S.gwork[b, g, GW_PIVOT + 1] + S.gwork[b, g, GW_DELTA + 1],
                   S.gwork[b, g, GW_PIVOT + 2] + S.gwork[b, g, GW_DELTA + 2]]])


@ti.func
def group_values(S: ti.template(), b, g, vec: ti.template()):
    """``vec`` at group ``g``'s two DOFs (0 at a pad)."""
    d1 = S.gint[g, GI_DOF1]
    return Pair([vec[b, S.gint[g, GI_DOF0]], ti.select(d1 >= 0, vec[b, ti.max(d1, 0)], 0.0)])


@ti.func
def front_coupling(S: ti.template(), b, i, last):
    """Rows i … i+3's coupling to the group in the front from its wheels' elimination: the
    rows up to ``last``, its wheels' last row (the rows after are the next group's)."""
    c = Coupling(0.0)
    for m in ti.static(range(4)):
        for k in ti.static(range(2)):
            c[m, k] = ti.select(i + m <= last, S.delta[b, i + m, CH_COUPLING + k], 0.0)
    return c


@ti.func
def wheels_end(S: ti.template(), b, g):
    """The last row of group ``g``'s wheels (−1 for a body no wheel touches)."""
    return ti.select(S.gint[g, GI_AXLE_LO] >= 0, ti.cast(S.gwork[b, g, GW_END], ti.i32), -1)


@ti.func
def copy_into(target: ti.template(), value):
    """``target``'s entries set to ``value``'s (a caller's local matrix, by reference)."""
    for index in ti.static(ti.grouped(ti.ndrange(*target.get_shape()))):
        target[index] = value[index]


@ti.func
def join_front(S: ti.template(), b, g, i, vec: ti.template(), c: ti.template(), block: ti.template(),
               y: ti.template()):
    """Group ``g`` joins the front before row ``i`` is eliminated: its block, its right-hand
    side (``vec``'s, from :func:`chain_before`) and the front rows' coupling to it. Returns the
    last row of its wheels."""
    last = wheels_end(S, b, g)
    copy_into(c, front_coupling(S, b, i, last))
    copy_into(block, group_block(S, b, g))
    copy_into(y, group_values(S, b, g, vec))
    return last


@ti.func
def leave_front(S: ti.template(), b, g, i, vec: ti.template(), front: ti.template(), f: ti.template(),
                c: ti.template(), block: ti.template(), y: ti.template()):
    """Group ``g`` leaves the front before row ``i`` is eliminated: its two DOFs are eliminated
    (the next group of its chain joining first, to receive their fill), their factors stored in
    ``gwork`` and their forward values in ``vec``; the front then holds the next group, or none.
    Returns the last row of the next group's wheels (−1: none)."""
    # the next group's terms (zero, and a unit block, where none follows: branch-free, which
    # keeps Taichi's dataflow passes over this inlined code short)
    following = S.gint[g, GI_FOLLOWING] == 1
    keep = ti.select(following, 1.0, 0.0)
    nxt = ti.min(g + 1, S.ipar[IPAR_N_GROUPS] - 1)
    last = ti.select(following, wheels_end(S, b, nxt), -1)
    ch = front_coupling(S, b, i, last)
    h = group_block(S, b, nxt) * keep + Block([[1.0, 0.0], [0.0, 1.0]]) * (1.0 - keep)
    yh = group_values(S, b, nxt, vec) * keep
    gh = Block([[S.gwork[b, g, GW_COUPLING], S.gwork[b, g, GW_COUPLING + 1]],  # the next group's DOF j to this one's k
                [S.gwork[b, g, GW_COUPLING + 2], S.gwork[b, g, GW_COUPLING + 3]]])  # (zero where none follows)
    rows = Coupling([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    ahead = Block([[0.0, 0.0], [0.0, 0.0]])
    solved = Pair([0.0, 0.0])
    inverse = Pair([0.0, 0.0])
    l10 = 0.0
    for k in ti.static(range(2)):
        inverse[k] = 1.0 / block[k, k]
        for m in ti.static(range(4)):
            rows[m, k] = c[m, k] * inverse[k]
        for j in ti.static(range(2)):
            ahead[j, k] = gh[j, k] * inverse[k]
        solved[k] = y[k]
        for m in ti.static(range(4)):
            for n in ti.static(range(m + 1)):
                front[m, n] -= rows[m, k] * c[n, k]
            f[m] -= rows[m, k] * solved[k]
            for j in ti.static(range(2)):
                ch[m, j] -= rows[m, k] * gh[j, k]
        for j in ti.static(range(2)):
            for q in ti.static(range(j + 1)):
                h[j, q] -= ahead[j, k] * gh[q, k]
            yh[j] -= ahead[j, k] * solved[k]
        if ti.static(k == 0):  # DOF 1 receives DOF 0's fill
            l10 = block[1, 0] * inverse[0]
            for m in ti.static(range(4)):
                c[m, 1] -= rows[m, 0] * block[1, 0]
            block[1, 1] -= l10 * block[1, 0]
            y[1] -= l10 * solved[0]
            for j in ti.static(range(2)):
                gh[j, 1] -= ahead[j, 0] * block[1, 0]
    S.gwork[b, g, GW_DINV0] = inverse[0]
    S.gwork[b, g, GW_L10] = l10
    S.gwork[b, g, GW_DINV1] = inverse[1]
    for m in ti.static(range(4)):
        S.gwork[b, g, GW_ROWS0 + m] = rows[m, 0]
        S.gwork[b, g, GW_ROWS1 + m] = rows[m, 1]
    for j in ti.static(range(2)):
        for k in ti.static(range(2)):
            S.gwork[b, g, GW_NEXT + 2 * j + k] = ahead[j, k]
    vec[b, S.gint[g, GI_DOF0]] = solved[0]
    if S.gint[g, GI_DOF1] >= 0:
        vec[b, S.gint[g, GI_DOF1]] = solved[1]
    copy_into(c, ch)
    copy_into(block, h)
    copy_into(y, yh)
    return last


@ti.func
def event_row(S: ti.template(), b, cursor, joined):
    """The row after which the next event happens: group ``cursor`` joining (``joined`` 0) or
    leaving (1); past the last group, after every row."""
    row = S.ipar[IPAR_NB]
    if cursor < S.ipar[IPAR_N_GROUPS]:
        row = ti.cast(S.gwork[b, cursor, GW_LEAVE if joined == 1 else GW_JOIN], ti.i32)
    return row


@ti.func
def stored_front(S: ti.template(), b, nb, s, rhs: ti.template(), y1, y2, y3, front: ti.template(),
                 f: ti.template()):
    """The front at row ``s`` from the stored factors of the rows before it (unchanged: they
    come before every row this factorisation redoes) and their forward values ``y1 … y3``
    (rows s−1 … s−3)."""
    for m in ti.static(range(4)):
        row = s + m
        pending = 0.0
        if row < nb:
            pending = rhs[b, row]
        for j in ti.static(range(1, 4 - m)):
            if s - j >= 0:
                yj = y1 if j == 1 else (y2 if j == 2 else y3)
                pending -= S.fac[b, row, m + j] * yj
        f[m] = pending
        for n in ti.static(range(m + 1)):
            value = band_entry(S, b, nb, row, m - n)
            for j in ti.static(range(1, 4 - m)):
                if s - j >= 0:
                    value -= S.fac[b, row, m + j] * S.fac[b, s + n, n + j] / S.dinv[b, s - j]
            front[m, n] = value


@ti.func
def chain_factor_and_forward(S: ti.template(), b, rhs: ti.template()):
    """LDLᵀ of the step's matrix in the chain's order, and the forward sweep ``L y = rhs`` in
    the same pass (in place: the beam rows, then each group's DOFs as it leaves)."""
    nb = S.ipar[IPAR_NB]
    lo, hi = narrow_wheel_terms(S, b)
    lo, hi = chain_rows(S, b, lo, hi)
    start, settled_after = refactorised_rows(S, b, lo, hi)
    front = Front(0.0)
    f = Rows(0.0)
    c = Coupling(0.0)
    block = Block([[1.0, 0.0], [0.0, 1.0]])
    y = Pair(0.0)
    cursor = 0
    joined = 0
    due = event_row(S, b, cursor, joined)
    refactoring = 0
    same = 0
    last = -1  # the last row of the wheels of the group in the front
    y1 = 0.0
    y2 = 0.0
    y3 = 0.0
    n_groups = S.ipar[IPAR_N_GROUPS]
    i = 0
    while i < nb or cursor < n_groups:  # segments of rows between events, each a tight loop
        if refactoring == 0 and i < nb and i >= start and same < 3:
            stored_front(S, b, nb, i, rhs, y1, y2, y3, front, f)
            c = front_coupling(S, b, i, last)
            refactoring = 1
        while due < i:  # past the last row (i = nb), every group left
            if joined == 0:
                last = join_front(S, b, cursor, i, rhs, c, block, y)
                joined = 1
            else:
                following = S.gint[cursor, GI_FOLLOWING]
                last = leave_front(S, b, cursor, i, rhs, front, f, c, block, y)
                cursor += 1
                joined = following
            due = event_row(S, b, cursor, joined)
        stop = ti.min(due + 1, nb)  # the rows before the next event (none past the last row)
        if refactoring == 1:
            settle = joined == 0
            while i < stop:
                inverse = 1.0 / front[0, 0]
                l1 = front[1, 0] * inverse
                l2 = front[2, 0] * inverse
                l3 = front[3, 0] * inverse
                g0 = c[0, 0] * inverse
                g1 = c[0, 1] * inverse
                yi = f[0]
                if settle and i > settled_after:
                    if (l1 == S.fac[b, i + 1, 1] and l2 == S.fac[b, i + 2, 2] and l3 == S.fac[b, i + 3, 3]
                            and inverse == S.dinv[b, i]):
                        same += 1
                    else:
                        same = 0
                S.fac[b, i + 1, 1] = l1
                S.fac[b, i + 2, 2] = l2
                S.fac[b, i + 3, 3] = l3
                S.dinv[b, i] = inverse
                S.delta[b, i, CH_L] = g0
                S.delta[b, i, CH_L + 1] = g1
                rhs[b, i] = yi
                block[0, 0] -= g0 * c[0, 0]
                block[1, 0] -= g1 * c[0, 0]
                block[1, 1] -= g1 * c[0, 1]
                y[0] -= g0 * yi
                y[1] -= g1 * yi
                row = i + 4
                incoming = Rows(0.0)  # row i+4's entries A(i+4, i+1 … i+4)
                f_next = 0.0
                if row < nb:
                    incoming = Rows([S.bkm[BAND_KHAT, row, 3] + S.delta[b, row, 3],
                                     S.bkm[BAND_KHAT, row, 2] + S.delta[b, row, 2],
                                     S.bkm[BAND_KHAT, row, 1] + S.delta[b, row, 1],
                                     S.bkm[BAND_KHAT, row, 0] + S.delta[b, row, 0]])
                    f_next = rhs[b, row]
                mine = row <= last  # (delta has four rows past the last)
                c_next = Pair([ti.select(mine, S.delta[b, row, CH_COUPLING], 0.0),
                               ti.select(mine, S.delta[b, row, CH_COUPLING + 1], 0.0)])
                # the next front: rows i+1 … i+4, row i eliminated and row i+4 brought in
                front = Front([[front[1, 1] - l1 * front[1, 0], 0.0, 0.0, 0.0],
                               [front[2, 1] - l2 * front[1, 0], front[2, 2] - l2 * front[2, 0], 0.0, 0.0],
                               [front[3, 1] - l3 * front[1, 0], front[3, 2] - l3 * front[2, 0],
                                front[3, 3] - l3 * front[3, 0], 0.0],
                               [incoming[0], incoming[1], incoming[2], incoming[3]]])
                f = Rows([f[1] - l1 * yi, f[2] - l2 * yi, f[3] - l3 * yi, f_next])
                c = Coupling([[c[1, 0] - l1 * c[0, 0], c[1, 1] - l1 * c[0, 1]],
                              [c[2, 0] - l2 * c[0, 0], c[2, 1] - l2 * c[0, 1]],
                              [c[3, 0] - l3 * c[0, 0], c[3, 1] - l3 * c[0, 1]],
                              [c_next[0], c_next[1]]])
                i += 1
                if same >= 3:  # settled: the forward sweep alone from here, from the last three values
                    refactoring = 0
                    y1 = rhs[b, i - 1]
                    y2 = rhs[b, i - 2]
                    y3 = rhs[b, i - 3]
                    break
        else:
            if same < 3:
                stop = ti.min(stop, ti.max(start, i + 1))
            while i < stop:
                yi = (rhs[b, i] - S.fac[b, i, 3] * y3 - S.fac[b, i, 2] * y2) - S.fac[b, i, 1] * y1
                rhs[b, i] = yi
                y3 = y2
                y2 = y1
                y1 = yi
                i += 1
    for w in range(S.ipar[IPAR_NAX]):
        e = S.axs[b, w, AXS_ELEM]
        if e >= 0:
            narrow_clear_rows(S, b, e, True)


@ti.func
def chain_backward(S: ti.template(), b, vec: ti.template()):
    """``D Lᵀ z = y`` in the chain's reverse order, in place, each group's DOFs solved where it
    left the front; adds the solution's beam rows to the iterate ``S.x``."""
    nb = S.ipar[IPAR_NB]
    cursor = S.ipar[IPAR_N_GROUPS] - 1
    joined = 1
    due = -2
    if cursor >= 0:
        due = ti.cast(S.gwork[b, cursor, GW_LEAVE], ti.i32)
    z1 = 0.0
    z2 = 0.0
    z3 = 0.0
    zg = Pair(0.0)
    i = nb - 1
    while i >= 0 or cursor >= 0:  # segments of rows between events, each a tight loop
        while cursor >= 0 and due >= i:
            if joined == 1:
                zg = group_back(S, b, cursor, vec, zg)
                if group_is_head(S, cursor) == 1:
                    joined = 0
                else:
                    cursor -= 1
            else:
                zg = Pair(0.0)
                cursor -= 1
                joined = 1
            if cursor >= 0:
                due = ti.cast(S.gwork[b, cursor, GW_LEAVE if joined == 1 else GW_JOIN], ti.i32)
        stop = -1  # the rows after the next event, down to it
        if cursor >= 0:
            stop = ti.max(due, -1)
        while i > stop:
            z = (vec[b, i] * S.dinv[b, i] - S.fac[b, i + 3, 3] * z3 - S.fac[b, i + 2, 2] * z2
                 - S.fac[b, i + 1, 1] * z1 - S.delta[b, i, CH_L] * zg[0] - S.delta[b, i, CH_L + 1] * zg[1])
            vec[b, i] = z
            S.x[b, i] = S.x[b, i] + z
            z3 = z2
            z2 = z1
            z1 = z
            i -= 1


@ti.func
def group_back(S: ti.template(), b, g, vec: ti.template(), ahead):
    """Group ``g``'s DOFs of the backward sweep, from the four rows after where it left the
    front and the next group's solution ``ahead``; returns them (also written to ``vec``)."""
    nb = S.ipar[IPAR_NB]
    p = ti.cast(S.gwork[b, g, GW_LEAVE], ti.i32)
    later0 = 0.0
    later1 = 0.0
    for m in ti.static(range(4)):
        row = p + 1 + m
        if row < nb:
            later0 += S.gwork[b, g, GW_ROWS0 + m] * vec[b, row]
            later1 += S.gwork[b, g, GW_ROWS1 + m] * vec[b, row]
    for j in ti.static(range(2)):
        later0 += S.gwork[b, g, GW_NEXT + 2 * j] * ahead[j]
        later1 += S.gwork[b, g, GW_NEXT + 2 * j + 1] * ahead[j]
    forward = group_values(S, b, g, vec)
    z1 = forward[1] * S.gwork[b, g, GW_DINV1] - later1
    z0 = forward[0] * S.gwork[b, g, GW_DINV0] - S.gwork[b, g, GW_L10] * z1 - later0
    vec[b, S.gint[g, GI_DOF0]] = z0
    if S.gint[g, GI_DOF1] >= 0:
        vec[b, S.gint[g, GI_DOF1]] = z1
    return Pair([z0, z1])


@ti.func
def chain_after(S: ti.template(), b, vec: ti.template()):
    """The wheels back-substituted, ``z_w = (r_w + kH Nᵀ z_b − K̂_ws z_s) / D_w``, and the
    solution's vehicle rows added to the iterate ``S.x``."""
    nb = S.ipar[IPAR_NB]
    for w in range(S.ipar[IPAR_NAX]):
        dof = S.axi[w, AXI_DOF]
        if dof >= 0:
            tw = wheel_with_rail(S, b, w, dof, vec)
            g = S.axi[w, AXI_GROUP]
            if g >= 0:
                z = group_values(S, b, g, vec)
                coupling = wheel_coupling(S, dof, g)
                tw -= coupling[0] * z[0] + coupling[1] * z[1]
            vec[b, dof] = tw / S.axw[b, w, AXW_PIVOT]
    for r in range(S.ipar[IPAR_NV]):
        S.x[b, nb + r] = S.x[b, nb + r] + vec[b, nb + r]


@ti.func
def chain_solve(S: ti.template(), b):
    """``x ← x + K̂⁻¹ r``, exactly (the beam rows of ``S.z`` hold ``r``; ``S.z`` ends as
    ``K̂⁻¹ r``)."""
    chain_before(S, b, S.r, S.z)
    chain_factor_and_forward(S, b, S.z)
    chain_backward(S, b, S.z)
    chain_after(S, b, S.z)


__all__ = ["chain_solve", "chain_windows", "narrow_clear_rows", "narrow_wheel_terms"]
