"""A modelled track across the bridge as one bridge model: the wheels ride the rail, the rail
rests on its pads, sleepers and ballast, and on the deck the ballast rests on the beam (or, on
slab track, the rail's pads rest on the deck itself and on rigid ground off it).

:func:`tikwrc.models.track.build_track_on_bridge` assembles the track (rail, sleepers, ballast)
and the FE beam, track DOFs first. Here those DOFs are renumbered by position along the line —
each rail node, sleeper, ballast mass and beam node where it stands, ties broken rail, sleeper,
ballast, beam — so that every spring and element couples DOFs a few places apart: the matrices
are one band, of half-bandwidth a sleeper bay's DOFs + 1 where the beam has an element to a bay
(13 with four rail elements to a bay, 9 with two; 11 and 7 on slab track, which has no sleepers
or ballast); longer beam elements widen it. The kernels factorise that
band as they do a beam's (tikwrc.kernels.band), and the wheels' contact springs act on the rail
element under them, anywhere on the track; beyond its ends the rail is rigid, as without a track.

The bridge's Rayleigh damping acts on the beam's own mass and stiffness (``α M_beam + β K_beam``);
the track's layers damp through their own dampers. The deck's mass is the beam's own: give the
bridge's mass per length without the track, which the model adds (rail, sleepers, ballast).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.sparse as sp

from tikwrc.models.beam import Beam, band_to_sparse, hermite_shape
from tikwrc.models.bridge import OnBeam, Rayleigh
from tikwrc.models.track import TrackParameters, TrackZone, build_track_on_bridge, rail_matrices, rail_mesh, zone_scales

#: a deck weight below this is round-off of a point on a beam node (its element's far node
#: weighed by 1e-17 would widen the band by a node)
ROUND_OFF_WEIGHT = 1e-12


@dataclass(frozen=True)
class TrackProbes:
    """Probes on a modelled track (:meth:`TrackBridge.probes`): at each ``x`` (m), ``rows``
    rows of (DOFs, weights) (``dofs``, ``weights``: (n · rows, 4)) whose displacement and
    velocity the kernels record; which rows are reported as displacements (name, row), and the
    spring–dampers between rows (name, row above, row below) with their (stiffness, damping)
    per probe in ``layers`` (n, 2); ``sleeper_x``: the sleeper (fastening) each probe reads."""

    x: np.ndarray
    sleeper_x: np.ndarray
    dofs: np.ndarray
    weights: np.ndarray
    rows: int
    displacements: tuple[tuple[str, int], ...]
    springs: tuple[tuple[str, int, int], ...]
    layers: dict[str, np.ndarray]

    @property
    def n_rows(self) -> int:
        return len(self.dofs)

    @property
    def quantities(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.displacements) + tuple(name for name, _, _ in self.springs)

    def response(self, displacement: np.ndarray, velocity: np.ndarray) -> dict[str, np.ndarray]:
        """Each of :attr:`quantities` (n_t, n_probes) from the rows' recorded ``displacement``
        and ``velocity`` (n_t, n · rows): a spring–damper between rows a (above) and b carries
        ``−k (u_a − u_b) − c (v_a − v_b)``, compression positive."""
        u = np.asarray(displacement).reshape(len(displacement), -1, self.rows)
        v = np.asarray(velocity).reshape(len(velocity), -1, self.rows)
        out = {name: u[..., row] for name, row in self.displacements}
        for name, above, below in self.springs:
            k, c = self.layers[name][:, 0], self.layers[name][:, 1]
            out[name] = -k * (u[..., above] - u[..., below]) - c * (v[..., above] - v[..., below])
        return out


def _lower_band(matrix: sp.spmatrix, width: int) -> np.ndarray:
    """``band[i, k] = A[i, i − k]`` (k = 0 … width) of a symmetric sparse matrix."""
    coo = sp.tril(matrix, format="coo")
    band = np.zeros((matrix.shape[0], width + 1))
    np.add.at(band, (coo.row, coo.row - coo.col), coo.data)
    return band


@dataclass(frozen=True)
class TrackBridge(OnBeam):
    """The track over the bridge ``fe`` in one numbering (see the module docstring).

    ``rail_x`` (m) the rail's nodes, ``rail_dofs`` (nodes, 2) their deflection and slope DOFs;
    ``sleeper_x`` (m), ``sleeper_node`` (the rail node on it), ``sleeper_dofs``, ``ballast_dofs``
    per sleeper, ``on_deck`` where the ballast rests on the beam; ``beam_dofs`` (fe.n_dof,)
    where each of the beam's DOFs went; the lower bands of K (supports applied as the beam's:
    identity), M (zero there), the track's dampers, and the beam's own K and M (Rayleigh's)."""

    fe: Beam
    parameters: TrackParameters
    zones: tuple[TrackZone, ...]
    #: "ballasted" or "slab" (no sleepers, no ballast: ``sleeper_*`` are the fastenings)
    track_model: str
    rail_x: np.ndarray
    rail_dofs: np.ndarray
    sleeper_x: np.ndarray
    sleeper_node: np.ndarray
    sleeper_dofs: np.ndarray
    ballast_dofs: np.ndarray
    on_deck: np.ndarray
    beam_dofs: np.ndarray
    k_band: np.ndarray
    m_band: np.ndarray
    c_band: np.ndarray
    beam_k_band: np.ndarray
    beam_m_band: np.ndarray
    #: the bridge model (tikwrc.models.bridge.Bridge.model): the kernels compile the wide band
    model: ClassVar[str] = "track"

    @property
    def n_dof(self) -> int:
        return self.k_band.shape[0]

    @property
    def half_bandwidth(self) -> int:
        return self.k_band.shape[1] - 1

    # the elements the wheels ride are the rail's
    @property
    def n_elements(self) -> int:
        return len(self.rail_x) - 1

    @property
    def elem_x0(self) -> np.ndarray:
        return self.rail_x[:-1]

    @property
    def elem_length(self) -> np.ndarray:
        return np.diff(self.rail_x)

    @property
    def element_dofs(self) -> np.ndarray:
        """(n_el, 4) each rail element's ``v1, θ1, v2, θ2`` (not contiguous)."""
        return np.concatenate([self.rail_dofs[:-1], self.rail_dofs[1:]], axis=1)

    @property
    def elem_dof(self) -> np.ndarray:
        return self.element_dofs[:, 0]

    @property
    def constrained(self) -> np.ndarray:
        held = np.zeros(self.n_dof, dtype=bool)
        held[self.beam_dofs[self.fe.constrained]] = True
        return held

    @property
    def free(self) -> np.ndarray:
        return np.where(self.constrained, 0.0, 1.0)

    def stiffness_band(self) -> np.ndarray:
        return self.k_band.copy()

    def mass_band(self) -> np.ndarray:
        return self.m_band.copy()

    def damping_band(self, rayleigh: Rayleigh) -> np.ndarray:
        """The track's dampers plus Rayleigh's ``α M_beam + β K_beam`` (α, β numbers, or arrays
        over this model's DOFs: row i is then ``α_i M_beam + β_i K_beam``'s)."""
        alpha, beta = (np.reshape(r, (-1, 1)) if np.ndim(r) else r for r in rayleigh)
        return self.c_band + alpha * self.beam_m_band + beta * self.beam_k_band

    def rayleigh_from_beam(self, rayleigh: Rayleigh) -> Rayleigh:
        """The beam's Rayleigh (α, β) — numbers, or arrays over its DOFs — over this model's
        DOFs (arrays zero on the track's, whose rows of the beam's K and M are empty)."""
        out = []
        for r in rayleigh:
            if np.ndim(r) == 0:
                out.append(r)
            else:
                spread = np.zeros(self.n_dof)
                spread[self.beam_dofs] = r
                out.append(spread)
        return out[0], out[1]

    def fe_rayleigh(self, rayleigh: Rayleigh) -> Rayleigh:
        """This model's Rayleigh (α, β) as the beam's: arrays restricted to its DOFs."""
        alpha, beta = (r if np.ndim(r) == 0 else np.asarray(r)[self.beam_dofs] for r in rayleigh)
        return alpha, beta

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rail element, local coordinate ξ (m) and an on-track mask of positions ``x`` (m);
        element -1 beyond the track's ends (rigid rail)."""
        x = np.asarray(x, dtype=float)
        on = (x >= self.rail_x[0]) & (x <= self.rail_x[-1])
        elem = np.clip(np.searchsorted(self.rail_x, x, side="right") - 1, 0, self.n_elements - 1)
        xi = np.clip(x - self.rail_x[elem], 0.0, self.rail_x[elem + 1] - self.rail_x[elem])
        return np.where(on, elem, -1), np.where(on, xi, 0.0), on

    def coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rail's element, DOFs and Hermite weights at ``x`` (m): what a wheel rides."""
        elem, xi, on = self.locate(x)
        e = np.maximum(elem, 0)
        shape = hermite_shape(xi, self.rail_x[e + 1] - self.rail_x[e]) * on[..., None]
        return elem, self.element_dofs[e], shape

    def deck_coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The beam's element, DOFs (in this numbering) and weights at ``x``: what a bridge
        probe measures."""
        elem, dofs, shape = self.fe.coupling(x)
        return elem, self.beam_dofs[dofs], shape

    def as_fe(self, vectors: np.ndarray) -> tuple[Beam, np.ndarray]:
        """The FE beam and ``vectors`` (this model's DOFs, …) restricted to its DOFs."""
        return self.fe, vectors[self.beam_dofs]

    def probes(self, x: np.ndarray) -> TrackProbes:
        """The :class:`TrackProbes` at each ``x`` (m): the rail at x, then at the sleeper (or
        fastening) nearest x the rail above it and what is below — on ballasted track the
        sleeper, its ballast mass and what that rests on (the deck under it; the ground off the
        bridge, a row of no DOFs), on slab track the deck or the ground — with each spring's
        stiffness and damping there (zones applied; a deck spring is the ballast's, as
        tikwrc.models.track.build_track_on_bridge has it)."""
        p = self.parameters
        x = np.asarray(x, dtype=float)
        at = np.array([int(np.argmin(np.abs(self.sleeper_x - xi))) for xi in x], dtype=np.int64)
        scale = {name: values[at] for name, values in zone_scales(self.sleeper_x, self.zones).items()}
        deck = self.on_deck[at]
        _, deck_dofs, deck_shape = self.deck_coupling(self.sleeper_x[at])
        rows = [self.coupling(x)[1:], self._single(self.rail_dofs[self.sleeper_node[at], 0])]
        layers = {"pad_force": np.stack([p.pad_stiffness * scale["pad"], p.pad_damping * scale["pad"]], axis=-1)}
        displacements: tuple[tuple[str, int], ...] = (("rail_displacement", 0),)
        springs: tuple[tuple[str, int, int], ...] = (("pad_force", 1, 2),)
        if self.track_model == "ballasted":
            rows += [self._single(self.sleeper_dofs[at]), self._single(self.ballast_dofs[at])]
            displacements += (("sleeper_displacement", 2), ("ballast_displacement", 3))
            springs += (("ballast_force", 2, 3), ("support_force", 3, 4))
            layers["ballast_force"] = np.stack([p.ballast_stiffness * scale["ballast"],
                                                p.ballast_damping * scale["ballast"]], axis=-1)
            subgrade = np.stack([p.subgrade_stiffness * scale["subgrade"], p.subgrade_damping * scale["subgrade"]],
                                axis=-1)
            layers["support_force"] = np.where(deck[:, None], [p.ballast_stiffness, p.ballast_damping], subgrade)
        rows.append((np.where(deck[:, None], deck_dofs, 0), np.where(deck[:, None], deck_shape, 0.0)))
        dofs = np.stack([r[0] for r in rows], axis=1).reshape(-1, 4)
        weights = np.stack([r[1] for r in rows], axis=1).reshape(-1, 4)
        return TrackProbes(x=x, sleeper_x=self.sleeper_x[at], dofs=dofs, weights=weights, rows=len(rows),
                           displacements=displacements, springs=springs, layers=layers)

    @staticmethod
    def _single(dofs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Probe rows that read one DOF each."""
        weights = np.zeros((len(dofs), 4))
        weights[:, 0] = 1.0
        return np.repeat(np.asarray(dofs)[:, None], 4, axis=1), weights

    def frequencies(self, count: int) -> np.ndarray:
        """The beam's own lowest ``count`` frequencies (Hz): Rayleigh's damping is fitted to
        them, the track's layers carrying their own dampers."""
        return self.fe.frequencies(count)


@dataclass(frozen=True)
class _Natural:
    """A track over a beam in its natural numbering (track DOFs, then the beam's from
    ``bridge_start``): matrices, each DOF's x and kind (0 rail, 1 sleeper, 2 ballast, 3 beam),
    the rail's nodes, the fastenings (sleepers) and their rail nodes, which are on the deck."""

    stiffness: sp.spmatrix
    mass: sp.spmatrix
    damping: sp.spmatrix
    x: np.ndarray
    kind: np.ndarray
    bridge_start: int
    rail_x: np.ndarray
    sleeper_x: np.ndarray
    sleeper_node: np.ndarray
    on_deck: np.ndarray


def _ballasted(p: TrackParameters, beam: Beam, approach: float, exit_: float, elements_per_bay: int,
               zones: tuple[TrackZone, ...]) -> _Natural:
    assembled = build_track_on_bridge(p, beam, approach, exit_, elements_per_bay, zones)
    track = assembled.track
    n_rail, n_s = 2 * len(track.x), len(track.sleeper_x)
    x = np.concatenate([np.repeat(track.x, 2), track.sleeper_x, track.sleeper_x, np.repeat(beam.node_x, 2)])
    kind = np.concatenate([np.zeros(n_rail), np.ones(n_s), np.full(n_s, 2.0), np.full(beam.n_dof, 3.0)])
    return _Natural(assembled.stiffness, assembled.mass, assembled.damping, x, kind, assembled.bridge_start,
                    track.x, track.sleeper_x, track.sleeper_node, assembled.on_deck)


def _slab(p: TrackParameters, beam: Beam, approach: float, exit_: float, elements_per_bay: int,
          zones: tuple[TrackZone, ...]) -> _Natural:
    """The rail on its pads (fastenings every ``sleeper_spacing``) straight on the deck, or on
    rigid ground off it: direct fastening, no sleepers or ballast."""
    bays = int(round((approach + beam.length + exit_) / p.sleeper_spacing))
    rail_x, node, h = rail_mesh(p, bays * p.sleeper_spacing, elements_per_bay, -approach)
    n_t, n = 2 * len(rail_x), 2 * len(rail_x) + beam.n_dof
    rail_k, rail_m = rail_matrices(p, len(rail_x) - 1, h, n)
    fastening_x = rail_x[node]
    on_deck = (fastening_x >= -1e-9) & (fastening_x <= beam.length + 1e-9)
    scale = zone_scales(fastening_x, zones)["pad"]
    # each pad's b vector: +1 on the rail's deflection, −N on the deck under it (nothing off the deck)
    _, deck_dofs, deck_shape = beam.coupling(fastening_x)
    deck_shape = np.where(np.abs(deck_shape) < ROUND_OFF_WEIGHT, 0.0, deck_shape)
    index = np.concatenate([2 * node[:, None], n_t + deck_dofs], axis=1)
    vector = np.concatenate([np.ones((len(node), 1)), -deck_shape * on_deck[:, None]], axis=1)
    outer = vector[:, :, None] * vector[:, None, :]
    pad_rows, pad_cols = np.repeat(index, 5, axis=1).ravel(), np.tile(index, (1, 5)).ravel()

    def pads(value: float) -> sp.coo_matrix:
        return sp.coo_matrix((((value * scale)[:, None, None] * outer).ravel(), (pad_rows, pad_cols)), shape=(n, n))

    beam_k = sp.block_diag([sp.csr_matrix((n_t, n_t)), band_to_sparse(beam.stiffness_band())])
    beam_m = sp.block_diag([sp.csr_matrix((n_t, n_t)), band_to_sparse(beam.mass_band())])
    stiffness = rail_k + pads(p.pad_stiffness) + beam_k
    mass = rail_m + beam_m
    x = np.concatenate([np.repeat(rail_x, 2), np.repeat(beam.node_x, 2)])
    kind = np.concatenate([np.zeros(n_t), np.full(beam.n_dof, 3.0)])
    return _Natural(stiffness.tocsr(), mass.tocsr(), pads(p.pad_damping).tocsr(), x, kind, n_t, rail_x,
                    fastening_x, node, on_deck)


#: the track models' natural assemblies, by ``[track] model``
TRACK_ASSEMBLIES = {"ballasted": _ballasted, "slab": _slab}


def build_track_bridge(parameters: TrackParameters, beam: Beam, approach: float, exit_: float,
                       elements_per_bay: int = 4, zones: tuple[TrackZone, ...] = (),
                       model: str = "ballasted") -> TrackBridge:
    """The ``model`` track ("ballasted": Zhai's; "slab": the rail's pads on the deck) from
    ``−approach`` to the bridge's end + ``exit_`` (m) over ``beam``, renumbered by position into
    one band (see the module docstring)."""
    natural = TRACK_ASSEMBLIES[model](parameters, beam, approach, exit_, elements_per_bay, zones)
    x, kind = natural.x, natural.kind
    order = np.lexsort((np.arange(len(x)), kind, np.round(x, 9)))
    new = np.empty(len(x), dtype=np.int64)
    new[order] = np.arange(len(x))
    permute = sp.csr_matrix((np.ones(len(x)), (new, np.arange(len(x)))), shape=(len(x), len(x)))

    def renumbered(matrix: sp.spmatrix) -> sp.csr_matrix:
        return (permute @ matrix @ permute.T).tocsr()

    k, m, c = (renumbered(a) for a in (natural.stiffness, natural.mass, natural.damping))
    n_t = natural.bridge_start
    zeros = sp.csr_matrix((n_t, n_t))
    beam_k = renumbered(sp.block_diag([zeros, band_to_sparse(beam.stiffness_band())]))
    beam_m = renumbered(sp.block_diag([zeros, band_to_sparse(beam.mass_band())]))
    pattern = (abs(k) + abs(m) + abs(c)).tocsr()
    pattern.eliminate_zeros()  # a point at a node weighs the element's far node by an explicit 0
    pattern = pattern.tocoo()
    width = int(np.max(np.abs(pattern.row - pattern.col), initial=1))
    n_nodes = len(natural.rail_x)
    n_s = int(np.sum(kind == 1))
    return TrackBridge(
        fe=beam, parameters=parameters, zones=tuple(zones), track_model=model, rail_x=natural.rail_x,
        rail_dofs=new[:2 * n_nodes].reshape(n_nodes, 2), sleeper_x=natural.sleeper_x,
        sleeper_node=natural.sleeper_node, sleeper_dofs=new[2 * n_nodes:2 * n_nodes + n_s],
        ballast_dofs=new[2 * n_nodes + n_s:n_t], on_deck=natural.on_deck, beam_dofs=new[n_t:],
        k_band=_lower_band(k, width), m_band=_lower_band(m, width), c_band=_lower_band(c, width),
        beam_k_band=_lower_band(beam_k, width), beam_m_band=_lower_band(beam_m, width))


__all__ = ["TRACK_ASSEMBLIES", "TrackBridge", "TrackProbes", "build_track_bridge"]
