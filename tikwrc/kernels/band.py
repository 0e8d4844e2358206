"""Taichi: the banded operations of a wide band, any half-bandwidth (a track under the wheels).

A beam's band has half-bandwidth 3, and :mod:`tikwrc.kernels.cg` carries its recurrences in
registers, unrolled. A track across a bridge interleaves rail, sleeper, ballast and beam DOFs by
position (:mod:`tikwrc.models.trackbridge`), which widens the band (w = 13 for Zhai's track with
four rail elements to a sleeper bay). The kernel variant of a wide band is compiled for its
half-bandwidth w (``S.wide``, the compile-time w; 0 for the narrow band): the rows that the band
reaches whole run loops unrolled over w, the current row's terms in registers; the first and
last w rows, which it reaches in part, run the same arithmetic in loops bounded at run time, as
every row does in a band wider than :data:`MAX_UNROLLED`.
Layouts are the narrow band's: ``bkm[band, i, k] = A(i, i−k)``, ``fac[b, i, k] = L(i, i−k)``
(w zero rows past the last), ``dinv[b, i] = 1/D(i)``.
"""

import taichi as ti

from tikwrc.kernels.layout import (
    BAND_KHAT,
    BST_FACTOR_FROM,
    BST_FACTOR_TO,
    IPAR_NB,
)

#: the widest band whose loops are unrolled (wider: the loops bounded at run time throughout, as
#: unrolling w² terms would take minutes to compile — w = 47 took 75 s)
MAX_UNROLLED = 24


@ti.func
def wide_row(S: ti.template(), band, b, i, src: ti.template()):
    """Row ``i`` of ``A src`` for the symmetric lower band ``S.bkm[band]``: the row's lower
    entries and, by symmetry, the column below its diagonal (any row)."""
    nb = S.ipar[IPAR_NB]
    w = ti.static(S.wide)
    s = S.bkm[band, i, 0] * src[b, i]
    for k in range(1, ti.min(w, i) + 1):
        s += S.bkm[band, i, k] * src[b, i - k]
    for k in range(1, ti.min(w, nb - 1 - i) + 1):
        s += S.bkm[band, i + k, k] * src[b, i + k]
    return s


@ti.func
def inner_row(S: ti.template(), band, b, i, src: ti.template()):
    """:func:`wide_row` for a row the band reaches whole (w ≤ i < nb − w), unrolled."""
    w = ti.static(S.wide)
    s = S.bkm[band, i, 0] * src[b, i]
    for k in ti.static(range(1, w + 1)):
        s += S.bkm[band, i, k] * src[b, i - k] + S.bkm[band, i + k, k] * src[b, i + k]
    return s


@ti.func
def band_row(S: ti.template(), band, b, i, src: ti.template()):
    """Row ``i`` of ``A src``, unrolled where the band reaches the row whole."""
    nb = S.ipar[IPAR_NB]
    w = ti.static(S.wide)
    s = 0.0
    if ti.static(w <= MAX_UNROLLED):
        if i >= w and i < nb - w:
            s = inner_row(S, band, b, i, src)
        else:
            s = wide_row(S, band, b, i, src)
    else:
        s = wide_row(S, band, b, i, src)
    return s


@ti.func
def wide_product(S: ti.template(), band, src: ti.template(), dst: ti.template(), b):
    """``dst = A src`` over the bridge rows; returns ``srcᵀ A src``."""
    energy = 0.0
    for i in range(S.ipar[IPAR_NB]):
        s = band_row(S, band, b, i, src)
        dst[b, i] = s
        energy += s * src[b, i]
    return energy


