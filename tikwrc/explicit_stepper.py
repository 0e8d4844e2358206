"""Taichi: the explicit steps — Zhai's two-step method and central differences — in one kernel
launch per chunk, with the same arrays, recording and contact element as the implicit kernel.

Zhai (1996), parameters ψ, φ (the first step with ψ = φ = 0, a_{−1} being unknown)::

    u_{n+1} = u_n + dt v_n + (1/2 + ψ) dt² a_n − ψ dt² a_{n−1}
    v_{n+1} = v_n + (1 + φ) dt a_n − φ dt a_{n−1}

Central differences, in velocity-Verlet form (the damping force taken at the predicted
velocity ``v_n + dt a_n``, which keeps the scheme explicit and second order)::

    u_{n+1} = u_n + dt v_n + dt²/2 a_n,   v_{n+1} = v_n + dt/2 (a_n + a_{n+1})

Either way ``a_{n+1} = M⁻¹ (F − K u_{n+1} − C v* + contact forces)``: a K and a C band product on
the bridge, the vehicles' sparse rows, each wheel's spring from its extension at ``u_{n+1}`` (in
contact while compressed: no iteration), then ``M⁻¹`` by the beam mass band's LDLᵀ (factorised
once by the driver into ``fac``/``dinv``; a lumped mass is its diagonal) and the vehicles'
block-diagonal ``M⁻¹`` (in ``sptr``/``scol``/``sval``).
"""

import taichi as ti

from .cg import backward, band_scatter, forward
from .contact import add_contact_residual, add_moving_forces, contact_forces, locate_axles, update_contact_status
from .layout import (AXS_PREV, AXS_STATUS, BAND_C, BAND_K, IPAR_NAX, IPAR_NB, IPAR_NV, PAR_DT, PAR_PHI,
                     PAR_PSI, VV_C, VV_K)
from .stepper import SAMPLE_STRIDE, Arrays, _f1, _f2, _f3, _i1, _i2, _i3, record

ZHAI, CENTRAL_DIFFERENCE = 0, 1
SCHEME_CODES = {"zhai": ZHAI, "central_difference": CENTRAL_DIFFERENCE}


@ti.func
def explicit_residual(S: ti.template(), b):
    """``r = F − K x − C q`` (x the new displacements, q the velocity the damping sees): on the
    bridge rows two band products, K of x and C of q (Rayleigh's on an FE bridge, the modal
    damping on a modal one, whose bands are diagonal), the second into the scratch ``S.t``."""
    nb = S.ipar[IPAR_NB]
    band_scatter(S, BAND_K, S.x, S.r, b)
    band_scatter(S, BAND_C, S.q, S.t, b)
    for i in range(nb):
        S.r[b, i] = -(S.r[b, i] + S.t[b, i])
    for r in range(S.ipar[IPAR_NV]):
        total = S.load[nb + r]
        for j in range(S.vptr[r], S.vptr[r + 1]):
            c = S.vcol[j]
            total -= S.vval[j, VV_K] * S.x[b, c] + S.vval[j, VV_C] * S.q[b, c]
        S.r[b, nb + r] = total
    add_moving_forces(S, b, S.r)


@ti.func
def explicit_step(S: ti.template(), b, s, t, first, scheme: ti.template()):
    """Advance sample ``b`` from ``t − dt`` to ``t`` explicitly; record it as chunk row ``s``."""
    nb = S.ipar[IPAR_NB]
    n = nb + S.ipar[IPAR_NV]
    dt = S.par[PAR_DT]
    psi = S.par[PAR_PSI]
    phi = S.par[PAR_PHI]
    if first:
        psi = 0.0
        phi = 0.0
    locate_axles(S, b, t)
    for w in range(S.ipar[IPAR_NAX]):
        S.axs[b, w, AXS_PREV] = S.axs[b, w, AXS_STATUS]
    for i in range(n):
        u = S.u[b, i]
        v = S.v[b, i]
        a = S.a[b, i]
        if ti.static(scheme == ZHAI):
            previous = S.p[b, i]
            S.x[b, i] = u + dt * v + (0.5 + psi) * dt * dt * a - psi * dt * dt * previous
            S.q[b, i] = v + (1.0 + phi) * dt * a - phi * dt * previous
        else:
            S.x[b, i] = u + dt * v + 0.5 * dt * dt * a
            S.q[b, i] = v + dt * a
    explicit_residual(S, b)
    update_contact_status(S, b, S.x)
    add_contact_residual(S, b, S.x, S.r)
    contact_forces(S, b)
    for i in range(nb):  # supports: no acceleration (the mass band's diagonal is 1 there)
        S.r[b, i] *= S.free[i]
    forward(S, b, S.r)
    backward(S, b, S.r, S.r)
    for r in range(S.ipar[IPAR_NV]):
        total = 0.0
        for j in range(S.sptr[r], S.sptr[r + 1]):
            total += S.sval[j] * S.r[b, S.scol[j]]
        S.t[b, nb + r] = total
    for i in range(n):
        a_new = S.r[b, i]
        if i >= nb:
            a_new = S.t[b, i]
        if ti.static(scheme == ZHAI):
            S.v[b, i] = S.q[b, i]
        else:
            S.v[b, i] += 0.5 * dt * (S.a[b, i] + a_new)
        S.p[b, i] = S.a[b, i]
        S.a[b, i] = a_new
        S.u[b, i] = S.x[b, i]
    record(S, b, s, t, 0, 1, 0, 0)


@ti.kernel
def advance_explicit(par: _f1, ipar: _i1, bkm: _f3, free: _f1, egeo: _f2, edof: _i1, vptr: _i1, vcol: _i1,
                     vval: _f2, vwheel: _i1, sptr: _i1, scol: _i1, sval: _f1, load: _f1, dweight: _f1,
                     axf: _f2, axi: _i2, pn: _f2, pdof: _i1, rec: _i1, prof: _f3, grid: _f3, fac: _f3,
                     dinv: _f2, delta: _f3, axw: _f3, axs: _i3, bst: _f2, hist: _f3, u: _f2, v: _f2, a: _f2,
                     x: _f2, r: _f2, z: _f2, p: _f2, q: _f2, h: _f2, t: _f2, g: _f2, phi: _f2, psi: _f3,
                     step0: ti.i32, n_steps: ti.i32, spread: ti.template(), scheme: ti.template(),
                     modal: ti.template()):
    """Advance every sample by ``n_steps`` explicit steps, the first ending at ``(step0 + 1) dt``
    (``spread`` as in :func:`tikwrc.stepper.advance`)."""
    S = ti.static(Arrays(par, ipar, bkm, free, egeo, edof, vptr, vcol, vval, vwheel, sptr, scol,
                         sval, load, dweight, axf, axi, pn, pdof, rec, prof, grid, fac, dinv, delta, axw,
                         axs, bst, hist, u, v, a, x, r, z, p, q, h, t, g, phi, psi, modal))
    if ti.static(spread):
        for b, j in ti.ndrange(u.shape[0], SAMPLE_STRIDE):
            if j == 0:
                for s in range(n_steps):
                    explicit_step(S, b, s, (step0 + s + 1) * S.par[PAR_DT], step0 + s == 0, scheme)
    else:
        for b in range(u.shape[0]):
            for s in range(n_steps):
                explicit_step(S, b, s, (step0 + s + 1) * S.par[PAR_DT], step0 + s == 0, scheme)
