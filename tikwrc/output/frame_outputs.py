"""The 3D crossing's run and outputs: ``history.csv``, ``summary.json`` and ``history.png``
(the paper's Figs. 25–28: a deck node's vertical displacement, the front wheel's displacement
and contact force, the first body's lateral displacement).

Column names of history.csv: ``t``; per probe node ``node<id>_ux``, ``_uy``, ``_uz`` (m), ``_rx``
(rad); per recorded axle k and rail (``l``, ``r``) ``wheel<k><rail>_displacement`` (m),
``_force`` (N, vertical, compression positive), ``_lateral_force`` (N, on the rail, positive to
the right); per vehicle j ``vehicle<j>_body_bounce`` (m), ``_roll`` (rad), ``_lateral`` (m).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tikwrc.base.tables import write_columns
from tikwrc.config.frame_model import FrameModel
from tikwrc.output.outdir import output_folder
from tikwrc.output.plot_worker import PlotWorker, submit
from tikwrc.output.results import write_summary
from tikwrc.solve.frame_direct import FrameHistory, simulate_frame_direct
from tikwrc.solve.frame_kernels import KernelSetup, PcgSettings, simulate_frame_kernels

#: EN 1990 A2 (A2.4.4.2.2): the deck twist is measured over 3 m, for the standard gauge
TWIST_BASE, STANDARD_GAUGE = 3.0, 1.435
#: the twist is evaluated along the rail lines every this many m
TWIST_STEP = 0.5


@dataclass(frozen=True)
class FrameResult:
    """A 3D run: its model, history, summary and wall time (s); ``setup``: the kernel run's
    (None for the direct solve)."""

    model: FrameModel
    history: FrameHistory
    summary: dict
    wall_time: float
    setup: KernelSetup | None = None


def _body_rows(model: FrameModel) -> list[tuple[str, int]]:
    """(column, DOF) of every vehicle's body bounce, roll and lateral."""
    return [(f"vehicle{j}_body_{name}", model.system.vehicle_dof(j, f"body {name}"))
            for j in range(len(model.system.vehicles)) for name in ("bounce", "roll", "lateral")]


def node_series(model: FrameModel, u: np.ndarray, node: int, dof: int) -> np.ndarray:
    """The history of DOF ``dof`` (0…5: ux … rz) of frame node ``node`` (an index) in the coupled
    system's ``u`` (steps, DOFs); zero where a support holds it."""
    k = model.frame.free_index()[6 * node + dof]
    return u[:, k] if k >= 0 else np.zeros(len(u))


def deck_twist(model: FrameModel, u: np.ndarray) -> np.ndarray:
    """Per step, the largest deck twist (m per 3 m, scaled to the standard gauge): the change of
    the two rail lines' cant (left minus right vertical displacement) over 3 m, along them.
    Empty where the frame has fewer than two rail lines."""
    frame = model.frame
    if len(frame.rail_lines) < 2:
        return np.zeros(0)
    left, right = frame.rail_lines
    lo = max(frame.coordinates[left.nodes[0], 0], frame.coordinates[right.nodes[0], 0])
    hi = min(frame.coordinates[left.nodes[-1], 0], frame.coordinates[right.nodes[-1], 0])
    x = np.arange(lo, hi - TWIST_BASE + 1e-9, TWIST_STEP)
    if len(x) == 0:
        return np.zeros(0)
    spacing = abs(frame.coordinates[right.nodes[0], 2] - frame.coordinates[left.nodes[0], 2])
    if spacing <= 0.0:
        return np.zeros(0)

    def vertical(line, at):
        index, weights, _ = frame.free_rail_coupling(line, at)
        return np.einsum("pk,tpk->tp", weights, u[:, index])

    cant = [vertical(left, at) - vertical(right, at) for at in (x, x + TWIST_BASE)]
    return np.max(np.abs(cant[1] - cant[0]), axis=1) * STANDARD_GAUGE / spacing


def _solver_summary(history: FrameHistory, setup: KernelSetup | None) -> dict:
    """The linear solver's part of the summary: PCG's iterations per step and the kernel's
    preconditioner and times (None for the direct solve)."""
    if setup is None or history.iterations is None:
        return {"solver": "direct", "pcg_iterations_mean": None, "pcg_iterations_max": None, "kernel": None}
    steps = history.iterations[1:]
    return {"solver": "cg", "pcg_iterations_mean": float(steps.mean()) if len(steps) else 0.0,
            "pcg_iterations_max": int(steps.max(initial=0)),
            "kernel": {"preconditioner_window": setup.window if np.isfinite(setup.window) else None,
                       "preconditioner_band": setup.band, "table_entries": setup.table_entries,
                       "factor_seconds": setup.factor_seconds, "table_seconds": setup.table_seconds,
                       "seconds_per_step": setup.kernel_seconds / setup.kernel_steps if setup.kernel_steps else None}}


