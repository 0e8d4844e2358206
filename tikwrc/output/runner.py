"""Run a built model with the chosen solver and write its outputs (the library side of
``tikwrc run``; the CLI only parses, calls this and reports)."""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tikwrc.base.errors import OutputError, TikwrcError
from tikwrc.base.registry import LINEAR_SOLVERS
from tikwrc.base.threads import pinned
from tikwrc.config.model import Model
from tikwrc.models.settings import ProgressCallback
from tikwrc.output.plot_worker import PlotWorker, submit
from tikwrc.output.results import (
    Result,
    history_figures,
    static_load_effects,
    summarize,
    write_envelopes_csv,
    write_history_csv,
    write_summary,
)

_log = logging.getLogger(__name__)

class SolverChoiceError(TikwrcError, ValueError):
    """A linear solver that the run cannot use."""


@pinned
def run(model: Model, solver: str | None = None, arch: str | None = None,
        progress: ProgressCallback | None = None, spool_folder: str | None = None) -> Result:
    """Run ``model`` with the Taichi PCG solver (``cg``) or the scipy reference (``direct``).

    ``solver`` defaults to the scenario's ``solver.linear_solver``; a large history is spooled to
    ``spool_folder`` (default: the temporary folder; see :class:`tikwrc.solve.recording.HistorySpool`).
    """
    solver = solver or model.scenario.solver.linear_solver
    LINEAR_SOLVERS.lookup(solver, SolverChoiceError)
    if solver == "direct" and model.stability is not None:
        raise SolverChoiceError(f"--solver direct is the implicit schemes' reference; scheme "
                         f"{model.settings.scheme!r} is explicit")
    output = model.scenario.output
    effects = output.envelopes or bool(output.moment_probes) or bool(output.shear_probes)
    if solver == "direct" and effects:
        key = "output.envelopes" if output.envelopes else "output.moment_probes" if output.moment_probes \
            else "output.shear_probes"
        raise SolverChoiceError(f"{key}: the load effects are recovered by the Taichi kernels; the direct "
                                "reference solver does not recover them (use --solver cg)")
    used_arch = None
    if solver == "cg":
        from tikwrc import runtime
        from tikwrc.solve.driver import simulate

        used_arch = runtime.require(arch)  # initialised by the entry point (CLI, tikwrc.api, a worker)
        started = time.perf_counter()
        history = simulate(model.system, model.settings, model.probes, progress=progress,
                           spool_folder=spool_folder, load_effects=effects)[0]
    else:
        from tikwrc.solve.direct import simulate_direct

        started = time.perf_counter()
        history = simulate_direct(model.system, model.settings, model.probes, progress=progress)
    wall = time.perf_counter() - started
    # an explicit scheme solves no linear system: its summary says so instead of "cg"
    label = "explicit" if model.stability is not None else solver
    static_effects = static_load_effects(model, history) if history.load_effects is not None else None
    summary = summarize(model, history, wall, label, used_arch, static_effects=static_effects)
    return Result(model=model, history=history, summary=summary, timings=_timings(history, wall),
                  static_effects=static_effects)


class BatchError(TikwrcError, ValueError):
    """Models that cannot run as one batch."""


@dataclasses.dataclass
class BatchRun:
    """A batch's crossings, run (:func:`launch_batch`) and not yet summarised: each model's
    history, the batch's wall time, the solver's label and the backend."""

    models: list[Model]
    histories: list
    wall: float
    label: str
    arch: str | None

    @pinned
    def summary(self, k: int) -> dict:
        """Sample ``k``'s ``summary.json`` dictionary (see :func:`tikwrc.output.results.summarize`)."""
        return summarize(self.models[k], self.histories[k], self.wall, self.label, self.arch)

    def results(self) -> list[Result]:
        """Each model's :class:`Result`, summarised here."""
        return [Result(model=model, history=history, summary=self.summary(k), timings={"run": self.wall})
                for k, (model, history) in enumerate(zip(self.models, self.histories))]


