"""What a run records at every step, and the numpy recorder shared by both solvers.

Probes are points on the bridge (m); recorded wheels are axle indices. A moving force has no
wheel DOF: its "wheel" displacement is the rail under it (deflection plus profile).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tikwrc.models.system import CoupledSystem
from tikwrc.models.trackbridge import TrackProbes


def track_probes(bridge, x: list[float] | tuple[float, ...] | np.ndarray) -> TrackProbes | None:
    """The :class:`~tikwrc.models.trackbridge.TrackProbes` at ``x`` (m) on a modelled track's
    ``bridge`` (None without any)."""
    return bridge.probes(np.asarray(x, dtype=float)) if len(x) else None


@dataclass(frozen=True)
class Probes:
    """Probe points on the bridge and the wheels whose histories are recorded (and, on a
    modelled track, its probes)."""

    x: np.ndarray
    labels: tuple[str, ...]
    wheels: np.ndarray
    #: moment and shear probes: the element end (element, 0 left | 1 right) each is read at,
    #: and that end's x (m) (see :func:`effect_probe_ends`)
    moment_ends: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    moment_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shear_ends: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    shear_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    track: TrackProbes | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", np.ascontiguousarray(self.x, dtype=float))
        object.__setattr__(self, "wheels", np.ascontiguousarray(self.wheels, dtype=np.int64))
        for name in ("moment_ends", "shear_ends"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=np.int64).reshape(-1, 2))
        for name in ("moment_x", "shear_x"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))

    def counts(self) -> tuple[int, int, int, int, int]:
        """Displacement probes, recorded wheels, moment probes, shear probes, track probe rows."""
        return (len(self.x), len(self.wheels), len(self.moment_ends), len(self.shear_ends),
                0 if self.track is None else self.track.n_rows)


def effect_probe_ends(beam, x: list[float] | tuple[float, ...] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The element end each load-effect probe is read at, and its x (m): the node nearest ``x``
    (the FE solution's end forces are exact at the nodes), at the left end of the element that
    starts there — the right end of the last element at the bridge's end. Where two spans of a
    chain meet, the next span's first element."""
    ends_x = np.concatenate([beam.elem_x0, [beam.elem_x0[-1] + beam.elem_length[-1]]])
    which = np.array([int(np.argmin(np.abs(ends_x - float(xi)))) for xi in x], dtype=np.int64)
    last = which == beam.n_elements
    ends = np.stack([np.where(last, beam.n_elements - 1, which), last.astype(np.int64)], axis=-1)
    return ends.reshape(-1, 2), ends_x[which]


def default_probes(system: CoupledSystem, extra_x: list[float] | tuple[float, ...] = (),
                   wheels: list[int] | tuple[int, ...] | None = None,
                   moments: list[float] | tuple[float, ...] = (), shears: list[float] | tuple[float, ...] = (),
                   track: list[float] | tuple[float, ...] = ()) -> Probes:
    """Every span's midspan, then the extra probe points; the first axle unless told; the
    moment and shear probes at the nodes nearest ``moments`` and ``shears`` (m); the track
    probes at ``track`` (m, a modelled track's)."""
    mid = system.bridge.midspans
    labels = [f"midspan{i + 1}" for i in range(len(mid))]
    labels += [f"x{float(x):g}" for x in extra_x]
    chosen = [0] if wheels is None else list(wheels)
    chosen = [w for w in chosen if w < system.n_axles]
    moment_ends, moment_x = effect_probe_ends(system.bridge.fe, moments)
    shear_ends, shear_x = effect_probe_ends(system.bridge.fe, shears)
    return Probes(x=np.concatenate([mid, np.asarray(extra_x, dtype=float)]), labels=tuple(labels),
                  wheels=np.asarray(chosen, dtype=np.int64), moment_ends=moment_ends, moment_x=moment_x,
                  shear_ends=shear_ends, shear_x=shear_x, track=track_probes(system.bridge, track))


