"""Monte Carlo studies over random track (the library side of ``tikwrc montecarlo``).

Sample k of a study with seed S is the scenario's crossing on the rail profile drawn from
``SeedSequence(S, spawn_key=(k,))`` (:func:`tikwrc.models.irregularity.random_profile`). Samples run
in batches: a batch's samples advance together in one set of kernel launches, one thread each,
and batches run in this process, in a pool of local processes, or on the workers of a Dask
cluster. A sample's row depends on (S, k) alone — not on its batch, the worker count, the
scheduler or interruptions — because each sample is the same serial arithmetic whatever runs
beside it, and its cells are written as text that reads back to the same value.

The output folder holds ``study.json`` (what the study is; a resume must match it),
``samples.csv`` (a row per finished sample, appended as each finishes and sorted when the study
stops), ``stats.json`` and, from the CLI, the plots.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tikwrc.base.errors import DivergedError, TikwrcError
from tikwrc.base.files import atomic_write_text
from tikwrc.base.statistics import CONFIDENCE, PERCENTILES, RESAMPLES, describe, proportion
from tikwrc.base.tables import append_row, numeric, row_cells, write_table
from tikwrc.base.threads import pinned, side_by_side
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

_log = logging.getLogger(__name__)
#: the scenario keys a study sets per sample: not part of its identity
PER_SAMPLE_KEYS = ("irregularity.seed", "irregularity.sample")

#: the peak quantities of ``summary.json`` a sample's row keeps, under the same names
QUANTITIES = ("daf", "midspan_displacement_min", "midspan_displacement_max", "midspan_acceleration_max_abs",
              "static_midspan_displacement", "contact_force_min", "contact_force_max", "contact_unloading_max",
              "separated", "first_separation_time", "wheel_displacement_min", "wheel_displacement_max",
              "wheel_displacement_final", "cg_iterations_max", "cg_unconverged_steps", "contact_unsettled_steps")
SPAN_KEYS = ("daf", "midspan_displacement_min", "midspan_acceleration_max_abs")
#: quantities given a histogram and a running-mean plot
PLOTTED = ("daf", "midspan_acceleration_max_abs", "contact_unloading_max", "midspan_displacement_min")
#: columns that are bookkeeping, not outcomes: no statistics
_NOT_STATISTICS = ("sample", "seed", "separated", "cg_iterations_max", "cg_unconverged_steps",
                   "contact_unsettled_steps", CHECK)
DEFAULT_BATCH = 4

if TYPE_CHECKING:
    from tikwrc.config.model import Model


class StudyError(TikwrcError, ValueError):
    """A study that cannot start: a bad option, or a resume of a different study."""


def columns(n_spans: int) -> tuple[str, ...]:
    """``samples.csv``'s header: sample, seed, the quantities, then each span's (several spans)."""
    spans = tuple(f"span{s + 1}_{key}" for s in range(n_spans) for key in SPAN_KEYS) if n_spans > 1 else ()
    return ("sample", "seed") + QUANTITIES + spans + (CHECK,)


@dataclass(frozen=True)
class Study:
    """What a study is: the scenario file (absolute path), its ``--set`` overrides, the seed,
    how many samples (indices 0 … samples − 1), and the resolved scenario (see
    :func:`tikwrc.studies.batches.scenario_identity`) that its rows depend on."""

    scenario: str
    overrides: tuple[str, ...]
    seed: int
    samples: int
    resolved: dict = dataclasses.field(default_factory=dict, compare=False)

    def identity(self) -> dict:
        """What must match for a resume (the sample count may grow; the file may move)."""
        return {"seed": self.seed, **{f"scenario.{k}": v for k, v in self.resolved.items()}}

    @property
    def digest(self) -> str:
        return digest(self.identity())

    def to_json(self) -> str:
        return json.dumps({"scenario": self.scenario, "overrides": list(self.overrides), "seed": self.seed,
                           "samples": self.samples, "digest": self.digest, "resolved": self.resolved},
                          indent=2) + "\n"


def check_random(scenario) -> None:
    """A study needs a random profile; raise the scenario's error if it has none."""
    kind = scenario.irregularity.kind
    if kind != "psd":
        raise scenario.error("irregularity.kind", f"a Monte Carlo study draws random rail profiles, but the "
                                                  f"irregularity is {kind!r}; set kind = \"psd\" (with psd or psd_file)")


