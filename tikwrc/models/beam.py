"""Euler–Bernoulli bridge beam: Hermite cubic elements, spans, supports, modes.

Plain numpy/scipy; knows nothing of Taichi. Two DOFs per node, ``v`` (m, positive up) and
``θ`` (rad). Matrices are stored as *lower bands*: ``band[i, k] = A[i, i - k]`` for
``k = 0 … 3`` (half-bandwidth 3), the layout the Taichi kernels factorise.

A chain of simply supported spans duplicates the node at each intermediate support (one node per
span end, both with ``v = 0``, rotations independent); a continuous beam shares it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tikwrc.models.bridge import Rayleigh

BANDWIDTH = 3  # half-bandwidth of a Hermite beam with (v, θ) per node


def hermite_shape(xi: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Shape functions ``[N1, G1, N2, G2]`` (paper Eq. 3) at local coordinate ``xi`` (m).

    Returns an array of shape ``xi.shape + (4,)``; ``N·[v1, θ1, v2, θ2]`` is the deflection.
    """
    xi = np.asarray(xi, dtype=float)
    s = xi / length
    return np.stack(
        [1.0 - 3.0 * s**2 + 2.0 * s**3, xi * (1.0 - s) ** 2, 3.0 * s**2 - 2.0 * s**3, xi * (s**2 - s)],
        axis=-1,
    )


def element_stiffness(ei, length) -> np.ndarray:
    """Hermite beam element stiffness (N/m, N, N·m) for bending stiffness ``ei`` (N·m²).

    Scalars give (4, 4); arrays of elements give (n, 4, 4).
    """
    ei, l = np.asarray(ei, dtype=float), np.asarray(length, dtype=float)
    one, ll = np.ones_like(l), l * l
    rows = [[12 * one, 6 * l, -12 * one, 6 * l], [6 * l, 4 * ll, -6 * l, 2 * ll],
            [-12 * one, -6 * l, 12 * one, -6 * l], [6 * l, 2 * ll, -6 * l, 4 * ll]]
    return (ei / l**3)[..., None, None] * np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def element_mass(mass_per_length, length) -> np.ndarray:
    """Consistent mass of a Hermite beam element (kg, kg·m, kg·m²); scalars or arrays as above."""
    m, l = np.asarray(mass_per_length, dtype=float), np.asarray(length, dtype=float)
    one, ll = np.ones_like(l), l * l
    rows = [[156 * one, 22 * l, 54 * one, -13 * l], [22 * l, 4 * ll, 13 * l, -3 * ll],
            [54 * one, 13 * l, 156 * one, -22 * l], [-13 * l, -3 * ll, -22 * l, 4 * ll]]
    return (m * l / 420.0)[..., None, None] * np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def element_lumped_mass(mass_per_length, length) -> np.ndarray:
    """Diagonal (HRZ) lumped mass of a Hermite element: the consistent diagonal scaled so the
    translations carry the element's mass, ``m L/2`` each, and the rotations ``m L³/78``
    (Hinton, Rock & Zienkiewicz 1976)."""
    consistent = element_mass(mass_per_length, length)
    diagonal = np.diagonal(consistent, axis1=-2, axis2=-1)
    scale = (np.asarray(mass_per_length, dtype=float) * np.asarray(length, dtype=float)
             / (diagonal[..., 0] + diagonal[..., 2]))
    return (scale[..., None] * diagonal)[..., None] * np.eye(4)


def band_to_sparse(band: np.ndarray) -> sp.csr_matrix:
    """Symmetric sparse matrix from a lower band ``band[i, k] = A[i, i - k]``."""
    n = band.shape[0]
    diagonals = [band[:, 0]]
    offsets = [0]
    for k in range(1, min(band.shape[1], n)):
        diagonals += [band[k:, k], band[k:, k]]
        offsets += [-k, k]
    return sp.diags(diagonals, offsets, shape=(n, n), format="csr")


