"""Speed sweeps: one run per speed, in parallel processes, neighbouring speeds together as the
batch axis of one kernel, into a resumable ``sweep.csv``.

Each speed runs the scenario until its last axle has left the bridge (a fixed
``solver.duration`` would not suit every speed). Rows are written as they finish, sorted by
speed, through an atomic rename, so an interrupted sweep keeps every finished row and
``resume`` runs only the missing speeds. A row depends only on its speed: the file is the same
whatever the number of workers or interruptions. ``sweep.json`` beside it records what the
sweep is, so a resume cannot mix two different sweeps.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tikwrc.base.errors import DivergedError, TikwrcError
from tikwrc.base.files import atomic_write_text
from tikwrc.base.forked import Forked, fork_available
from tikwrc.base.tables import numeric, read_rows, row_cells, write_table
from tikwrc.config.frame_scenario import FrameScenario
from tikwrc.models.standards import simply_supported_frequencies
from tikwrc.output.outdir import output_folder
from tikwrc.studies.batches import (
    CHECK,
    check_resume,
    digest,
    read_checked_rows,
    run_in_pool,
    scenario_identity,
    warn_dropped,
    with_check,
)

if TYPE_CHECKING:
    from tikwrc.output.runner import BatchRun

_log = logging.getLogger(__name__)

BASE_COLUMNS = ("speed", "speed_ratio", "daf", "midspan_displacement_min", "midspan_displacement_max",
                "midspan_acceleration_max_abs", "static_midspan_displacement", "contact_force_min",
                "contact_force_max", "separated", "first_separation_time", "steps", "cg_iterations_mean")
SPAN_KEYS = ("daf", "midspan_displacement_min", "midspan_acceleration_max_abs")
#: a 3D sweep's columns (a frame bridge): the first probe node's vertical extremes, the wheels'
#: forces, the deck twist and the bodies' largest roll (rad) and sway (m)
FRAME_COLUMNS = ("speed", "speed_ratio", "midspan_displacement_min", "midspan_displacement_max", "contact_force_min",
                 "contact_force_max", "lateral_force_min", "lateral_force_max", "separated", "deck_twist_max",
                 "body_roll_max_abs", "body_lateral_max_abs", "steps")
#: the scenario keys a sweep sets per row: not part of its identity
PER_ROW_KEYS = ("speed", "solver.duration")
#: speeds run together as one batch of the kernel (``tikwrc sweep --batch``): about 1.8x one by
#: one on 2 cores (scripts/bench_sweep.py; see the README's "Speed sweeps")
DEFAULT_BATCH = 4
#: a batch's summaries go to a forked child only where one of them takes this long (s): while a
#: child runs, this process pays for every page it writes (copy on write), measured at 0.07 s
#: while a batch of 4 speeds of ``montecarlo_fra`` was built beside a child, whose summaries
#: (0.02 s each) it would have saved less than that
FORK_MINIMUM_SECONDS = 0.05


class SweepError(TikwrcError, ValueError):
    """A sweep that cannot start (bad grid, or a resume of a different sweep)."""


def grid(start: float, stop: float, step: float) -> np.ndarray:
    """``start, start + step, …`` up to ``stop`` inclusive (to 1e-9 of a step)."""
    if step <= 0.0 or stop < start:
        raise SweepError(f"expected START <= STOP and STEP > 0, got {start:g}:{stop:g}:{step:g}")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    return start + step * np.arange(count)


def first_span_frequency(scenario) -> float:
    """f1 (Hz) of the first span alone, simply supported: (π/L)² √(EI/m) / 2π."""
    b = scenario.bridge
    return float(simply_supported_frequencies(b.spans[0], b.E[0] * b.I[0], b.mass_per_length[0], 1)[0])


def speed_ratio(scenario, speed: float) -> float:
    """c / (2 L f1) with L and f1 of the first span."""
    return speed / (2.0 * scenario.bridge.spans[0] * first_span_frequency(scenario))


def columns(n_spans: int) -> tuple[str, ...]:
    """``sweep.csv``'s header: the base columns, each span's, and the row check."""
    return BASE_COLUMNS + tuple(f"span{s + 1}_{key}" for s in range(n_spans) for key in SPAN_KEYS) + (CHECK,)


def frame_columns() -> tuple[str, ...]:
    """A 3D sweep's ``sweep.csv`` header."""
    return FRAME_COLUMNS + (CHECK,)