def sample_row(summary: dict, sample: int, seed: int) -> dict:
    """A sample's ``samples.csv`` row from its ``summary.json`` dictionary."""
    row: dict[str, Any] = {"sample": sample, "seed": seed}
    row.update({key: summary.get(key) for key in QUANTITIES})
    if len(summary["spans"]) > 1:
        for span in summary["spans"]:
            row.update({f"span{span['span']}_{key}": span[key] for key in SPAN_KEYS})
    return row


@pinned
def run_batch(model, seed: int, samples: Sequence[int]) -> list[dict]:
    """Run samples ``samples`` of study ``seed`` together on ``model``; their rows, in order.

    Raises KeyboardInterrupt if the run was interrupted (a partial sample is not a sample).
    """
    from tikwrc.config.model import sample_profile
    from tikwrc.output.results import static_extremes, summarize
    from tikwrc.runtime import current_arch, host_threads
    from tikwrc.solve.driver import simulate

    # the draws (matrix products and sines over the rail's grid) side by side, on the kernel's cores
    profiles = side_by_side(lambda k: sample_profile(model, k, seed), samples, host_threads())
    histories = simulate(model.system, model.settings, model.probes, profiles=profiles, parallel_samples=True)
    for k, history in zip(samples, histories):
        if history.diverged:
            raise DivergedError(f"sample {k} of study seed {seed}: the run diverged ({history.diverged})")
    if histories[0].interrupted:
        raise KeyboardInterrupt
    static = static_extremes(model, histories[0].t)
    rows = []
    for k, profile, history in zip(samples, profiles, histories):
        sampled = dataclasses.replace(model, system=dataclasses.replace(model.system, profile=profile))
        solver = "explicit" if model.stability is not None else "cg"
        summary = summarize(sampled, history, 0.0, solver, current_arch(), static=static)
        rows.append(sample_row(summary, int(k), seed))
    return rows


@dataclass(frozen=True)
class BatchTask:
    """One batch of a study, as a worker process receives it."""

    scenario: str
    overrides: tuple[str, ...]
    seed: int
    samples: tuple[int, ...]
    arch: str = "cpu"
    cpu_threads: int | None = None
    #: the study's digest: a worker that loads a scenario file changed since refuses to run it
    digest: str | None = None


class WorkerModel:
    """The model a worker process serves: built for its first batch of a study, reused for the
    study's next batches, replaced when a batch of another study comes (a Dask worker may serve
    several studies). A worker's state — one per worker process — not the library's: the
    study's own process passes its model to :func:`run_batch` directly."""

    def __init__(self) -> None:
        self.key: tuple[str, tuple[str, ...]] | None = None
        self.model: Model | None = None

    def for_task(self, task: BatchTask) -> Model:
        """The model of ``task``'s study, built if this worker has another (or none)."""
        from tikwrc.config.model import build
        from tikwrc.config.scenario import load_scenario

        key = (task.scenario, task.overrides)
        if key != self.key:
            self.key, self.model = None, None
            scenario = load_scenario(task.scenario, task.overrides)
            if task.digest is not None:
                resolved = Study(task.scenario, task.overrides, task.seed, 0,
                                 scenario_identity(scenario, PER_SAMPLE_KEYS))
                if resolved.digest != task.digest:
                    raise StudyError(f"{task.scenario}: the scenario changed while the study ran; its rows "
                                     f"would mix two models")
            self.model, self.key = build(scenario), key
        assert self.model is not None
        return self.model


#: this worker process's model (see :class:`WorkerModel`)
_worker_model = WorkerModel()
# Taichi's runtime is not for concurrent launches from several threads (a Dask worker may run
# several tasks at once): one batch at a time per process
_taichi_lock = threading.Lock()


def run_task(task: BatchTask) -> list[dict]:
    """Run a batch in a worker process (of the local pool or of Dask): Taichi initialised for
    the task's backend, the study's model built once per process (:class:`WorkerModel`)."""
    from tikwrc import runtime

    with _taichi_lock:
        runtime.init(task.arch, task.cpu_threads)
        return run_batch(_worker_model.for_task(task), task.seed, task.samples)


