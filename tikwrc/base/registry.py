"""One registry per concept: the names a scenario, the CLI and the API accept, each defined once
with what the rest of tikwrc needs to know about it.

Time-integration schemes (with their kernel code, whether they are explicit, their scenario
settings and defaults, and their stability rule), linear solvers and the linear solver's
controls, preconditioners, Taichi backends, bridge models and mass matrices live here; the PSD
models (:mod:`tikwrc.models.irregularity`) and the named vehicles and trains (:mod:`tikwrc.models.trains`) are
registries of the same kind beside the objects they build. The scenario schema reads its
choices and defaults from these definitions. Plain Python: no numpy, no Taichi.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Generic, TypeVar

from tikwrc.base.errors import TikwrcError

T = TypeVar("T")

#: the sign checks of a number in a scenario table
POSITIVE = "positive"
NON_NEGATIVE = "non_negative"


class UnknownName(TikwrcError, KeyError):
    """A name that is not in a registry; the message lists the names that are."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class Registry(Mapping[str, T], Generic[T]):
    """The named definitions of one ``concept``, in a fixed order; ``default`` names the one a
    scenario gets when it names none. ``error`` is the exception :meth:`lookup` raises (a
    :class:`UnknownName` unless the concept's module has its own)."""

    def __init__(self, concept: str, entries: Mapping[str, T], default: str | None = None,
                 error: type[Exception] = UnknownName):
        if default is not None and default not in entries:
            raise ValueError(f"default {default!r} is not a {concept}")
        self.concept = concept
        self._entries = dict(entries)
        self._default = default
        self.error = error

    @property
    def default(self) -> str:
        """The name a scenario gets when it names none."""
        if self._default is None:
            raise ValueError(f"the {self.concept} registry has no default")
        return self._default

    def __getitem__(self, name: str) -> T:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def names(self) -> tuple[str, ...]:
        """Every name, in order."""
        return tuple(self._entries)

    def lookup(self, name: str, error: type[Exception] | None = None) -> T:
        """The definition named ``name``; else ``error`` (default the registry's) naming the
        valid names."""
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise (error or self.error)(f"unknown {self.concept} {name!r}; choose one of "
                                        f"{', '.join(self._entries)}") from None


@dataclass(frozen=True)
class Setting:
    """A number of a scenario table: its key, default, inclusive bounds, sign check
    (``"positive"`` or ``"non_negative"``) and what it is."""

    name: str
    default: float
    low: float | None = None
    high: float | None = None
    check: str | None = None
    doc: str = ""


@dataclass(frozen=True)
class Scheme:
    """A time-integration scheme: ``code`` is its compile-time code in the kernel; ``explicit``
    schemes solve no linear system (a diagonal or banded mass inverse instead); ``settings`` are
    the ``[solver]`` keys it reads; ``stability`` its rule, as said to a user."""

    name: str
    code: int
    explicit: bool
    settings: tuple[Setting, ...]
    stability: str
    doc: str

    def defaults(self) -> dict[str, float]:
        """Its settings' defaults by key."""
        return {s.name: s.default for s in self.settings}


#: HHT-α's α when the scenario gives none (Abaqus's default for moderate dissipation)
HHT_ALPHA_DEFAULT = -0.05

SCHEMES: Registry[Scheme] = Registry("scheme", {s.name: s for s in (
    Scheme("newmark", 0, False,
           (Setting("beta", 0.25, check=POSITIVE, doc="Newmark's β"),
            Setting("gamma", 0.5, low=0.5, high=1.0, doc="Newmark's γ")),
           "unconditionally stable for beta >= (gamma + 1/2)^2 / 4",
           "Newmark-β, average acceleration by default (Bathe's constants)"),
    Scheme("hht", 1, False,
           (Setting("alpha", HHT_ALPHA_DEFAULT, low=-1.0 / 3.0, high=0.0,
                    doc="HHT's α; gamma = 1/2 - alpha, beta = (1 - alpha)^2 / 4"),),
           "unconditionally stable for alpha in [-1/3, 0]",
           "Hilber–Hughes–Taylor α: second order, damps high frequencies"),
    Scheme("zhai", 2, True,
           (Setting("psi", 0.5, low=0.0, high=1.0, doc="Zhai's ψ"),
            Setting("phi", 0.5, low=0.0, high=1.0, doc="Zhai's φ")),
           "conditionally stable: dt below the limit of tikwrc.models.stability (ω_max dt < Ω_crit)",
           "Zhai's (1996) explicit two-step method"),
    Scheme("central_difference", 3, True, (),
           "conditionally stable: dt below the limit of tikwrc.models.stability (ω_max dt < 2 undamped)",
           "central differences in velocity-Verlet form"),
)}, default="newmark")