def summarize_frame(model: FrameModel, history: FrameHistory, wall_time: float,
                    setup: KernelSetup | None = None) -> dict:
    """The ``summary.json`` dictionary of a 3D run (SI units; keys are a public format);
    ``setup``: the kernel run's (None: the direct solve)."""
    frame, system = model.frame, model.system
    probes = []
    for node in model.probes:
        entry = {"node": int(frame.node_ids[node]), "xyz": [float(c) for c in frame.coordinates[node]]}
        for d, name in ((1, "uy"), (2, "uz")):
            series = node_series(model, history.u, node, d)
            entry[f"{name}_min"], entry[f"{name}_max"] = float(series.min()), float(series.max())
        probes.append(entry)
    lost = ~history.in_contact
    first_separation = float(history.t[np.argmax(lost.any(axis=1))]) if lost.any() else None
    bodies = []
    for column, dof in _body_rows(model):
        bodies.append({"name": column, "min": float(history.u[:, dof].min()), "max": float(history.u[:, dof].max())})
    twist = deck_twist(model, history.u)
    return {
        "scenario": model.scenario.name,
        "bridge_model": "frame",
        "structure": str(model.scenario.bridge.path),
        "frame": {"nodes": frame.n_nodes, "elements": frame.n_elements, "dofs": frame.n_dof,
                  "mass": frame.total_mass, "rail_lines": [line.name for line in frame.rail_lines],
                  "frequencies": [float(f) for f in model.frequencies], "modes": list(model.labels)},
        "vehicles": [v.name for v in system.vehicles],
        "dofs": system.n_dof,
        "steps": int(len(history.t) - 1),
        "dt": model.dt,
        "speed": system.speed,
        "scheme": model.scenario.solver.scheme,
        "alpha": model.scenario.solver.alpha if model.scenario.solver.scheme == "hht" else None,
        **_solver_summary(history, setup),
        "wall_time": wall_time,
        "probes": probes,
        "contact_force_min": float(history.contact_force.min()),
        "contact_force_max": float(history.contact_force.max()),
        "lateral_force_min": float(history.lateral_force.min()),
        "lateral_force_max": float(history.lateral_force.max()),
        "separated": bool(lost.any()),
        "first_separation_time": first_separation,
        "contact_passes_max": int(history.passes.max(initial=0)),
        "contact_passes_mean": float(history.passes[1:].mean()) if len(history.passes) > 1 else 0.0,
        "contact_unsettled_steps": int(history.unsettled.sum()),
        "bodies": bodies,
        "deck_twist_max": float(twist.max()) if len(twist) else None,
        "interrupted": history.interrupted,
        "diverged": history.divergence is not None,
        "divergence": history.divergence,
    }


def summary_scalars(summary: dict) -> dict:
    """The 3D summary's numbers flat (``probe<k>_uy_min``, ``<body column>_max`` …): what the
    shipped scenarios' goldens keep."""
    flat = {key: summary[key] for key in ("steps", "contact_force_min", "contact_force_max", "lateral_force_min",
                                          "lateral_force_max", "separated", "deck_twist_max")}
    for k, probe in enumerate(summary["probes"]):
        flat.update({f"probe{k}_{q}": probe[q] for q in ("uy_min", "uy_max", "uz_min", "uz_max")})
    for body in summary["bodies"]:
        flat[f"{body['name']}_min"], flat[f"{body['name']}_max"] = body["min"], body["max"]
    return flat


def history_columns(model: FrameModel, history: FrameHistory) -> tuple[list[str], list[np.ndarray]]:
    """history.csv's names and columns (see the module docstring)."""
    frame = model.frame
    names, columns = ["t"], [history.t]
    for node in model.probes:
        for d, name in ((0, "ux"), (1, "uy"), (2, "uz"), (3, "rx")):
            names.append(f"node{frame.node_ids[node]}_{name}")
            columns.append(node_series(model, history.u, node, d))
    system = model.system
    for axle in model.scenario.output.wheels:
        for side, letter in ((0, "l"), (1, "r")):
            w = 2 * axle + side
            names += [f"wheel{axle}{letter}_{q}" for q in ("displacement", "force", "lateral_force")]
            columns += [history.u[:, system.wheel_dof[w]], history.contact_force[:, w], history.lateral_force[:, w]]
    for column, dof in _body_rows(model):
        names.append(column)
        columns.append(history.u[:, dof])
    return names, columns


