"""The 3D crossing stepped by the Taichi kernel (:mod:`tikwrc.kernels.frame3d`): the arrays
packed from a :class:`~tikwrc.models.crossing3d.FrameCrossing` (numpy/scipy, once per run), the
rails' profiles under the wheels given chunk by chunk, the histories gathered back.

Each step's system is ``(A + s Gᵀ K G) u = b + s Gᵀ K r``: ``A = a0 M + s (K + a1 C)`` constant
(the frame and the vehicles, no contact), ``G`` the rows of the springs in contact (each wheel's
vertical and lateral extension), ``K`` their stiffnesses, ``r`` the rails' profiles there, ``s`` =
1 + α (design-3d.md §5's option 1). With the springs' forces ``λ = s K (G u − r)`` it is
``A u = b − Gᵀ λ``, so that

    u = A⁻¹ (b − Gᵀ λ),   ((s K)⁻¹ + G A⁻¹ Gᵀ) λ = G A⁻¹ b − r,

an SPD system of one row per spring (Woodbury's capacitance). ``A`` is factored once per run
(SuperLU's symmetric mode, ``P A Pᵀ = L D Lᵀ``). The capacitance system is solved by PCG from
the last step's forces; its product applies ``A⁻¹`` exactly (one solve with the factor, its
result folded into u), so a pass costs one solve and one per iteration. The preconditioner is
the capacitance built from a table of ``A⁻¹`` between the DOFs the springs touch (the rail
lines' and the wheels'), for the springs within ``window`` m of each other: a frame's response
to a point load decays along the rails (on the Boyne viaduct at 2 ms, 10⁻⁴ of its peak 40 m
away, 10⁻¹⁴ at 120 m), so a window over the whole bridge makes it the exact capacitance and a
local one leaves the far coupling to the iterations. The start is the direct solver's
(:func:`tikwrc.solve.frame_direct.initial_state`), so that the two march from the same state.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tikwrc.base.threads import pinned
from tikwrc.kernels import frame_layout as FL
from tikwrc.models.crossing3d import FrameCrossing
from tikwrc.solve.driver import HOST_ARCHES, KernelArrays
from tikwrc.solve.frame_direct import (
    DIVERGENCE_FACTOR,
    MAX_PASSES,
    FrameHistory,
    FrameSolveError,
    _forces,
    _internal,
    initial_state,
    step_constants,
    step_matrix,
)

_log = logging.getLogger(__name__)

#: PCG's stop: the springs' residual relative to their extensions (tikwrc.base.registry's
#: cg_tolerance default, the [solver] key that sets it)
TOLERANCE = 1e-10
#: the most PCG iterations of a contact pass
MAX_ITERATIONS = 50


@dataclass(frozen=True)
class PcgSettings:
    """``tolerance``: PCG's stop on the springs' residual over their extensions (‖G u − r −
    λ/(sK)‖ / ‖G u − r‖); ``max_iterations`` per pass; ``window`` (m): the preconditioner
    couples springs this close (inf: every pair; None: chosen, :func:`choose_window`)."""

    tolerance: float = TOLERANCE
    max_iterations: int = MAX_ITERATIONS
    window: float | None = None


def coupling_dofs(system: FrameCrossing) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The DOFs the contact springs touch: every free DOF of the rail lines' nodes (the five a
    rail point reads) and every wheel's vertical and wheelset's lateral DOF. Returns the DOFs,
    their x (m; a vehicle DOF's is nan) and their block (0 the frame, j + 1 vehicle j)."""
    frame = system.frame
    free_index = frame.free_index()
    bridge = []
    for line in frame.rail_lines:
        dofs = (6 * line.nodes[:, None] + np.array([1, 2, 3, 4, 5])[None, :]).ravel()
        bridge.append(free_index[dofs])
    bridge_dofs = np.unique(np.concatenate(bridge))
    bridge_dofs = bridge_dofs[bridge_dofs >= 0]
    node_of = np.flatnonzero(frame.free) // 6
    vehicle_dofs = np.unique(np.concatenate([system.wheel_dof, system.wheel_lateral_dof]))
    first = system.vehicle_first
    block = np.searchsorted(first, vehicle_dofs, side="right")
    dofs = np.concatenate([bridge_dofs, vehicle_dofs])
    x = np.concatenate([frame.coordinates[node_of[bridge_dofs], 0], np.full(len(vehicle_dofs), np.nan)])
    return dofs, x, np.concatenate([np.zeros(len(bridge_dofs), int), block])


