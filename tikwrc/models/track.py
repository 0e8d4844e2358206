"""The ballasted track under the rail (numpy/scipy): Zhai's three-layer model on rigid ground.

The rail is an Euler–Bernoulli beam (EI, mass per length) of Hermite elements, several per
sleeper bay; at every sleeper a rail pad (spring–damper) joins the rail to the sleeper mass, the
ballast spring–damper joins the sleeper to its ballast mass, neighbouring ballast masses are
joined by the ballast's shear spring–damper, and the subgrade spring–damper holds each ballast
mass on the ground (W. Zhai, K. Wang, J. Lin, Modelling and experiment of railway ballast
vibrations, J. Sound Vib. 270 (2004) 673–683; Zhai's "three-layer" model). In 2D both rails are
one beam: the rail's EI and mass are twice one rail's, and a sleeper is whole.

This module assembles the track's K, M, C and answers what a track engineer checks first: the
static deflection under a wheel load, the receptance (rail displacement per unit harmonic
force) and the frequencies of the periodic cell that set its resonances. The crossing on it
(``[track] model = "ballasted"``) renumbers this assembly into one band:
:mod:`tikwrc.models.trackbridge`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tikwrc.models.beam import Beam, band_to_sparse, element_mass, element_stiffness, hermite_shape
from tikwrc.models.settings import Newmark


@dataclass(frozen=True)
class TrackParameters:
    """One 2D track (both rails lumped), SI: the rail's bending stiffness (N·m²) and mass per
    length (kg/m), the sleeper spacing (m), each sleeper's rail pads, mass, ballast (mass,
    spring–damper, shear spring–damper to the next ballast block) and subgrade."""

    rail_EI: float
    rail_mass: float
    sleeper_spacing: float
    pad_stiffness: float
    pad_damping: float
    sleeper_mass: float
    ballast_mass: float
    ballast_stiffness: float
    ballast_damping: float
    subgrade_stiffness: float
    subgrade_damping: float
    ballast_shear_stiffness: float = 0.0
    ballast_shear_damping: float = 0.0

    def with_values(self, **values: float) -> TrackParameters:
        """The same track with some values replaced (by field name)."""
        unknown = set(values) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"not track parameters: {', '.join(sorted(unknown))}")
        return replace(self, **values)


#: Zhai, Wang & Lin (2004)'s ballasted track as TTB-2D enters it for its 2D model (D. Cantero,
#: github.com/DanielCanteroNTNU/TTB-2D, TrackProp_Zhai_et_al_WithBallastOnBridge.m): a 60 kg/m
#: rail (E = 2.059e11 Pa, I = 3.217e-5 m⁴, 60.64 kg/m) doubled for the two rails; pads 65 MN/m,
#: 75 kN·s/m; sleepers 2 × 125.5 kg at 0.6 m; ballast 531.4 kg, 137.75 MN/m, 58.8 kN·s/m;
#: sub-ballast (the subgrade here) 77.5 MN/m, 31.15 kN·s/m. TTB-2D leaves out the ballast's
#: shear coupling; so does this preset (``ballast_shear_*`` = 0; give them to add it).
ZHAI_2004 = TrackParameters(
    rail_EI=2.059e11 * 2.0 * 3.217e-5, rail_mass=2.0 * 60.64, sleeper_spacing=0.6,
    pad_stiffness=6.5e7, pad_damping=7.5e4, sleeper_mass=2.0 * 125.5,
    ballast_mass=531.4, ballast_stiffness=137.75e6, ballast_damping=5.88e4,
    subgrade_stiffness=77.5e6, subgrade_damping=3.115e4)


#: the layers a transition zone may scale, by factor name: the fields each factor multiplies
ZONE_FACTORS = {"pad": ("pad_stiffness", "pad_damping"), "ballast": ("ballast_stiffness", "ballast_damping"),
                "subgrade": ("subgrade_stiffness", "subgrade_damping")}


@dataclass(frozen=True)
class TrackZone:
    """A transition zone: the sleepers at ``start`` ≤ x ≤ ``end`` (m) have their layers'
    stiffness and damping multiplied by ``factors`` (by layer: pad, ballast, subgrade), e.g. a
    soft embankment or an approach slab."""

    start: float
    end: float
    factors: tuple[tuple[str, float], ...]

    def __post_init__(self) -> None:
        unknown = [name for name, _ in self.factors if name not in ZONE_FACTORS]
        if unknown:
            raise ValueError(f"a zone scales {', '.join(ZONE_FACTORS)}; not {', '.join(unknown)}")
        if any(value <= 0.0 for _, value in self.factors):
            raise ValueError("a zone's factors must be > 0")
        if self.end <= self.start:
            raise ValueError(f"a zone ends beyond its start ({self.start:g} m), not at {self.end:g} m")


@dataclass(frozen=True)
class TrackModel:
    """An assembled track: rail nodes at ``x`` (m; DOFs ``2j`` deflection, ``2j + 1`` slope),
    sleepers at ``sleeper_x`` (their DOFs after the rail's, then the ballast masses'), and the
    sparse ``stiffness``, ``mass`` and ``damping`` (N/m, kg, N·s/m) over all of them."""

    parameters: TrackParameters
    x: np.ndarray
    sleeper_x: np.ndarray
    sleeper_node: np.ndarray
    stiffness: sp.csr_matrix
    mass: sp.csr_matrix
    damping: sp.csr_matrix

    @property
    def n_dof(self) -> int:
        return self.stiffness.shape[0]

    def node_at(self, x: float) -> int:
        """The rail node at ``x`` (m); an error if there is none within 1e-9 m."""
        j = int(np.argmin(np.abs(self.x - x)))
        if abs(self.x[j] - x) > 1e-9:
            raise ValueError(f"no rail node at x = {x:g} m (nodes every {self.x[1] - self.x[0]:g} m)")
        return j

    def static_deflection(self, x_load: float, force: float) -> np.ndarray:
        """The rail's deflection (m, up positive) at every node under a downward ``force`` (N)
        at the node ``x_load``."""
        load = np.zeros(self.n_dof)
        load[2 * self.node_at(x_load)] = -force
        return spla.spsolve(self.stiffness.tocsc(), load)[0:2 * len(self.x):2]

    def receptance(self, x_load: float, frequencies: np.ndarray) -> np.ndarray:
        """The rail's displacement at ``x_load`` per unit harmonic force there (m/N, complex)
        at each frequency (Hz): ``[(K + iωC − ω²M)⁻¹]`` at the load's deflection DOF."""
        dof = 2 * self.node_at(x_load)
        load = np.zeros(self.n_dof, dtype=complex)
        load[dof] = 1.0
        out = np.empty(len(frequencies), dtype=complex)
        k, c, m = self.stiffness.tocsc(), self.damping.tocsc(), self.mass.tocsc()
        for i, f in enumerate(np.asarray(frequencies, dtype=float)):
            omega = 2.0 * np.pi * f
            out[i] = spla.spsolve((k + 1j * omega * c - omega ** 2 * m).tocsc(), load)[dof]
        return out