@ti.func
def factor_row_bounded(S: ti.template(), b, i, rhs: ti.template(), delta: ti.template()):
    """Row ``i`` of the LDLᵀ of ``K̂ + delta`` and of the forward sweep, loops bounded at run
    time (its ``D(i−k) L(i, i−k)`` formed in ``fac[b, i, k]``, then scaled to L). Returns
    whether any of the row's factors changed."""
    w = ti.static(S.wide)
    reach = ti.min(w, i)
    old_dinv = S.dinv[b, i]
    changed = 0
    for j in range(reach):
        k = reach - j
        u = S.bkm[BAND_KHAT, i, k] + delta[b, i, k]
        for m in range(k + 1, reach + 1):
            u -= S.fac[b, i - k, m - k] * S.fac[b, i, m]
        S.fac[b, i, k] = u
    d = S.bkm[BAND_KHAT, i, 0] + delta[b, i, 0]
    y = rhs[b, i]
    for k in range(1, reach + 1):
        u = S.fac[b, i, k]
        lower = u * S.dinv[b, i - k]
        d -= lower * u
        y -= lower * rhs[b, i - k]
        S.fac[b, i, k] = lower
    S.dinv[b, i] = 1.0 / d
    rhs[b, i] = y
    if S.dinv[b, i] != old_dinv:
        changed = 1
    return changed


@ti.func
def factor_row_unrolled(S: ti.template(), b, i, rhs: ti.template(), delta: ti.template()):
    """:func:`factor_row_bounded` for a row the band reaches whole (i ≥ w), unrolled, the
    row's terms in registers; returns whether any of its factors changed."""
    w = ti.static(S.wide)
    changed = 0
    terms = ti.Vector([0.0] * (w + 1), dt=ti.f64)
    for j in ti.static(range(w)):
        k = ti.static(w - j)
        u = S.bkm[BAND_KHAT, i, k] + delta[b, i, k]
        for m in ti.static(range(k + 1, w + 1)):
            u -= S.fac[b, i - k, m - k] * terms[m]
        terms[k] = u
    d = S.bkm[BAND_KHAT, i, 0] + delta[b, i, 0]
    y = rhs[b, i]
    for k in ti.static(range(1, w + 1)):
        lower = terms[k] * S.dinv[b, i - k]
        d -= lower * terms[k]
        y -= lower * rhs[b, i - k]
        if lower != S.fac[b, i, k]:
            changed = 1
        S.fac[b, i, k] = lower
    inverse = 1.0 / d
    if inverse != S.dinv[b, i]:
        changed = 1
    S.dinv[b, i] = inverse
    rhs[b, i] = y
    return changed


@ti.func
def forward_row(S: ti.template(), b, i, vec: ti.template()):
    """Row ``i`` of ``L y = vec``, in place."""
    w = ti.static(S.wide)
    y = vec[b, i]
    if ti.static(w <= MAX_UNROLLED):
        if i >= w:
            for k in ti.static(range(1, w + 1)):
                y -= S.fac[b, i, k] * vec[b, i - k]
        else:
            for k in range(1, i + 1):
                y -= S.fac[b, i, k] * vec[b, i - k]
    else:
        for k in range(1, ti.min(w, i) + 1):
            y -= S.fac[b, i, k] * vec[b, i - k]
    vec[b, i] = y


@ti.func
def refactorised_rows(S: ti.template(), b, lo, hi):
    """The rows a factorisation of the band ``K̂ + delta`` must redo, from ``lo … hi``, the first
    and last rows of this pass's ``delta`` (``nb, −1`` for none), and the last pass's (kept in
    ``bst``, which then holds this pass's): returns ``start``, before which every row is the last
    factorisation's (every row it depends on being so too), and ``settled_after``, past which a
    band's width of rows that come out the same to the bit means every row after does (each
    depends on the rows before it and on its own unchanged row of the band)."""
    start = ti.min(lo, ti.cast(S.bst[b, BST_FACTOR_FROM], ti.i32))
    settled_after = ti.max(hi, ti.cast(S.bst[b, BST_FACTOR_TO], ti.i32))
    S.bst[b, BST_FACTOR_FROM] = lo
    S.bst[b, BST_FACTOR_TO] = hi
    return start, settled_after