def frame_speed_ratio(model, speed: float) -> float:
    """c / (2 L f_v) of a frame bridge: L between its supports, f_v its first vertical mode
    (NaN when none is among its lowest)."""
    vertical = [f for f, label in zip(model.frequencies, model.labels) if label == "vertical"]
    return speed / (2.0 * model.length * vertical[0]) if vertical else math.nan


def _frame_row(scenario_path: str, overrides: list[str], speed: float, scenario_digest: str | None,
               arch: str = "cpu") -> dict:
    """One 3D sweep row (a frame bridge), as :func:`run_speed`."""
    from tikwrc.config.frame_model import build_frame_model
    from tikwrc.config.frame_scenario import frame_scenario_from_dict
    from tikwrc.config.scenario import load_scenario_data
    from tikwrc.output.frame_outputs import run_frame

    data, source = load_scenario_data(scenario_path, overrides)
    scenario = frame_scenario_from_dict(data, source, tuple(overrides))
    if scenario_digest is not None and digest(scenario_identity(scenario, PER_ROW_KEYS)) != scenario_digest:
        raise SweepError(f"{scenario_path}: the scenario changed while the sweep ran; its rows would mix two models")
    scenario = dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, duration=None))
    model = build_frame_model(scenario)
    if scenario.solver.linear_solver == "cg":
        from tikwrc import runtime

        runtime.init(arch)
    summary = run_frame(model).summary
    if summary["diverged"]:
        raise DivergedError(f"{scenario_path}: at speed {speed:g} m/s the run diverged ({summary['divergence']})")
    if summary["interrupted"]:
        raise KeyboardInterrupt
    bodies = summary["bodies"]
    return {"speed": float(speed), "speed_ratio": frame_speed_ratio(model, float(speed)),
            "midspan_displacement_min": summary["probes"][0]["uy_min"],
            "midspan_displacement_max": summary["probes"][0]["uy_max"],
            **{key: summary[key] for key in ("contact_force_min", "contact_force_max", "lateral_force_min",
                                             "lateral_force_max", "separated", "deck_twist_max", "steps")},
            "body_roll_max_abs": max(max(abs(b["min"]), abs(b["max"])) for b in bodies if b["name"].endswith("roll")),
            "body_lateral_max_abs": max(max(abs(b["min"]), abs(b["max"])) for b in bodies
                                        if b["name"].endswith("lateral"))}


def _sweep_overrides(overrides: tuple[str, ...], speed: float) -> list[str]:
    """The run's overrides at this speed; any solver.duration is dropped (see module docstring)."""
    kept = [o for o in overrides if not o.partition("=")[0].strip() == "solver.duration"]
    return kept + [f"speed={speed!r}"]


def _speed_scenario(scenario_path: str, overrides: tuple[str, ...], speed: float, scenario_digest: str | None):
    """The 2D scenario at ``speed``, without a fixed duration; one changed since the sweep's
    ``scenario_digest`` was taken is refused."""
    from tikwrc.config.scenario import load_scenario

    scenario = load_scenario(scenario_path, _sweep_overrides(overrides, speed))
    if scenario_digest is not None and digest(scenario_identity(scenario, PER_ROW_KEYS)) != scenario_digest:
        raise SweepError(f"{scenario_path}: the scenario changed while the sweep ran; its rows would mix two models")
    return dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, duration=None))


