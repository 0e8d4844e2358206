"""Taichi: the explicit step of one sample — Zhai's two-step method or central differences — with
the same arrays, recording and contact element as the implicit step (run by
:func:`tikwrc.kernels.advance.advance`).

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

from tikwrc.base.registry import SCHEMES
from tikwrc.kernels.cg import backward, band_scatter, forward
from tikwrc.kernels.contact import (
    add_contact_residual,
    add_moving_forces,
    contact_forces,
    locate_axles,
    prepare_contacts,
    update_contact_status,
)
from tikwrc.kernels.layout import (
    AXS_PREV,
    AXS_STATUS,
    BAND_C,
    BAND_K,
    IPAR_NAX,
    IPAR_NB,
    IPAR_NV,
    PAR_DT,
    PAR_PHI,
    PAR_PSI,
    VV_C,
    VV_K,
)
from tikwrc.kernels.newmark import record

#: Zhai's compile-time code (tikwrc.base.registry.SCHEMES); any other explicit code is central differences
ZHAI = SCHEMES["zhai"].code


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
    add_moving_forces(S, b, (S.r,))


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
    prepare_contacts(S, b)  # (linear springs: kH; a Hertz spring is linearised at x below)
    for w in range(S.ipar[IPAR_NAX]):
        S.axs[b, w, AXS_PREV] = S.axs[b, w, AXS_STATUS]
    for i in range(n):
        u = S.u[b, i]
        v = S.v[b, i]
        a = S.a[b, i]
        if ti.static(scheme == ZHAI):
            previous = S.a_previous[b, i]
            S.x[b, i] = u + dt * v + (0.5 + psi) * dt * dt * a - psi * dt * dt * previous
            S.q[b, i] = v + (1.0 + phi) * dt * a - phi * dt * previous
        else:
            S.x[b, i] = u + dt * v + 0.5 * dt * dt * a
            S.q[b, i] = v + dt * a
    explicit_residual(S, b)
    update_contact_status(S, b, S.x)
    add_contact_residual(S, b, S.x, (S.r,))
    contact_forces(S, b)
    for i in range(nb):  # supports: no acceleration (the mass band's diagonal is 1 there)
        S.r[b, i] = S.r[b, i] * S.free[i]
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
            S.v[b, i] = S.v[b, i] + (0.5 * dt * (S.a[b, i] + a_new))
        if ti.static(scheme == ZHAI):
            S.a_previous[b, i] = S.a[b, i]
        S.a[b, i] = a_new
        S.u[b, i] = S.x[b, i]
    record(S, b, s, t, 0, 1, 0, 0)
