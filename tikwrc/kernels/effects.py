"""Taichi: load effects — the bending moment and shear force at both ends of every element of the
bridge (an FE bridge's, or a modal bridge's FE beam with its DOFs from the modes), from the
element's end forces, their extremes over the run kept step by step.

An element's end forces are ``f_e = K_e (u_e + β v_e) + M_e (a_e + α v_e) − N_eᵀ q_e``: its
stiffness, inertia and Rayleigh damping forces at the step's state, less the consistent nodal
loads of the contact and moving forces acting inside it (``q = −F``, F compression positive).
With ``f_e = [V1, M1, V2, M2]`` in the DOF directions (y up, rotations counter-clockwise), the
bending moment (sagging positive) is ``−M1`` at the left end and ``M2`` at the right, the shear
force ``V = dM/dx`` is ``V1`` and ``−V2``; the end rotations (rad, counter-clockwise) and the
nodal reactions ride along. For Hermite elements under point loads these end
values are the exact ones of the FE solution's equilibrium, where the curvature of the cubic
is one order less accurate.
"""

import taichi as ti

from tikwrc.kernels.contact import axle_x, hermite
from tikwrc.kernels.layout import AXS_ELEM, AXW_FORCE, BAND_C, BAND_K, IPAR_NAX, IPAR_NB, IPAR_NEL

# ``env`` (batch, n_elements, 2 ends, 8): the extremes of moment, shear, rotation and nodal
# reaction at each element end, each quantity's max then min, in the order of
# tikwrc.models.effects.QUANTITIES (the reaction: at an element's left end the jump of the shear
# across its node, V(e) − V(e−1) where the two share the node, V(e) where it is a span's first
# end; at a right end −V where no element follows on the same node, else 0 — at a support, the
# support's reaction, N, up positive)


@ti.func
def whole_shape_row(S: ti.template(), b, w, e, t):
    """Axle ``w``'s shape row in its element ``e`` at time ``t``, unmasked (the kernels' own row
    is masked at the supports, whose share of the load is the reaction's)."""
    return hermite(axle_x(S, b, w, t) - S.egeo[e, 0], S.egeo[e, 1])


@ti.func
def load_effects(S: ti.template(), b, s, t):
    """Fold the end moments and shears of every element at time ``t`` into ``env``; write the
    moment and shear probes' into chunk row ``s`` of ``hist``."""
    for w in range(S.ipar[IPAR_NAX]):  # the loads inside each element, as consistent nodal loads
        e = S.axs[b, w, AXS_ELEM]
        if e >= 0:
            load = -S.axw[b, w, AXW_FORCE]  # on the bridge, y up: a wheel's −F, a moving force's −P
            shape = whole_shape_row(S, b, w, e, t)
            for k in ti.static(range(4)):
                S.eload[b, e, k] = S.eload[b, e, k] + load * shape[k]
    if ti.static(S.modal):
        static_solution(S, b, t)
    previous_shear = 0.0  # the right-end shear of the element before (the loop is serial)
    for e in range(S.ipar[IPAR_NEL]):
        d = S.edof[e, 0]
        stiff = ti.Vector([0.0, 0.0, 0.0, 0.0], dt=ti.f64)  # what K_e multiplies
        inert = ti.Vector([0.0, 0.0, 0.0, 0.0], dt=ti.f64)  # what M_e multiplies
        if ti.static(S.modal):
            # the mode-acceleration method: u = K⁻¹ (F − M a − C v) = K⁻¹ F − Σ φ_j (q̈_j +
            # 2ζ_jω_j q̇_j) / ω_j² (K φ_j = ω_j² M φ_j; the modal damping C Φ = M Φ diag(2ζω)),
            # exact for the modal dynamics where the displacement Φ q would miss the static
            # share of the modes left out; the inertia and damping forces M Φ (q̈ + 2ζω q̇)
            for q in ti.static(range(4)):
                stiff[q] = S.wfe[b, d + q]
                for j in range(S.ipar[IPAR_NB]):
                    shape = S.phi[d + q, j]
                    modal_force = S.a[b, j] + S.bkm[BAND_C, j, 0] * S.v[b, j]
                    stiff[q] -= shape * modal_force / S.bkm[BAND_K, j, 0]
                    inert[q] += shape * modal_force
        else:
            alpha = S.rayleigh[d, 0]
            beta = S.rayleigh[d, 1]
            for q in ti.static(range(4)):
                stiff[q] = S.u[b, d + q] + beta * S.v[b, d + q]
                inert[q] = S.a[b, d + q] + alpha * S.v[b, d + q]
        ends = ti.Vector([0.0, 0.0, 0.0, 0.0], dt=ti.f64)
        for p in ti.static(range(4)):
            total = -S.eload[b, e, p]
            for q in ti.static(range(4)):
                total += S.emat[0, e, p, q] * stiff[q] + S.emat[1, e, p, q] * inert[q]
            ends[p] = total
        moment_left, moment_right = -ends[1], ends[3]
        shear_left, shear_right = ends[0], -ends[2]
        rotation_left = S.u[b, d + 1]
        rotation_right = S.u[b, d + 3]
        if ti.static(S.modal):
            rotation_left = stiff[1]  # the mode-acceleration displacement
            rotation_right = stiff[3]
        reaction_left = shear_left
        if e > 0 and S.edof[e - 1, 0] + 2 == d:  # the previous element ends on this node
            reaction_left -= previous_shear
        reaction_right = -shear_right
        if e + 1 < S.ipar[IPAR_NEL] and S.edof[e + 1, 0] == d + 2:  # the next one starts on it
            reaction_right = 0.0
        previous_shear = shear_right
        update_extremes(S, b, e, 0, moment_left, shear_left, rotation_left, reaction_left)
        update_extremes(S, b, e, 1, moment_right, shear_right, rotation_right, reaction_right)
        record_probe(S, b, s, S.emap[e, 0, 0], moment_left)
        record_probe(S, b, s, S.emap[e, 0, 1], shear_left)
        record_probe(S, b, s, S.emap[e, 1, 0], moment_right)
        record_probe(S, b, s, S.emap[e, 1, 1], shear_right)
    for w in range(S.ipar[IPAR_NAX]):
        e = S.axs[b, w, AXS_ELEM]
        if e >= 0:
            for k in ti.static(range(4)):
                S.eload[b, e, k] = 0.0