def _row(scenario_path: str, scenario, speed: float, summary: dict) -> dict:
    """A 2D sweep row of the run at ``speed`` (m/s) that gave ``summary``."""
    if summary["diverged"]:
        raise DivergedError(f"{scenario_path}: at speed {speed:g} m/s the run diverged ({summary['divergence']})")
    row = {key: summary[key] for key in BASE_COLUMNS if key in summary}
    row["speed"] = float(speed)
    row["speed_ratio"] = speed_ratio(scenario, float(speed))
    for span in summary["spans"]:
        for key in SPAN_KEYS:
            row[f"span{span['span']}_{key}"] = span[key]
    return row


def run_speed(scenario_path: str, overrides: tuple[str, ...], speed: float, arch: str = "cpu",
              scenario_digest: str | None = None) -> dict:
    """One sweep row: run the scenario at ``speed`` (m/s), without a fixed duration.

    ``scenario_digest``: the sweep's resolved scenario; a file changed since is refused. Raises
    KeyboardInterrupt if the run was interrupted (a partial crossing is not a row)."""
    from tikwrc import runtime
    from tikwrc.config.frame_scenario import is_frame
    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario_data
    from tikwrc.output.runner import run

    if is_frame(load_scenario_data(scenario_path, _sweep_overrides(overrides, speed))[0]):
        return _frame_row(scenario_path, _sweep_overrides(overrides, speed), speed, scenario_digest, arch)
    runtime.init(arch)
    scenario = _speed_scenario(scenario_path, overrides, speed, scenario_digest)
    summary = run(build(scenario), arch=arch).summary
    if summary["interrupted"]:
        raise KeyboardInterrupt
    return _row(scenario_path, scenario, speed, summary)


def run_speeds(scenario_path: str, overrides: tuple[str, ...], speeds: Sequence[float], arch: str = "cpu",
               scenario_digest: str | None = None, cpu_threads: int | None = None) -> tuple[list[dict | None], bool]:
    """Sweep rows of several speeds run as one batch of the kernel, a thread a speed (see
    :func:`tikwrc.output.runner.launch_batch`): the scenario's model is the same at every speed
    but for its motion and step count. Returns the rows in the speeds' order and whether Ctrl-C
    stopped the batch; a stopped batch has the rows of the speeds that had reached their end (the
    faster ones first) and None for the others. A frame bridge's speeds run one by one (the 3D
    kernel takes one crossing), and so do models the packing cannot batch (with a warning).
    ``cpu_threads``: Taichi's threads, where this call initialises it."""
    batch = start_speeds(scenario_path, overrides, speeds, arch, scenario_digest, cpu_threads)
    return batch.rows(batch.summaries())


@dataclass
class SpeedBatch:
    """A batch of speeds whose crossings have run: the rows already made (the speeds run one by
    one) and the batch run whose summaries the other rows still need (:meth:`summaries`, which
    a caller may compute in another process meanwhile, then :meth:`rows`)."""

    scenario_path: str
    speeds: tuple[float, ...]
    made: list[dict | None]
    interrupted: bool
    scenarios: list = field(default_factory=list)
    run: BatchRun | None = None  # the batched speeds' run

    def pending(self) -> list[int]:
        """The batched speeds (indices) that reached their end: the rows still to make."""
        if self.run is None:
            return []
        return [k for k, history in enumerate(self.run.histories) if not history.interrupted]

    def summaries(self, part: slice = slice(None)) -> list[dict]:
        """The ``part`` of :meth:`pending`'s summaries."""
        run = self.run
        return [] if run is None else [run.summary(k) for k in self.pending()[part]]

    def rows(self, summaries: Sequence[dict]) -> tuple[list[dict | None], bool]:
        """The rows in the speeds' order (None: not reached) from the pending speeds'
        ``summaries``, and whether Ctrl-C stopped the batch."""
        rows = list(self.made)
        for k, summary in zip(self.pending(), summaries):
            rows[k] = _row(self.scenario_path, self.scenarios[k], self.speeds[k], summary)
        return rows, self.interrupted or any(row is None for row in rows)


