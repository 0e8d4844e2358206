"""The 3D crossing stepped with scipy's sparse LU (the reference the kernels are checked
against; numpy/scipy): Newmark's average acceleration or HHT-α, each step's contact status resolved by
passes that solve the coupled system with the springs of the wheels in contact and recount them
until no wheel changes (design.md §4's element, per wheel, vertical and lateral).

The run starts from the static state of the vehicles (their weight on the rails at t = 0, each
wheel's status resolved the same way), moving on with that equilibrium's velocity
(:func:`initial_state`), as the 2D runs do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tikwrc.base.errors import TikwrcError
from tikwrc.base.threads import pinned
from tikwrc.models.crossing3d import FrameCrossing

#: the most contact passes a step may take (solver.contact_max_iterations' default)
MAX_PASSES = 20
#: a run has diverged when a displacement exceeds this many times the static state's largest
#: (plus 1 m) or is not finite
DIVERGENCE_FACTOR = 10.0


class FrameSolveError(TikwrcError):
    """A 3D step whose contact status does not settle, or a singular system."""


@dataclass(frozen=True)
class FrameHistory:
    """The 3D crossing's histories at ``t`` (s): ``u`` (steps + 1, DOFs) every DOF of the coupled
    system (frame free DOFs, then the vehicles'); per wheel ``x`` (m), ``contact_force`` (N,
    compression positive), ``lateral_force`` (N, on the rail, positive to the right) and
    ``in_contact``; ``passes`` and ``unsettled`` per step; ``interrupted``: stopped by Ctrl-C."""

    t: np.ndarray
    u: np.ndarray
    x: np.ndarray
    contact_force: np.ndarray
    lateral_force: np.ndarray
    in_contact: np.ndarray
    passes: np.ndarray
    #: per step: the contact status had not settled within the passes allowed
    unsettled: np.ndarray
    #: per step: the PCG iterations of the Taichi kernel's run (None: the direct solve's)
    iterations: np.ndarray | None = None
    #: stopped by Ctrl-C: the arrays hold the steps finished
    interrupted: bool = False
    #: why the run stopped early as diverged (None: it did not)
    divergence: str | None = None


def _springs(system: FrameCrossing, g_v: sp.csr_matrix, g_l: sp.csr_matrix, status: np.ndarray) -> sp.csr_matrix:
    """Σ over the wheels in contact of kH g gᵀ (vertical) and k_lat l lᵀ (lateral)."""
    kv = sp.diags(np.where(status, system.wheel_contact_stiffness, 0.0))
    kl = sp.diags(np.where(status, system.wheel_lateral_stiffness, 0.0))
    return (g_v.T @ kv @ g_v + g_l.T @ kl @ g_l).tocsr()


def _spring_loads(system: FrameCrossing, g_v, g_l, r_v, r_l, status) -> np.ndarray:
    """The springs' loads from the profiles: Σ k r g over the wheels in contact."""
    return (g_v.T @ np.where(status, system.wheel_contact_stiffness * r_v, 0.0)
            + g_l.T @ np.where(status, system.wheel_lateral_stiffness * r_l, 0.0))


def _settle(system: FrameCrossing, base: sp.csr_matrix, rhs: np.ndarray, t: float, status: np.ndarray,
            max_passes: int = MAX_PASSES, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray, int, tuple, bool]:
    """Solve ``(base + s springs) u = rhs + s spring loads`` (``s``: ``scale``, HHT-α's 1 + α)
    at time t from the contact ``status``,
    recounting the wheels in contact until none changes. A status that comes back (a wheel in
    tension with its spring, penetrating without it: a step too long for the contact) ends the
    passes: every wheel in contact in any status of the cycle is kept in contact, which adds no
    energy (its spring may then pull a little), the system solved once more and the step reported
    unsettled; so is the last pass's solution after ``max_passes``. Returns u, the status, the
    passes, the contact rows and whether the status settled."""
    rows = system.contact_rows(t)
    g_v, g_l, r_v, r_l = rows
    seen: list[np.ndarray] = []

    def solve(state: np.ndarray) -> np.ndarray:
        matrix = (base + scale * _springs(system, g_v, g_l, state)).tocsc()
        try:
            return spla.splu(matrix).solve(rhs + scale * _spring_loads(system, g_v, g_l, r_v, r_l, state))
        except RuntimeError as err:
            raise FrameSolveError(f"t = {t:.6g} s: the coupled system is singular ({err})") from None

    for passes in range(1, max_passes + 1):
        u = solve(status)
        new = (g_v @ u - r_v) < 0.0
        if np.array_equal(new, status):
            return u, status, passes, rows, True
        seen.append(status)
        repeat = next((k for k, old in enumerate(seen) if np.array_equal(old, new)), None)
        if repeat is not None:
            status = np.logical_or.reduce(seen[repeat:] + [new])
            return solve(status), status, passes + 1, rows, False
        if passes < max_passes:
            status = new
    return u, status, max_passes, rows, False


