"""Speed sweeps: one run per speed, in parallel processes, into a resumable ``sweep.csv``.

Each speed runs the scenario until its last axle has left the bridge (a fixed
``solver.duration`` would not suit every speed). Rows are written as they finish, sorted by
speed, through an atomic rename, so an interrupted sweep keeps every finished row and
``resume`` runs only the missing speeds. A row depends only on its speed: the file is the same
whatever the number of workers or interruptions. ``sweep.json`` beside it records what the
sweep is, so a resume cannot mix two different sweeps.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .results import atomic_write_text
from .tables import numeric, read_rows, write_table

_log = logging.getLogger(__name__)

BASE_COLUMNS = ("speed", "speed_ratio", "daf", "midspan_displacement_min", "midspan_displacement_max",
                "midspan_acceleration_max_abs", "static_midspan_displacement", "contact_force_min",
                "contact_force_max", "separated", "first_separation_time", "steps", "cg_iterations_mean")
SPAN_KEYS = ("daf", "midspan_displacement_min", "midspan_acceleration_max_abs")


class SweepError(ValueError):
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
    length = b.spans[0]
    return (math.pi / length) ** 2 * math.sqrt(b.E[0] * b.I[0] / b.mass_per_length[0]) / (2 * math.pi)


def speed_ratio(scenario, speed: float) -> float:
    """c / (2 L f1) with L and f1 of the first span."""
    return speed / (2.0 * scenario.bridge.spans[0] * first_span_frequency(scenario))


def columns(n_spans: int) -> tuple[str, ...]:
    return BASE_COLUMNS + tuple(f"span{s + 1}_{key}" for s in range(n_spans) for key in SPAN_KEYS)


def _sweep_overrides(overrides: tuple[str, ...], speed: float) -> list[str]:
    """The run's overrides at this speed; any solver.duration is dropped (see module docstring)."""
    kept = [o for o in overrides if not o.partition("=")[0].strip() == "solver.duration"]
    return kept + [f"speed={speed!r}"]


def run_speed(scenario_path: str, overrides: tuple[str, ...], speed: float, arch: str = "cpu") -> dict:
    """One sweep row: run the scenario at ``speed`` (m/s), without a fixed duration.

    Raises KeyboardInterrupt if the run was interrupted (a partial crossing is not a row)."""
    import dataclasses

    from . import runtime
    from .model import build
    from .runner import run
    from .scenario import load_scenario

    runtime.init(arch)
    scenario = load_scenario(scenario_path, _sweep_overrides(overrides, speed))
    scenario = dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, duration=None))
    summary = run(build(scenario), arch=arch).summary
    if summary["interrupted"]:
        raise KeyboardInterrupt
    row = {key: summary[key] for key in BASE_COLUMNS if key in summary}
    row["speed"] = float(speed)
    row["speed_ratio"] = speed_ratio(scenario, float(speed))
    for span in summary["spans"]:
        for key in SPAN_KEYS:
            row[f"span{span['span']}_{key}"] = span[key]
    return row


def write_rows(path: Path, header: tuple[str, ...], rows: dict[int, dict]) -> None:
    """Rewrite ``sweep.csv`` atomically with the finished rows, in speed order."""
    write_table(path, header, rows)


def read_speeds(path: Path) -> tuple[list[str], list[tuple[float, list[str]]]]:
    """Header, and speed and raw cells of each complete row of an existing ``sweep.csv``."""
    header, rows, _ = read_rows(path)
    return header, [(float(row[0]), row) for row in rows]


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep is: the scenario, its overrides and the speeds (m/s)."""

    scenario: str
    overrides: tuple[str, ...]
    speeds: tuple[float, ...]

    def to_json(self) -> str:
        return json.dumps({"scenario": self.scenario, "overrides": list(self.overrides),
                           "speeds": [float(v) for v in self.speeds]}, indent=2) + "\n"


def _run_task(task: tuple[int, str, tuple[str, ...], float, str]) -> tuple[int, dict]:
    index, path, overrides, speed, arch = task
    return index, run_speed(path, overrides, speed, arch)


def _ignore_interrupts() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops them and keeps the finished rows."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_sweep(plan: SweepPlan, out_dir: Path, n_spans: int, workers: int = 1, resume: bool = False,
              arch: str = "cpu", progress: Callable[[int, int], None] | None = None) -> tuple[dict[int, dict], bool]:
    """Run every speed of ``plan`` not yet in ``out_dir/sweep.csv``; returns (rows, interrupted).

    Rows carried over by ``resume`` are kept as the text they were written with.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, plan_path = out_dir / "sweep.csv", out_dir / "sweep.json"
    header = columns(n_spans)
    rows: dict[int, dict] = {}
    if resume and csv_path.exists():
        if not plan_path.exists() or json.loads(plan_path.read_text()) != json.loads(plan.to_json()):
            raise SweepError(f"--resume: {csv_path} was written by a different sweep (see {plan_path}); "
                             f"use another --out or drop --resume")
        old_header, existing = read_speeds(csv_path)
        if tuple(old_header) != header:
            raise SweepError(f"--resume: {csv_path} has other columns than this sweep")
        for speed, cells in existing:
            for index, s in enumerate(plan.speeds):
                if math.isclose(s, speed, rel_tol=1e-12):
                    rows[index] = dict(zip(header, cells))
    atomic_write_text(plan_path, plan.to_json())
    todo = [i for i in range(len(plan.speeds)) if i not in rows]
    total = len(plan.speeds)

    def keep(index: int, row: dict) -> None:
        rows[index] = row
        write_rows(csv_path, header, rows)
        if progress is not None:
            progress(len(rows), total)

    if progress is not None:
        progress(len(rows), total)
    tasks = [(i, plan.scenario, plan.overrides, plan.speeds[i], arch) for i in todo]
    try:
        if workers <= 1 or len(tasks) <= 1:
            for task in tasks:
                keep(*_run_task(task))
        else:
            context = multiprocessing.get_context("spawn")
            pool = context.Pool(min(workers, len(tasks)), initializer=_ignore_interrupts)
            try:
                for index, row in pool.imap_unordered(_run_task, tasks):
                    keep(index, row)
                pool.close()
            finally:
                pool.terminate()
                pool.join()
    except KeyboardInterrupt:
        return rows, True
    return rows, False


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and numeric values of a ``sweep.csv`` (booleans as 0/1, empty cells as NaN)."""
    header, rows, _ = read_rows(path)
    return header, numeric(rows)
