"""The Python API: a scenario run, swept over speeds or sampled over random track, from a script.

``tikwrc.run``, ``tikwrc.studies.sweep`` and ``tikwrc.studies.montecarlo`` take a shipped scenario's name or a
TOML path, and overrides either as keyword arguments for top-level keys (``speed=30``) or as a
dict of dotted keys (``{"solver.dt": 0.001, "bridge.spans": [20, 30]}``), validated exactly as
the command line's ``--set``. They initialise Taichi's CPU backend if the script has not (call
:func:`tikwrc.runtime.init` first to choose another) and raise :class:`tikwrc.base.errors.TikwrcError`
(one line, naming the file and key) for bad input. Units are SI throughout.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tikwrc.base.errors import TikwrcError


def _toml_value(value: Any, key: str) -> str:
    """A Python value as the TOML text of a ``--set`` override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            return {math.inf: "inf", -math.inf: "-inf"}.get(float(value), "nan")
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string is a JSON string
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(v, key) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_toml_value(v, key)}" for k, v in value.items()) + "}"
    raise TikwrcError(f"{key}: cannot be set to a {type(value).__name__} ({value!r})")


def overrides_of(set_keys: Mapping[str, Any] | Sequence[str] | None = None, **keys: Any) -> tuple[str, ...]:
    """``KEY=VALUE`` override strings from a dict of dotted keys (or ready strings) and keyword
    arguments of top-level keys."""
    texts: list[str] = []
    if isinstance(set_keys, Mapping):
        texts += [f"{k}={_toml_value(v, k)}" for k, v in set_keys.items()]
    elif set_keys is not None:
        texts += [str(t) for t in set_keys]
    texts += [f"{k}={_toml_value(v, k)}" for k, v in keys.items()]
    return tuple(texts)


def _runtime(arch: str) -> str:
    """The backend this process runs on: the script's choice if it initialised Taichi, else ``arch``."""
    from tikwrc import runtime

    requested = runtime.requested_arch()
    if requested is None:
        runtime.init(arch)
        return arch
    return requested


@dataclass(frozen=True)
class _Outcome:
    """What every run gives: its summary, history, built model and output folder (or None)."""

    summary: dict
    history: Any
    model: Any
    out: Path | None

    @property
    def t(self) -> np.ndarray:
        return self.history.t


@dataclass(frozen=True)
class RunResult(_Outcome):
    """One run: ``summary`` (the ``summary.json`` dictionary), the ``history`` it came from
    (:class:`tikwrc.solve.recording.History`), the built ``model`` and the folder the outputs were
    written to (None if none). ``t`` (s), ``histories`` (name → numpy array, axis 0 is time:
    ``displacement`` and ``acceleration`` per probe in ``probe_labels``, ``wheel_*`` per recorded
    wheel in ``wheels``, per-step statistics) read the history."""

    @property
    def histories(self) -> dict[str, np.ndarray]:
        from tikwrc.solve.recording import history_fields

        return {name: getattr(self.history, name) for name in history_fields(0, 0)}

    @property
    def probe_labels(self) -> tuple[str, ...]:
        return tuple(self.history.probes.labels)

    @property
    def wheels(self) -> tuple[int, ...]:
        return tuple(int(w) for w in self.history.probes.wheels)

    def dataframe(self):
        """The histories as a pandas DataFrame, columns as in ``history.csv`` (needs pandas)."""
        try:
            import pandas as pd
        except ImportError:
            raise TikwrcError("RunResult.dataframe needs pandas: pip install pandas") from None
        from tikwrc.output.results import history_columns

        names, columns = history_columns(self.history)
        return pd.DataFrame(dict(zip(names, columns)))


@dataclass(frozen=True)
class FrameRunResult(_Outcome):
    """A 3D run (a frame bridge): ``summary`` (the ``summary.json`` dictionary), the ``history``
    (:class:`tikwrc.solve.frame_direct.FrameHistory`: every DOF, every wheel's forces), the built
    ``model`` (:class:`tikwrc.config.frame_model.FrameModel`) and the output folder (or None).
    ``columns`` are history.csv's, by name."""

    @property
    def columns(self) -> dict[str, np.ndarray]:
        from tikwrc.output.frame_outputs import history_columns

        names, columns = history_columns(self.model, self.history)
        return dict(zip(names, columns))