def start_speeds(scenario_path: str, overrides: tuple[str, ...], speeds: Sequence[float], arch: str = "cpu",
                 scenario_digest: str | None = None, cpu_threads: int | None = None) -> SpeedBatch:
    """:func:`run_speeds` up to the summaries of the batched speeds."""
    from tikwrc import runtime
    from tikwrc.config.frame_scenario import is_frame
    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario_data
    from tikwrc.output.runner import BatchError, launch_batch, run

    speeds = tuple(speeds)
    made: list[dict | None] = [None] * len(speeds)
    if len(speeds) == 1 or is_frame(load_scenario_data(scenario_path, _sweep_overrides(overrides, speeds[0]))[0]):
        for k, speed in enumerate(speeds):
            try:
                made[k] = run_speed(scenario_path, overrides, speed, arch, scenario_digest)
            except KeyboardInterrupt:
                return SpeedBatch(scenario_path, speeds, made, True)
        return SpeedBatch(scenario_path, speeds, made, False)
    runtime.init(arch, cpu_threads)
    scenarios = [_speed_scenario(scenario_path, overrides, speed, scenario_digest) for speed in speeds]
    models = [build(scenarios[0])]
    models += [build(scenario, like=models[0]) for scenario in scenarios[1:]]  # the same bridge and rail
    try:
        return SpeedBatch(scenario_path, speeds, made, False, scenarios, launch_batch(models, arch=arch))
    except BatchError as err:
        _log.warning("%s; its speeds run one by one", err)
    interrupted = False
    for k, model in enumerate(models):
        summary = run(model, arch=arch).summary
        if summary["interrupted"]:
            interrupted = True
            break
        made[k] = _row(scenario_path, scenarios[k], speeds[k], summary)
    return SpeedBatch(scenario_path, speeds, made, interrupted)


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep is: the scenario file, its overrides, the speeds (m/s) and the resolved
    scenario (see :func:`tikwrc.studies.batches.scenario_identity`) its rows depend on."""

    scenario: str
    overrides: tuple[str, ...]
    speeds: tuple[float, ...]
    resolved: dict = field(default_factory=dict, compare=False)

    def identity(self) -> dict:
        return {"speeds": [float(v) for v in self.speeds], **{f"scenario.{k}": v for k, v in self.resolved.items()}}

    @property
    def digest(self) -> str:
        return digest(self.identity())

    def to_json(self) -> str:
        return json.dumps({"scenario": self.scenario, "overrides": list(self.overrides),
                           "speeds": [float(v) for v in self.speeds], "digest": self.digest,
                           "resolved": self.resolved}, indent=2) + "\n"


Task = tuple[tuple[int, ...], str, tuple[str, ...], tuple[float, ...], str, str, int | None]


def _start_task(task: Task) -> tuple[tuple[int, ...], SpeedBatch]:
    """A batch of speeds started (:func:`start_speeds`), with its speeds' indices."""
    return task[0], start_speeds(*task[1:])


def _indexed(indices: tuple[int, ...], rows: list[dict | None], interrupted: bool
             ) -> tuple[list[tuple[int, dict]], bool]:
    return [(index, row) for index, row in zip(indices, rows) if row is not None], interrupted


def _run_task(task: Task) -> tuple[list[tuple[int, dict]], bool]:
    """A batch of speeds (:func:`run_speeds`): its rows by speed index, and whether Ctrl-C
    stopped it."""
    return _indexed(task[0], *run_speeds(*task[1:]))


class _Summaries:
    """A batch's summaries under way (:func:`_start_summaries`): those made here, and a forked
    child's (the rest), if any."""

    def __init__(self, here: list[dict], forked: Forked | None = None) -> None:
        self.here, self.forked = here, forked

    def result(self) -> list[dict]:
        """Every pending speed's summary, in order."""
        try:
            return self.here + (self.forked.result() if self.forked is not None else [])
        finally:
            self.cancel()

    def cancel(self) -> None:
        if self.forked is not None:
            self.forked.cancel()