def influence_table(system: FrameCrossing, base: sp.csc_matrix, dofs: np.ndarray, x: np.ndarray, block: np.ndarray,
                    window: float) -> sp.csr_matrix:
    """``A⁻¹`` between ``dofs`` (rows and columns in their order) for the pairs in one block (A
    is block diagonal) and, in the frame, within ``window`` m; ``base`` is A.

    A vehicle's block is inverted whole. The frame's columns are solved segment by segment
    along x (:data:`TABLE_SEGMENT` m), each on the frame cut :data:`TABLE_MARGIN` m beyond the
    segment (held there): exact where the cut frame is the whole frame (a bridge of up to
    TABLE_SEGMENT + 2 TABLE_MARGIN m), else what the response lost beyond the cut (10⁻⁸ of its
    peak on the Boyne viaduct at 2 ms) — a preconditioner's accuracy, which PCG makes up."""
    rows, cols, values = [], [], []

    def keep(columns: np.ndarray, solved: np.ndarray, at: np.ndarray) -> None:
        """Keep the solved columns' entries at the table rows ``at`` within the window."""
        near = np.ones(solved.shape, dtype=bool)
        if block[columns[0]] == 0:
            near = np.abs(x[at][:, None] - x[None, columns]) <= window
        r, c = np.nonzero(near)
        rows.append(at[r])
        cols.append(columns[c])
        values.append(solved[r, c])

    for b in np.unique(block[block > 0]):
        members = np.flatnonzero(block == b)
        first = int(system.vehicle_first[b - 1])
        span = slice(first, first + system.vehicles[b - 1].n_dof)
        inverse = np.linalg.inv(base[span, span].toarray())
        local = dofs[members] - first
        keep(members, inverse[np.ix_(local, local)], members)
    frame = system.frame
    n_b = frame.n_dof
    node_x = frame.coordinates[np.flatnonzero(frame.free) // 6, 0]
    on_frame = np.flatnonzero(block == 0)
    if len(on_frame):
        bridge = base[:n_b, :n_b].tocsc()
        edges = np.arange(np.min(x[on_frame]), np.max(x[on_frame]) + TABLE_SEGMENT, TABLE_SEGMENT)
        for lo, hi in zip(edges[:-1], edges[1:]):
            columns = on_frame[(x[on_frame] >= lo) & ((x[on_frame] < hi) | (hi >= np.max(x[on_frame])))]
            if not len(columns):
                continue
            cut = np.flatnonzero((node_x >= lo - TABLE_MARGIN) & (node_x <= hi + TABLE_MARGIN))
            where = np.full(n_b, -1)
            where[cut] = np.arange(len(cut))
            try:
                factor = spla.splu(bridge[cut][:, cut].tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                   options={"SymmetricMode": True})
            except RuntimeError as err:
                raise FrameSolveError(f"the frame cut at x = {lo - TABLE_MARGIN:.1f} … {hi + TABLE_MARGIN:.1f} m is "
                                      f"singular ({err})") from None
            unit = np.zeros((len(cut), len(columns)))
            unit[where[dofs[columns]], np.arange(len(columns))] = 1.0
            inside = on_frame[where[dofs[on_frame]] >= 0]
            keep(columns, factor.solve(unit)[where[dofs[inside]]], inside)
    table = sp.csr_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(dofs), len(dofs)))
    return ((table + table.T) * 0.5).tocsr()


#: the frame's table is solved in segments this long (m), each on the frame cut this far beyond
TABLE_SEGMENT, TABLE_MARGIN = 60.0, 60.0
#: rows of u a chunk holds at most (its bytes: rows × DOFs × 8)
CHUNK_VALUES = 2_000_000
#: the preconditioner's window (m) where the whole-bridge table is too large
LOCAL_WINDOW = 12.0
#: the whole-bridge table's largest size (DOFs the springs touch) and the most springs its
#: dense capacitance band may hold
WHOLE_TABLE_DOFS, WHOLE_BAND_SPRINGS = 2500, 200


