"""The coupled bridge–vehicle system as plain arrays: DOF numbering, matrices, contact terms.

Global DOF vector: the beam's DOFs first (``0 … n_beam-1``), then every vehicle's DOFs in
scenario order. Axles (wheels and moving forces) are numbered in scenario order, front to back
within each vehicle.

The WRC element (paper Eqs. 9–16, design.md §4): a wheel at ``x`` on element ``e`` with shape row
``N`` has extension ``e = u_w − (N·d_e + f(x))``; in contact (``e < 0``) it adds ``kH b bᵀ`` to
the stiffness and ``kH f b`` to the load, ``b = [−N, +1]`` on ``[d_e, u_w]``; on the rigid rail
``b = [+1]``. Its contact force is ``F = −kH e`` (compression positive).

This module assembles those terms as scipy sparse matrices for the static solve and the direct
reference solver; the Taichi kernels build the same operator matrix-free.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from tikwrc.base.registry import CONTACT_LINEAR
from tikwrc.models.beam import band_to_sparse
from tikwrc.models.bridge import Bridge, Rayleigh
from tikwrc.models.contact import spring_force, static_stiffness
from tikwrc.models.defects import Defects, flat_dip
from tikwrc.models.irregularity import Profile
from tikwrc.models.motion import Motion, constant
from tikwrc.models.vehicle import Vehicle, static_axle_loads


def _rayleigh(rayleigh: Rayleigh) -> Rayleigh:
    """(α, β) as floats, or as float arrays where given per DOF."""
    return tuple(float(r) if np.ndim(r) == 0 else np.ascontiguousarray(r, dtype=float)  # type: ignore[return-value]
                 for r in rayleigh)


@dataclass(frozen=True)
class CoupledSystem:
    """Bridge, vehicles and rail profile of one run, with the global numbering.

    Arrays are per axle unless stated: ``axle_x0`` (m, at t = 0), ``axle_dof`` (global DOF of the
    wheel, -1 for a moving force), ``axle_kh`` (N/m), ``axle_force`` (N, moving forces),
    ``axle_massless`` (a massless wheel never separates), ``axle_vehicle`` (index),
    ``axle_static_load`` (N, on a rigid level rail), ``axle_motion`` (index into ``motions``) and
    ``axle_direction`` (+1 towards +x, −1 towards −x): axle ``w`` is at
    ``axle_x0[w] + axle_direction[w] · motions[axle_motion[w]].travel(t)``.
    """

    bridge: Bridge
    vehicles: tuple[Vehicle, ...]
    positions: np.ndarray
    gaps: np.ndarray
    motions: tuple[Motion, ...]
    gravity: float
    #: Rayleigh's (α, β) of the FE bridge: numbers, or arrays over the bridge DOFs (a chain of
    #: simply supported spans damped span by span)
    rayleigh: Rayleigh
    profile: Profile
    vehicle_start: np.ndarray
    axle_x0: np.ndarray
    axle_dof: np.ndarray
    axle_kh: np.ndarray
    axle_force: np.ndarray
    axle_massless: np.ndarray
    axle_vehicle: np.ndarray
    axle_static_load: np.ndarray
    axle_motion: np.ndarray
    axle_direction: np.ndarray
    #: each axle's contact law (tikwrc.base.registry.CONTACT_LAWS codes; ``axle_kh`` holds kH
    #: (N/m) or Hertz's C_H (N/m^1.5)) and contact damper (N·s/m); not given: linear, undamped
    axle_law: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    axle_damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: local rail defects and wheel flats, added to ``profile`` under the wheels
    defects: Defects = field(default_factory=Defects)

    def __post_init__(self) -> None:
        if len(self.axle_law) != len(self.axle_x0):
            object.__setattr__(self, "axle_law", np.zeros(len(self.axle_x0), dtype=np.int64))
        if len(self.axle_damping) != len(self.axle_x0):
            object.__setattr__(self, "axle_damping", np.zeros(len(self.axle_x0)))

    @property
    def nonlinear_contact(self) -> bool:
        """Whether a wheel has a nonlinear (Hertz) contact law."""
        return bool(np.any((self.axle_law != CONTACT_LINEAR) & self.is_wheel))

    @property
    def damped_contact(self) -> bool:
        """Whether a wheel has a contact damper."""
        return bool(np.any((self.axle_damping > 0.0) & self.is_wheel))

    @property
    def axle_stiffness(self) -> np.ndarray:
        """Each wheel's contact stiffness under its static load (N/m): kH, or Hertz's tangent
        there (what a time step must resolve, and the preconditioner's reference)."""
        return static_stiffness(self.axle_law, self.axle_kh, self.axle_static_load)

    def spring_forces(self, ext: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
        """The contact springs' forces (N, compression positive; no damper) at extensions
        ``ext``: the law's in contact, 0 when separated, the force of a moving force."""
        spring = spring_force(self.axle_law, self.axle_kh, ext)
        return np.where(self.is_wheel, np.where(in_contact, spring, 0.0), self.axle_force)

    @property
    def speed(self) -> float:
        """The initial speed (m/s) of the first motion (the only one of most runs)."""
        return self.motions[0].initial_speed

    @property
    def n_beam(self) -> int:
        return self.bridge.n_dof

    @property
    def n_dof(self) -> int:
        return int(self.vehicle_start[-1])

    @property
    def n_vehicle_dof(self) -> int:
        return self.n_dof - self.n_beam

    @property
    def n_axles(self) -> int:
        return len(self.axle_x0)

    @property
    def is_wheel(self) -> np.ndarray:
        """Axles that are wheels on a contact spring (not moving forces)."""
        return self.axle_dof >= 0

    def _per_axle(self, values: list[np.ndarray]) -> np.ndarray:
        """Per-motion arrays of equal shape, each axle's picked on a last axis (one motion:
        broadcast to every axle)."""
        if len(values) == 1:
            return values[0][..., None]
        return np.stack(values, axis=-1)[..., self.axle_motion]

    def rail_profile(self, t: float | np.ndarray) -> np.ndarray:
        """The rail profile f (m) under every axle at time(s) ``t``: the irregularity, the rail
        defects and each wheel's flat as it has rolled. Shape ``t.shape + (n_axles,)``."""
        return self.profile(self.axle_positions(t)) + self.local_defects(t)

    def local_defects(self, t: float | np.ndarray) -> np.ndarray:
        """What the rail defects and the wheel flats add to the profile under every axle at
        time(s) ``t`` (m; zeros without defects)."""
        x = self.axle_positions(t)
        f = np.zeros(x.shape)
        if self.defects:
            f = f + self.defects.along(x)
            if self.defects.flats:
                flats = self.defects.flat_table(self.n_axles)
                f = f + flat_dip(flats[:, 0], flats[:, 1], flats[:, 2], flats[:, 3], np.abs(x - self.axle_x0))
        return f

    def axle_positions(self, t: float | np.ndarray) -> np.ndarray:
        """x of every axle (m) at time(s) ``t``: shape ``t.shape + (n_axles,)``."""
        t = np.asarray(t, dtype=float)
        return self.axle_x0 + self.axle_direction * self._per_axle([m.travel(t) for m in self.motions])

    def axle_velocities(self, t: float | np.ndarray) -> np.ndarray:
        """dx/dt of every axle (m/s, negative for a train running towards −x) at time(s) ``t``."""
        t = np.asarray(t, dtype=float)
        return self.axle_direction * self._per_axle([m.speed(t) for m in self.motions])

    def speed_range(self, duration: float) -> tuple[float, float]:
        """Lowest and highest speed (m/s) of any motion over ``[0, duration]``."""
        ranges = [m.speed_range(duration) for m in self.motions]
        return min(r[0] for r in ranges), max(r[1] for r in ranges)

    def time_to_leave(self, x_lo: float, x_hi: float) -> float:
        """The time (s) at which the last axle has left ``[x_lo, x_hi]`` for good, running out at
        its far end (``inf`` if one never does: its train comes to rest before)."""
        latest = 0.0
        for m in range(len(self.motions)):
            for direction in (1.0, -1.0):
                mine = (self.axle_motion == m) & (self.axle_direction == direction)
                if np.any(mine):
                    x0 = self.axle_x0[mine]
                    distance = x_hi - x0.min() if direction > 0 else x0.max() - x_lo
                    latest = max(latest, self.motions[m].time_to_travel(float(distance)))
        return latest

    def vehicle_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        """Block-diagonal K, M, C over the vehicle DOFs (sparse, n_vehicle_dof square)."""
        blocks = [v for v in self.vehicles if v.n_dof > 0]
        if not blocks:
            empty = sp.csr_matrix((0, 0))
            return empty, empty, empty
        return tuple(sp.block_diag([getattr(v, name) for v in blocks], format="csr")
                     for name in ("stiffness", "mass", "damping"))

    def travel_extent(self, duration: float) -> tuple[float, float]:
        """x range (m) the axles run over during ``duration`` (s) (travel never decreases, so
        the ends of the run bound it)."""
        ends = np.concatenate([self.axle_x0, self.axle_positions(float(duration))])
        return float(ends.min()), float(ends.max())

    def swept_positions(self, duration: float, step: float) -> np.ndarray:
        """Axle positions (n, n_axles) over ``[0, duration]`` in which no axle moves more than
        ``step`` (m) from one row to the next: for one motion, its travel in steps of ``step``;
        for several, the times at which each motion's travel reaches a multiple of ``step``."""
        if len(self.motions) == 1:
            travel = float(self.motions[0].travel(float(duration)))
            shifts = np.arange(0.0, travel + 0.5 * step, step)
            return self.axle_x0 + self.axle_direction * shifts[:, None]
        times = [np.zeros(1), np.full(1, float(duration))]
        for m in self.motions:
            marks = np.arange(step, float(m.travel(float(duration))), step)
            times.append(np.array([m.time_to_travel(float(s)) for s in marks]))
        return self.axle_positions(np.unique(np.concatenate(times)))

    def structural_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        """Global K, M, C without contact springs (beam with supports, then vehicles)."""
        kb = band_to_sparse(self.bridge.stiffness_band())
        mb = band_to_sparse(self.bridge.mass_band())
        cb = band_to_sparse(self.bridge.damping_band(self.rayleigh))
        kv, mv, cv = self.vehicle_matrices()
        return tuple(sp.block_diag([b, v], format="csr") for b, v in ((kb, kv), (mb, mv), (cb, cv)))

    def vehicle_loads(self) -> np.ndarray:
        """Constant external forces on every global DOF (N, positive up): gravity and point loads."""
        load = np.zeros(self.n_dof)
        for v, start in zip(self.vehicles, self.vehicle_start[:-1]):
            load[start:start + v.n_dof] = v.loads(self.gravity)
        return load

    def contact_terms(self, t: float, in_contact: np.ndarray, stiffness: np.ndarray | None = None,
                      shift: np.ndarray | None = None) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
        """Contact stiffness, contact and moving-force loads, and the B matrix at time ``t``.

        ``in_contact`` (bool per axle) selects the wheels whose springs act. Returns
        ``(K_c, f_c, B)`` where ``B`` has one row ``bᵀ`` per axle (zero for moving forces), so that
        the extension is ``e = B u − f(x)`` for wheels. The springs are linear, ``F = −k (e − s)``:
        ``k`` is ``stiffness`` (default ``axle_kh``, the linear law's), ``s`` is ``shift``
        (default 0) — a nonlinear or damped law's linearisation (see :mod:`tikwrc.models.contact`).
        """
        x = self.axle_positions(t)
        elem, dofs, shape = self.bridge.coupling(x)
        f = self.rail_profile(t)
        n_ax = self.n_axles
        rows, cols, vals = [], [], []
        on = elem >= 0
        wheel = self.is_wheel
        for a in range(shape.shape[-1]):
            sel = wheel & on
            rows.append(np.flatnonzero(sel))
            cols.append(dofs[sel, a])
            vals.append(-shape[sel, a])
        rows.append(np.flatnonzero(wheel))
        cols.append(self.axle_dof[wheel])
        vals.append(np.ones(int(wheel.sum())))
        b = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n_ax, self.n_dof))
        active = wheel & np.asarray(in_contact, dtype=bool)
        weight = np.where(active, self.axle_kh if stiffness is None else stiffness, 0.0)
        k_c = (b.T @ sp.diags(weight) @ b).tocsr()
        f_c = b.T @ (weight * (f if shift is None else f + np.where(active, shift, 0.0)))
        # moving forces: −P N on the beam under the force, nothing on the rigid rail
        force = ~wheel & on
        np.add.at(f_c, dofs[force].ravel(), (-self.axle_force[force, None] * shape[force]).ravel())
        return k_c, f_c, b

    def contact_load(self, t: float, u: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
        """The force vector (N, on every DOF) of the contact springs of the wheels ``in_contact``
        at state ``u`` by their laws (no damper), and of the moving forces, at time ``t``:
        ``Bᵀ F`` (F compression positive) and ``−P N``."""
        _, f_moving, b = self.contact_terms(t, np.zeros(self.n_axles, dtype=bool))
        ext = b @ u - self.rail_profile(t)
        force = np.where(self.is_wheel, self.spring_forces(ext, np.asarray(in_contact, dtype=bool)), 0.0)
        return f_moving + b.T @ force

    def extensions(self, t: float, u: np.ndarray, rows: sp.csr_matrix | None = None) -> np.ndarray:
        """Spring extension ``e`` (m) of every axle for state ``u``; NaN for moving forces.
        ``rows``: :meth:`contact_terms`' ``B`` at ``t``, where already known."""
        b = self.contact_terms(t, np.zeros(self.n_axles, dtype=bool))[2] if rows is None else rows
        e = b @ u - self.rail_profile(t)
        return np.where(self.is_wheel, e, np.nan)


def _motions(speed: float | Motion | Sequence[float | Motion], n_vehicles: int) -> tuple[tuple[Motion, ...], list[int]]:
    """The distinct motions of the run and each vehicle's index into them: equal speeds are one
    constant motion, and the same Motion object is one motion."""
    constants: dict[float, Motion] = {}

    def as_motion(item: float | Motion) -> Motion:
        return item if isinstance(item, Motion) else constants.setdefault(float(item), constant(float(item)))

    shared: Motion | None = None
    if isinstance(speed, (float, int, Motion)):
        shared = as_motion(speed)
        given = [shared] * n_vehicles
    else:
        given = [as_motion(item) for item in speed]
    if len(given) != n_vehicles:
        raise ValueError(f"one motion per vehicle is needed, got {len(given)} for {n_vehicles}")
    motions: list[Motion] = []
    for motion in given:
        if not any(motion is known for known in motions):
            motions.append(motion)
    index = [next(k for k, known in enumerate(motions) if known is motion) for motion in given]
    if not motions:  # no vehicles: the kernels' table still has a row
        motions.append(shared if shared is not None else constant(1.0))
    return tuple(motions), index


def couple(
    bridge: Bridge,
    vehicles: list[Vehicle] | tuple[Vehicle, ...],
    positions: list[float] | np.ndarray,
    speed: float | Motion | Sequence[float | Motion],
    gravity: float = 9.81,
    rayleigh: Rayleigh = (0.0, 0.0),
    profile: Profile | None = None,
    gaps: list[float] | np.ndarray | None = None,
    directions: list[int] | np.ndarray | None = None,
) -> CoupledSystem:
    """Number the DOFs and axles of ``vehicles`` (front axles at ``positions``, m) on ``bridge``
    (an FE beam or a modal bridge: see :class:`tikwrc.models.bridge.Bridge`).

    ``speed``: a constant speed (m/s) or a :class:`~tikwrc.models.motion.Motion`, for all the
    vehicles or one per vehicle (vehicles given the same Motion object move together).
    ``directions``: per vehicle, +1 (towards +x, the default) or −1 (towards −x: the vehicle is
    mirrored, its trailing axles at larger x than its front one)."""
    from tikwrc.models.irregularity import smooth

    vehicles = tuple(vehicles)
    positions = np.asarray(positions, dtype=float).reshape(len(vehicles))
    gaps = np.zeros(len(vehicles)) if gaps is None else np.asarray(gaps, dtype=float).reshape(len(vehicles))
    directions = np.ones(len(vehicles)) if directions is None else np.asarray(directions, dtype=float).reshape(len(vehicles))
    if np.any(np.abs(directions) != 1.0):
        raise ValueError(f"a direction is +1 or -1, got {directions}")
    motions, motion_index = _motions(speed, len(vehicles))
    starts = [bridge.n_dof]
    x0, dof, kh, force, massless, owner, static, moving, heading = [], [], [], [], [], [], [], [], []
    law, damping = [], []
    for i, v in enumerate(vehicles):
        start = starts[-1]
        x0.append(positions[i] + directions[i] * v.axle_offset)
        moving.append(np.full(v.n_axles, motion_index[i]))
        heading.append(np.full(v.n_axles, directions[i]))
        dof.append(np.where(v.axle_dof >= 0, v.axle_dof + start, -1))
        kh.append(v.axle_contact_stiffness)
        law.append(np.full(v.n_axles, v.contact_law))
        damping.append(np.where(v.axle_dof >= 0, v.contact_damping, 0.0))
        force.append(v.axle_force)
        light = v.massless_dofs
        massless.append(np.array([d >= 0 and bool(light[d]) for d in v.axle_dof], dtype=bool))
        owner.append(np.full(v.n_axles, i))
        static.append(static_axle_loads(v, gravity))
        starts.append(start + v.n_dof)

    def cat(parts: list, dtype=float) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate(parts) if parts else np.zeros(0), dtype=dtype)

    return CoupledSystem(
        bridge=bridge, vehicles=vehicles, positions=positions, gaps=gaps, motions=motions,
        gravity=float(gravity), rayleigh=_rayleigh(rayleigh),
        profile=smooth() if profile is None else profile,
        vehicle_start=np.asarray(starts, dtype=np.int64),
        axle_x0=cat(x0), axle_dof=cat(dof, np.int64), axle_kh=cat(kh), axle_force=cat(force),
        axle_massless=cat(massless, bool), axle_vehicle=cat(owner, np.int64), axle_static_load=cat(static),
        axle_motion=cat(moving, np.int64), axle_direction=cat(heading), axle_law=cat(law, np.int64),
        axle_damping=cat(damping),
    )