@ti.func
def wide_factor_and_forward(S: ti.template(), b, rhs: ti.template(), delta: ti.template(), start, settled_after):
    """LDLᵀ of the band ``K̂ + delta`` (the wheels' terms in ``delta``) and, in the same pass,
    the forward sweep ``L y = rhs`` in place — refactorising only the rows that change
    (:func:`refactorised_rows`): before ``start`` the forward sweep alone runs; from there on each
    row is refactorised, and past ``settled_after`` compared with what it was, until w rows in a
    row come out the same to the bit, after which the rest is the forward sweep again. The factor
    is exactly the full factorisation's; a track far longer than the train is refactorised under
    the train and for the few tens of metres ahead in which the wheels' change dies out."""
    nb = S.ipar[IPAR_NB]
    w = ti.static(S.wide)
    same = 0
    for i in range(nb):
        if i < start or same >= w:
            forward_row(S, b, i, rhs)
        else:
            changed = 0
            if ti.static(w <= MAX_UNROLLED):
                if i >= w:
                    changed = factor_row_unrolled(S, b, i, rhs, delta)
                else:
                    changed = factor_row_bounded(S, b, i, rhs, delta)
            else:
                changed = factor_row_bounded(S, b, i, rhs, delta)
            if i > settled_after:
                same = 0 if changed == 1 else same + 1


@ti.func
def wide_forward(S: ti.template(), b, vec: ti.template()):
    """``L y = vec`` over the bridge DOFs, in place."""
    for i in range(S.ipar[IPAR_NB]):
        forward_row(S, b, i, vec)


@ti.func
def wide_backward(S: ti.template(), b, src: ti.template(), vec: ti.template()):
    """``D Lᵀ x = y`` over the bridge DOFs, in place; returns ``Σ K̂_ii x_i²`` and
    ``Σ src_i x_i`` over them."""
    nb = S.ipar[IPAR_NB]
    w = ti.static(S.wide)
    zz = 0.0
    rz = 0.0
    for j in range(nb):
        i = nb - 1 - j
        z = vec[b, i] * S.dinv[b, i]
        if ti.static(w <= MAX_UNROLLED):
            if i < nb - w:
                for k in ti.static(range(1, w + 1)):
                    z -= S.fac[b, i + k, k] * vec[b, i + k]
            else:
                for k in range(1, nb - i):
                    z -= S.fac[b, i + k, k] * vec[b, i + k]
        else:
            for k in range(1, ti.min(w, nb - 1 - i) + 1):
                z -= S.fac[b, i + k, k] * vec[b, i + k]
        vec[b, i] = z
        zz += S.dweight[i] * z * z
        rz += src[b, i] * z
    return zz, rz


@ti.func
def wide_add_pair(S: ti.template(), b, w, e, weight, delta: ti.template()):
    """``delta += weight N Nᵀ`` on the lower band at element ``e``'s four DOFs (in any order,
    not contiguous), ``N`` axle ``w``'s shape row (``axw``'s first four columns). Returns the
    first and last rows it touched."""
    first = S.edof[e, 0]
    last = S.edof[e, 0]
    for p in ti.static(range(4)):
        first = ti.min(first, S.edof[e, p])
        last = ti.max(last, S.edof[e, p])
        for q in ti.static(range(p + 1)):
            rp = S.edof[e, p]
            rq = S.edof[e, q]
            hi = ti.max(rp, rq)
            k = hi - ti.min(rp, rq)
            delta[b, hi, k] = delta[b, hi, k] + weight * S.axw[b, w, p] * S.axw[b, w, q]
    return first, last


@ti.func
def wide_clear_rows(S: ti.template(), b, e, delta: ti.template()):
    """Zero ``delta``'s rows at element ``e``'s DOFs (every pair term lands in one of them)."""
    for p in ti.static(range(4)):
        for k in range(S.wide + 1):
            delta[b, S.edof[e, p], k] = 0.0