@dataclass(frozen=True)
class History:
    """Time histories of one run (SI units; y up; contact forces compression positive).

    ``displacement``/``acceleration``: (n_t, n_probes); ``wheel_*``: (n_t, n_wheels);
    ``force_min``/``force_max``: extremes over all axles at each step; ``separated``: wheels
    out of contact; ``cg_iterations`` and ``contact_passes`` per step (0 at t = 0);
    ``unsettled``: the contact status had not settled within the allowed passes;
    ``cg_unconverged``: a PCG solve stopped at its iteration limit; ``unloading``: the largest
    contact-force unloading ``1 − F/Q0`` over the axles with a static load ``Q0 > 0`` (1 for a
    wheel in the air; −1e300 when no axle has one).
    """

    t: np.ndarray
    probes: Probes
    displacement: np.ndarray
    acceleration: np.ndarray
    wheel_displacement: np.ndarray
    wheel_acceleration: np.ndarray
    wheel_force: np.ndarray
    force_min: np.ndarray
    force_max: np.ndarray
    separated: np.ndarray
    cg_iterations: np.ndarray
    contact_passes: np.ndarray
    unsettled: np.ndarray
    cg_unconverged: np.ndarray
    unloading: np.ndarray
    #: the axle that carries ``force_max`` at each step (the first of equals)
    force_max_axle: np.ndarray
    first_separation_time: float | None
    interrupted: bool = False
    #: (steps, seconds) of each kernel launch of the time loop (empty for the direct solver)
    chunks: tuple[tuple[int, float], ...] = ()
    #: why the run was stopped as diverged (see :mod:`tikwrc.solve.guards`), None if it was not
    diverged: str | None = None
    #: what the kernel's steps ran on ("chain", "sgs", "jacobi"; see
    #: :func:`tikwrc.solve.packing.kernel_preconditioner`); None for the direct solver and an
    #: explicit scheme
    preconditioner: str | None = None
    #: the largest relative residual of the assembled equation of motion at the ends of the
    #: kernel launches (see :class:`tikwrc.solve.guards.EquilibriumCheck`); None where not checked
    equilibrium_residual_max: float | None = None
    #: the extremes over the run at both ends of every element, (n_elements, 2, 8): bending
    #: moment (N·m, sagging positive), shear force (N), rotation (rad), nodal reaction (N, a
    #: support's reaction), each max then min (see :mod:`tikwrc.kernels.effects`); None where
    #: not recovered
    load_effects: np.ndarray | None = None
    #: the bending moment (N·m, sagging positive) at each moment probe and the shear force (N)
    #: at each shear probe, per step (empty without them)
    moment: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))
    shear: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))
    #: the track probes' rows (see :class:`TrackProbes`): displacement (m) and velocity (m/s)
    #: per step (empty without them); :meth:`track` names what they give
    track_displacement: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))
    track_velocity: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)))

    def track(self) -> dict[str, np.ndarray]:
        """The track probes' quantities (their :attr:`TrackProbes.quantities`: rail, sleeper and
        ballast displacements, pad, ballast and support forces on ballasted track; rail
        displacement and pad force on slab track), each (n_t, n_track_probes); empty without
        track probes."""
        if self.probes.track is None:
            return {}
        return self.probes.track.response(self.track_displacement, self.track_velocity)

    @property
    def steps(self) -> int:
        return len(self.t) - 1


class Recorder:
    """Computes one history row from a global state vector (numpy; the reference and t = 0)."""

    def effects(self, x: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The moment and shear probes' values under the axle ``force`` (N, compression
        positive) at ``x``, as a static state of the FE beam: the run starts in static
        equilibrium, at rest (only the first row, t = 0, is computed here)."""
        probes = self.probes
        if not len(probes.moment_ends) and not len(probes.shear_ends):
            return np.zeros(0), np.zeros(0)
        from tikwrc.models.effects import end_effects, nodal_loads, static_solver

        beam = self.system.bridge.fe
        loads = nodal_loads(beam, x, force)
        effects = end_effects(beam, static_solver(beam)(loads), loads)
        return (effects[probes.moment_ends[:, 0], probes.moment_ends[:, 1], 0],
                effects[probes.shear_ends[:, 0], probes.shear_ends[:, 1], 1])

    def __init__(self, system: CoupledSystem, probes: Probes):
        self.system = system
        self.probes = probes
        elem, dofs, shape = system.bridge.deck_coupling(probes.x)
        if np.any(elem < 0):
            raise ValueError("probe outside the bridge")
        self.probe_dofs = dofs
        self.probe_shape = shape

    def row(self, t: float, u: np.ndarray, a: np.ndarray, in_contact: np.ndarray,
            contact_force: np.ndarray | None = None, v: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Probe and wheel values and the per-step statistics at time ``t`` (``contact_force``:
        each axle's force where the springs' laws at ``u`` are not all of it — a contact damper;
        ``v``: the velocities, which the track probes need)."""
        sys_ = self.system
        disp = np.sum(self.probe_shape * u[self.probe_dofs], axis=1)
        acc = np.sum(self.probe_shape * a[self.probe_dofs], axis=1)
        x = sys_.axle_positions(t)
        _, dofs, shape = sys_.bridge.coupling(x)
        rail_u = np.sum(shape * u[dofs], axis=1) + sys_.rail_profile(t)
        rail_a = np.sum(shape * a[dofs], axis=1)
        wheel = sys_.is_wheel
        ext = u[np.maximum(sys_.axle_dof, 0)] - rail_u
        force = sys_.spring_forces(ext, in_contact) if contact_force is None else contact_force
        w_disp = np.where(wheel, u[np.maximum(sys_.axle_dof, 0)], rail_u)
        w_acc = np.where(wheel, a[np.maximum(sys_.axle_dof, 0)], rail_a)
        sel = self.probes.wheels
        loaded = sys_.axle_static_load > 0.0
        unloading = np.max(1.0 - force[loaded] / sys_.axle_static_load[loaded], initial=-1e300)
        moment, shear = self.effects(x, force)
        track = self.probes.track
        track_u, track_v = np.zeros(0), np.zeros(0)
        if track is not None:
            if v is None:
                raise ValueError("the track probes need the velocities")
            track_u = np.sum(track.weights * u[track.dofs], axis=1)
            track_v = np.sum(track.weights * v[track.dofs], axis=1)
        return dict(displacement=disp, acceleration=acc, moment=moment, shear=shear, wheel_displacement=w_disp[sel],
                    track_displacement=track_u, track_velocity=track_v,
                    wheel_acceleration=w_acc[sel], wheel_force=force[sel],
                    force_min=force.min(initial=np.inf), force_max=force.max(initial=-np.inf),
                    force_max_axle=int(np.argmax(force)) if len(force) else 0,
                    separated=int(np.sum(wheel & ~in_contact)), unloading=unloading)