@dataclass(frozen=True)
class PreconditionerBlocks:
    """The constant parts of the PCG preconditioner for ``K̂ = K + a0 M + a1 C`` (design.md §6).

    ``sprung_inverse``: inverse of each vehicle's sprung block (vehicle-DOF indexing; wheel rows
    and columns empty), block (b). ``wheel_schur``: per axle, the diagonal of
    ``K̂_ws K̂_ss⁻¹ K̂_sw`` at its wheel — what its sprung bodies give back — which the wheel's
    pivot in block (a) subtracts, so that (a) is the Schur complement of the sprung bodies less
    only its wheel–wheel off-diagonal terms. ``exact``: those terms vanish (at most one wheel per
    sprung subsystem and no wheel–wheel springs), so the preconditioner is ``K̂⁻¹`` itself.
    """

    sprung_inverse: sp.csr_matrix
    wheel_schur: np.ndarray
    exact: bool


def preconditioner_blocks(system: CoupledSystem, a0: float, a1: float) -> PreconditionerBlocks:
    """Invert each vehicle's sprung block and form its Schur terms on the wheels (numpy, once)."""
    n_v = system.n_vehicle_dof
    rows, cols, vals = [], [], []
    schur = np.zeros(system.n_axles)
    exact = True
    axle_of_dof = {int(d): i for i, d in enumerate(system.axle_dof) if d >= 0}
    for v, start in zip(system.vehicles, system.vehicle_start[:-1]):
        wheels = np.array([d for d in range(v.n_dof) if start + d in axle_of_dof], dtype=np.int64)
        sprung = np.array([d for d in range(v.n_dof) if start + d not in axle_of_dof], dtype=np.int64)
        khat = v.stiffness + a0 * v.mass + a1 * v.damping
        coupled = khat[np.ix_(wheels, wheels)].copy()
        if len(sprung):
            inverse = sla.inv(khat[np.ix_(sprung, sprung)])
            local = start - system.n_beam + sprung
            rr, cc = np.meshgrid(local, local, indexing="ij")
            rows.append(rr.ravel())
            cols.append(cc.ravel())
            vals.append(inverse.ravel())
            k_ws = khat[np.ix_(wheels, sprung)]
            given_back = k_ws @ inverse @ k_ws.T
            coupled -= given_back
            for j, d in enumerate(wheels):
                schur[axle_of_dof[int(start + d)]] = given_back[j, j]
        off = coupled - np.diag(np.diag(coupled))
        if np.any(np.abs(off) > 1e-14 * np.abs(np.diag(coupled)).max(initial=0.0)):
            exact = False
    if rows:
        inverse = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                shape=(n_v, n_v))
    else:
        inverse = sp.csr_matrix((n_v, n_v))
    return PreconditionerBlocks(sprung_inverse=inverse, wheel_schur=schur, exact=exact)