def _start_summaries(batch: SpeedBatch, last: bool) -> _Summaries:
    """Begin ``batch``'s summaries: the first here, timed; the others in a forked child where it
    took at least :data:`FORK_MINIMUM_SECONDS` (on the last batch, with nothing to overlap,
    shared between the child and this process), else here."""
    count = len(batch.pending())
    started = time.perf_counter()
    here = batch.summaries(slice(0, 1))
    if count < 2 or time.perf_counter() - started < FORK_MINIMUM_SECONDS or not fork_available():
        return _Summaries(here + batch.summaries(slice(1, None)))
    split = (count + 1) // 2 if last else 1
    summaries = _Summaries(here, Forked(batch.summaries, slice(split, None)))
    try:
        summaries.here += batch.summaries(slice(1, split))
    except BaseException:
        summaries.cancel()
        raise
    return summaries


def _run_in_turn(tasks: Sequence[Task], keep_all: Callable[[list[tuple[int, dict]], bool], None]) -> None:
    """The batches one after another in this process. Where a batch's summaries (its quasi-static
    references above all) are slow enough to be worth a fork (:func:`_start_summaries`), all but
    the first are computed in a forked child (:class:`tikwrc.base.forked.Forked`) while this
    process builds and runs the next batch, and the last batch's are shared between a child and
    this process: so a batch's serial work takes the core its neighbour's serial work leaves
    idle. Ctrl-C, or an error, keeps the rows of the batch before the one it stopped."""
    waiting: tuple[tuple[int, ...], SpeedBatch, _Summaries] | None = None

    def collect() -> None:
        nonlocal waiting
        if waiting is not None:
            indices, batch, summaries = waiting
            waiting = None
            keep_all(*_indexed(indices, *batch.rows(summaries.result())))

    try:
        for n, task in enumerate(tasks):
            try:
                indices, batch = _start_task(task)
            except BaseException:  # Ctrl-C, or an error: the batch before had ended, its rows are kept
                collect()
                raise
            collect()
            last = n == len(tasks) - 1 or batch.interrupted
            summaries = _start_summaries(batch, last)
            if last:
                keep_all(*_indexed(indices, *batch.rows(summaries.result())))
            else:
                waiting = (indices, batch, summaries)
    finally:
        if waiting is not None:
            waiting[2].cancel()


def _resumed_rows(plan: SweepPlan, csv_path: Path, plan_path: Path, header: tuple[str, ...]) -> dict[int, dict]:
    """The rows of an earlier run of ``plan`` that pass every check, by speed index; a bad row is
    dropped with a warning (its speed runs again); a different sweep is refused."""
    check_resume(plan_path, csv_path, plan.identity(), ("speeds",), "was written by a different sweep", SweepError)
    back = read_checked_rows(csv_path, plan.digest, header)
    dropped = list(back.dropped)
    rows: dict[int, dict] = {}
    for cells in back.rows:
        speed = float(cells[0])
        index = next((i for i, s in enumerate(plan.speeds) if math.isclose(s, speed, rel_tol=1e-12)), None)
        if index is None:
            dropped.append(f"speed {cells[0]} m/s: not a speed of this sweep")
        elif index in rows and rows[index] != dict(zip(header, cells)):
            dropped.append(f"speed {cells[0]} m/s: two different rows")
            rows.pop(index)
        else:
            rows[index] = dict(zip(header, cells))
    warn_dropped(csv_path, dropped, "speed")
    return rows


def _check_swept_speed(scenario) -> None:
    """A sweep sets the scenario's speed: refuse a train or vehicle that keeps a speed of its own
    (its rows would all run it at that one speed, labelled with the sweep's). A frame scenario's
    vehicles all run at its speed."""
    if not hasattr(scenario, "motion"):
        return
    movers = [(spec.key, spec) for spec in scenario.trains]
    movers += [(f"vehicles.{i}", spec) for i, spec in enumerate(scenario.vehicles)]
    for key, spec in movers:
        own = spec.motion
        if own is not None and (own.axis is not None or own.speed != scenario.speed
                                or own.acceleration != scenario.motion.acceleration):
            raise SweepError(f"{scenario.source}: {key}.speed: a sweep sets the scenario's speed, and this one has "
                             f"its own; remove its speed (or acceleration) to sweep it")


