"""Static equilibrium (the initial state) and the quasi-static crossing (the DAF reference).

Both are direct sparse solves of the coupled system of :mod:`tikwrc.models.system`, done once per run.
The bridge is measured from its dead-load state: gravity acts on the vehicles, not on the beam.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tikwrc.base.errors import TikwrcError
from tikwrc.base.registry import CONTACT_HERTZ
from tikwrc.models.beam import Beam, band_to_sparse
from tikwrc.models.bridge import Bridge, is_wide
from tikwrc.models.contact import linearise, spring_force
from tikwrc.models.system import CoupledSystem

#: the static Newton iteration of a Hertz law: its force test (relative to the static loads)
#: and its iteration limit
NEWTON_TOLERANCE = 1e-12
NEWTON_MAX_ITERATIONS = 100
#: axle positions per block of the quasi-static sums (bounds their temporary arrays)
INFLUENCE_CHUNK = 50_000
#: axle positions from which a quasi-static sum looks only at the times and elements each
#: probe's extent reaches
MANY_POSITIONS = 4096
#: the quasi-static extremes' searches stop where the abscissa fixes the value to this fraction
#: of the probe's peak deflection (the steepest change over a step beside the extreme bounding
#: the slope), or to 1e-9 of the interval, whichever is coarser
EXTREME_TOLERANCE = 1e-12


class StaticError(TikwrcError, ValueError):
    """The vehicles cannot stand in static equilibrium (a vehicle without support)."""


@dataclass(frozen=True)
class InitialState:
    """Displacement, velocity, acceleration (global DOF vectors) and contact status at t = 0."""

    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    in_contact: np.ndarray


def _lift(system: CoupledSystem, u: np.ndarray, rows: sp.csr_matrix) -> np.ndarray:
    """Per-DOF upward shift (m) that puts each vehicle with an initial gap above its rail
    (``rows``: the contact rows ``B`` at t = 0).

    The vehicle translates vertically (pitch unchanged, suspension still at its static
    deflection) until its most compressed wheel spring has extension ``gap``: the smallest
    clearance between a wheel's spring and the rail is the gap.
    """
    lift = np.zeros(system.n_dof)
    if not np.any(system.gaps > 0.0):
        return lift
    ext = system.extensions(0.0, u, rows)
    for i, (v, gap) in enumerate(zip(system.vehicles, system.gaps)):
        if gap <= 0.0:
            continue
        mine = (system.axle_vehicle == i) & system.is_wheel
        start = system.vehicle_start[i]
        shift = gap - np.min(ext[mine])
        lift[start:start + v.n_dof] = np.where(np.asarray(v.rotational), 0.0, shift)
    return lift


def _static_solve(system: CoupledSystem, k: sp.csr_matrix, t: float, in_contact: np.ndarray,
                  grounded_axles: np.ndarray) -> tuple[np.ndarray, tuple[sp.csr_matrix, np.ndarray, np.ndarray]]:
    """Static displacement at time ``t`` with the wheels ``in_contact`` on the rail (beam or
    rigid) and the ``grounded_axles`` on a rigid rail under them whatever the beam does; with
    the last solve's :meth:`~tikwrc.models.system.CoupledSystem.contact_terms` ``(K_c, f_c, B)``
    (a Hertz law's: those of its last linearisation).

    A Hertz law is solved by Newton's method from the linear spring that carries the static
    load at the static compression (its tangent there), until the law's forces and the last
    linear springs' agree to :data:`NEWTON_TOLERANCE` of the static loads."""
    dofs, kh = system.axle_dof[grounded_axles], system.axle_kh[grounded_axles]
    grounded = sp.csr_matrix((kh, (dofs, dofs)), shape=(system.n_dof, system.n_dof))
    grounded_load = np.zeros(system.n_dof)
    np.add.at(grounded_load, dofs, kh * system.rail_profile(t)[grounded_axles])
    stiffness, shift = None, None
    hertz = (system.axle_law == CONTACT_HERTZ) & system.is_wheel
    no_damper = np.zeros(system.n_axles)
    if np.any(hertz):  # first iterate: each Hertz spring at its static compression (Q/C_H)^(2/3)
        load = np.maximum(system.axle_static_load, 0.0)
        depth = np.cbrt((load / np.where(hertz, system.axle_kh, 1.0)) ** 2)
        stiffness, shift = linearise(system.axle_law, system.axle_kh, no_damper, np.where(hertz, -depth, 0.0))
    scale = np.maximum(np.abs(system.axle_static_load), 1.0)
    for _ in range(NEWTON_MAX_ITERATIONS):
        k_c, f_c, b = system.contact_terms(t, in_contact, stiffness, shift)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", spla.MatrixRankWarning)
            u = spla.spsolve((k + k_c + grounded).tocsc(), system.vehicle_loads() + f_c + grounded_load)
        if not np.all(np.isfinite(u)):
            raise StaticError("no static equilibrium: a vehicle has no wheel in contact")
        if stiffness is None or shift is None:
            return u, (k_c, f_c, b)
        ext = b @ u - system.rail_profile(t)
        linear_force = -stiffness * (ext - shift)
        law_force = spring_force(system.axle_law, system.axle_kh, ext)
        if np.all(np.abs(law_force - linear_force)[hertz & in_contact] <= NEWTON_TOLERANCE * scale[hertz & in_contact]):
            return u, (k_c, f_c, b)
        stiffness, shift = linearise(system.axle_law, system.axle_kh, no_damper, ext)  # (linear springs: kH, 0)
    raise StaticError("the static Hertz contact did not converge")


def initial_state(system: CoupledSystem, max_passes: int = 50) -> InitialState:
    """The steady quasi-static state at t = 0: static equilibrium of the bridge and of every
    vehicle (on the rigid rail or the bridge); the bridge at rest, each vehicle with the velocity
    of that equilibrium as it moves on (``du_s/dt``, a central difference of two static solves),
    so that a vehicle on an irregular rail starts without a transient.

    A vehicle with an initial gap is first put in equilibrium on a rigid rail under its wheels,
    then lifted by the gap; it starts out of contact and at rest, in free fall. A wheel that the
    static solution puts in tension is taken out of contact and the solve repeated.
    """
    k, m, c = system.structural_matrices()
    wheel = system.is_wheel
    lifted_axle = np.isin(system.axle_vehicle, np.flatnonzero(system.gaps > 0.0)) & wheel
    in_contact = wheel & ~lifted_axle
    for _ in range(max_passes):
        u, terms = _static_solve(system, k, 0.0, in_contact, lifted_axle)
        rows = terms[2]  # B at t = 0, whatever is in contact
        # 1e-12 m: a weightless vehicle (gravity off) rests at e = 0 with no force, still in contact
        tension = in_contact & ~system.axle_massless & (system.extensions(0.0, u, rows) > 1e-12)
        if not np.any(tension):
            break
        in_contact = in_contact & ~tension
    else:
        raise StaticError("static contact status did not settle")
    speeds = np.abs(system.axle_velocities(0.0))
    v = np.zeros(system.n_dof)
    if np.any(speeds > 0.0):  # (a run that starts at rest starts with every velocity 0)
        delta = 1e-3 * system.bridge.elem_length.min() / float(speeds.max())
        # a central difference, unless an axle stands on a support (the static path has a kink
        # there: rigid rail behind, bridge ahead): then the motion that led to t = 0, backwards
        supports = np.concatenate([system.bridge.fe.support_x, system.bridge.span_starts, [system.bridge.length]])
        on_support = np.any(np.abs(system.axle_x0[:, None] - supports[None, :]) <= (speeds * delta)[:, None])
        ahead = 0.0 if on_support else delta
        v = (_static_solve(system, k, ahead, in_contact, lifted_axle)[0]
             - _static_solve(system, k, -delta, in_contact, lifted_axle)[0]) / (ahead + delta)
    v[:system.n_beam] = 0.0
    lift = _lift(system, u, rows)
    v[lift != 0.0] = 0.0
    u = u + lift
    status = in_contact.copy()
    # the last static solve's contact terms are those of the status at t = 0 (they do not depend
    # on u); with linear laws, the laws' own
    a = initial_acceleration(system, m, k, c, u, v, status, terms[:2])
    return InitialState(u=u, v=v, a=a, in_contact=status)


def initial_acceleration(system: CoupledSystem, m: sp.csr_matrix, k: sp.csr_matrix, c: sp.csr_matrix,
                         u: np.ndarray, v: np.ndarray, in_contact: np.ndarray,
                         contact: tuple[sp.csr_matrix, np.ndarray] | None = None) -> np.ndarray:
    """``M a = F − K u − C v`` at t = 0 on the DOFs that have mass (zero on the others).
    ``contact``: ``(K_c, f_c)`` of ``in_contact`` at t = 0, where already known (read with
    linear laws only: a Hertz law's forces come from the law)."""
    if system.nonlinear_contact:
        residual = system.vehicle_loads() + system.contact_load(0.0, u, in_contact) - k @ u - c @ v
    else:
        k_c, f_c = system.contact_terms(0.0, in_contact)[:2] if contact is None else contact
        residual = system.vehicle_loads() + f_c - (k + k_c) @ u - c @ v
    has_mass = np.asarray(m.diagonal() > 0.0)
    a = np.zeros(system.n_dof)
    if np.any(has_mass):
        idx = np.flatnonzero(has_mass)
        mm = m[idx][:, idx].tocsc()
        rhs = residual[idx]
        if np.max(np.abs(rhs), initial=0.0) > 0.0:
            a[idx] = spla.spsolve(mm, rhs)
    return a


def influence_vectors(system: CoupledSystem, x_probes: np.ndarray) -> np.ndarray:
    """``K⁻¹ Nᵀ(x_p)`` for each probe: column p holds the beam's displacement under a unit upward
    force at probe p, so the probe's deflection under a unit upward force at x is ``N(x)·g_p``
    (Maxwell reciprocity). Shape (n_beam, n_probes)."""
    beam = system.bridge
    kb = band_to_sparse(beam.stiffness_band()).tocsc()
    _, dofs, shape = beam.deck_coupling(np.asarray(x_probes, dtype=float))
    rhs = np.zeros((beam.n_dof, len(dofs)))
    for p, (d, n) in enumerate(zip(dofs, shape)):
        rhs[d, p] = n
    g = spla.splu(kb).solve(rhs)
    return np.ascontiguousarray(g)


@dataclass(frozen=True)
class InfluencePlan:
    """The probes' influence lines arranged for :func:`quasi_static_displacement`: the beam
    that carries the loads, the lines as its DOF values (DOFs, probes) and the probes grouped by
    the x extent (m) outside which their lines are negligible."""

    carrier: Bridge
    lines: np.ndarray
    groups: tuple[tuple[float, float, tuple[int, ...]], ...]

    def only(self, probe: int) -> InfluencePlan:
        """The plan of probe ``probe`` alone (its column 0)."""
        return InfluencePlan(self.carrier, self.lines[:, probe:probe + 1],
                             tuple((lo, hi, (0,)) for lo, hi, probes in self.groups if probe in probes))


def influence_plan(system: CoupledSystem, g: np.ndarray, support_tolerance: float = 1e-9) -> InfluencePlan:
    """The plan of the influence vectors ``g`` (:func:`influence_vectors`): a probe's extent is
    where its line exceeds ``support_tolerance`` of its peak (under a modelled track, the whole
    rail)."""
    if is_wide(system.bridge):  # the loads ride a modelled track's rail, from its start to its end
        carrier = system.bridge
        extent = (float(carrier.elem_x0[0]), float(carrier.elem_x0[-1] + carrier.elem_length[-1]))
        return InfluencePlan(carrier, g, ((*extent, tuple(range(g.shape[1]))),))
    fe, lines = system.bridge.as_fe(g)
    groups: dict[tuple[float, float], list[int]] = {}
    for p in range(g.shape[1]):
        extent = fe.influence_extent(lines[:, p], support_tolerance)
        if extent[1] >= extent[0]:
            groups.setdefault((max(extent[0], 0.0), min(extent[1], fe.length)), []).append(p)
    return InfluencePlan(fe, lines, tuple((lo, hi, tuple(probes)) for (lo, hi), probes in groups.items()))


def quasi_static_displacement(system: CoupledSystem, x_probes: np.ndarray, times: np.ndarray,
                              support_tolerance: float = 1e-9, g: np.ndarray | None = None,
                              plan: InfluencePlan | None = None) -> np.ndarray:
    """Deflection (m) at each probe when every axle carries its static load with no inertia.

    Sum over axles of the influence line at the axle's position; axles where the probe's
    influence line is below ``support_tolerance`` of its peak are skipped. ``g`` passes the
    probes' influence vectors when they are already known, ``plan`` their
    :func:`influence_plan`. Shape (n_t, n_probes).

    The influence lines are evaluated on the FE beam (a modal bridge's as its modes' nodal
    values), probes that share an extent together, in chunks of axle positions; under a
    modelled track, on its rail (the loads spread through the track as in the crossing).
    """
    if plan is None:
        plan = influence_plan(system, influence_vectors(system, x_probes) if g is None else g, support_tolerance)
    times = np.asarray(times, dtype=float)
    x = system.axle_positions(times)
    weight = -system.axle_static_load  # downward loads
    out = np.zeros((len(times), plan.lines.shape[1]))
    # few positions (a search's step): the beam's shape rows at all of them at once, each
    # group taking its own (the same values, in the same order, as a call of its own)
    every = plan.carrier.coupling(x.ravel())[1:] if x.size <= INFLUENCE_CHUNK and len(plan.groups) > 1 else None
    # many (a sampled crossing): each group's rows are those times when an axle is within its
    # extent, an FE beam's lines taken by element (below that, these cost more than they save)
    reach = (x.min(axis=1), x.max(axis=1)) if every is None and x.size >= MANY_POSITIONS else None
    for x_lo, x_hi, probes in plan.groups:
        lines = plan.lines[:, probes]
        for t_chunk, a_chunk, weighed, shape in _loaded_positions(plan.carrier, x, x_lo, x_hi, lines, every, reach):
            loaded = weight[a_chunk, None] * np.einsum("ik,ikp->ip", shape, weighed)
            for j, p in enumerate(probes):
                out[:, p] += np.bincount(t_chunk, weights=loaded[:, j], minlength=len(times))
    return out


def _loaded_positions(carrier: Bridge, x: np.ndarray, x_lo: float, x_hi: float, lines: np.ndarray,
                      every: tuple | None, reach: tuple[np.ndarray, np.ndarray] | None):
    """The axle positions ``x`` (times, axles) within ``[x_lo, x_hi]``, in blocks of
    :data:`INFLUENCE_CHUNK` in row order: time and axle indices, the values of ``lines`` (DOFs,
    probes) at the DOFs each couples to (…, 4, probes) and its shape rows on the carrier (taken
    from ``every``, the coupling of all of ``x``, where given; ``reach``: each time's lowest and
    highest position, which bounds the times looked at, where there are :data:`MANY_POSITIONS`)."""
    if every is not None:
        flat = np.flatnonzero((x >= x_lo) & (x <= x_hi))
        yield (*np.divmod(flat, x.shape[1]), lines[every[0][flat]], every[1][flat])
        return
    first = 0
    if reach is not None:
        reached = np.flatnonzero((reach[1] >= x_lo) & (reach[0] <= x_hi))
        if not len(reached):
            return
        first = int(reached[0])
        x = x[first:int(reached[-1]) + 1]
    flat = np.flatnonzero((x >= x_lo) & (x <= x_hi))
    # on an FE beam: the lines by element (the same values as by DOF), the shape rows quicker
    beam = carrier if (reach is not None and isinstance(carrier, Beam)
                       and x_lo >= 0.0 and x_hi <= carrier.length) else None
    by_element = None if beam is None else lines[beam.element_dofs]
    for start in range(0, len(flat), INFLUENCE_CHUNK):
        chunk = flat[start:start + INFLUENCE_CHUNK]
        t_chunk, a_chunk = np.divmod(chunk, x.shape[1])
        positions = x.reshape(-1)[chunk]
        if beam is not None and by_element is not None:
            elem, shape = beam.shape_on(positions)
            yield t_chunk + first, a_chunk, by_element[elem], shape
        else:
            _, dofs, shape = carrier.coupling(positions)
            yield t_chunk + first, a_chunk, lines[dofs], shape


def brent_minima(f, lo: np.ndarray, hi: np.ndarray, tolerance: np.ndarray, max_iterations: int = 500) -> np.ndarray:
    """The minima of functions on ``[lo_i, hi_i]``, function ``i``'s to an abscissa within about
    ``tolerance_i + √ε |t − lo_i|``, by Brent's method (parabolic steps where the function is
    smooth, golden section otherwise: scipy's ``fminbound``) run side by side: ``f(t)`` takes one
    abscissa per function and returns their values, so each iteration is one call. The abscissae
    are measured from ``lo`` (the relative precision of a parabolic step is then that of the
    interval, not of its position on the time axis)."""
    golden = 0.5 * (3.0 - np.sqrt(5.0))
    sqrt_eps = np.sqrt(np.finfo(float).eps)
    origin = np.array(lo, dtype=float)
    a, b = np.zeros_like(origin), np.array(hi, dtype=float) - origin
    tolerance = np.broadcast_to(np.asarray(tolerance, dtype=float), a.shape)
    best = a + golden * (b - a)  # the best abscissa so far, the second best and the one before
    second, third = best.copy(), best.copy()
    f_best = np.asarray(f(origin + best), dtype=float)
    f_second, f_third = f_best.copy(), f_best.copy()
    step, previous_step = np.zeros_like(a), np.zeros_like(a)

    def unfinished(best, a, b):
        tol1 = sqrt_eps * np.abs(best) + tolerance / 3.0
        return np.abs(best - 0.5 * (a + b)) > 2.0 * tol1 - 0.5 * (b - a), tol1

    active, tol1 = unfinished(best, a, b)
    for _ in range(max_iterations):
        if not active.any():
            break
        middle = 0.5 * (a + b)
        r = (best - second) * (f_best - f_third)
        q = (best - third) * (f_best - f_second)
        p = (best - third) * q - (best - second) * r
        q = 2.0 * (q - r)
        p = np.where(q > 0.0, -p, p)
        q = np.abs(q)
        parabolic = ((np.abs(previous_step) > tol1) & (np.abs(p) < np.abs(0.5 * q * previous_step))
                     & (p > q * (a - best)) & (p < q * (b - best)))
        with np.errstate(divide="ignore", invalid="ignore"):
            fitted = np.where(parabolic, p / q, 0.0)
        near_end = ((best + fitted - a) < 2.0 * tol1) | ((b - best - fitted) < 2.0 * tol1)
        toward_middle = np.sign(middle - best) + ((middle - best) == 0)
        fitted = np.where(near_end, tol1 * toward_middle, fitted)
        section = np.where(best >= middle, a - best, b - best)
        new_previous = np.where(parabolic, step, section)
        new_step = np.where(parabolic, fitted, golden * section)
        x = best + (np.sign(new_step) + (new_step == 0)) * np.maximum(np.abs(new_step), tol1)
        x = np.where(active, x, best)
        fx = np.asarray(f(origin + x), dtype=float)
        better = active & (fx <= f_best)
        worse = active & ~(fx <= f_best)
        as_second = worse & ((fx <= f_second) | (second == best))
        as_third = worse & ~as_second & ((fx <= f_third) | (third == best) | (third == second))
        a, b = (np.where(better & (x >= best), best, np.where(worse & (x < best), x, a)),
                np.where(better & (x < best), best, np.where(worse & (x >= best), x, b)))
        third, f_third = (np.where(better | as_second, second, np.where(as_third, x, third)),
                          np.where(better | as_second, f_second, np.where(as_third, fx, f_third)))
        second, f_second = (np.where(better, best, np.where(as_second, x, second)),
                            np.where(better, f_best, np.where(as_second, fx, f_second)))
        best, f_best = np.where(better, x, best), np.where(better, fx, f_best)
        step, previous_step = np.where(active, new_step, step), np.where(active, new_previous, previous_step)
        still, tol1 = unfinished(best, a, b)
        active = active & still
    return f_best


def quasi_static_extremes(system: CoupledSystem, x_probes: np.ndarray, times: np.ndarray,
                          stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Min and max over the run of the quasi-static probe deflections: sampled every ``stride``
    steps, refined over the steps around each extreme, then between those steps by a bounded
    1-D minimisation (:func:`brent_minima`, every probe's and extreme's searches side by side;
    the response is smooth in time; a search where the deflection is flat is not needed), so
    the extreme does not depend on dt.

    Returns ``(minimum, maximum, sampled_times, sampled_values)`` with shapes (n_p,), (n_p,),
    (n_s,), (n_s, n_p).
    """
    times = np.asarray(times, dtype=float)
    stride = max(1, int(stride))
    idx = np.arange(0, len(times), stride)
    if idx[-1] != len(times) - 1:
        idx = np.append(idx, len(times) - 1)
    x_probes = np.asarray(x_probes, dtype=float)
    plan = influence_plan(system, influence_vectors(system, x_probes))
    sampled = quasi_static_displacement(system, x_probes, times[idx], plan=plan)
    n_p = sampled.shape[1]
    peaks = np.max(np.abs(sampled), axis=0)
    dt = float(times[1] - times[0]) if len(times) > 1 else 0.0
    extremes = np.zeros((2, n_p))  # signed: the minimum of sign × deflection
    searches = []  # (extreme, probe, sign, lo, hi, tolerance)
    for p in range(n_p):
        alone = plan.only(p)
        for e, (pick, sign) in enumerate(((np.argmin, 1.0), (np.argmax, -1.0))):
            j = idx[pick(sampled[:, p])]
            window = np.arange(max(0, j - stride), min(len(times), j + stride + 1))
            fine = sign * quasi_static_displacement(system, x_probes[p:p + 1], times[window], plan=alone)[:, 0]
            best = int(np.argmin(fine))
            k = window[best]
            extremes[e, p] = float(fine.min())
            lo, hi = times[max(k - 1, 0)], times[min(k + 1, len(times) - 1)]
            # the steepest change beside the best step (per second); none: the deflection is
            # flat there (no load within the probe's reach), the sampled value is the extreme
            beside = fine[max(best - 1, 0):best + 2]
            slope = float(np.max(np.abs(beside - fine[best]))) / dt if dt > 0.0 else 0.0
            if hi > lo and slope > 0.0:
                # to the abscissa that fixes the value to EXTREME_TOLERANCE of the probe's peak
                tolerance = max(1e-9 * (hi - lo), EXTREME_TOLERANCE * peaks[p] / slope)
                searches.append((e, p, sign, lo, hi, tolerance))
    if searches:
        which, probes, signs, lo, hi, tolerance = (np.array(column) for column in zip(*searches))
        rows = np.arange(len(searches))

        def deflections(t: np.ndarray) -> np.ndarray:  # search i's sign × its probe's deflection at t_i
            return signs * quasi_static_displacement(system, x_probes, t, plan=plan)[rows, probes]

        found = brent_minima(deflections, lo, hi, tolerance)
        np.minimum.at(extremes, (which, probes), found)
    return extremes[0], -extremes[1], times[idx], sampled