def static_state(system: FrameCrossing, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The vehicles' weight on the rails and the frame with the vehicles where they are at
    time t: (u, contact status)."""
    _, k, _ = system.matrices()
    u, status, _, _, settled = _settle(system, k, system.loads(), t, np.ones(system.n_wheels, dtype=bool))
    if not settled:
        raise FrameSolveError(f"t = {t:.6g} s: the vehicles' static contact status did not settle")
    return u, status


def initial_state(system: FrameCrossing) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``u, v, a`` and the contact status at t = 0: the static state; the vehicles moving on with
    the velocity of that equilibrium (a central difference of two static states, or the motion
    that led to t = 0 where a wheel stands at a support, where the static path has a kink), the
    frame at rest; ``M a = F − K u − C v`` with the springs (as the 2D runs start: no transient
    on an irregular rail)."""
    m, k, c = system.matrices()
    u, status = static_state(system)
    shortest = float(np.min(np.diff(system.frame.coordinates[system.frame.rail_lines[0].nodes, 0])))
    delta = 1e-3 * shortest / system.speed if system.speed > 0.0 else 0.0
    v = np.zeros_like(u)
    if delta > 0.0:
        stations = np.concatenate([system.frame.support_stations]
                                  + [system.frame.coordinates[line.nodes[[0, -1]], 0] for line in system.frame.rail_lines])
        on_support = np.any(np.abs(system.wheel_x0[:, None] - stations[None, :]) <= system.speed * delta)
        ahead = 0.0 if on_support else delta
        v = (static_state(system, ahead)[0] - static_state(system, -delta)[0]) / (ahead + delta)
        v[:system.n_bridge] = 0.0
    residual = system.loads() - _internal(system, k, c, u, v, system.contact_rows(0.0), status)
    has_mass = np.asarray(m.diagonal() > 0.0)
    a = np.zeros_like(u)
    index = np.flatnonzero(has_mass)
    a[index] = spla.spsolve(m[index][:, index].tocsc(), residual[index])
    return u, v, a, status


def _forces(system: FrameCrossing, u: np.ndarray, rows: tuple, status: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    g_v, g_l, r_v, r_l = rows
    vertical = np.where(status, -system.wheel_contact_stiffness * (g_v @ u - r_v), 0.0)
    lateral = np.where(status, system.wheel_lateral_stiffness * (g_l @ u - r_l), 0.0)
    return vertical, lateral


def _internal(system: FrameCrossing, k, c, u: np.ndarray, v: np.ndarray, rows: tuple, status: np.ndarray
              ) -> np.ndarray:
    """The internal forces ``K u + C v`` and the springs' of the wheels in contact (HHT-α's f)."""
    g_v, g_l, r_v, r_l = rows
    return (k @ u + c @ v + _springs(system, g_v, g_l, status) @ u
            - _spring_loads(system, g_v, g_l, r_v, r_l, status))


def step_constants(dt: float, alpha: float) -> tuple[float, tuple[float, ...], float]:
    """HHT-α's γ = 1/2 − α, Newmark's a0…a5 for β = (1 − α)²/4 (u_{n+1} = u + …: a0 = 1/(β dt²),
    a1 = γ/(β dt), a2 = 1/(β dt), a3 = 1/(2β) − 1, a4 = γ/β − 1, a5 = dt (γ/β − 2)/2) and the
    springs' scale 1 + α."""
    gamma, beta = 0.5 - alpha, 0.25 * (1.0 - alpha) ** 2
    constants = (1.0 / (beta * dt ** 2), gamma / (beta * dt), 1.0 / (beta * dt), 0.5 / beta - 1.0, gamma / beta - 1.0,
                 0.5 * dt * (gamma / beta - 2.0))
    return gamma, constants, 1.0 + alpha


def step_matrix(system: FrameCrossing, dt: float, alpha: float) -> sp.csr_matrix:
    """The step's constant matrix ``a0 M + (1 + α)(K + a1 C)`` (no contact springs)."""
    m, k, c = system.matrices()
    _, (a0, a1, *_), scale = step_constants(dt, alpha)
    return (a0 * m + scale * (k + a1 * c)).tocsr()


@pinned
def simulate_frame_direct(system: FrameCrossing, dt: float, steps: int, interruptible: bool = False,
                          max_passes: int = MAX_PASSES, alpha: float = 0.0) -> FrameHistory:
    """``steps`` steps of ``dt`` (s) of HHT-α (``alpha`` in [−1/3, 0]; γ = 1/2 − α,
    β = (1 − α)²/4; α = 0 is Newmark's average acceleration), at most ``max_passes`` contact
    passes a step. HHT-α's ``M a_{n+1} + (1+α) f_{n+1} − α f_n = F`` (f the internal forces,
    the contact springs' included, F the vehicles' constant weight) is solved for u_{n+1} with
    Newmark's relations. With ``interruptible``, Ctrl-C ends the run with the steps finished
    (marked ``interrupted``)."""
    m, k, c = system.matrices()
    gamma, (a0, a1, a2, a3, a4, a5), scale = step_constants(dt, alpha)
    base = step_matrix(system, dt, alpha)
    loads = system.loads()
    u, v, a, status = initial_state(system)
    n_w = system.n_wheels
    out_u = np.zeros((steps + 1, system.n_dof))
    forces, laterals = np.zeros((steps + 1, n_w)), np.zeros((steps + 1, n_w))
    contact, passes = np.zeros((steps + 1, n_w), dtype=bool), np.zeros(steps + 1, dtype=int)
    unsettled = np.zeros(steps + 1, dtype=bool)
    rows = system.contact_rows(0.0)
    out_u[0], contact[0] = u, status
    forces[0], laterals[0] = _forces(system, u, rows, status)
    internal = _internal(system, k, c, u, v, rows, status) if alpha else None
    done = 0
    bound = DIVERGENCE_FACTOR * float(np.max(np.abs(u), initial=0.0)) + 1.0
    divergence = None
    try:
        for n in range(1, steps + 1):
            t = n * dt
            rhs = loads + m @ (a0 * u + a2 * v + a3 * a) + scale * (c @ (a1 * u + a4 * v + a5 * a))
            if internal is not None:
                rhs += alpha * internal
            new_u, status, passes[n], rows, settled = _settle(system, base, rhs, t, status, max_passes, scale)
            unsettled[n] = not settled
            new_a = a0 * (new_u - u) - a2 * v - a3 * a
            v = v + dt * ((1.0 - gamma) * a + gamma * new_a)
            u, a = new_u, new_a
            if internal is not None:
                internal = _internal(system, k, c, u, v, rows, status)
            out_u[n], contact[n] = u, status
            forces[n], laterals[n] = _forces(system, u, rows, status)
            done = n
            largest = float(np.max(np.abs(u)))
            if not largest <= bound:
                divergence = (f"at t = {t:.6g} s a displacement reached {largest:.3g} m (bound {bound:.3g} m: "
                              f"{DIVERGENCE_FACTOR:g} x the static state's largest + 1 m)")
                break
    except KeyboardInterrupt:
        if not interruptible:
            raise
    kept = done + 1
    times = dt * np.arange(kept)
    return FrameHistory(t=times, u=out_u[:kept], x=system.wheel_x0[None, :] + system.speed * times[:, None],
                        contact_force=forces[:kept], lateral_force=laterals[:kept], in_contact=contact[:kept],
                        passes=passes[:kept], unsettled=unsettled[:kept],
                        interrupted=done < steps and divergence is None, divergence=divergence)


__all__ = ["FrameHistory", "FrameSolveError", "initial_state", "simulate_frame_direct", "static_state", "step_constants",
           "step_matrix"]
