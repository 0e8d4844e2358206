"""The time-stepping driver: fills the kernels' arrays once, advances in chunks, collects histories.

The state lives in Taichi ndarrays for the whole run; Python only launches one ``advance``
kernel per chunk of steps (sized to take about half a second) and copies that chunk's history
rows out. A batch of samples — the same bridge and vehicles on different rail profiles, or at
different speeds — advances in the same launches, one sample per thread.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from tikwrc.base.registry import SCHEMES
from tikwrc.base.threads import pinned
from tikwrc.kernels import layout as L
from tikwrc.models.bridge import is_wide
from tikwrc.models.irregularity import Profile
from tikwrc.models.modal import is_modal
from tikwrc.models.settings import ProgressCallback, SolverSettings
from tikwrc.models.statics import InitialState, initial_state
from tikwrc.models.system import CoupledSystem
from tikwrc.runtime import HOST_ARCHES
from tikwrc.solve.guards import EquilibriumCheck, response_bound
from tikwrc.solve.packing import build_arrays, kernel_preconditioner
from tikwrc.solve.recording import History, HistorySpool, Probes, Recorder, history_fields, stack_history

_log = logging.getLogger(__name__)



class KernelArrays:
    """The kernel's arrays by name (:data:`tikwrc.kernels.layout.ARGUMENTS`) where the kernels
    can reach them, each flat (1-D), their shapes appended to the integer parameters
    (``shapes``: which array, its length; :mod:`tikwrc.kernels.packs`).
    On a CPU backend these are flat views of the numpy arrays themselves, which the kernels
    read and write in place (no second copy of the state, no copy kernels for Taichi to
    compile at start-up); on a GPU, Taichi ndarrays uploaded once. ``arguments``: the kernel's
    arrays by role (the 2D kernel's by default). :meth:`read` gives one back as numpy in its
    shape (a view on the CPU: read it before the next launch)."""

    def __init__(self, host: dict[str, np.ndarray], arch: str,
                 arguments: dict[str, dict[str, tuple[str, int]]] = L.ARGUMENTS,
                 shapes: tuple[str, int] = L.SHAPES):
        from tikwrc.kernels.packs import with_dims

        self.on_host = arch in HOST_ARCHES
        self.arrays: dict[str, Any] = {}
        self.host: dict[str, np.ndarray] = {}
        for members in arguments.values():
            for name, (dtype, _) in members.items():
                self.host[name] = np.ascontiguousarray(host[name], dtype=np.int32 if dtype == L.I32 else np.float64)
        self.host[shapes[0]] = with_dims(arguments, self.host, shapes)
        for name, array in self.host.items():
            self.arrays[name] = self._device(array.reshape(-1))

    def _device(self, array: np.ndarray) -> Any:
        if self.on_host:
            return array
        import taichi as ti

        from tikwrc.kernels.packs import DTYPES

        device = ti.ndarray(DTYPES[L.I32 if array.dtype == np.int32 else L.F64], array.shape)
        device.from_numpy(array)
        return device

    def read(self, name: str) -> np.ndarray:
        """Array ``name`` as numpy, in its shape."""
        if self.on_host:
            return self.host[name]
        return self.arrays[name].to_numpy().reshape(self.host[name].shape)

    def write(self, name: str, values: np.ndarray) -> None:
        """Fill array ``name`` with ``values`` (its shape and dtype)."""
        if self.on_host:
            self.host[name][...] = values
        else:
            flat = np.ascontiguousarray(values, dtype=self.host[name].dtype).reshape(-1)
            self.arrays[name].from_numpy(flat)


def _unpack_chunk(hist: np.ndarray, counts: tuple[int, int, int, int, int]) -> dict[str, np.ndarray]:
    """Split history channels (rows, channels) into named per-step arrays of the
    :class:`History` fields' dtypes (``counts``: :meth:`Probes.counts`)."""
    fields = history_fields(*counts)
    return {name: hist[:, column].astype(fields[name][1]) for name, column in L.history_columns(*counts).items()}


def _initial_row(system: CoupledSystem, probes: Probes, state: InitialState) -> dict[str, np.ndarray]:
    row: dict[str, Any] = Recorder(system, probes).row(0.0, state.u, state.a, state.in_contact, v=state.v)
    row.update(cg_iterations=0, contact_passes=0, unsettled=False, cg_unconverged=False)
    return {k: np.asarray(v)[None] for k, v in row.items()}


@pinned
def simulate(system: CoupledSystem, settings: SolverSettings, probes: Probes,
             profiles: Sequence[Profile] | None = None,
             progress: ProgressCallback | None = None,
             target_chunk_seconds: float = 0.5, parallel_samples: bool = False,
             spool_folder: str | None = None, load_effects: bool = False,
             samples: Sequence[CoupledSystem] | None = None,
             steps: Sequence[int] | None = None) -> list[History]:
    """Run the crossing with the Taichi PCG solver; one :class:`History` per sample.

    The samples are ``system`` on each of ``profiles`` (default: the system's own), or
    ``samples``: ``system``'s model on each one's rail profile and motions (a sweep's speeds,
    checked to share everything else by the caller), each run for its own count of ``steps``
    (default: ``settings.steps``; the batch's launches run to the most, each sample stopping at
    its own end: see :func:`tikwrc.kernels.advance.own_steps`). ``parallel_samples`` runs each sample of the batch on a thread of its own (see
    :func:`tikwrc.kernels.advance.advance`). Ctrl-C between chunks stops the run and returns what
    was finished, marked ``interrupted`` where a sample had not reached its end. Histories
    larger than :data:`tikwrc.solve.recording.SPOOL_THRESHOLD` are kept on disk in
    ``spool_folder`` (see :class:`~tikwrc.solve.recording.HistorySpool`), block by block as the
    kernels advance.
    """
    from tikwrc.kernels.advance import advance, pack_arguments
    from tikwrc.kernels.packs import check_extents
    from tikwrc.runtime import require

    arch = require()
    modal = is_modal(system.bridge)
    if samples is not None:
        systems = list(samples)
        profiles = [s.profile for s in systems]
    else:
        profiles = [system.profile] if profiles is None else list(profiles)
        systems = [dataclasses.replace(system, profile=p) for p in profiles]
    ends = [settings.steps] * len(systems) if steps is None else [int(n) for n in steps]
    if len(ends) != len(systems) or min(ends) < 1:
        raise ValueError("steps: one count of at least 1 for each sample")
    if load_effects and len(set(ends)) > 1:
        raise ValueError("the load effects' envelopes cover every step of the batch: its samples' steps must be equal")
    states = [initial_state(s) for s in systems]
    total = max(ends)
    capacity = min(total, 20000)
    arrays = build_arrays(system, settings, probes, profiles, states, chunk=capacity, effects=load_effects,
                          moving=systems if samples is not None else None, ends=ends)
    device = KernelArrays(arrays, arch)
    packs = pack_arguments(device.arrays)
    # a wide band's kernels are compiled for its half-bandwidth (tikwrc.kernels.band)
    wide = int(arrays["bkm"].shape[2] - 1) if is_wide(system.bridge) else 0
    chained = bool(arrays["ipar"][L.IPAR_N_GROUPS] > 0)  # the exact solve (tikwrc.kernels.chain)
    linearised = system.nonlinear_contact or system.damped_contact
    check_extents(arrays, L.static_extents(wide, linearised, chained))
    preconditioner = kernel_preconditioner(arrays, settings)

    spool = HistorySpool(probes, total + 1, len(profiles), folder=spool_folder)
    for i, (s_i, st) in enumerate(zip(systems, states)):
        spool.put(i, 0, _initial_row(s_i, probes, st))
    bound = response_bound(system, profiles, total * settings.dt)
    equilibrium = EquilibriumCheck(system, settings.scheme, settings.newmark.alpha)
    residuals: list[list[float]] = [[] for _ in profiles]
    done = 0
    chunk = min(total, 50)
    interrupted = False
    diverged: list[str | None] = [None] * len(profiles)
    timings = []
    try:
        while done < total:
            chunk = max(1, min(chunk, total - done, capacity))
            started = time.perf_counter()
            advance(**packs, step0=done, n_steps=chunk, spread=parallel_samples,
                    scheme=SCHEMES[settings.scheme].code, modal=modal, effects=load_effects,
                    linearised=linearised, defects=bool(system.defects),
                    wide=wide, chained=chained)
            rows = device.read("hist")[:, :chunk]
            elapsed = time.perf_counter() - started
            timings.append((chunk, elapsed))
            times = (done + 1 + np.arange(chunk)) * settings.dt
            found = []
            for i in range(len(profiles)):
                block = _unpack_chunk(rows[i], probes.counts())
                spool.put(i, done + 1, block)
                own = max(0, min(chunk, ends[i] - done))  # the rows within the sample's own steps
                found.append(bound.violation({k: v[:own] for k, v in block.items()}, times[:own]) if own else None)
            if any(found):
                # the run ends at the first step beyond the bound (every sample of the batch)
                cut = min(f[0] for f in found if f) + 1
                for i, violation in enumerate(found):
                    diverged[i] = violation[1] if violation else None
                done += cut
                _log.warning("diverged after %d of %d steps: %s", done, total, next(d for d in diverged if d))
                break
            done += chunk
            if equilibrium.active:
                state = {name: device.read(name) for name in ("u", "v", "a")}
                status = device.read("axs")[:, :, L.AXS_STATUS] > 0
                for i, sample in enumerate(systems):  # each sample's own rail profile
                    if done > ends[i]:
                        continue
                    residuals[i].append(equilibrium.residual(done * settings.dt, state["u"][i], state["v"][i],
                                                             state["a"][i], status[i], system=sample))
            if progress is not None:
                progress(done, total)
            rate = elapsed / chunk
            chunk = int(np.clip(target_chunk_seconds / max(rate, 1e-9), 1, capacity))
    except KeyboardInterrupt:
        interrupted = True
        _log.warning("interrupted after %d of %d steps", done, total)
    first_sep = device.read("bst")[:, L.BST_FIRST_SEPARATION]
    envelopes = device.read("env").copy() if load_effects else None
    histories = []
    for i in range(len(profiles)):
        reached = min(done, ends[i])
        t = np.arange(reached + 1) * settings.dt
        merged = spool.fields(i, reached + 1)
        # (the kernel stops a sample at its end: no separation after t[-1] is its own)
        sep = float(first_sep[i]) if 0.0 <= first_sep[i] <= t[-1] * (1.0 + 1e-12) else None
        history = stack_history(t, probes, merged, sep, interrupted and done < ends[i], chunks=tuple(timings),
                                diverged=diverged[i])
        histories.append(dataclasses.replace(history, equilibrium_residual_max=max(residuals[i], default=None),
                                             load_effects=envelopes[i] if envelopes is not None else None,
                                             preconditioner=preconditioner))
    return histories