#: the keys that HHT-α sets from its α (a scenario giving them with scheme = "hht" is refused)
HHT_DERIVED = ("beta", "gamma")


@dataclass(frozen=True)
class Choice:
    """A named option with its compile-time code (where the kernel has one) and what it is."""

    name: str
    doc: str
    code: int = -1


def _choices(concept: str, default: str, *choices: Choice) -> Registry[Choice]:
    return Registry(concept, {c.name: c for c in choices}, default=default)


LINEAR_SOLVERS = _choices("linear solver", "cg",
                          Choice("cg", "the Taichi kernels' preconditioned conjugate gradients"),
                          Choice("direct", "scipy's sparse LU of every contact pass (the reference)"))
#: the kernel's preconditioner codes (the kernels compare ipar's entry with them)
PRECOND_SGS, PRECOND_JACOBI, PRECOND_CHAIN = 0, 1, 2
PRECONDITIONERS = _choices("preconditioner", "chain",
                           Choice("chain", "the step's exact LDLᵀ, each vehicle's sprung bodies eliminated along "
                                  "the bridge with its rows (one iteration; sgs where the train does not have "
                                  "that shape or the bridge is modal or has a track)", PRECOND_CHAIN),
                           Choice("sgs", "banded LDLᵀ of the bridge with the wheels' Schur terms", PRECOND_SGS),
                           Choice("jacobi", "the diagonal", PRECOND_JACOBI))
BACKENDS = _choices("arch", "cpu",
                    Choice("cpu", "Taichi's x64/arm64 backend"),
                    Choice("gpu", "CUDA if present, else Vulkan"),
                    Choice("cuda", "Taichi's CUDA backend"),
                    Choice("vulkan", "Taichi's Vulkan backend"))
BRIDGE_MODELS = _choices("bridge model", "fe",
                         Choice("fe", "Euler–Bernoulli beam elements"),
                         Choice("modal", "the FE beam's lowest modes"),
                         Choice("frame", "3D frame elements in any layout, from a structure file (a 3D crossing)"))
TRACK_MODELS = _choices("track model", "rigid",
                        Choice("rigid", "a rigid rail off the bridge, the beam itself on it"),
                        Choice("ballasted", "Zhai's rail on pads, sleepers and ballast, on the deck across the bridge"),
                        Choice("slab", "the rail on its pads straight on the deck (direct fastening), on rigid ground off it"))
#: the wheel–rail contact laws (the kernels compare an axle's law with these codes)
CONTACT_LINEAR, CONTACT_HERTZ = 0, 1
CONTACT_LAWS = _choices("contact law", "linear",
                        Choice("linear", "the paper's linear spring F = kH δ (contact_stiffness, N/m)", CONTACT_LINEAR),
                        Choice("hertz", "Hertz's F = C_H δ^(3/2) (hertz_coefficient, N/m^1.5, or wheel_radius)",
                               CONTACT_HERTZ))
MASS_MATRICES = _choices("mass matrix", "consistent",
                         Choice("consistent", "the Hermite elements' consistent mass"),
                         Choice("lumped", "half of each element's mass at each node"))

#: the linear solver's controls in ``[solver]`` (the PCG tolerance on the relative residual,
#: its iteration limit, the limit of contact passes per step)
CG_TOLERANCE = Setting("cg_tolerance", 1e-10, high=1e-2, check=POSITIVE)
CG_MAX_ITERATIONS = Setting("cg_max_iterations", 50, low=1)
CONTACT_MAX_ITERATIONS = Setting("contact_max_iterations", 20, low=1)
#: the Newton test of a nonlinear contact law: the law's force at the new iterate against the
#: linear spring that produced it, relative to the axle's static load
NEWTON_TOLERANCE = Setting("newton_tolerance", 1e-9, high=1e-2, check=POSITIVE)
#: gravity (m/s²)
GRAVITY = Setting("gravity", 9.81, check=NON_NEGATIVE)