@dataclass(frozen=True)
class KernelSetup:
    """What the packing found: the preconditioner's window (m), the capacitance's half-bandwidth
    (springs), the table's entries, and the seconds spent factoring and tabulating; after the
    run, the seconds its kernel launches took (the steps alone) and the steps they made."""

    window: float
    band: int
    table_entries: int
    factor_seconds: float
    table_seconds: float
    kernel_seconds: float = 0.0
    kernel_steps: int = 0


def choose_window(settings: PcgSettings, table_dofs: int, n_wheels: int) -> float:
    """The preconditioner's window (m): ``settings.window`` where given; else the whole bridge
    (inf) where its table (``table_dofs``, the DOFs the springs touch) and the springs' dense band
    are small (the preconditioner is then the exact capacitance), :data:`LOCAL_WINDOW` otherwise."""
    if settings.window is not None:
        return float(settings.window)
    if table_dofs <= WHOLE_TABLE_DOFS and 2 * n_wheels <= WHOLE_BAND_SPRINGS:
        return float("inf")
    return LOCAL_WINDOW


def _band(x: np.ndarray, window: float) -> int:
    """The springs' half-bandwidth: in the order along x (two springs a wheel), the farthest
    spring within ``window`` m of another."""
    springs = np.repeat(x, 2)
    if not np.isfinite(window):
        return max(len(springs) - 1, 0)
    reach = np.searchsorted(springs, springs + window, side="right") - 1
    return int(np.max(reach - np.arange(len(springs)), initial=0))


def _csrs(matrices: tuple[sp.csr_matrix, ...]) -> dict[str, np.ndarray]:
    """The CSRs of ``matrices`` (M, C, K), each its own pattern without its zeros, their entries
    one after the other: ``mat_ptr`` (3, rows + 1), ``mat_col``, ``mat_val``."""
    parts = []
    for matrix in matrices:
        matrix = matrix.tocsr(copy=True)
        matrix.eliminate_zeros()
        matrix.sort_indices()
        parts.append(matrix)
    starts = np.cumsum([0] + [m.nnz for m in parts])
    return {"mat_ptr": np.stack([m.indptr + start for m, start in zip(parts, starts)]),
            "mat_col": np.concatenate([m.indices for m in parts]), "mat_val": np.concatenate([m.data for m in parts])}


def factor_arrays(factor: spla.SuperLU) -> dict[str, np.ndarray]:
    """The factor's arrays: the permutation (row i of A is row perm[i] of the factor), L's strict
    lower part and its transpose (CSR) and D, for ``P A Pᵀ = L U = L D Lᵀ`` (SuperLU's symmetric mode on an SPD
    matrix, checked: its U is D Lᵀ)."""
    lower, upper = factor.L.tocsr(), factor.U.tocsr()
    diag = upper.diagonal()
    if not np.array_equal(factor.perm_r, factor.perm_c) or np.any(diag <= 0.0):
        raise FrameSolveError("the step's constant system is not symmetric positive definite (its factor pivots)")
    mismatch = abs(upper - sp.diags(diag) @ lower.T).max()
    if mismatch > 1e-10 * abs(upper).max():
        raise FrameSolveError(f"the step's constant system is not symmetric (its factor's U is not D Lᵀ: {mismatch:.3g})")
    strict = sp.tril(lower, k=-1, format="csr")
    strict.sort_indices()
    transposed = strict.T.tocsr()
    transposed.sort_indices()
    return {"perm": factor.perm_r.astype(np.int32), "l_ptr": strict.indptr, "l_col": strict.indices,
            "l_val": strict.data, "lt_ptr": transposed.indptr, "lt_col": transposed.indices,
            "lt_val": transposed.data, "d": diag}