@ti.func
def record_probe(S: ti.template(), b, s, channel, value):
    if channel >= 0:
        S.hist[b, s, channel] = value


@ti.func
def update_extremes(S: ti.template(), b, e, end, moment, shear, rotation, reaction):
    values = ti.Vector([moment, shear, rotation, reaction], dt=ti.f64)
    for k in ti.static(range(4)):
        S.env[b, e, end, 2 * k] = ti.max(S.env[b, e, end, 2 * k], values[k])
        S.env[b, e, end, 2 * k + 1] = ti.min(S.env[b, e, end, 2 * k + 1], values[k])


@ti.func
def static_solution(S: ti.template(), b, t):
    """``wfe = K⁻¹ F``: the FE beam's static deflection under the step's contact and moving
    forces (a modal bridge's mode-acceleration term), by its stiffness band's LDLᵀ (``kfac``: L
    and, in its first column, 1/D; factorised once by the driver; the last three values in registers)."""
    n = S.kfac.shape[0] - 3
    for i in range(n):
        S.wfe[b, i] = 0.0
    for w in range(S.ipar[IPAR_NAX]):
        e = S.axs[b, w, AXS_ELEM]
        if e >= 0:
            d = S.edof[e, 0]
            shape = whole_shape_row(S, b, w, e, t)
            for k in ti.static(range(4)):
                S.wfe[b, d + k] = S.wfe[b, d + k] + (-S.axw[b, w, AXW_FORCE] * shape[k] * S.efree[d + k])
    y1 = 0.0
    y2 = 0.0
    y3 = 0.0
    for i in range(n):
        y = (S.wfe[b, i] - S.kfac[i, 3] * y3 - S.kfac[i, 2] * y2) - S.kfac[i, 1] * y1
        S.wfe[b, i] = y
        y3 = y2
        y2 = y1
        y1 = y
    z1 = 0.0
    z2 = 0.0
    z3 = 0.0
    for j in range(n):
        i = n - 1 - j
        z = (S.wfe[b, i] * S.kfac[i, 0] - S.kfac[i + 3, 3] * z3 - S.kfac[i + 2, 2] * z2) - S.kfac[i + 1, 1] * z1
        S.wfe[b, i] = z
        z3 = z2
        z2 = z1
        z1 = z