def stack_history(t: np.ndarray, probes: Probes, rows: dict[str, np.ndarray], first_separation: float | None,
                  interrupted: bool = False, chunks: tuple[tuple[int, float], ...] = (),
                  diverged: str | None = None) -> History:
    """A :class:`History` from per-field arrays whose first axis is time."""
    return History(t=np.asarray(t, dtype=float), probes=probes, first_separation_time=first_separation,
                   interrupted=interrupted, chunks=tuple(chunks), diverged=diverged,
                   **{k: np.asarray(v) for k, v in rows.items()})  # type: ignore[arg-type]


#: a history smaller than this (bytes, all samples) stays in memory; a larger one is spooled
SPOOL_THRESHOLD = 64 * 1024 * 1024


def history_fields(n_probes: int, n_wheels: int, n_moments: int = 0, n_shears: int = 0,
                   n_track_rows: int = 0) -> dict[str, tuple[tuple[int, ...], type]]:
    """Each field of a :class:`History` row: its shape after the time axis and its dtype."""
    f8, i8 = np.float64, np.int64
    return {"displacement": ((n_probes,), f8), "acceleration": ((n_probes,), f8),
            "moment": ((n_moments,), f8), "shear": ((n_shears,), f8),
            "track_displacement": ((n_track_rows,), f8), "track_velocity": ((n_track_rows,), f8),
            "wheel_displacement": ((n_wheels,), f8), "wheel_acceleration": ((n_wheels,), f8),
            "wheel_force": ((n_wheels,), f8), "force_min": ((), f8), "force_max": ((), f8),
            "separated": ((), i8), "cg_iterations": ((), i8), "contact_passes": ((), i8),
            "unsettled": ((), np.bool_), "cg_unconverged": ((), np.bool_), "unloading": ((), f8),
            "force_max_axle": ((), i8)}


def history_row_bytes(n_probes: int, n_wheels: int, n_moments: int = 0, n_shears: int = 0,
                      n_track_rows: int = 0) -> int:
    """Bytes of one time step of one sample's history."""
    return sum(int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
               for shape, dtype in history_fields(n_probes, n_wheels, n_moments, n_shears, n_track_rows).values())


class HistorySpool:
    """The histories of a batch, filled block by block as the kernels advance: in memory when
    small, else in memory-mapped files in ``folder`` (default: the system's temporary folder)
    that are unlinked as soon as they are mapped, so a run's histories take disk, not memory,
    and nothing is left behind whatever ends the process."""

    def __init__(self, probes: Probes, rows: int, samples: int, folder: str | None = None,
                 threshold: int | None = None):
        import tempfile

        threshold = SPOOL_THRESHOLD if threshold is None else threshold
        fields = history_fields(*probes.counts())
        self.spooled = rows * samples * history_row_bytes(*probes.counts()) > threshold
        self.arrays: list[dict[str, np.ndarray]] = []
        for _ in range(samples):
            arrays: dict[str, np.ndarray] = {}
            for name, (shape, dtype) in fields.items():
                if self.spooled:
                    with tempfile.NamedTemporaryFile(dir=folder, prefix=f".tikwrc-history-{name}.") as handle:
                        arrays[name] = np.lib.format.open_memmap(handle.name, mode="w+", dtype=dtype,
                                                                 shape=(rows,) + shape)
                else:
                    arrays[name] = np.zeros((rows,) + shape, dtype=dtype)
            self.arrays.append(arrays)

    def put(self, sample: int, start: int, block: dict[str, np.ndarray]) -> None:
        """Store ``block`` (fields with a leading time axis) at rows ``start`` … of ``sample``."""
        for name, values in block.items():
            values = np.asarray(values)
            self.arrays[sample][name][start:start + len(values)] = values

    def fields(self, sample: int, rows: int) -> dict[str, np.ndarray]:
        """The first ``rows`` rows of each field of ``sample``."""
        return {name: values[:rows] for name, values in self.arrays[sample].items()}
