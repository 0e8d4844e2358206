"""The modal bridge: the FE beam reduced to its lowest modes (plain numpy/scipy).

The bridge's displacement is ``w(x, t) = Σ_j φ_j(x) q_j(t)`` over N mass-normalised modes of the
FE beam (``Φᵀ M Φ = I``, ``Φᵀ K Φ = diag ω²``), so the bridge's equations decouple into
``q̈_j + 2 ζ_j ω_j q̇_j + ω_j² q_j = φ_j(x_w)·(forces at the wheels)``. A wheel at ``x`` couples
to every mode through ``φ_j(x)``, the Hermite interpolation of mode j's nodal values on the
element under it (the FE beam's own shape functions, so the modal bridge with all modes is the
FE bridge). Damping: one ratio per mode, by default the ratios the FE bridge's Rayleigh damping
gives each mode (``ζ_j = α/2ω_j + β ω_j/2``, which makes the modal bridge the FE bridge's
exact truncation), or the ratios given.

:class:`ModalBridge` answers the same questions as :class:`~tikwrc.models.beam.Beam` (DOFs, bands,
coupling at a point, geometry), so the coupled system, the statics, the direct reference and the
kernels take either.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, TypeGuard

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from tikwrc.base.errors import TikwrcError
from tikwrc.base.threads import pinned
from tikwrc.models import standards
from tikwrc.models.beam import BANDWIDTH, Beam, band_to_sparse
from tikwrc.models.bridge import Bridge, OnBeam, Rayleigh

#: the reduced FE size up to which the modes come from a dense solve
DENSE_LIMIT = 1200
#: relative tolerance of "a mode up to f Hz": two eigen-solves of one beam (dense and ARPACK,
#: or another BLAS) agree to ~1e-8, so a cutoff derived from a frequency (EN 1990's f3) must
#: not drop that same frequency found 1e-8 higher by another solve
FREQUENCY_TOLERANCE = 1e-6


class ModalError(TikwrcError, ValueError):
    """The requested modes cannot be had from this FE beam."""


@dataclass(frozen=True)
class ModalBridge(OnBeam):
    """The FE beam ``fe`` reduced to modes ``shapes`` (fe.n_dof, N; mass-normalised, zero at
    the supports) of circular frequencies ``omega`` (rad/s) and damping ratios ``damping_ratios``."""

    fe: Beam
    shapes: np.ndarray
    omega: np.ndarray
    damping_ratios: np.ndarray
    #: which bridge model this is (see Beam.model)
    model: ClassVar[str] = "modal"

    @property
    def n_dof(self) -> int:
        return len(self.omega)

    @property
    def n_modes(self) -> int:
        return len(self.omega)

    # the geometry is the FE beam's (spans and length: OnBeam's)
    @property
    def continuous(self) -> bool:
        return self.fe.continuous

    @property
    def elem_x0(self) -> np.ndarray:
        return self.fe.elem_x0

    @property
    def elem_length(self) -> np.ndarray:
        return self.fe.elem_length

    @property
    def elem_dof(self) -> np.ndarray:
        """The FE element's first DOF (rows of ``shapes``), which the kernels interpolate."""
        return self.fe.elem_dof

    @property
    def n_elements(self) -> int:
        return self.fe.n_elements

    @property
    def node_x(self) -> np.ndarray:
        return self.fe.node_x

    @property
    def lumped_mass(self) -> bool:
        return False

    @property
    def constrained(self) -> np.ndarray:
        """No modal coordinate is constrained (the modes satisfy the supports)."""
        return np.zeros(self.n_dof, dtype=bool)

    @property
    def free(self) -> np.ndarray:
        return np.ones(self.n_dof)

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.fe.locate(x)

    def _diagonal_band(self, diagonal: np.ndarray) -> np.ndarray:
        band = np.zeros((self.n_dof, BANDWIDTH + 1))
        band[:, 0] = diagonal
        return band

    def stiffness_band(self) -> np.ndarray:
        """``diag ω²`` (N/m per unit modal mass) in the lower-band layout."""
        return self._diagonal_band(self.omega ** 2)

    def mass_band(self) -> np.ndarray:
        """The identity (mass-normalised modes) in the lower-band layout."""
        return self._diagonal_band(np.ones(self.n_dof))

    def damping_band(self, rayleigh: Rayleigh | None = None) -> np.ndarray:
        """``diag 2 ζ_j ω_j``; the modal ratios already hold the damping (``rayleigh`` unused)."""
        return self._diagonal_band(2.0 * self.damping_ratios * self.omega)

    def coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Element (-1 off the bridge), the modes (…, N) and ``φ_j(x)`` (…, N) at ``x`` (m)."""
        elem, dofs, shape = self.fe.coupling(x)
        weights = np.einsum("...k,...kj->...j", shape, self.shapes[dofs])
        modes = np.broadcast_to(np.arange(self.n_dof), weights.shape)
        return elem, modes, weights

    @property
    def element_dofs(self) -> np.ndarray:
        """The FE elements' DOFs (rows of ``shapes``), which the kernels interpolate."""
        return self.fe.element_dofs

    def deck_coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The beam is the rail: :meth:`coupling`."""
        return self.coupling(x)

    def shape_values(self, x: np.ndarray) -> np.ndarray:
        """``φ_j(x)`` (…, N): the mode shapes at positions ``x`` (m), zero off the bridge."""
        return self.coupling(x)[2]

    def as_fe(self, vectors: np.ndarray) -> tuple[Beam, np.ndarray]:
        """The FE beam and modal ``vectors`` (modes, …) as its nodal values ``Φ vectors``."""
        return self.fe, self.shapes @ vectors

    def fe_rayleigh(self, rayleigh: Rayleigh) -> Rayleigh:
        """The run's Rayleigh (α, β): the FE beam's already (numbers, or arrays over its DOFs)."""
        return rayleigh

    def frequencies(self, count: int) -> np.ndarray:
        """The ``count`` lowest natural frequencies (Hz)."""
        return self.omega[:count] / (2.0 * np.pi)


@pinned
def fe_modes(beam: Beam, count: int | None = None, max_frequency: float | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """The lowest modes of the FE beam: ``(omega (rad/s), shapes (n_dof, N))``, mass-normalised,
    zero at the supports, each signed so that its largest nodal deflection is positive. Either
    the first ``count`` modes or all those up to ``max_frequency`` (Hz)."""
    k, m = beam.reduced_matrices()
    n = k.shape[0]
    limit = None if max_frequency is None else (2.0 * np.pi * max_frequency * (1.0 + FREQUENCY_TOLERANCE)) ** 2
    if count is not None and count > n:
        raise ModalError(f"{count} modes asked of a beam with {n} free DOFs; refine the mesh "
                         f"(bridge.elements_per_span)")
    if n <= DENSE_LIMIT:
        if count is not None:
            w2, vectors = sla.eigh(k.toarray(), m.toarray(), subset_by_index=(0, count - 1))
        else:
            w2, vectors = sla.eigh(k.toarray(), m.toarray(), subset_by_value=(-np.inf, limit))
    else:
        start = np.linspace(1.0, 2.0, n)  # fixed: ARPACK's default start is random
        want = count if count is not None else 8
        while True:
            w2, vectors = spla.eigsh(k.tocsc(), k=min(want, n - 1), M=m.tocsc(), sigma=0.0, which="LM", v0=start)
            order = np.argsort(w2)
            w2, vectors = w2[order], vectors[:, order]
            if count is not None or w2[-1] > limit or want >= n - 1:
                break
            want *= 2
        if count is None:
            keep = w2 <= limit
            w2, vectors = w2[keep], vectors[:, keep]
    if len(w2) == 0:
        raise ModalError(f"the bridge has no mode below {max_frequency:g} Hz (its first is "
                         f"{beam.frequencies(1)[0]:g} Hz)")
    free = np.flatnonzero(~beam.constrained)
    shapes = np.zeros((beam.n_dof, len(w2)))
    shapes[free] = vectors
    mass = m.toarray() if n <= DENSE_LIMIT else m
    for j in range(len(w2)):
        norm = np.sqrt(float(vectors[:, j] @ (mass @ vectors[:, j])))
        nodal = shapes[0::2, j]
        sign = 1.0 if nodal[np.argmax(np.abs(nodal))] >= 0.0 else -1.0
        shapes[:, j] *= sign / norm
    return np.sqrt(np.abs(w2)), np.ascontiguousarray(shapes)


def modal_bridge(beam: Beam, count: int | None = None, max_frequency: float | None = None,
                 damping_ratios: Sequence[float] | np.ndarray | None = None,
                 rayleigh: Rayleigh = (0.0, 0.0)) -> ModalBridge:
    """``beam`` reduced to its first ``count`` modes or those up to ``max_frequency`` (Hz).

    ``damping_ratios``: one ratio for every mode, or one per mode (the last repeated for the
    modes beyond the list); by default each mode's ratio under the Rayleigh ``(α, β)``.
    """
    omega, shapes = fe_modes(beam, count, max_frequency)
    if damping_ratios is None and all(np.ndim(r) == 0 for r in rayleigh):
        alpha, beta = rayleigh
        ratios = alpha / (2.0 * omega) + 0.5 * beta * omega
    elif damping_ratios is None:  # Rayleigh per span: each mode's share, φ_jᵀ C φ_j / 2ω_j
        damping = band_to_sparse(beam.damping_band(rayleigh))
        ratios = np.einsum("ij,ij->j", shapes, damping @ shapes) / (2.0 * omega)
    else:
        given = np.atleast_1d(np.asarray(damping_ratios, dtype=float))
        ratios = np.concatenate([given, np.full(max(0, len(omega) - len(given)), given[-1])])[:len(omega)]
    return ModalBridge(fe=beam, shapes=shapes, omega=omega, damping_ratios=np.ascontiguousarray(ratios))


def is_modal(bridge: Bridge) -> TypeGuard[ModalBridge]:
    """Whether ``bridge`` is a modal bridge: the one way tikwrc asks (by the Bridge protocol's
    ``model``; the kernels compile the modal coupling in for it)."""
    return bridge.model == "modal"


def modes_up_to(frequencies: np.ndarray, cutoff: float) -> int:
    """How many of the ascending ``frequencies`` (Hz) are at or below ``cutoff`` (Hz), within
    :data:`FREQUENCY_TOLERANCE` (see there)."""
    return int(np.sum(np.asarray(frequencies) <= cutoff * (1.0 + FREQUENCY_TOLERANCE)))


def simply_supported_frequencies(beam: Beam, count: int) -> np.ndarray | None:
    """The ``count`` frequencies (Hz) of a single uniform simply supported span, None for any
    other bridge."""
    if (len(beam.span_lengths) != 1 or len(np.unique(beam.elem_ei)) != 1 or len(np.unique(beam.elem_mass)) != 1
            or not beam.pinned_at_span_ends):
        return None
    return standards.simply_supported_frequencies(float(beam.span_lengths[0]), beam.elem_ei[0], beam.elem_mass[0],
                                                  count)


def mode_shape_table(bridge: ModalBridge, points_per_element: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """``x`` (m) along the bridge and ``φ_j(x)`` (n_x, N), each mode scaled to a peak of 1."""
    x = np.linspace(0.0, bridge.length, bridge.n_elements * points_per_element + 1)
    shapes = bridge.shape_values(x)
    peak = np.abs(shapes).max(axis=0)
    return x, shapes / np.where(peak > 0.0, peak, 1.0)
