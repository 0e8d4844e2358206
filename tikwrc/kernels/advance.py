"""Taichi: the one kernel, ``advance``: a chunk of steps of every sample in the batch in one
launch, the step of the run's scheme compiled in.

The outer loop over samples is the parallel one (a CPU thread or a GPU thread per sample); each
sample's steps run serially inside it (:func:`tikwrc.kernels.newmark.newmark_step`,
:func:`tikwrc.kernels.explicit.explicit_step`).
"""

from collections import namedtuple

import taichi as ti

from tikwrc.base.registry import SCHEMES
from tikwrc.kernels.effects import load_effects
from tikwrc.kernels.explicit import explicit_step
from tikwrc.kernels.layout import ARGUMENTS, ARRAY_NAMES, BST_END, PAR_DT, SHAPES, static_extents
from tikwrc.kernels.newmark import newmark_step
from tikwrc.kernels.packs import dims_entry, fill_packs, pack_members, pack_types

#: the implicit schemes' compile-time codes (tikwrc.base.registry.SCHEMES)
NEWMARK, HHT = SCHEMES["newmark"].code, SCHEMES["hht"].code

#: Taichi 1.7's CPU backend hands the iterations of a parallel loop to its threads in blocks of
#: 512 (measured: a loop over 4 samples ran on one thread, neither ti.loop_config nor the
#: cpu block settings changed it); samples 512 iterations apart each get a block of their own,
#: so the samples of a batch run on all cores.
SAMPLE_STRIDE = 512

#: one argument pack type per role of :data:`tikwrc.kernels.layout.ARGUMENTS`, its members by name
PACKS = pack_types(ARGUMENTS)
ModelPack, VehiclesPack, AxlesPack, RailPack, StatePack, WorkPack, HistoryPack = PACKS.values()

#: the kernel functions' namespace ``S``: every array by name, and ``modal`` (compile time: a
#: modal bridge)
Arrays = namedtuple("Arrays", ARRAY_NAMES + ("modal", "effects", "linearised", "defects", "wide", "chained"))  # type: ignore[misc]
#: where ``ipar`` holds the batch's samples (the state's first extent)
SAMPLES = dims_entry(ARGUMENTS, SHAPES, "u", 0)


def namespace(packs, modal, effects, linearised, defects, wide, chained=False) -> Arrays:
    """The kernel functions' ``S`` from the argument packs (called at compile time, inside the
    samples' loop: :func:`tikwrc.kernels.packs.pack_members`)."""
    return Arrays(modal=modal, effects=effects, linearised=linearised, defects=defects,  # type: ignore[call-arg]
                  wide=wide, chained=chained,
                  **pack_members(packs, ARGUMENTS, SHAPES, static_extents(wide, linearised, chained)))


@ti.func
def step(S: ti.template(), b, s, step_index, scheme: ti.template()):
    """Advance sample ``b`` by its step ``step_index`` (to ``(step_index + 1) dt``), recorded as
    chunk row ``s``."""
    t = (step_index + 1) * S.par[PAR_DT]
    if ti.static(scheme == NEWMARK or scheme == HHT):
        newmark_step(S, b, s, t, ti.static(scheme == HHT))
    else:
        explicit_step(S, b, s, t, step_index == 0, scheme)
    if ti.static(S.effects):
        load_effects(S, b, s, t)


@ti.func
def own_steps(S: ti.template(), b, step0, n_steps):
    """How many of the launch's ``n_steps`` are sample ``b``'s own (``bst``'s end: a sweep's
    batch advances to its longest crossing, the others stop at theirs)."""
    return ti.max(ti.min(n_steps, ti.cast(S.bst[b, BST_END], ti.i32) - step0), 0)


@ti.kernel
def advance(model: ModelPack, vehicles: VehiclesPack, axles: AxlesPack, rail: RailPack, state: StatePack,
            work: WorkPack, history: HistoryPack, step0: ti.i32, n_steps: ti.i32,
            spread: ti.template(), scheme: ti.template(), modal: ti.template(), effects: ti.template(),
            linearised: ti.template(), defects: ti.template(), wide: ti.template(), chained: ti.template()):
    """Advance every sample by ``n_steps`` steps of ``scheme`` (its code in :data:`tikwrc.base.registry.SCHEMES`), the
    first ending at ``(step0 + 1) dt``; a sample stops at its own end (:func:`own_steps`). The arrays come in one argument pack per role of
    :data:`tikwrc.kernels.layout.ARGUMENTS` (:data:`PACKS`), in that order, each array flat, its
    shape in ``ipar`` (:mod:`tikwrc.kernels.packs`).

    With ``spread``, the samples are spread SAMPLE_STRIDE iterations apart so that each runs on
    a thread of its own; without, they share one thread, which is 10–20 % faster per step for a
    lone sample (measured on the flagship). The two compile to different code: a study uses
    one of them for all its batches, so that its rows do not depend on the batch size. Each
    scheme compiles to a variant of its own (Newmark pays nothing for HHT-α's terms), and
    ``modal`` compiles the modal bridge's coupling in (``phi``: the FE modes, ``psi``: φ_j at each
    axle), ``effects`` the load effects' extremes (:mod:`tikwrc.kernels.effects`, FE bridge),
    ``linearised`` the contact laws' linearisation each step (a Hertz law or a contact damper;
    without, every spring is kH and only the linear law's code is compiled), ``defects`` the
    local rail defects and wheel flats, ``wide`` (a half-bandwidth, or 0) the banded operations of
    that half-bandwidth (:mod:`tikwrc.kernels.band`: a track under the wheels; 0: the beam's),
    ``chained`` the exact solve of the elimination chain (:mod:`tikwrc.kernels.chain`) in place of
    the iterated preconditioner.
    """
    if ti.static(spread):
        for b, j in ti.ndrange(model.ipar[SAMPLES], SAMPLE_STRIDE):  # type: ignore[attr-defined]
            if j == 0:
                S = ti.static(namespace((model, vehicles, axles, rail, state, work, history), modal, effects,
                                        linearised, defects, wide, chained))
                for s in range(own_steps(S, b, step0, n_steps)):
                    step(S, b, s, step0 + s, scheme)
    else:
        for b in range(model.ipar[SAMPLES]):  # type: ignore[attr-defined]
            S = ti.static(namespace((model, vehicles, axles, rail, state, work, history), modal, effects,
                                    linearised, defects, wide, chained))
            for s in range(own_steps(S, b, step0, n_steps)):
                step(S, b, s, step0 + s, scheme)


def pack_arguments(arrays: dict) -> dict:
    """The kernel's argument packs (role -> pack) from its flat arrays by name
    (:attr:`tikwrc.solve.driver.KernelArrays.arrays`)."""
    return fill_packs(PACKS, ARGUMENTS, arrays)