def _run_frame(model: Any, out: str | Path | None, solver: str | None, plots: bool, arch: str) -> FrameRunResult:
    """:func:`run` of a built scenario on a frame bridge."""
    from tikwrc.base.errors import DivergedError
    from tikwrc.config.frame_model import with_linear_solver
    from tikwrc.output.frame_outputs import run_frame, run_frame_into

    source = model.scenario.source
    if solver is not None:
        model = with_linear_solver(model, solver)
    if model.scenario.solver.linear_solver == "cg":
        _runtime(arch)
    folder = Path(out) if out is not None else None
    result = run_frame(model) if folder is None else run_frame_into(model, folder, plots=plots)[0]
    if result.summary["diverged"]:
        raise DivergedError(f"{source}: the run diverged ({result.summary['divergence']})")
    return FrameRunResult(summary=result.summary, history=result.history, model=model, out=folder)


def run(scenario: str | Path, set_keys: Mapping[str, Any] | Sequence[str] | None = None, *,
        out: str | Path | None = None, solver: str | None = None, arch: str = "cpu", plots: bool = False,
        **keys: Any) -> RunResult | FrameRunResult:
    """Run a scenario once.

    Parameters
    ----------
    scenario : str or Path
        A shipped scenario's name (``"sprung_mass"``) or a TOML file.
    set_keys : dict or sequence of str, optional
        Overrides by dotted key, e.g. ``{"solver.dt": 0.001}``, or ``["solver.dt=0.001"]``.
    out : str or Path, optional
        A folder to write ``summary.json``, ``history.csv`` (and with ``plots`` the PNGs) into,
        checked and locked as the command line does; None writes nothing.
    solver : {"cg", "direct"}, optional
        The linear solver; default the scenario's.
    arch : {"cpu", "gpu", "cuda", "vulkan"}
        Taichi's backend, used if Taichi is not initialised yet.
    plots : bool
        Draw the PNGs into ``out``.
    **keys
        Overrides of top-level keys, e.g. ``speed=30`` (m/s).

    Returns
    -------
    RunResult or FrameRunResult
        The summary (SI), the histories as numpy arrays, the model; a frame bridge's scenario
        (``[bridge] model = "frame"``) gives the 3D run's :class:`FrameRunResult`.

    Raises
    ------
    tikwrc.base.errors.TikwrcError
        Bad input (file, key, value), an unusable ``out``, a missing backend, a diverged run.
    """
    from tikwrc.base.errors import DivergedError
    from tikwrc.config.frame_scenario import load_any_model
    from tikwrc.config.model import Model
    from tikwrc.output.runner import run as run_model
    from tikwrc.output.runner import run_into

    model = load_any_model(scenario, overrides_of(set_keys, **keys))
    if not isinstance(model, Model):  # a frame bridge's 3D crossing
        return _run_frame(model, out, solver, plots, arch)
    used = _runtime(arch) if (solver or model.scenario.solver.linear_solver) == "cg" else arch
    folder = Path(out) if out is not None else None
    if folder is None:
        result = run_model(model, solver=solver, arch=used)
    else:
        result, _ = run_into(model, folder, solver=solver, arch=used, plots=plots)
    if result.summary["diverged"]:
        raise DivergedError(f"{model.scenario.source}: the run diverged ({result.summary['divergence']})")
    return RunResult(summary=result.summary, history=result.history, model=model, out=folder)