@pinned
def launch_batch(models: Sequence[Model], arch: str | None = None,
                 progress: ProgressCallback | None = None) -> BatchRun:
    """Run ``models`` as one batch of the Taichi kernel, a thread a sample: one scenario at
    several speeds (a sweep's), the same model otherwise — the caller makes sure of that; here
    the solver settings (but the step count), the DOFs, axles and motions are checked. Each
    model runs its own steps (each stops at its end, the batch at the last); an interrupted
    one's history is marked so where it had not reached its end. The summaries are left to the
    caller (:meth:`BatchRun.summary`, :meth:`BatchRun.results`), which may compute them
    elsewhere meanwhile."""
    from tikwrc import runtime
    from tikwrc.solve.driver import simulate

    models = list(models)
    first = models[0]
    for model in models[1:]:
        same = (dataclasses.replace(model.settings, steps=first.settings.steps) == first.settings
                and model.system.n_dof == first.system.n_dof and model.system.n_axles == first.system.n_axles
                and len(model.system.motions) == len(first.system.motions) and model.stability == first.stability)
        if not same:
            raise BatchError(f"{model.scenario.name}: a batch's models must differ only in their motion "
                             f"(solver settings, DOFs, axles and motions as {first.scenario.name}'s)")
    used_arch = runtime.require(arch)
    started = time.perf_counter()
    try:
        histories = simulate(first.system, first.settings, first.probes, progress=progress, parallel_samples=True,
                             samples=[model.system for model in models],
                             steps=[model.settings.steps for model in models])
    except ValueError as err:  # what the packing refuses in a batch (rail profiles on different grids)
        raise BatchError(f"{first.scenario.name}: these models cannot run as one batch ({err})") from err
    wall = time.perf_counter() - started
    label = "explicit" if first.stability is not None else "cg"
    return BatchRun(models=models, histories=histories, wall=wall, label=label, arch=used_arch)


@pinned
def run_together(models: Sequence[Model], arch: str | None = None,
                 progress: ProgressCallback | None = None) -> list[Result]:
    """:func:`launch_batch` and each model's summary: their results in order, each as :func:`run`
    gives it (without load effects), an interrupted one marked so where it had not reached its
    end."""
    if not models:
        return []
    return launch_batch(models, arch, progress).results()


def _timings(history, wall: float) -> dict[str, float]:
    """The run's wall time split into the first launch's kernel compile or cache load (its time
    beyond its steps at the later launches' median rate) and the time loop."""
    if len(history.chunks) < 2:
        return {"run": wall}
    rate = float(np.median([seconds / steps for steps, seconds in history.chunks[1:]]))
    steps, seconds = history.chunks[0]
    load = max(seconds - rate * steps, 0.0)
    return {"kernel load": load, "run": wall - load}


#: bytes of one ``history.csv`` cell (``%.10g`` and its comma, at most)
CSV_CELL_BYTES = 18
#: the PNG plots and summary.json together, at most (bytes)
PLOTS_BYTES = 2_000_000


def expected_output_bytes(model: Model, plots: bool = True) -> int:
    """An upper estimate of what :func:`write_outputs` writes for ``model`` (bytes)."""
    probes = model.probes
    columns = 1 + 2 * len(probes.x) + 3 * len(probes.wheels)
    csv = (model.settings.steps // model.scenario.output.every + 2) * columns * CSV_CELL_BYTES
    spool = model.size.disk_bytes if model.size is not None else 0
    return csv + spool + (PLOTS_BYTES if plots else 100_000)


def run_into(model: Model, out_dir: Path, solver: str | None = None, arch: str | None = None,
             progress: ProgressCallback | None = None, plots: bool = True,
             plotter: PlotWorker | None = None) -> tuple[Result, list[Path]]:
    """:func:`run` into ``out_dir`` — checked and locked before the run (see :mod:`tikwrc.output.outdir`),
    its large histories spooled there — then :func:`write_outputs` (the plots drawn by ``plotter``
    where one is given); the result and the files."""
    from tikwrc.output.outdir import output_folder

    out_dir = Path(out_dir)
    with output_folder(out_dir, expected_output_bytes(model, plots=plots)):
        result = run(model, solver=solver, arch=arch, progress=progress, spool_folder=str(out_dir))
        return result, write_outputs(result, out_dir, plots=plots, plotter=plotter)


def write_outputs(result: Result, out_dir: Path, plots: bool = True, plotter: PlotWorker | None = None) -> list[Path]:
    """Write ``summary.json``, ``history.csv`` and the PNG plots (drawn by ``plotter`` where one
    is given, see :mod:`tikwrc.output.plot_worker`) into ``out_dir``."""
    out_dir = Path(out_dir)
    written = [out_dir / "summary.json", out_dir / "history.csv"]
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        write_summary(result.summary, written[0])  # the smallest first: it survives a disk that fills
        # a worker draws while the tables are written; without one, the plots follow them
        figures = submit(plotter, history_figures(result), result, out_dir) if plots else None
        write_history_csv(result.history, written[1], result.model.scenario.output.every)
        if result.history.load_effects is not None and result.model.scenario.output.envelopes:
            written.append(out_dir / "envelopes.csv")
            write_envelopes_csv(result, written[-1])
        result.timings["files"] = time.perf_counter() - started
        if figures is not None:
            started = time.perf_counter()
            written += figures()
            result.timings["plots"] = time.perf_counter() - started  # the wait for a worker's
    except OSError as err:
        kept = [p.name for p in written if p.exists()]
        raise OutputError(f"{out_dir}: writing the outputs failed ({err.strerror or err}); "
                          f"{', '.join(kept) if kept else 'nothing'} written") from None
    return written
