"""The scipy reference solver: the same Newmark (or HHT-α) step, assembled sparse and solved directly.

Written the way a user would write it with scipy — assemble the coupled ``K̂`` with the contact
springs of the wheels now in contact, ``splu`` it, solve, re-check the contact status, repeat —
it is the oracle of the PCG tests and the baseline of the benchmarks (``--solver direct``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse.linalg as spla

from tikwrc.base.registry import CONTACT_HERTZ
from tikwrc.base.threads import pinned
from tikwrc.models.contact import linearise, spring_force
from tikwrc.models.settings import ProgressCallback, SolverSettings
from tikwrc.models.statics import initial_state
from tikwrc.models.system import CoupledSystem
from tikwrc.solve.guards import response_bound
from tikwrc.solve.recording import History, Probes, Recorder, stack_history

_log = logging.getLogger(__name__)


@pinned
def simulate_direct(system: CoupledSystem, settings: SolverSettings, probes: Probes,
                    progress: ProgressCallback | None = None,
                    step_callback: Callable[[int, np.ndarray], None] | None = None) -> History:
    """Run the crossing with a sparse direct solve per contact pass (a Python loop over steps).

    ``step_callback(step, u)`` sees the displacement after every step (tests compare it with
    the PCG solver's).
    """
    k, m, c = system.structural_matrices()
    a0, a1, a2, a3, a4, a5, a6, a7 = settings.newmark.constants(settings.dt)
    # HHT-α: M a_{n+1} + (1+α) R_{n+1} − α R_n = 0 with R = K u + C v + K_c u − f_c − F, the
    # residual force (internal less external); α = 0 is Newmark
    alpha = settings.newmark.alpha
    base = (a0 * m + (1.0 + alpha) * (k + a1 * c)).tocsr()
    load = system.vehicle_loads()
    state = initial_state(system)
    u, v, a = state.u.copy(), state.v.copy(), state.a.copy()
    status = state.in_contact.copy()

    def residual_force(t: float, in_contact: np.ndarray, u: np.ndarray, v: np.ndarray,
                       stiffness: np.ndarray | None = None, shift: np.ndarray | None = None) -> np.ndarray:
        k_c, f_c, _ = system.contact_terms(t, in_contact, stiffness, shift)
        return k @ u + c @ v + k_c @ u - f_c - load

    wheel = system.is_wheel
    # a Hertz law or a contact damper: each contact pass solves with the linear springs tangent to
    # the laws at the last iterate (Newton's method), the damper through Newmark's ė = a1 e − h
    # on each wheel's extension e (its state e_n, ė_n, ë_n kept here); linear undamped springs
    # keep the plain assembly
    law, coefficient, damping = system.axle_law, system.axle_kh, system.axle_damping
    hertz = (law == CONTACT_HERTZ) & wheel
    linearised = system.nonlinear_contact or system.damped_contact
    ext = system.extensions(0.0, u)
    ext = np.where(wheel, ext, 0.0)
    rate, rate2 = np.zeros(system.n_axles), np.zeros(system.n_axles)
    stiffness, shift = linearise(law, coefficient, damping, ext) if linearised else (None, None)
    scale = np.maximum(np.abs(system.axle_static_load), 1.0)
    previous_residual = residual_force(0.0, status, u, v, stiffness, shift) if alpha != 0.0 else np.zeros(system.n_dof)
    recorder = Recorder(system, probes)

    names = ("displacement", "acceleration", "wheel_displacement", "wheel_acceleration", "wheel_force",
             "force_min", "force_max", "separated", "cg_iterations", "contact_passes", "unsettled",
             "cg_unconverged", "unloading", "force_max_axle", "track_displacement", "track_velocity")
    rows: dict[str, list] = {name: [] for name in names}

    def keep(row: dict, passes: int, unsettled: bool) -> None:
        row.update(cg_iterations=0, contact_passes=passes, unsettled=unsettled, cg_unconverged=False)
        for name in names:
            rows[name].append(row[name])

    keep(recorder.row(0.0, u, a, status, v=v), 0, False)
    bound = response_bound(system, [system.profile], settings.steps * settings.dt)
    diverged = None
    first_separation = None
    interrupted = False
    done = 0
    last_report = time.perf_counter()
    try:
        for step in range(1, settings.steps + 1):
            t = step * settings.dt
            history_load = (m @ (a0 * u + a2 * v + a3 * a)
                            + (1.0 + alpha) * (c @ (a1 * u + a4 * v + a5 * a) + load))
            if alpha != 0.0:
                history_load += alpha * previous_residual
            previous = status.copy()
            unsettled = True
            passes = 0
            rate_term = a1 * ext + a4 * rate + a5 * rate2
            if linearised:
                stiffness, shift = linearise(law, coefficient, damping, ext, rate_term, a1)
            ext_previous = ext
            while passes < settings.contact_max_iterations:
                passes += 1
                k_c, f_c, b = system.contact_terms(t, status, stiffness, shift)
                x = spla.splu((base + (1.0 + alpha) * k_c).tocsc()).solve(history_load + (1.0 + alpha) * f_c)
                ext = np.where(wheel, b @ x - system.rail_profile(t), 0.0)
                force = spring_force(law, coefficient, ext) + damping * (rate_term - a1 * ext)
                new = wheel & (((ext < 0.0) & (force > 0.0)) | system.axle_massless)
                newton = True
                if stiffness is not None and shift is not None and np.any(hertz):
                    mismatch = np.abs(force + stiffness * (ext - shift))
                    newton = bool(np.all(mismatch[hertz & new & status] <= settings.newton_tolerance
                                         * scale[hertz & new & status]))
                    # anew at this iterate (a linear law's spring does not depend on it)
                    stiffness, shift = linearise(law, coefficient, damping, ext, rate_term, a1)
                if np.array_equal(new, status) and newton:
                    unsettled = False
                    break
                status = new
            rate2_new = a0 * (ext - ext_previous) - a2 * rate - a3 * rate2
            rate = rate + a6 * rate2 + a7 * rate2_new
            rate2 = rate2_new
            a_new = a0 * (x - u) - a2 * v - a3 * a
            v = v + a6 * a + a7 * a_new
            a = a_new
            u = x
            if alpha != 0.0:
                previous_residual = residual_force(t, status, u, v, stiffness, shift)
            if first_separation is None and np.any(previous & ~status & wheel):
                first_separation = t
            contact_force = None
            if linearised:
                contact_force = np.where(wheel, np.where(status, force, 0.0), system.axle_force)
            keep(recorder.row(t, u, a, status, contact_force, v=v), passes, unsettled)
            found = bound.violation({name: np.asarray(rows[name][-1:]) for name in names}, np.array([t]))
            if found:
                diverged, done = found[1], step
                _log.warning("diverged after %d of %d steps: %s", done, settings.steps, diverged)
                break
            if step_callback is not None:
                step_callback(step, u)
            done = step
            if progress is not None and time.perf_counter() - last_report > 0.2:
                progress(step, settings.steps)
                last_report = time.perf_counter()
    except KeyboardInterrupt:
        interrupted = True
        _log.warning("interrupted after %d of %d steps", done, settings.steps)
    if progress is not None:
        progress(done, settings.steps)
    times = np.arange(done + 1) * settings.dt
    return stack_history(times, probes, {k: np.asarray(v) for k, v in rows.items()}, first_separation, interrupted,
                         diverged=diverged)