def run_sweep(plan: SweepPlan, out_dir: Path, n_spans: int, workers: int = 1, resume: bool = False,
              arch: str = "cpu", progress: Callable[[int, int], None] | None = None,
              scenario=None, header: tuple[str, ...] | None = None,
              batch: int = DEFAULT_BATCH) -> tuple[dict[int, dict], bool]:
    """Run every speed of ``plan`` not yet in ``out_dir/sweep.csv``; returns (rows, interrupted).

    ``scenario`` (the plan's scenario loaded, default: loaded here) gives the sweep its
    identity; ``header`` the table's columns (default :func:`columns` of ``n_spans``; a frame
    bridge's: :func:`frame_columns`). ``batch`` speeds, neighbours in the plan, run together as
    the batch axis of one kernel (see :func:`run_speeds`; a row is the same either way; a frame
    bridge's one by one). Rows
    carried over by ``resume`` are kept as the text they were written with; a finished sweep is
    not overwritten without ``resume``. The folder is locked for the sweep.
    """
    if batch < 1:
        raise SweepError("--batch must be at least 1")
    if scenario is None:
        from tikwrc.config.scenario import load_scenario

        scenario = load_scenario(plan.scenario, plan.overrides)
    _check_swept_speed(scenario)
    if isinstance(scenario, FrameScenario):
        batch = 1  # the 3D kernel takes one crossing: its speeds are tasks of their own
    plan = dataclasses.replace(plan, resolved=scenario_identity(scenario, PER_ROW_KEYS))
    out_dir = Path(out_dir)
    with output_folder(out_dir):
        return _run_sweep(plan, out_dir, header or columns(n_spans), workers, resume, arch, progress, batch)


def _run_sweep(plan: SweepPlan, out_dir: Path, header: tuple[str, ...], workers: int, resume: bool, arch: str,
               progress: Callable[[int, int], None] | None, batch: int) -> tuple[dict[int, dict], bool]:
    csv_path, plan_path = out_dir / "sweep.csv", out_dir / "sweep.json"
    rows: dict[int, dict] = {}
    if resume and csv_path.exists():
        rows = _resumed_rows(plan, csv_path, plan_path, header)
    elif csv_path.exists() and csv_path.read_bytes().count(b"\n") > 1:
        raise SweepError(f"{csv_path} already holds a sweep; --resume continues it, or choose another --out")
    atomic_write_text(plan_path, plan.to_json())
    write_table(csv_path, header, rows)
    todo = [i for i in range(len(plan.speeds)) if i not in rows]
    total = len(plan.speeds)

    def keep(index: int, row: dict) -> None:
        rows[index] = dict(zip(header, with_check(plan.digest, header, row_cells(header[:-1], row))))
        write_table(csv_path, header, rows)
        if progress is not None:
            progress(len(rows), total)

    if progress is not None:
        progress(len(rows), total)
    def keep_all(found: list[tuple[int, dict]], interrupted: bool) -> None:
        for index, row in found:
            keep(index, row)
        if interrupted:
            raise KeyboardInterrupt

    # each local process gets its share of the cores (a batch's speeds are its threads)
    threads = None if workers <= 1 or len(todo) <= batch else max(1, (os.cpu_count() or 1) // workers)
    groups = [tuple(todo[i:i + batch]) for i in range(0, len(todo), batch)]
    tasks = [(group, plan.scenario, plan.overrides, tuple(plan.speeds[i] for i in group), arch, digest(plan.resolved),
              threads) for group in groups]
    try:
        if workers <= 1 or len(tasks) <= 1:
            _run_in_turn(tasks, keep_all)
        else:
            run_in_pool(_run_task, tasks, workers, lambda task, result: keep_all(*result), what="speed")
    except KeyboardInterrupt:
        return rows, True
    return rows, False


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and numeric values of a ``sweep.csv`` (booleans as 0/1, empty cells as NaN)."""
    header, rows, _ = read_rows(path)
    return header, numeric(rows)