def zone_scales(sleeper_x: np.ndarray, zones: tuple[TrackZone, ...]) -> dict[str, np.ndarray]:
    """Per layer of :data:`ZONE_FACTORS`, each sleeper's factor: the product of the zones it is
    in (1 outside them)."""
    scale = {name: np.ones(len(sleeper_x)) for name in ZONE_FACTORS}
    for zone in zones:
        inside = (sleeper_x >= zone.start - 1e-9) & (sleeper_x <= zone.end + 1e-9)
        for name, value in zone.factors:
            scale[name][inside] *= value
    return scale


def rail_mesh(parameters: TrackParameters, length: float, elements_per_bay: int,
              x0: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The rail's nodes (m) from ``x0`` over ``length`` (a whole number of sleeper bays),
    ``elements_per_bay`` elements to a bay, the nodes a sleeper is under (each bay's ends) and
    the elements' length (m)."""
    p = parameters
    bays = int(round(length / p.sleeper_spacing))
    if bays < 1 or abs(bays * p.sleeper_spacing - length) > 1e-9 * max(length, 1.0):
        raise ValueError(f"a track of {length:g} m is not a whole number of {p.sleeper_spacing:g} m sleeper bays")
    n_el = bays * elements_per_bay
    h = p.sleeper_spacing / elements_per_bay
    return x0 + h * np.arange(n_el + 1), np.arange(0, n_el + 1, elements_per_bay), h


def rail_matrices(parameters: TrackParameters, elements: int, h: float,
                  n: int) -> tuple[sp.coo_matrix, sp.coo_matrix]:
    """The rail's K and M (N/m, kg): ``elements`` Hermite elements of length ``h`` (m) in a row,
    node j's DOFs ``2j`` and ``2j + 1``, in a space of ``n`` DOFs."""
    p = parameters
    dofs = 2 * np.arange(elements)[:, None] + np.arange(4)
    rows, cols = np.repeat(dofs, 4, axis=1).ravel(), np.tile(dofs, (1, 4)).ravel()
    stiffness = np.tile(element_stiffness(p.rail_EI, h).ravel(), len(dofs))
    mass = np.tile(element_mass(p.rail_mass, h).ravel(), len(dofs))
    return (sp.coo_matrix((stiffness, (rows, cols)), shape=(n, n)),
            sp.coo_matrix((mass, (rows, cols)), shape=(n, n)))


def build_track(parameters: TrackParameters, length: float, elements_per_bay: int = 4, x0: float = 0.0,
                zones: tuple[TrackZone, ...] = ()) -> TrackModel:
    """The track from ``x0`` over ``length`` (m, a whole number of sleeper bays), rail elements
    ``elements_per_bay`` to a bay, a sleeper at each end of every bay; ``zones`` scale the layers
    of the sleepers in them (a sleeper in two zones takes both factors)."""
    p = parameters
    x, sleeper_node, h = rail_mesh(p, length, elements_per_bay, x0)
    n_s = len(sleeper_node)
    n_rail = 2 * len(x)
    sleeper, ballast = n_rail + np.arange(n_s), n_rail + n_s + np.arange(n_s)
    n = n_rail + 2 * n_s
    stiffness, mass = rail_matrices(p, len(x) - 1, h, n)
    mass = mass + sp.diags(np.concatenate([np.zeros(n_rail), np.full(n_s, p.sleeper_mass), np.full(n_s, p.ballast_mass)]))

    def springs(a: np.ndarray, b: np.ndarray | None, value: np.ndarray) -> sp.coo_matrix:
        """``value`` (one per pair) between DOFs ``a`` and ``b`` pairwise (``b`` None: to the ground)."""
        if b is None:
            return sp.coo_matrix((value, (a, a)), shape=(n, n))
        r = np.concatenate([a, b, a, b])
        c = np.concatenate([a, b, b, a])
        return sp.coo_matrix((np.concatenate([value, value, -value, -value]), (r, c)), shape=(n, n))

    rail_at_sleepers = 2 * sleeper_node
    scale = zone_scales(x[sleeper_node], zones)

    def layers(pad: float, bal: float, shear: float, ground: float) -> sp.coo_matrix:
        return (springs(rail_at_sleepers, sleeper, pad * scale["pad"]) + springs(sleeper, ballast, bal * scale["ballast"])
                + springs(ballast[:-1], ballast[1:], np.full(n_s - 1, shear))
                + springs(ballast, None, ground * scale["subgrade"]))

    stiffness = stiffness + layers(p.pad_stiffness, p.ballast_stiffness, p.ballast_shear_stiffness, p.subgrade_stiffness)
    damping = layers(p.pad_damping, p.ballast_damping, p.ballast_shear_damping, p.subgrade_damping)
    return TrackModel(parameters=p, x=x, sleeper_x=x[sleeper_node], sleeper_node=sleeper_node,
                      stiffness=stiffness.tocsr(), mass=mass.tocsr(), damping=damping.tocsr())


@dataclass(frozen=True)
class TrackOnBridge:
    """A track across a bridge: ``track``'s DOFs first, then the beam's (from ``bridge_start``),
    the sleepers on the deck resting on it through their ballast (``on_deck``), the others on the
    subgrade; ``stiffness``, ``mass`` and ``damping`` over all of them (the beam undamped: its
    Rayleigh damping is the run's)."""

    track: TrackModel
    beam: Beam
    bridge_start: int
    on_deck: np.ndarray
    stiffness: sp.csr_matrix
    mass: sp.csr_matrix
    damping: sp.csr_matrix

    def static_solution(self, x_load: float, force: float) -> tuple[np.ndarray, np.ndarray]:
        """The rail's nodal deflections and the beam's DOF values (m, rad) under a downward
        ``force`` (N) on the rail node at ``x_load``."""
        load = np.zeros(self.stiffness.shape[0])
        load[2 * self.track.node_at(x_load)] = -force
        u = spla.spsolve(self.stiffness.tocsc(), load)
        return u[0:2 * len(self.track.x):2], u[self.bridge_start:]

    def frequencies(self, count: int) -> np.ndarray:
        """The lowest ``count`` undamped frequencies (Hz) of the whole (a dense eigen-solve; the
        beam's constrained DOFs, massless with unit stiffness, left out)."""
        keep = np.ones(self.stiffness.shape[0], dtype=bool)
        keep[self.bridge_start + np.flatnonzero(self.beam.constrained)] = False
        k = self.stiffness[keep][:, keep].toarray()
        m = self.mass[keep][:, keep].toarray()
        values = sla.eigh(k, m, eigvals_only=True, subset_by_index=[0, count - 1])
        return np.sqrt(values) / (2.0 * np.pi)


def moving_forces_on_track(system: TrackOnBridge, x0: np.ndarray, forces: np.ndarray, speed: float, dt: float,
                           steps: int, probe_x: float, rayleigh: tuple[float, float] = (0.0, 0.0),
                           on_rail: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moving forces (N, downward; front axle positions ``x0`` at t = 0, m) at ``speed`` (m/s)
    over the track and bridge, Newmark's average acceleration (one LU of K̂ for the run): the
    deck's deflection (m) and acceleration (m/s²) at ``probe_x`` at every step. ``rayleigh``
    (α, β): α on every mass, β on the beam's own stiffness, beside the track's dampers; ``on_rail`` False puts the forces on the deck itself (the rail-on-beam
    model of today's kernels, the track then carried along unloaded), for comparison.

    A force on the rail acts through the rail element's Hermite shape row under it; off the
    track's ends it acts on nothing."""
    track, beam = system.track, system.beam
    n = system.stiffness.shape[0]
    nb = system.bridge_start
    k, m, c = system.stiffness.tocsc(), system.mass.tocsc(), system.damping.tocsc()
    # Rayleigh's α on every mass (the track's on the deck moves with it, as a deck mass that
    # includes the track's would), β on the beam's own K (not on the track's springs)
    alpha, beta = rayleigh
    c_beam = beta * band_to_sparse(beam.stiffness_band())
    c = (c + alpha * m + sp.block_diag([sp.csr_matrix((nb, nb)), c_beam])).tocsc()
    a0, a1, a2, a3, a4, a5, a6, a7 = Newmark().constants(dt)
    solve = spla.splu((k + a0 * m + a1 * c).tocsc()).solve
    h = track.x[1] - track.x[0]
    _, probe_dofs, probe_shape = beam.coupling(np.array([probe_x]))
    probe_dofs, probe_shape = nb + probe_dofs[0], probe_shape[0]

    def load(t: float) -> np.ndarray:
        f = np.zeros(n)
        x = np.asarray(x0) + speed * t
        if on_rail:
            e = np.floor((x - track.x[0]) / h).astype(int)
            inside = (e >= 0) & (e < len(track.x) - 1)
            xi = x[inside] - track.x[e[inside]]
            shape = hermite_shape(xi, np.full(len(xi), h))
            np.add.at(f, 2 * e[inside, None] + np.arange(4), -forces[inside, None] * shape)
        else:
            _, dofs, shape = beam.coupling(x)
            np.add.at(f, nb + dofs, -forces[:, None] * shape)
        return f

    u, v, a = np.zeros(n), np.zeros(n), spla.spsolve(m + sp.diags(np.where(m.diagonal() > 0.0, 0.0, 1.0)), load(0.0))
    deflection, acceleration = np.zeros(steps + 1), np.zeros(steps + 1)
    deflection[0], acceleration[0] = probe_shape @ u[probe_dofs], probe_shape @ a[probe_dofs]
    for step in range(1, steps + 1):
        rhs = load(step * dt) + m @ (a0 * u + a2 * v + a3 * a) + c @ (a1 * u + a4 * v + a5 * a)
        x = solve(rhs)
        a_new = a0 * (x - u) - a2 * v - a3 * a
        v = v + a6 * a + a7 * a_new
        u, a = x, a_new
        deflection[step], acceleration[step] = probe_shape @ u[probe_dofs], probe_shape @ a[probe_dofs]
    return np.arange(steps + 1) * dt, deflection, acceleration


def build_track_on_bridge(parameters: TrackParameters, beam: Beam, approach: float, exit_: float,
                          elements_per_bay: int = 4, zones: tuple[TrackZone, ...] = (),
                          deck_stiffness: float | None = None, deck_damping: float | None = None) -> TrackOnBridge:
    """The track from ``−approach`` to the bridge's end + ``exit_`` (m; whole sleeper bays from
    −approach), over the FE ``beam``: a sleeper on the deck (0 ≤ x ≤ L) has its ballast mass on
    the deck through a spring–damper (``deck_stiffness``/``deck_damping``, default the ballast's,
    as TTB-2D's ballast on the beam), attached at the sleeper's x by the beam's Hermite shape
    row (support-masked); the others stand on the subgrade."""
    p = parameters
    total = approach + beam.length + exit_
    bays = int(round(total / p.sleeper_spacing))
    track = build_track(p, bays * p.sleeper_spacing, elements_per_bay, -approach, zones)
    n_t, n_b = track.n_dof, beam.n_dof
    n = n_t + n_b
    n_s = len(track.sleeper_x)
    ballast = 2 * len(track.x) + n_s + np.arange(n_s)
    on_deck = (track.sleeper_x >= -1e-9) & (track.sleeper_x <= beam.length + 1e-9)
    k_deck = p.ballast_stiffness if deck_stiffness is None else deck_stiffness
    c_deck = p.ballast_damping if deck_damping is None else deck_damping
    # on the deck the subgrade's spring to the ground gives way to the deck's spring to the beam
    subgrade = zone_scales(track.sleeper_x, zones)["subgrade"]
    ground = sp.coo_matrix((-np.where(on_deck, subgrade, 0.0), (ballast, ballast)), shape=(n_t, n_t))
    _, dofs, shape = beam.coupling(track.sleeper_x[on_deck])
    shape = np.where(np.abs(shape) < 1e-12, 0.0, shape)  # round-off of a sleeper on a beam node
    # each deck spring's b vector: +1 on its ballast mass, −N on the beam DOFs under it
    pairs = [(ballast[on_deck][j], dofs[j], shape[j]) for j in range(int(on_deck.sum()))]

    def deck_springs(value: float) -> sp.coo_matrix:
        rows, cols, vals = [], [], []
        for b_dof, d, nrow in pairs:
            idx = np.concatenate([[b_dof], n_t + d])
            vec = np.concatenate([[1.0], -nrow])
            rows.append(np.repeat(idx, 5))
            cols.append(np.tile(idx, 5))
            vals.append(value * np.outer(vec, vec).ravel())
        if not rows:
            return sp.coo_matrix((n, n))
        return sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))

    def padded(matrix: sp.spmatrix) -> sp.coo_matrix:
        return sp.block_diag([matrix, sp.csr_matrix((n_b, n_b))], format="coo")

    k_beam = band_to_sparse(beam.stiffness_band())
    m_beam = band_to_sparse(beam.mass_band())
    stiffness = (padded(track.stiffness + p.subgrade_stiffness * ground) + deck_springs(k_deck)
                 + sp.block_diag([sp.csr_matrix((n_t, n_t)), k_beam]))
    damping = padded(track.damping + p.subgrade_damping * ground) + deck_springs(c_deck)
    mass = sp.block_diag([track.mass, m_beam])
    return TrackOnBridge(track=track, beam=beam, bridge_start=n_t, on_deck=on_deck, stiffness=stiffness.tocsr(),
                         mass=mass.tocsr(), damping=damping.tocsr())


def cell_frequencies(parameters: TrackParameters) -> np.ndarray:
    """The undamped frequencies (Hz) of the track's periodic cell moving in phase from sleeper to
    sleeper (wavenumber zero: the rail translates without bending, the ballast's shear idle) —
    a bay of rail on its pad, the sleeper on the ballast, the ballast on the subgrade: the
    track's resonances in its receptance, lowest first."""
    p = parameters
    m = np.diag([p.rail_mass * p.sleeper_spacing, p.sleeper_mass, p.ballast_mass])
    k = np.array([[p.pad_stiffness, -p.pad_stiffness, 0.0],
                  [-p.pad_stiffness, p.pad_stiffness + p.ballast_stiffness, -p.ballast_stiffness],
                  [0.0, -p.ballast_stiffness, p.ballast_stiffness + p.subgrade_stiffness]])
    return np.sqrt(sla.eigh(k, m, eigvals_only=True)) / (2.0 * np.pi)


def pinned_pinned_frequency(parameters: TrackParameters) -> float:
    """The rail's pinned–pinned frequency (Hz): a bending wave with its nodes at the sleepers,
    ``(π/l_s)² √(EI/m) / 2π``."""
    p = parameters
    return float((np.pi / p.sleeper_spacing) ** 2 * np.sqrt(p.rail_EI / p.rail_mass) / (2.0 * np.pi))


def foundation_modulus(parameters: TrackParameters) -> float:
    """The smeared support stiffness per length (N/m²): pad, ballast and subgrade in series, per
    sleeper spacing."""
    p = parameters
    series = 1.0 / (1.0 / p.pad_stiffness + 1.0 / p.ballast_stiffness + 1.0 / p.subgrade_stiffness)
    return series / p.sleeper_spacing


def winkler_deflection(x: np.ndarray, force: float, ei: float, modulus: float) -> np.ndarray:
    """The deflection (m, up positive) of an infinite beam on a Winkler foundation under a
    downward point ``force`` (N) at x = 0: ``−P β/(2k) e^(−β|x|)(cos β|x| + sin β|x|)``,
    ``β = (k/4EI)^(1/4)``."""
    beta = (modulus / (4.0 * ei)) ** 0.25
    r = np.abs(np.asarray(x, dtype=float))
    return -force * beta / (2.0 * modulus) * np.exp(-beta * r) * (np.cos(beta * r) + np.sin(beta * r))


__all__ = ["TrackModel", "TrackOnBridge", "TrackParameters", "TrackZone", "build_track_on_bridge", "rail_matrices", "rail_mesh", "moving_forces_on_track", "ZHAI_2004", "ZONE_FACTORS", "build_track", "cell_frequencies", "foundation_modulus",
           "pinned_pinned_frequency", "winkler_deflection"]
