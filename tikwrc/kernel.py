"""Taichi: the one kernel, ``advance``: a chunk of steps of every sample in the batch in one
launch, the step of the run's scheme compiled in.

The outer loop over samples is the parallel one (a CPU thread or a GPU thread per sample); each
sample's steps run serially inside it (:func:`tikwrc.stepper.newmark_step`,
:func:`tikwrc.explicit_stepper.explicit_step`).
"""

import taichi as ti

from .explicit_stepper import CENTRAL_DIFFERENCE, ZHAI, explicit_step
from .layout import PAR_DT
from .stepper import Arrays, newmark_step

#: the schemes' compile-time codes
NEWMARK, HHT, ZHAI_SCHEME, CENTRAL_DIFFERENCE_SCHEME = 0, 1, 2, 3
SCHEME_CODES = {"newmark": NEWMARK, "hht": HHT, "zhai": ZHAI_SCHEME, "central_difference": CENTRAL_DIFFERENCE_SCHEME}

#: Taichi 1.7's CPU backend hands the iterations of a parallel loop to its threads in blocks of
#: 512 (measured: a loop over 4 samples ran on one thread, neither ti.loop_config nor the
#: cpu block settings changed it); samples 512 iterations apart each get a block of their own,
#: so the samples of a batch run on all cores.
SAMPLE_STRIDE = 512

_f1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
_f2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
_f3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
_i1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
_i2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
_i3 = ti.types.ndarray(dtype=ti.i32, ndim=3)


@ti.func
def step(S: ti.template(), b, s, step_index, scheme: ti.template()):
    """Advance sample ``b`` by its step ``step_index`` (to ``(step_index + 1) dt``), recorded as
    chunk row ``s``."""
    t = (step_index + 1) * S.par[PAR_DT]
    if ti.static(scheme == NEWMARK or scheme == HHT):
        newmark_step(S, b, s, t, ti.static(scheme == HHT))
    else:
        explicit_step(S, b, s, t, step_index == 0,
                      ti.static(ZHAI if scheme == ZHAI_SCHEME else CENTRAL_DIFFERENCE))


@ti.kernel
def advance(par: _f1, ipar: _i1, bkm: _f3, free: _f1, egeo: _f2, edof: _i1, vptr: _i1, vcol: _i1,
            vval: _f2, vwheel: _i1, sptr: _i1, scol: _i1, sval: _f1, load: _f1, dweight: _f1,
            axf: _f2, axi: _i2, pn: _f2, pdof: _i1, rec: _i1, prof: _f3, grid: _f3, fac: _f3,
            dinv: _f2, delta: _f3, axw: _f3, axs: _i3, bst: _f2, hist: _f3, u: _f2, v: _f2, a: _f2, x: _f2,
            r: _f2, z: _f2, p: _f2, q: _f2, h: _f2, t: _f2, g: _f2, phi: _f2, psi: _f3, step0: ti.i32,
            n_steps: ti.i32, spread: ti.template(), scheme: ti.template(), modal: ti.template()):
    """Advance every sample by ``n_steps`` steps of ``scheme`` (a :data:`SCHEME_CODES` value), the
    first ending at ``(step0 + 1) dt``.

    With ``spread``, the samples are spread SAMPLE_STRIDE iterations apart so that each runs on
    a thread of its own; without, they share one thread, which is 10–20 % faster per step for a
    lone sample (measured on the flagship). The two compile to different code: a study uses
    one of them for all its batches, so that its rows do not depend on the batch size. Each
    scheme compiles to a variant of its own (Newmark pays nothing for HHT-α's terms), and
    ``modal`` compiles the modal bridge's coupling in (``phi``: the FE modes, ``psi``: φ_j at each
    axle).
    """
    S = ti.static(Arrays(par, ipar, bkm, free, egeo, edof, vptr, vcol, vval, vwheel, sptr, scol,
                         sval, load, dweight, axf, axi, pn, pdof, rec, prof, grid, fac, dinv, delta, axw,
                         axs, bst, hist, u, v, a, x, r, z, p, q, h, t, g, phi, psi, modal))
    if ti.static(spread):
        for b, j in ti.ndrange(u.shape[0], SAMPLE_STRIDE):
            if j == 0:
                for s in range(n_steps):
                    step(S, b, s, step0 + s, scheme)
    else:
        for b in range(u.shape[0]):
            for s in range(n_steps):
                step(S, b, s, step0 + s, scheme)
