"""The bridge interface: what the coupled system, the statics, the solvers and the outputs ask
of a bridge model (numpy only). The FE beam (:class:`tikwrc.models.beam.Beam`) and its modal
reduction (:class:`tikwrc.models.modal.ModalBridge`) implement it; a new model (a 3D frame) implements
it too and is then taken by every layer above.

DOFs are the model's own (nodal displacements and rotations, or modal coordinates); geometry
is in m along the track; bands are symmetric banded matrices, ``band[i, k] = A[i, i + k]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from tikwrc.models.beam import Beam

#: Rayleigh's (α, β) of an FE bridge: numbers, or arrays over its DOFs (a chain of simply
#: supported spans damped span by span)
Rayleigh = tuple[float | np.ndarray, float | np.ndarray]


@runtime_checkable
class Bridge(Protocol):
    """A bridge model: its DOFs, matrices, the coupling of a point on the rail to its DOFs, and
    the FE geometry underneath (``fe``) that outputs and statics are drawn on."""

    #: which model: "fe", "modal" or "track" (a track on the bridge: tikwrc.models.trackbridge;
    #: the kernels compile a variant per model)
    model: ClassVar[str]

    @property
    def fe(self): ...  # the FE beam underneath (itself for an FE beam)

    @property
    def n_dof(self) -> int: ...

    @property
    def length(self) -> float: ...  # m

    @property
    def span_lengths(self) -> np.ndarray: ...  # m

    @property
    def span_starts(self) -> np.ndarray: ...  # m

    @property
    def midspans(self) -> np.ndarray: ...  # m

    @property
    def n_elements(self) -> int: ...

    @property
    def elem_x0(self) -> np.ndarray: ...  # m

    @property
    def elem_length(self) -> np.ndarray: ...  # m

    @property
    def elem_dof(self) -> np.ndarray: ...

    @property
    def constrained(self) -> np.ndarray: ...  # bool per DOF

    @property
    def free(self) -> np.ndarray: ...

    def stiffness_band(self) -> np.ndarray: ...  # N/m, N·m/rad (or modal ω²)

    def mass_band(self) -> np.ndarray: ...  # kg (or modal 1)

    def damping_band(self, rayleigh: Rayleigh) -> np.ndarray: ...  # N·s/m

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    @property
    def element_dofs(self) -> np.ndarray: ...  # (n_elements, 4): the DOFs each element's shape row weighs

    def coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(element, dofs, weights)`` of points ``x`` on the rail: the rail's deflection at x
        is ``weights · u[dofs]`` (element −1 and zero weights off the elements)."""
        ...

    def deck_coupling(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The same for the deck at ``x`` (what a bridge probe measures): the rail's coupling
        where the rail is the beam."""
        ...

    def as_fe(self, vectors: np.ndarray): ...  # (FE beam, the vectors as its nodal values)

    def fe_rayleigh(self, rayleigh: Rayleigh) -> Rayleigh: ...  # the run's (α, β) as the FE beam's

    def frequencies(self, count: int) -> np.ndarray: ...  # Hz, the lowest ``count``


def is_wide(bridge: Bridge) -> bool:
    """Whether ``bridge``'s band is wider than a beam's (a track on it): the kernels then compile
    the banded operations of any half-bandwidth (tikwrc.kernels.band)."""
    return bridge.model == "track"


class OnBeam:
    """The geometry of a model built on an FE beam ``fe`` (its modes, a track over it): the
    bridge's length, spans and mass lumping are the beam's."""

    fe: Beam

    @property
    def length(self) -> float:
        return self.fe.length

    @property
    def span_lengths(self) -> np.ndarray:
        return self.fe.span_lengths

    @property
    def span_starts(self) -> np.ndarray:
        return self.fe.span_starts

    @property
    def midspans(self) -> np.ndarray:
        return self.fe.midspans

    @property
    def lumped_mass(self) -> bool:
        return self.fe.lumped_mass