def _table_rows(x: np.ndarray, block: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """Each table row's contiguous column range [lo, hi): its block's DOFs, in the frame those
    within ``window`` m (the DOFs sorted by block, then x)."""
    n = len(x)
    lo, hi = np.zeros(n, int), np.zeros(n, int)
    for b in np.unique(block):
        members = np.flatnonzero(block == b)
        if b == 0 and np.isfinite(window):
            xs = x[members]
            lo[members] = members[0] + np.searchsorted(xs, xs - window, side="left")
            hi[members] = members[0] + np.searchsorted(xs, xs + window, side="right")
        else:
            lo[members], hi[members] = members[0], members[-1] + 1
    return lo, hi


def pack(system: FrameCrossing, dt: float, alpha: float, max_passes: int, settings: PcgSettings,
         chunk: int) -> tuple[dict[str, np.ndarray], np.ndarray, KernelSetup]:
    """The kernel's arrays (:data:`tikwrc.kernels.frame_layout.ARGUMENTS`) at the initial state,
    the order of the wheels along x (kernel wheel w is the system's ``order[w]``) and the setup."""
    m, k, c = system.matrices()
    gamma, constants, scale = step_constants(dt, alpha)
    base = step_matrix(system, dt, alpha).tocsc()
    started = time.perf_counter()
    try:
        factor = spla.splu(base, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError as err:
        raise FrameSolveError(f"the constant part of the step's system is singular ({err})") from None
    factored = time.perf_counter()

    # the table of A⁻¹ between the DOFs the springs touch, sorted by block and x
    dofs, x, block = coupling_dofs(system)
    window = choose_window(settings, len(dofs), system.n_wheels)
    order_q = np.lexsort((dofs, np.nan_to_num(x, nan=0.0), block))
    dofs, x, block = dofs[order_q], x[order_q], block[order_q]
    frame = system.frame
    lengths = [np.diff(frame.coordinates[line.nodes, 0]) for line in frame.rail_lines]
    reach = window + 2.0 * max(float(np.max(length)) for length in lengths)
    table = influence_table(system, base, dofs, x, block, reach)
    lo, hi = _table_rows(x, block, reach)
    offsets = np.concatenate([[0], np.cumsum(hi - lo)]).astype(np.int64)
    if offsets[-1] >= 2 ** 31:
        raise FrameSolveError(f"the preconditioner's table would hold {offsets[-1]:,} entries: set a shorter window")
    values = np.zeros(int(offsets[-1]))
    rows = np.repeat(np.arange(len(dofs)), np.diff(table.indptr))
    values[offsets[rows] + table.indices - lo[rows]] = table.data
    tabulated = time.perf_counter()
    position = np.full(system.n_dof, -1, dtype=np.int64)
    position[dofs] = np.arange(len(dofs))

    # wheels along x, their rail lines and DOFs
    order = np.argsort(system.wheel_x0, kind="stable")
    n_w = len(order)
    lines = frame.rail_lines
    line_of = np.minimum(system.wheel_side[order], len(lines) - 1)
    vehicle = np.stack([system.wheel_dof[order], system.wheel_lateral_dof[order]], axis=1)
    stiffness = np.stack([system.wheel_contact_stiffness[order], system.wheel_lateral_stiffness[order]], axis=1)
    most = max(len(line.nodes) for line in lines)
    line_x = np.full((len(lines), most), np.inf)
    e_dof = np.full((len(lines), most - 1, 10), -1, dtype=np.int64)
    free_index = frame.free_index()
    for i, line in enumerate(lines):
        nodes = line.nodes
        line_x[i, :len(nodes)] = frame.coordinates[nodes, 0]
        a, b = nodes[:-1, None], nodes[1:, None]
        local = np.concatenate([6 * a + 1, 6 * a + 5, 6 * b + 1, 6 * b + 5, 6 * a + 2, 6 * a + 4, 6 * b + 2,
                                6 * b + 4, 6 * a + 3, 6 * b + 3], axis=1)
        e_dof[i, :len(nodes) - 1] = free_index[local]
    e_tab = np.where(e_dof >= 0, position[np.maximum(e_dof, 0)], -1)

    u, v, a, status = initial_state(system)
    springs = system.contact_rows(0.0)
    fint = _internal(system, k, c, u, v, springs, status) if alpha else np.zeros_like(u)
    n = system.n_dof
    band = _band(system.wheel_x0[order], window)
    n_c = 2 * n_w
    fp = np.zeros(FL.N_FP)
    fp[[FL.FP_A0, FL.FP_A1, FL.FP_A2, FL.FP_A3, FL.FP_A4, FL.FP_A5]] = constants
    fp[FL.FP_GAMMA], fp[FL.FP_DT], fp[FL.FP_ALPHA], fp[FL.FP_SCALE] = gamma, dt, alpha, scale
    fp[FL.FP_SPEED], fp[FL.FP_TOLERANCE] = system.speed, settings.tolerance
    fp[FL.FP_WINDOW] = window if np.isfinite(window) else 1e300
    fi = np.zeros(FL.N_FI, dtype=np.int32)
    fi[FL.FI_DOF], fi[FL.FI_WHEELS], fi[FL.FI_BAND] = n, n_w, band
    fi[FL.FI_MAX_ITERATIONS], fi[FL.FI_MAX_PASSES] = settings.max_iterations, max_passes
    # the springs' forces λ = s K (G u − r) of the static state, PCG's first iterate
    vertical, lateral = _forces(system, u, springs, status)
    sw = np.zeros((FL.N_SW, max(n_c, 1)))
    sw[FL.SW_LAM, :n_c] = scale * np.stack([-vertical, lateral], axis=1)[order].ravel()
    arrays = {"fp": fp, "fi": fi, **_csrs((m, c, k)), **factor_arrays(factor),
              "loads": system.loads(), "w_x0": system.wheel_x0[order], "w_line": line_of, "w_dof": vehicle,
              "w_tab": position[vehicle], "c_k": stiffness.ravel(), "line_x": line_x,
              "line_n": np.array([len(line.nodes) for line in lines]),
              "line_head": np.array([line.railhead for line in lines]), "e_dof": e_dof, "e_tab": e_tab,
              "t_lo": lo, "t_hi": hi, "t_off": offsets[:-1], "t_val": values,
              "u": u, "v": v, "a": a, "fint": fint, "status": status[order].astype(np.int32),
              "c_dof": np.zeros((n_c, FL.SLOTS), np.int32), "c_tab": np.zeros((n_c, FL.SLOTS), np.int32),
              "c_w": np.zeros((n_c, FL.SLOTS)), "cap": np.zeros((max(n_c, 1), band + 1)),
              "dw": np.zeros((FL.N_DW, n)), "sw": sw,
              "trial": np.zeros(max(n_w, 1), np.int32), "new": np.zeros(max(n_w, 1), np.int32),
              "seen": np.zeros((max_passes + 1, max(n_w, 1)), np.int32),
              "prof": np.zeros((chunk, max(n_w, 1), 2)), "h_u": np.zeros((chunk, n)),
              "h_force": np.zeros((chunk, max(n_w, 1), 2)), "h_contact": np.zeros((chunk, max(n_w, 1)), np.int32),
              "cnt": np.zeros((chunk, FL.N_CNT), np.int32)}
    setup = KernelSetup(window=window, band=band, table_entries=int(offsets[-1]),
                        factor_seconds=factored - started, table_seconds=tabulated - factored)
    return arrays, order, setup


def _profiles(system: FrameCrossing, order: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The rails' vertical and lateral profiles under the wheels (kernel order) at ``times``:
    (len(times), wheels, 2)."""
    x = system.wheel_x0[order][None, :] + system.speed * times[:, None]
    sides = system.wheel_side[order]
    out = np.zeros(x.shape + (2,))
    for side in np.unique(sides):
        on = sides == side
        out[:, on, 0] = system.profiles[side](x[:, on])
        out[:, on, 1] = system.alignments[side](x[:, on])
    return out


FAILURES = {FL.FAIL_PIVOT: "the contact preconditioner has a pivot that is not positive",
            FL.FAIL_PCG: "PCG did not converge within its iteration limit"}


@pinned
def simulate_frame_kernels(system: FrameCrossing, dt: float, steps: int, interruptible: bool = False,
                           max_passes: int = MAX_PASSES, alpha: float = 0.0,
                           settings: PcgSettings = PcgSettings()) -> tuple[FrameHistory, KernelSetup]:
    """:func:`tikwrc.solve.frame_direct.simulate_frame_direct`'s run on the Taichi kernel (the
    backend :func:`tikwrc.runtime.init` chose): the same start, steps, contact passes, outputs;
    the history's ``iterations`` are PCG's per step. Ctrl-C (``interruptible``) keeps the chunks
    finished."""
    from tikwrc.kernels.frame3d import frame_advance, pack_arguments
    from tikwrc.runtime import require

    arch = require()
    if arch not in HOST_ARCHES:
        _log.warning("the 3D kernel steps one run serially: on %s it runs on one thread (the CPU backend is faster)",
                     arch)
    chunk = int(np.clip(CHUNK_VALUES // max(system.n_dof, 1), 1, 256))
    chunk = max(1, min(chunk, steps))
    host, order, setup = pack(system, dt, alpha, max_passes, settings, chunk)
    device = KernelArrays(host, arch, FL.ARGUMENTS, FL.SHAPES)
    packs = pack_arguments(device.arrays)
    n_w = system.n_wheels
    back = np.argsort(order)
    u0 = host["u"].copy()
    out_u = np.zeros((steps + 1, system.n_dof))
    forces, laterals = np.zeros((steps + 1, n_w)), np.zeros((steps + 1, n_w))
    contact = np.zeros((steps + 1, n_w), dtype=bool)
    passes, iterations = np.zeros(steps + 1, dtype=int), np.zeros(steps + 1, dtype=int)
    unsettled = np.zeros(steps + 1, dtype=bool)
    out_u[0], contact[0] = u0, host["status"][back] > 0
    forces[0], laterals[0] = _forces(system, u0, system.contact_rows(0.0), contact[0])
    bound = DIVERGENCE_FACTOR * float(np.max(np.abs(u0), initial=0.0)) + 1.0
    done, divergence = 0, None
    kernel_seconds = 0.0
    try:
        while done < steps:
            count = min(chunk, steps - done)
            times = dt * (done + 1 + np.arange(count))
            profile = np.zeros((chunk, max(n_w, 1), 2))
            profile[:count, :n_w] = _profiles(system, order, times)
            device.write("prof", profile)
            launched = time.perf_counter()
            frame_advance(**packs, step0=done, n_steps=count, hht=bool(alpha))
            kernel_seconds += time.perf_counter() - launched
            cnt = device.read("cnt")[:count]
            block = slice(done + 1, done + 1 + count)
            out_u[block] = device.read("h_u")[:count]
            force = device.read("h_force")[:count]
            forces[block] = force[:, back, 0]
            laterals[block] = force[:, back, 1]
            contact[block] = device.read("h_contact")[:count][:, back] > 0
            passes[block], iterations[block] = cnt[:, FL.CNT_PASSES], cnt[:, FL.CNT_ITERATIONS]
            unsettled[block] = cnt[:, FL.CNT_UNSETTLED] > 0
            failed = np.flatnonzero(cnt[:, FL.CNT_FAILURE])
            largest = np.max(np.abs(out_u[block]), axis=1)
            beyond = np.flatnonzero(~(largest <= bound))
            if len(failed) and (not len(beyond) or failed[0] < beyond[0]):
                when = times[failed[0]]
                raise FrameSolveError(f"t = {when:.6g} s: {FAILURES[int(cnt[failed[0], FL.CNT_FAILURE])]}")
            if len(beyond):
                first = int(beyond[0])
                done += first + 1
                divergence = (f"at t = {times[first]:.6g} s a displacement reached {largest[first]:.3g} m (bound "
                              f"{bound:.3g} m: {DIVERGENCE_FACTOR:g} x the static state's largest + 1 m)")
                break
            done += count
    except KeyboardInterrupt:
        if not interruptible:
            raise
    kept = done + 1
    t = dt * np.arange(kept)
    history = FrameHistory(t=t, u=out_u[:kept], x=system.wheel_x0[None, :] + system.speed * t[:, None],
                           contact_force=forces[:kept], lateral_force=laterals[:kept], in_contact=contact[:kept],
                           passes=passes[:kept], unsettled=unsettled[:kept], iterations=iterations[:kept],
                           interrupted=done < steps and divergence is None, divergence=divergence)
    return history, dataclasses.replace(setup, kernel_seconds=kernel_seconds, kernel_steps=done)


__all__ = ["KernelSetup", "PcgSettings", "choose_window", "coupling_dofs", "factor_arrays", "influence_table", "pack",
           "simulate_frame_kernels"]