def band_matvec(band: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A @ x`` for the symmetric lower band ``band`` (x may have trailing batch axes)."""
    xm = x.reshape(len(x), -1)
    y = band[:, 0, None] * xm
    for k in range(1, band.shape[1]):
        y[k:] += band[k:, k, None] * xm[:-k]
        y[:-k] += band[k:, k, None] * xm[k:]
    return y.reshape(x.shape)


@dataclass(frozen=True)
class Beam:
    """A meshed bridge beam.

    Attributes (arrays are C-contiguous float64 unless noted)
    ----------------------------------------------------------
    span_lengths : (n_spans,) m
    continuous : True when one beam runs over the intermediate supports
    elem_x0 : (n_el,) m, x of each element's left node
    elem_length : (n_el,) m
    elem_dof : (n_el,) int, index of the element's first DOF (``v1``); its DOFs are ``d … d+3``
    elem_span : (n_el,) int, span of each element
    elem_ei, elem_mass : (n_el,) N·m², kg/m
    node_x : (n_nodes,) m (intermediate supports of a simply supported chain appear twice)
    constrained : (n_dof,) bool, ``v = 0`` at rigid supports, ``θ = 0`` at fixed ones
    spring : (n_dof,) elastic supports' stiffness added to K's diagonal (or None)
    """

    span_lengths: np.ndarray
    continuous: bool
    elem_x0: np.ndarray
    elem_length: np.ndarray
    elem_dof: np.ndarray
    elem_span: np.ndarray
    elem_ei: np.ndarray
    elem_mass: np.ndarray
    node_x: np.ndarray
    constrained: np.ndarray
    lumped_mass: bool = False
    #: (n_dof,) stiffness of the elastic supports on each DOF (N/m on a v, N·m/rad on a θ)
    spring: np.ndarray | None = None

    @property
    def n_dof(self) -> int:
        return 2 * len(self.node_x)

    @property
    def n_elements(self) -> int:
        return len(self.elem_x0)

    #: which bridge model this is: "fe" (this meshed beam) or "modal" (ModalBridge)
    model: ClassVar[str] = "fe"

    @property
    def fe(self) -> "Beam":
        """The FE beam under the model: itself (a modal bridge's is the beam it reduces)."""
        return self

    @property
    def length(self) -> float:
        """Total bridge length (m)."""
        return float(np.sum(self.span_lengths))

    @property
    def span_starts(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.span_lengths)[:-1]])

    @property
    def midspans(self) -> np.ndarray:
        """x of each span's midspan (m)."""
        return self.span_starts + 0.5 * self.span_lengths

    @property
    def support_x(self) -> np.ndarray:
        """x (m) of the vertical supports, rigid or elastic (each once)."""
        held = self.constrained[0::2] | ((self.spring[0::2] > 0.0) if self.spring is not None else False)
        return np.unique(self.node_x[held])

    @property
    def pinned_at_span_ends(self) -> bool:
        """True where the supports are today's default: a rigid pin at every span end, nothing
        else (no bearing springs, no fixed rotation, no support inside a span)."""
        ends = np.unique(np.concatenate([self.span_starts, [self.length]]))
        return (self.spring is None and not np.any(self.constrained[1::2])
                and len(self.support_x) == len(ends) and bool(np.allclose(self.support_x, ends)))

    @property
    def free(self) -> np.ndarray:
        """(n_dof,) 1.0 on free DOFs, 0.0 on constrained ones."""
        return np.where(self.constrained, 0.0, 1.0)

    def _assemble_band(self, local: np.ndarray) -> np.ndarray:
        band = np.zeros((self.n_dof, BANDWIDTH + 1))
        # index and value arrays of equal shape: numpy 2.4.6's add.at misreads broadcast values
        for a in range(4):
            for b in range(a + 1):
                np.add.at(band, (self.elem_dof + a, np.full(self.n_elements, a - b)), local[:, a, b])
        return band

    def stiffness_band(self) -> np.ndarray:
        """Lower band of K, elastic supports included, with the rigid ones applied (constrained
        rows/columns → identity)."""
        local = element_stiffness(self.elem_ei, self.elem_length)
        band = self._assemble_band(local)
        if self.spring is not None:
            band[:, 0] += self.spring
        return self._constrain(band, diagonal=1.0)

    def mass_band(self) -> np.ndarray:
        """Lower band of M — consistent, or HRZ-lumped with ``lumped_mass`` — with supports
        applied (constrained rows/columns → 0)."""
        element = element_lumped_mass if self.lumped_mass else element_mass
        local = element(self.elem_mass, self.elem_length)
        return self._constrain(self._assemble_band(local), diagonal=0.0)

    def _constrain(self, band: np.ndarray, diagonal: float) -> np.ndarray:
        fixed = np.flatnonzero(self.constrained)
        for i in fixed:
            band[i, :] = 0.0
            for k in range(1, BANDWIDTH + 1):
                if i + k < self.n_dof:
                    band[i + k, k] = 0.0
            band[i, 0] = diagonal
        return band

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Element index, local coordinate ξ (m) and an on-bridge mask for positions ``x`` (m).

        Off the bridge (rigid rail) the element index is -1. A position on an element boundary
        belongs to the element on its right, except at the bridge's right end.
        """
        x = np.asarray(x, dtype=float)
        on = (x >= 0.0) & (x <= self.length)
        elem, xi = self._nearest_element(x)
        return np.where(on, elem, -1), np.where(on, xi, 0.0), on

    def _nearest_element(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The element at or nearest each position ``x`` (m) and the local coordinate ξ (m)
        clipped to it."""
        elem = np.clip(np.searchsorted(self.elem_x0, x, side="right") - 1, 0, self.n_elements - 1)
        return elem, np.clip(x - self.elem_x0[elem], 0.0, self.elem_length[elem])

    def shape_at(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index and support-masked shape row ``N`` (…, 4) at positions ``x``.

        Off the bridge ``N = 0`` and the element is -1.
        """
        elem, xi, on = self.locate(x)
        e = np.maximum(elem, 0)
        n = hermite_shape(xi, self.elem_length[e])
        dofs = self.elem_dof[e][..., None] + np.arange(4)
        n = n * self.free[dofs] * on[..., None]
        return elem, n

    def coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What a point at ``x`` (m) sees of the beam: element (-1 off the bridge), the DOFs it
        couples to (…, 4) and their weights (…, 4), so that the deflection there is
        ``Σ weights · u[dofs]`` (the support-masked shape row)."""
        elem, shape = self.shape_at(x)
        dofs = self.elem_dof[np.maximum(elem, 0)][..., None] + np.arange(4)
        return elem, dofs, shape

    def shape_on(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`shape_at` for positions ``x`` (m) on the beam, ``0 ≤ x ≤ length``: the same
        element indices and shape rows, without the off-bridge masks (the quasi-static sums'
        hot loop)."""
        elem, xi = self._nearest_element(np.asarray(x, dtype=float))
        shape = hermite_shape(xi, self.elem_length[elem])
        free = self.free[self.element_dofs]
        # the support masks where an element has a fixed DOF (elsewhere × 1 changes nothing)
        fixed = (~np.all(free > 0.0, axis=1))[elem]
        shape[fixed] *= free[elem[fixed]]
        return elem, shape

    @property
    def element_dofs(self) -> np.ndarray:
        """(n_el, 4) each element's DOFs ``v1, θ1, v2, θ2``."""
        return self.elem_dof[:, None] + np.arange(4)

    def deck_coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The beam is the rail: :meth:`coupling`."""
        return self.coupling(x)

    def as_fe(self, vectors: np.ndarray) -> tuple["Beam", np.ndarray]:
        """The FE beam and ``vectors`` (DOFs, …) as its DOF values: the beam itself."""
        return self, vectors

    def fe_rayleigh(self, rayleigh: Rayleigh) -> Rayleigh:
        """The run's Rayleigh (α, β) as this beam's: themselves."""
        return rayleigh

    def influence_extent(self, displacement: np.ndarray, tolerance: float) -> tuple[float, float]:
        """x range (m) where the nodal deflections of ``displacement`` exceed ``tolerance`` of
        their peak, widened by an element (empty, hi < lo, where none does)."""
        node = np.abs(displacement[0::2])
        significant = node > tolerance * node.max(initial=0.0)
        if not np.any(significant):
            return 1.0, 0.0
        pad = self.elem_length.max()
        return float(self.node_x[significant].min() - pad), float(self.node_x[significant].max() + pad)

    def damping_band(self, rayleigh: Rayleigh) -> np.ndarray:
        """Lower band of Rayleigh's ``C = α M + β K`` (``rayleigh = (α, β)``, numbers or arrays
        over the DOFs: row i is then ``α_i M + β_i K``'s, exact where α, β are constant over each
        part of the beam that M and K couple, a span of a chain; K's unit diagonal at the
        supports included, as the kernels' fused products have it)."""
        alpha, beta = (np.reshape(r, (-1, 1)) if np.ndim(r) else r for r in rayleigh)
        return alpha * self.mass_band() + beta * self.stiffness_band()

    def frequencies(self, count: int) -> np.ndarray:
        """The ``count`` lowest natural frequencies (Hz) of the supported beam."""
        k, m = self.reduced_matrices()
        count = min(count, k.shape[0] - 1)
        if k.shape[0] <= 600:
            w2 = sla.eigh(k.toarray(), m.toarray(), eigvals_only=True)
        else:
            # a fixed starting vector: ARPACK's default is random, and the frequencies (which set
            # the Rayleigh coefficients) would then differ in the last digit from run to run
            start = np.linspace(1.0, 2.0, k.shape[0])
            w2 = spla.eigsh(k.tocsc(), k=count, M=m.tocsc(), sigma=0.0, which="LM", v0=start,
                            return_eigenvectors=False)
        return np.sqrt(np.sort(np.abs(w2))[:count]) / (2.0 * np.pi)

    def reduced_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """K and M restricted to the free DOFs (sparse)."""
        free = np.flatnonzero(~self.constrained)
        k = band_to_sparse(self.stiffness_band())[free][:, free]
        m = band_to_sparse(self.mass_band())[free][:, free]
        return k.tocsr(), m.tocsr()


def rayleigh_coefficients(damping_ratio: float, f1: float, f2: float) -> tuple[float, float]:
    """``C = α M + β K`` with ratio ``damping_ratio`` at frequencies ``f1``, ``f2`` (Hz)."""
    if damping_ratio == 0.0:
        return 0.0, 0.0
    w1, w2 = 2.0 * np.pi * f1, 2.0 * np.pi * f2
    if abs(w2 - w1) <= 1e-9 * w1:
        # one frequency: split the ratio equally between the mass and stiffness terms
        return damping_ratio * w1, damping_ratio / w1
    alpha = 2.0 * damping_ratio * w1 * w2 / (w1 + w2)
    beta = 2.0 * damping_ratio / (w1 + w2)
    return alpha, beta


@dataclass(frozen=True)
class Support:
    """A bearing at ``x`` (m): its vertical stiffness (N/m; ``inf`` rigid) and rotational
    stiffness (N·m/rad; 0 a pin, ``inf`` a fixed end)."""

    x: float
    vertical: float = math.inf
    rotational: float = 0.0


@dataclass(frozen=True)
class Sections:
    """Bending stiffness EI (N·m²) and mass per length (kg/m) along the bridge, piecewise linear
    in ``x`` (m, non-decreasing: a repeated x is a step); None keeps the spans' own. Each
    element takes the values at its midpoint."""

    x: tuple[float, ...]
    ei: tuple[float, ...] | None = None
    mass_per_length: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Damage:
    """A stiffness factor on the elements whose midpoints lie in ``[start, end]`` (m): a
    cracked or damaged zone (``factor`` < 1) or a stiffened one."""

    start: float
    end: float
    factor: float


class BeamError(ValueError):
    """Supports or sections that give no beam: a mechanism, a support off the bridge, a damage
    zone without an element (``part``: "supports" or "damage", the input at fault)."""

    def __init__(self, message: str, part: str = "supports"):
        super().__init__(message)
        self.part = part


def _segments(start: float, length: float, elements: int, breaks: np.ndarray) -> list[tuple[float, float, int]]:
    """A span cut at ``breaks`` (m, inside it) into segments ``(x0, length, elements)``, the
    elements shared out in proportion to length (one at least)."""
    edges = np.concatenate([[start], np.sort(breaks), [start + length]])
    return [(float(a), float(b - a), max(1, int(round(elements * (b - a) / length)))) for a, b in zip(edges, edges[1:])]


def build_beam(
    span_lengths: Sequence[float] | np.ndarray,
    elastic_modulus: Sequence[float] | np.ndarray,
    second_moment: Sequence[float] | np.ndarray,
    mass_per_length: Sequence[float] | np.ndarray,
    elements_per_span: int | Sequence[int],
    continuous: bool = False,
    lumped_mass: bool = False,
    supports: Sequence[Support] | None = None,
    sections: Sections | None = None,
    damage: Sequence[Damage] = (),
) -> Beam:
    """Mesh a bridge of one or more spans (properties per span; scalars broadcast); HRZ-lumped
    mass with ``lumped_mass``, consistent otherwise.

    ``supports`` (default: a rigid pin at every span end) may stand anywhere on the bridge: a
    node is placed at each one inside a span, the span's elements shared out around it. Where
    two spans of a chain meet, a support holds both span ends. ``sections`` and ``damage`` then
    set the elements' EI and mass. Raises :class:`BeamError` for supports that leave the beam a
    mechanism or stand off it.
    """
    spans = np.atleast_1d(np.asarray(span_lengths, dtype=float))
    n_spans = len(spans)
    e_mod = np.broadcast_to(np.asarray(elastic_modulus, dtype=float), (n_spans,))
    inertia = np.broadcast_to(np.asarray(second_moment, dtype=float), (n_spans,))
    mass = np.broadcast_to(np.asarray(mass_per_length, dtype=float), (n_spans,))
    n_el = np.broadcast_to(np.asarray(elements_per_span, dtype=int), (n_spans,))
    total = float(np.sum(spans))
    tolerance = 1e-9 * max(total, 1.0)
    starts = np.concatenate([[0.0], np.cumsum(spans)[:-1]])
    if supports is None:
        supports = [Support(float(x)) for x in np.unique(np.concatenate([starts, [total]]))]
    for support in supports:
        if not -tolerance <= support.x <= total + tolerance:
            raise BeamError(f"a support at x = {support.x:g} m is off the bridge (0 … {total:g} m)")

    elem_x0, elem_len, elem_dof, elem_span, node_x = [], [], [], [], []
    node = 0
    for s in range(n_spans):
        inside = np.array([p.x for p in supports if starts[s] + tolerance < p.x < starts[s] + spans[s] - tolerance])
        first_node = node if (s == 0 or not continuous) else node - 1
        if s == 0 or not continuous:
            node_x.append(float(starts[s]))
            node += 1
        current = first_node
        for x0, length, count in _segments(float(starts[s]), float(spans[s]), int(n_el[s]), np.unique(inside)):
            l = length / count
            for j in range(count):
                elem_x0.append(x0 + j * l)
                elem_len.append(l)
                elem_dof.append(2 * current)
                elem_span.append(s)
                node_x.append(x0 + (j + 1) * l if j + 1 < count else x0 + length)
                current = node
                node += 1
    nodes = np.asarray(node_x, dtype=float)
    n_dof = 2 * node
    constrained = np.zeros(n_dof, dtype=bool)
    spring = np.zeros(n_dof)
    for support in supports:
        for k in np.flatnonzero(np.abs(nodes - support.x) <= tolerance):
            for dof, stiffness in ((2 * k, support.vertical), (2 * k + 1, support.rotational)):
                if math.isinf(stiffness):
                    constrained[dof] = True
                else:
                    spring[dof] += stiffness
    elem_span_arr = np.asarray(elem_span, dtype=np.int64)
    elem_x0_arr, elem_len_arr = np.asarray(elem_x0, dtype=float), np.asarray(elem_len, dtype=float)
    elem_ei = (e_mod * inertia)[elem_span_arr].copy()
    elem_mass = mass[elem_span_arr].copy()
    middle = elem_x0_arr + 0.5 * elem_len_arr
    if sections is not None:
        if sections.ei is not None:
            elem_ei = np.interp(middle, sections.x, sections.ei)
        if sections.mass_per_length is not None:
            elem_mass = np.interp(middle, sections.x, sections.mass_per_length)
    for zone in damage:
        hit = (middle >= zone.start) & (middle <= zone.end)
        if not np.any(hit):
            raise BeamError(f"no element's midpoint lies in the zone {zone.start:g} … {zone.end:g} m; widen it or "
                            f"refine the mesh", part="damage")
        elem_ei[hit] *= zone.factor
    beam = Beam(
        span_lengths=np.ascontiguousarray(spans),
        continuous=bool(continuous),
        elem_x0=elem_x0_arr,
        elem_length=elem_len_arr,
        elem_dof=np.asarray(elem_dof, dtype=np.int64),
        elem_span=elem_span_arr,
        elem_ei=elem_ei,
        elem_mass=elem_mass,
        node_x=nodes,
        constrained=constrained,
        lumped_mass=bool(lumped_mass),
        spring=spring if np.any(spring) else None,
    )
    _refuse_mechanism(beam)
    return beam


def _refuse_mechanism(beam: Beam) -> None:
    """A beam its supports do not hold is refused: each connected part (a chain's span, or the
    whole continuous beam) has two rigid-body motions, which need a vertical restraint and a
    second one — another vertical at another node, or a rotational one."""
    held = beam.constrained | ((beam.spring if beam.spring is not None else 0.0) > 0.0)
    parts = [np.arange(beam.n_elements)] if beam.continuous else \
        [np.flatnonzero(beam.elem_span == s) for s in range(len(beam.span_lengths))]
    for s, elements in enumerate(parts):
        dofs = np.unique((beam.elem_dof[elements][:, None] + np.arange(4)).ravel())
        vertical = np.count_nonzero(held[dofs[dofs % 2 == 0]])
        rotational = np.count_nonzero(held[dofs[dofs % 2 == 1]])
        if vertical == 0 or vertical + rotational < 2:
            where = "the beam" if beam.continuous else f"span {s + 1}"
            raise BeamError(f"the supports leave {where} free to move (a mechanism): it needs a vertical support "
                            f"and a second one, or a fixed or elastic rotation")
