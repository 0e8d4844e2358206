"""A modelled track across the bridge as one bridge model: the wheels ride the rail, the rail
rests on its pads, sleepers and ballast, and on the deck the ballast rests on the beam.

:func:`tikwrc.models.track.build_track_on_bridge` assembles the track (rail, sleepers, ballast)
and the FE beam, track DOFs first. Here those DOFs are renumbered by position along the line —
each rail node, sleeper, ballast mass and beam node where it stands, ties broken rail, sleeper,
ballast, beam — so that every spring and element couples DOFs a few places apart: the matrices
are one band, of half-bandwidth a sleeper bay's DOFs + 2 where the beam has an element to a bay
(14 with four rail elements to a bay, 10 with two); longer beam elements widen it. The kernels factorise that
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
from tikwrc.models.track import TrackOnBridge, TrackParameters, TrackZone, build_track_on_bridge, zone_scales

#: rows of a track probe (see :meth:`TrackBridge.probe_rows`)
TRACK_PROBE_ROWS = 5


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

    def layers(self) -> dict[str, np.ndarray]:
        """Per sleeper, the (stiffness N/m, damping N·s/m) of its rail pad, its ballast and the
        spring under its ballast mass — the subgrade's, or on the deck the deck spring's (the
        ballast's own values: tikwrc.models.track.build_track_on_bridge) — zones applied."""
        p = self.parameters
        scale = zone_scales(self.sleeper_x, self.zones)
        subgrade = np.stack([p.subgrade_stiffness * scale["subgrade"], p.subgrade_damping * scale["subgrade"]], axis=-1)
        deck = np.broadcast_to([p.ballast_stiffness, p.ballast_damping], subgrade.shape)
        return {"pad": np.stack([p.pad_stiffness * scale["pad"], p.pad_damping * scale["pad"]], axis=-1),
                "ballast": np.stack([p.ballast_stiffness * scale["ballast"], p.ballast_damping * scale["ballast"]], axis=-1),
                "support": np.where(self.on_deck[:, None], deck, subgrade)}

    def probe_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What a track probe at each ``x`` (m) reads, as rows of (DOFs, weights) (…, 4): the
        rail at x, then at the sleeper nearest x the rail above it, the sleeper, its ballast
        mass and what that rests on (the deck under it; nothing — the ground — off the bridge),
        :data:`TRACK_PROBE_ROWS` rows a probe; and each probe's sleeper."""
        x = np.asarray(x, dtype=float)
        sleeper = np.array([int(np.argmin(np.abs(self.sleeper_x - xi))) for xi in x], dtype=np.int64)
        dofs = np.zeros((len(x), TRACK_PROBE_ROWS, 4), dtype=np.int64)
        weights = np.zeros((len(x), TRACK_PROBE_ROWS, 4))
        _, dofs[:, 0], weights[:, 0] = self.coupling(x)
        for row, single in ((1, self.rail_dofs[self.sleeper_node[sleeper], 0]), (2, self.sleeper_dofs[sleeper]),
                            (3, self.ballast_dofs[sleeper])):
            dofs[:, row] = single[:, None]
            weights[:, row, 0] = 1.0
        deck = self.on_deck[sleeper]
        _, deck_dofs, deck_shape = self.deck_coupling(self.sleeper_x[sleeper])
        dofs[:, 4] = np.where(deck[:, None], deck_dofs, 0)
        weights[:, 4] = np.where(deck[:, None], deck_shape, 0.0)
        return dofs.reshape(-1, 4), weights.reshape(-1, 4), sleeper

    def frequencies(self, count: int) -> np.ndarray:
        """The beam's own lowest ``count`` frequencies (Hz): Rayleigh's damping is fitted to
        them, the track's layers carrying their own dampers."""
        return self.fe.frequencies(count)


def _positions(assembled: TrackOnBridge) -> tuple[np.ndarray, np.ndarray]:
    """Each DOF of the natural numbering's x (m) and kind (0 rail, 1 sleeper, 2 ballast, 3 beam)."""
    track, beam = assembled.track, assembled.beam
    n_rail, n_s = 2 * len(track.x), len(track.sleeper_x)
    x = np.concatenate([np.repeat(track.x, 2), track.sleeper_x, track.sleeper_x, np.repeat(beam.node_x, 2)])
    kind = np.concatenate([np.zeros(n_rail), np.ones(n_s), np.full(n_s, 2.0), np.full(beam.n_dof, 3.0)])
    return x, kind


def build_track_bridge(parameters: TrackParameters, beam: Beam, approach: float, exit_: float,
                       elements_per_bay: int = 4, zones: tuple[TrackZone, ...] = ()) -> TrackBridge:
    """Zhai's ballasted track from ``−approach`` to the bridge's end + ``exit_`` (m) over
    ``beam``, renumbered by position into one band (see the module docstring)."""
    assembled = build_track_on_bridge(parameters, beam, approach, exit_, elements_per_bay, zones)
    x, kind = _positions(assembled)
    order = np.lexsort((np.arange(len(x)), kind, np.round(x, 9)))
    new = np.empty(len(x), dtype=np.int64)
    new[order] = np.arange(len(x))
    permute = sp.csr_matrix((np.ones(len(x)), (new, np.arange(len(x)))), shape=(len(x), len(x)))

    def renumbered(matrix: sp.spmatrix) -> sp.csr_matrix:
        return (permute @ matrix @ permute.T).tocsr()

    k, m, c = (renumbered(a) for a in (assembled.stiffness, assembled.mass, assembled.damping))
    n_t = assembled.bridge_start
    zeros = sp.csr_matrix((n_t, n_t))
    beam_k = renumbered(sp.block_diag([zeros, band_to_sparse(beam.stiffness_band())]))
    beam_m = renumbered(sp.block_diag([zeros, band_to_sparse(beam.mass_band())]))
    pattern = (abs(k) + abs(m) + abs(c)).tocoo()
    width = int(np.max(np.abs(pattern.row - pattern.col), initial=1))
    track = assembled.track
    n_nodes, n_s = len(track.x), len(track.sleeper_x)
    return TrackBridge(
        fe=beam, parameters=parameters, zones=tuple(zones), rail_x=track.x,
        rail_dofs=new[:2 * n_nodes].reshape(n_nodes, 2), sleeper_x=track.sleeper_x, sleeper_node=track.sleeper_node,
        sleeper_dofs=new[2 * n_nodes:2 * n_nodes + n_s], ballast_dofs=new[2 * n_nodes + n_s:n_t],
        on_deck=assembled.on_deck, beam_dofs=new[n_t:],
        k_band=_lower_band(k, width), m_band=_lower_band(m, width), c_band=_lower_band(c, width),
        beam_k_band=_lower_band(beam_k, width), beam_m_band=_lower_band(beam_m, width))


__all__ = ["TRACK_PROBE_ROWS", "TrackBridge", "build_track_bridge"]
