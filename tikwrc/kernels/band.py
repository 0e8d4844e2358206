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

from tikwrc.kernels.layout import BAND_KHAT, IPAR_NB

#: the widest band whose loops are unrolled (wider: the loops bounded at run time throughout, as
#: unrolling w² terms would take minutes to compile — w = 47 took 75 s)
MAX_UNROLLED = 24


@ti.func
def unrolled_rows_from(S: ti.template()):
    """The first row that runs unrolled loops: w, or past the last row (nb) for a band too wide
    to unroll."""
    start = S.ipar[IPAR_NB]
    if ti.static(S.wide <= MAX_UNROLLED):
        start = ti.min(S.wide, S.ipar[IPAR_NB])
    return start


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
def wide_factor_and_forward(S: ti.template(), b, rhs: ti.template(), delta: ti.template()):
    """LDLᵀ of the band ``K̂ + delta`` (the wheels' terms in ``delta``) and, in the same
    pass, the forward sweep ``L y = rhs`` in place. Row i's ``D(i−k) L(i, i−k)`` are formed from
    the farthest column in (in ``fac[b, i, k]`` for the first w rows, in registers after), then
    scaled to L."""
    nb = S.ipar[IPAR_NB]
    w = ti.static(S.wide)
    head = unrolled_rows_from(S)
    for i in range(head):
        reach = ti.min(w, i)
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
    if ti.static(w <= MAX_UNROLLED):
        for i in range(head, nb):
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
                S.fac[b, i, k] = lower
            S.dinv[b, i] = 1.0 / d
            rhs[b, i] = y


@ti.func
def wide_forward(S: ti.template(), b, vec: ti.template()):
    """``L y = vec`` over the bridge DOFs, in place."""
    nb = S.ipar[IPAR_NB]
    w = ti.static(S.wide)
    head = unrolled_rows_from(S)
    for i in range(head):
        y = vec[b, i]
        for k in range(1, ti.min(w, i) + 1):
            y -= S.fac[b, i, k] * vec[b, i - k]
        vec[b, i] = y
    if ti.static(w <= MAX_UNROLLED):
        for i in range(head, nb):
            y = vec[b, i]
            for k in ti.static(range(1, w + 1)):
                y -= S.fac[b, i, k] * vec[b, i - k]
            vec[b, i] = y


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
    not contiguous), ``N`` axle ``w``'s shape row (``axw``'s first four columns)."""
    for p in ti.static(range(4)):
        for q in ti.static(range(p + 1)):
            rp = S.edof[e, p]
            rq = S.edof[e, q]
            hi = ti.max(rp, rq)
            delta[b, hi, hi - ti.min(rp, rq)] += weight * S.axw[b, w, p] * S.axw[b, w, q]


@ti.func
def wide_clear_rows(S: ti.template(), b, e, delta: ti.template()):
    """Zero ``delta``'s rows at element ``e``'s DOFs (every pair term lands in one of them)."""
    for p in ti.static(range(4)):
        for k in range(S.wide + 1):
            delta[b, S.edof[e, p], k] = 0.0