def plot_frame_history(model: FrameModel, history: FrameHistory, out_dir: Path) -> Path:
    """``history.png``: the paper's Figs. 25–28 for this run."""
    from tikwrc.output.plotting import _figure, _finish

    fig, axes = _figure((8, 9), rows=4)
    frame, system = model.frame, model.system
    for node in model.probes:
        axes[0].plot(history.t, 1e3 * node_series(model, history.u, node, 1), lw=1.0,
                     label=f"node {frame.node_ids[node]}")
    axes[0].set_ylabel("deck vertical (mm)")
    axes[1].plot(history.t, 1e3 * history.u[:, system.wheel_dof[0]], lw=1.0, label="front wheel, left rail")
    axes[1].plot(history.t, 1e3 * history.u[:, system.wheel_dof[1]], lw=0.8, ls="--", label="front wheel, right rail")
    axes[1].set_ylabel("wheel vertical (mm)")
    axes[2].plot(history.t, 1e-3 * history.contact_force[:, 0], lw=1.0, label="front wheel, left rail")
    axes[2].plot(history.t, 1e-3 * history.contact_force[:, 1], lw=0.8, ls="--", label="front wheel, right rail")
    axes[2].set_ylabel("contact force (kN)")
    axes[3].plot(history.t, 1e3 * history.u[:, system.vehicle_dof(0, "body lateral")], lw=1.0,
                 label=f"{system.vehicles[0].name} body")
    axes[3].set_ylabel("body lateral (mm)")
    axes[3].set_xlabel("t (s)")
    axes[0].set_title(model.scenario.name, fontsize=10)
    return _finish(fig, axes, Path(out_dir) / "history.png")


def run_frame(model: FrameModel) -> FrameResult:
    """The 3D crossing by its scenario's linear solver: the Taichi kernel (``cg``; Taichi
    initialised by the caller) or scipy's direct solve; Ctrl-C returns the steps finished."""
    started = time.perf_counter()
    solver = model.scenario.solver
    alpha = solver.alpha if solver.scheme == "hht" else 0.0
    setup = None
    if solver.linear_solver == "direct":
        history = simulate_frame_direct(model.system, model.dt, model.steps, interruptible=True,
                                        max_passes=solver.contact_max_iterations, alpha=alpha)
    else:
        settings = PcgSettings(tolerance=solver.cg_tolerance, max_iterations=solver.cg_max_iterations)
        history, setup = simulate_frame_kernels(model.system, model.dt, model.steps, interruptible=True,
                                                max_passes=solver.contact_max_iterations, alpha=alpha,
                                                settings=settings)
    wall = time.perf_counter() - started
    return FrameResult(model=model, history=history, summary=summarize_frame(model, history, wall, setup),
                       wall_time=wall, setup=setup)


def run_frame_into(model: FrameModel, out_dir: Path, plots: bool = True,
                   plotter: PlotWorker | None = None) -> tuple[FrameResult, list[Path]]:
    """Run and write summary.json, history.csv (every ``output.every``-th step and the last) and
    history.png (drawn by ``plotter`` where one is given) into ``out_dir``."""
    with output_folder(out_dir):
        result = run_frame(model)
        written = [out_dir / "summary.json", out_dir / "history.csv"]
        # a worker draws while the table is written
        figures = submit(plotter, ["tikwrc.output.frame_outputs:plot_frame_history"], model, result.history,
                         out_dir) if plots else None
        names, columns = history_columns(model, result.history)
        steps = len(result.history.t)
        rows = np.unique(np.concatenate([np.arange(0, steps, model.scenario.output.every), [steps - 1]]))
        write_columns(written[1], names, columns, rows=rows)
        if figures is not None:
            written += figures()
        write_summary(result.summary, written[0])
    return result, written


__all__ = ["FrameResult", "deck_twist", "history_columns", "node_series", "run_frame", "run_frame_into", "summarize_frame",
           "summary_scalars"]