def sweep(scenario: str | Path, speeds: Sequence[float], out: str | Path,
          set_keys: Mapping[str, Any] | Sequence[str] | None = None, *, workers: int = 1, batch: int | None = None,
          resume: bool = False, arch: str = "cpu", **keys: Any) -> dict[str, np.ndarray]:
    """Run a scenario at each speed (m/s), each until its last axle has left the bridge.

    Parameters
    ----------
    scenario : str or Path
        A shipped scenario's name or a TOML file.
    speeds : sequence of float
        Speeds in m/s (``tikwrc.studies.sweep.grid(start, stop, step)`` makes an inclusive grid).
    out : str or Path
        The sweep's folder: ``sweep.csv`` and ``sweep.json`` (locked while it runs).
    set_keys, **keys
        Overrides, as for :func:`run`.
    workers : int
        Processes running speeds in parallel.
    batch : int, optional
        Neighbouring speeds run together as the batch axis of one kernel, a thread each (default
        ``tikwrc.studies.sweep.DEFAULT_BATCH``; a frame bridge's speeds run one by one). The
        rows are the same whatever the batch.
    resume : bool
        Keep the rows of an earlier run of the same sweep in ``out`` and run the rest.
    arch : str
        Taichi's backend in each process.

    Returns
    -------
    dict of str to numpy.ndarray
        ``sweep.csv``'s columns by name (one value per finished speed, in speed order).

    Raises
    ------
    tikwrc.base.errors.TikwrcError
        Bad input, another sweep in ``out``, a diverged speed; KeyboardInterrupt after keeping the
        finished speeds.
    """
    from tikwrc.config.frame_scenario import frame_scenario_from_dict, is_frame
    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario, load_scenario_data, resolve_scenario
    from tikwrc.studies.sweep import DEFAULT_BATCH, SweepError, SweepPlan, frame_columns, read_table, run_sweep

    overrides = overrides_of(set_keys, **keys)
    path = resolve_scenario(scenario)
    data, source = load_scenario_data(path, overrides)
    frame = is_frame(data)
    # a frame scenario (3D) is checked as it is read, its model built per speed
    loaded: Any = (frame_scenario_from_dict(data, source, overrides) if frame
                   else build(load_scenario(path, overrides)).scenario)
    values = tuple(float(v) for v in speeds)
    if not values or any(not v > 0.0 for v in values):
        raise SweepError("speeds: give one or more speeds > 0 (m/s)")
    plan = SweepPlan(scenario=str(path.resolve()), overrides=overrides, speeds=values)
    rows, interrupted = run_sweep(plan, Path(out), 0 if frame else len(loaded.bridge.spans), workers=workers,
                                  resume=resume, arch=arch, scenario=loaded, header=frame_columns() if frame else None,
                                  batch=DEFAULT_BATCH if batch is None else batch)
    if interrupted:
        raise KeyboardInterrupt
    header, table = read_table(Path(out) / "sweep.csv")
    return {name: table[:, j] for j, name in enumerate(header)}


def montecarlo(scenario: str | Path, samples: int, out: str | Path,
               set_keys: Mapping[str, Any] | Sequence[str] | None = None, *, seed: int | None = None,
               workers: int = 1, batch: int | None = None, scheduler: str | None = None, resume: bool = False,
               arch: str = "cpu", **keys: Any) -> dict:
    """Run a scenario on ``samples`` random rail profiles (sample k of seed S from (S, k)).

    Parameters
    ----------
    scenario : str or Path
        A shipped scenario's name or a TOML file with ``irregularity.kind = "psd"``.
    samples : int
        How many samples (0 … samples − 1).
    out : str or Path
        The study's folder: ``samples.csv``, ``stats.json``, ``study.json`` (locked while it runs).
    set_keys, **keys
        Overrides, as for :func:`run`.
    seed : int, optional
        The study's seed; default the scenario's ``irregularity.seed``.
    workers, batch, scheduler
        Local processes, samples per kernel batch (default 4), or a Dask scheduler's address.
    resume : bool
        Keep the samples of an earlier run of the same study and run the rest.
    arch : str
        Taichi's backend.

    Returns
    -------
    dict
        ``stats.json``: per quantity count, mean, std, percentiles with bootstrap intervals,
        the separation probability with its Clopper–Pearson interval.

    Raises
    ------
    tikwrc.base.errors.TikwrcError
        Bad input, another study in ``out``, a diverged sample; KeyboardInterrupt after keeping
        the finished samples.
    """
    from tikwrc.config.model import build
    from tikwrc.config.scenario import load_scenario, resolve_scenario
    from tikwrc.studies.montecarlo import DEFAULT_BATCH, Study, check_random, run_study

    overrides = overrides_of(set_keys, **keys)
    path = resolve_scenario(scenario)
    model = build(load_scenario(path, overrides))
    check_random(model.scenario)
    study = Study(scenario=str(path.resolve()), overrides=overrides,
                  seed=model.scenario.irregularity.seed if seed is None else int(seed), samples=int(samples))
    if workers <= 1 and scheduler is None:
        _runtime(arch)
    outcome = run_study(study, model, Path(out), workers=workers, batch=batch or DEFAULT_BATCH,
                        scheduler=scheduler, resume=resume, arch=arch)
    if outcome.interrupted:
        raise KeyboardInterrupt
    return json.loads((Path(out) / "stats.json").read_text(encoding="utf-8"))