def _run_on_dask(tasks: list[BatchTask], address: str, keep: Callable[[list[dict]], None]) -> None:
    """Run ``tasks`` on the workers of the Dask scheduler at ``address``; Dask reruns the tasks of
    a worker that dies."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise StudyError("--scheduler needs Dask distributed: pip install 'tikwrc[dask]'") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as err:
        raise StudyError(f"--scheduler {address}: cannot reach the Dask scheduler ({err})") from None
    futures = []
    try:
        futures = [client.submit(run_task, task, pure=False) for task in tasks]
        for future in as_completed(futures):
            keep(future.result())
    except (OSError, TimeoutError) as err:  # distributed's CommClosedError is an OSError
        raise StudyError(f"--scheduler {address}: lost the Dask scheduler ({type(err).__name__}: {err}); the "
                         f"finished samples are kept, --resume completes the study") from None
    finally:
        if futures:
            with contextlib.suppress(Exception):  # the scheduler may be gone
                client.cancel(futures)
        with contextlib.suppress(Exception):
            client.close(timeout=5)


@dataclass
class StudyRun:
    """What a call of :func:`run_study` left: every finished row (as its text cells) by sample
    index, the header, whether it was interrupted, how many samples it ran and in how long."""

    rows: dict[int, dict]
    header: tuple[str, ...]
    interrupted: bool
    ran: int
    wall_time: float


def _resumed_rows(study: Study, out_dir: Path, header: tuple[str, ...]) -> dict[int, dict]:
    """The rows of ``out_dir/samples.csv`` that belong to ``study`` and pass every check; a bad
    row is dropped with a warning (its sample runs again); a different study is refused."""
    csv_path, plan_path = out_dir / "samples.csv", out_dir / "study.json"
    if not csv_path.exists():
        return {}
    check_resume(plan_path, csv_path, study.identity(), ("seed",), "belongs to a different study", StudyError)
    back = read_checked_rows(csv_path, study.digest, header)
    dropped = list(back.dropped)
    by_sample: dict[int, list[list[str]]] = {}
    for cells in back.rows:
        if not cells[0].isdigit() or cells[1] != str(study.seed):
            dropped.append(f"sample {cells[0]!r}, seed {cells[1]!r}: not a sample of study seed {study.seed}")
            continue
        by_sample.setdefault(int(cells[0]), []).append(cells)
    rows: dict[int, dict] = {}
    for sample, copies in sorted(by_sample.items()):
        if any(c != copies[0] for c in copies):
            dropped.append(f"sample {sample}: {len(copies)} different rows")
            continue
        if len(copies) > 1:
            _log.warning("%s: sample %d appears %d times; kept once", csv_path, sample, len(copies))
        rows[sample] = dict(zip(header, copies[0]))
    warn_dropped(csv_path, dropped, "sample")
    if rows and max(rows) >= study.samples:
        raise StudyError(f"--resume: {csv_path} already holds sample {max(rows)} of this study; --samples must be "
                         f"at least {max(rows) + 1}")
    return rows


def run_study(study: Study, model, out_dir: Path, workers: int = 1, batch: int = DEFAULT_BATCH,
              scheduler: str | None = None, resume: bool = False, arch: str = "cpu",
              progress: Callable[[int, int], None] | None = None) -> StudyRun:
    """Run every sample of ``study`` not yet in ``out_dir/samples.csv`` and write the study's
    files; Ctrl-C (or SIGTERM turned into it) stops it keeping every finished sample.

    ``model`` is the study's scenario built (its batches run in this process when ``workers`` is
    1 and there is no ``scheduler``); ``workers`` local processes otherwise, or the Dask
    scheduler at ``scheduler``.
    """
    if study.samples < 1:
        raise StudyError("--samples must be at least 1")
    if batch < 1:
        raise StudyError("--batch must be at least 1")
    study = dataclasses.replace(study, resolved=scenario_identity(model.scenario, PER_SAMPLE_KEYS))
    out_dir = Path(out_dir)
    with output_folder(out_dir):
        return _run_study(study, model, out_dir, workers, batch, scheduler, resume, arch, progress)


def _run_study(study: Study, model, out_dir: Path, workers: int, batch: int, scheduler: str | None,
               resume: bool, arch: str, progress: Callable[[int, int], None] | None) -> StudyRun:
    csv_path, plan_path = out_dir / "samples.csv", out_dir / "study.json"
    header = columns(len(model.system.bridge.span_lengths))
    if resume:
        rows = _resumed_rows(study, out_dir, header)
    else:
        if csv_path.exists() and csv_path.read_bytes().count(b"\n") > 1:
            raise StudyError(f"{csv_path} already holds samples; --resume continues that study, or choose "
                             f"another --out")
        rows = {}
    atomic_write_text(plan_path, study.to_json())
    write_table(csv_path, header, rows)  # only the checked rows: appends start on a fresh line

    todo = [k for k in range(study.samples) if k not in rows]
    # each local process gets its share of the cores (a batch's samples are its threads)
    threads = None if workers <= 1 or scheduler else max(1, (os.cpu_count() or 1) // workers)
    tasks = [BatchTask(study.scenario, study.overrides, study.seed, tuple(todo[i:i + batch]), arch, threads,
                       study.digest) for i in range(0, len(todo), batch)]
    ran = 0

    def keep(batch_rows: list[dict]) -> None:
        nonlocal ran
        for row in batch_rows:
            cells = dict(zip(header, with_check(study.digest, header, row_cells(header[:-1], row))))
            append_row(csv_path, header, cells)
            rows[int(row["sample"])] = cells
            ran += 1
        if progress is not None:
            progress(len(rows), study.samples)

    if progress is not None:
        progress(len(rows), study.samples)
    started = time.perf_counter()
    interrupted = False
    try:
        if scheduler:
            _run_on_dask(tasks, scheduler, keep)
        elif workers <= 1:
            from tikwrc import runtime

            runtime.require(arch)  # this process is the study's: its entry point initialised Taichi
            for task in tasks:
                keep(run_batch(model, task.seed, task.samples))
        else:
            run_in_pool(run_task, tasks, workers, lambda task, batch_rows: keep(batch_rows), what="batch")
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - started
        write_table(csv_path, header, rows)
        write_statistics(out_dir / "stats.json", study, header, rows)
    return StudyRun(rows=rows, header=header, interrupted=interrupted, ran=ran, wall_time=wall)


def statistics(study: Study, header: Sequence[str], rows: dict[int, dict]) -> dict:
    """``stats.json``: per quantity the count, mean, std, percentiles with bootstrap intervals;
    ``separated``: the probability of separation with its Clopper–Pearson interval."""
    ordered = [row_cells(header, rows[k]) for k in sorted(rows)]
    values = numeric(ordered) if ordered else np.zeros((0, len(header)))
    out: dict = {"study": {
        "scenario": study.scenario, "overrides": list(study.overrides), "seed": study.seed,
        "samples_requested": study.samples, "samples": len(ordered), "confidence": CONFIDENCE,
        "bootstrap_resamples": RESAMPLES, "percentiles": list(PERCENTILES),
        "percentile_method": "linear (numpy default)", "std_ddof": 1,
        "interval_method": "bootstrap percentile; Clopper-Pearson for the separation probability"}}
    for j, name in enumerate(header):
        if name in _NOT_STATISTICS:
            continue
        out[name] = describe(values[:, j], seed=_bootstrap_seed(study.seed, j))
    separated = values[:, header.index("separated")] if len(ordered) else np.zeros(0)
    out["separated"] = proportion(int(np.sum(separated > 0.5)), len(separated))
    return out


def _bootstrap_seed(seed: int, column: int) -> list[int]:
    """The bootstrap's seed for one column: fixed by the study, distinct per column."""
    return [seed, 0x5EED, column]


def write_statistics(path: Path, study: Study, header: Sequence[str], rows: dict[int, dict]) -> dict:
    stats = statistics(study, header, rows)
    atomic_write_text(path, json.dumps(stats, indent=2, allow_nan=False) + "\n")
    return stats


def sample_values(header: Sequence[str], rows: dict[int, dict], name: str) -> np.ndarray:
    """One column of the finished rows as numbers, in sample order (NaN where empty)."""
    if not rows:
        return np.zeros(0)
    return numeric([row_cells(header, rows[k]) for k in sorted(rows)])[:, list(header).index(name)]
