"""Command line: ``tikwrc run | validate | sweep | montecarlo | modes | scenarios | vehicles | irregularity``.
Parses, calls the library, reports.

Errors in the input (scenario keys, ``--set`` overrides, backends) are one line on stderr and
exit status 2, before any work; an interrupted run writes what it finished and exits 130.
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NoReturn

import click
import numpy as np

from tikwrc.base.errors import TikwrcError
from tikwrc.base.registry import BACKENDS, LINEAR_SOLVERS
from tikwrc.base.version import __version__
from tikwrc.config.scenario import DEFAULT_TERMS, ScenarioError, load_scenario, resolve_scenario, shipped_scenarios

#: the fewest modes ``tikwrc modes`` shows of an FE bridge
MODES_AT_LEAST = 6


class _LazyProgress:
    """A progress callback ``(done, total)`` whose bar appears on a terminal only once the work
    has taken ``delay`` seconds."""

    def __init__(self, label: str, delay: float):
        self.label, self.delay = label, delay
        self.started = time.perf_counter()
        self.bar: Any = None  # a click progress bar once shown
        self.shown = 0

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if not sys.stderr.isatty() or time.perf_counter() - self.started < self.delay:
                return
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr, show_eta=True)
            self.bar.__enter__()
        self.bar.update(done - self.shown)
        self.shown = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


@contextlib.contextmanager
def _progress(label: str, delay: float = 0.0) -> Iterator[_LazyProgress]:
    """Every command's progress: a callback for the library, its bar closed however the work ends."""
    progress = _LazyProgress(label, delay)
    try:
        yield progress
    finally:
        progress.close()


def _interrupted(kept: str) -> NoReturn:
    """Every command's end after Ctrl-C or SIGTERM: say what was kept, exit 130."""
    click.echo(f"interrupted: {kept}", err=True)
    sys.exit(130)


def _count(n: int, noun: str) -> str:
    """``1 axle``, ``2 axles``."""
    return f"{n:,} {noun}{'' if n == 1 else 's'}"


def _fail(message: str, code: int = 2) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def _load(scenario: str, overrides: tuple[str, ...]):
    from tikwrc.config.model import build

    path = resolve_scenario(scenario)
    return build(load_scenario(path, overrides)), path


def _load_any(scenario: str, overrides: tuple[str, ...]) -> tuple[Any, Path, bool]:
    """SCENARIO read once and built: its model, its path, and whether that is a frame bridge's
    3D :class:`~tikwrc.config.frame_model.FrameModel` (else a 2D Model)."""
    from tikwrc.config.frame_scenario import load_any_model
    from tikwrc.config.model import Model

    path = resolve_scenario(scenario)
    model = load_any_model(path, overrides)
    return model, path, not isinstance(model, Model)


def _run_frame(model, path: Path, out_dir: Path | None, no_plots: bool, plotter=None) -> None:
    """``tikwrc run`` on a frame bridge: the 3D crossing (the Taichi kernel or scipy's direct solve)."""
    from tikwrc.output.frame_outputs import run_frame_into

    out_dir = out_dir or Path("out") / path.stem
    with _progress(f"{model.scenario.name[:40]}", delay=2.0):
        result, written = run_frame_into(model, out_dir, plots=not no_plots, plotter=plotter)
    s = result.summary
    scheme = s["scheme"] if s["alpha"] is None else f"{s['scheme']}, alpha {s['alpha']:g}"
    linear = s["solver"] if s["pcg_iterations_mean"] is None else f"cg, {s['pcg_iterations_mean']:.2f} PCG iterations a step"
    click.echo(f"{s['scenario']}: {s['steps']} steps of {s['dt']:g} s in {s['wall_time']:.2f} s ({scheme}, {linear}, "
               f"3D: {s['dofs']:,} DOFs)")
    for probe in s["probes"]:
        click.echo(f"  node {probe['node']}: vertical {probe['uy_min']:.6g} … {probe['uy_max']:.6g} m, lateral "
                   f"{probe['uz_min']:.6g} … {probe['uz_max']:.6g} m")
    click.echo(f"  contact force {s['contact_force_min']:.6g} … {s['contact_force_max']:.6g} N, lateral "
               f"{s['lateral_force_min']:.6g} … {s['lateral_force_max']:.6g} N, separated: "
               f"{'yes, first at t = %.4g s' % s['first_separation_time'] if s['separated'] else 'no'}")
    for body in s["bodies"]:
        if body["name"].endswith(("roll", "lateral")):
            click.echo(f"  {body['name']}: {body['min']:.4g} … {body['max']:.4g}")
    if s["deck_twist_max"] is not None:
        click.echo(f"  deck twist: at most {1e3 * s['deck_twist_max']:.4g} mm over 3 m (standard gauge)")
    if s["contact_unsettled_steps"]:
        click.echo(f"  warning: {s['contact_unsettled_steps']} steps with contact unsettled (a wheel's status "
                   f"changed in every pass; a smaller solver.dt resolves it)", err=True)
    click.echo(f"  wrote {', '.join(str(p) for p in written)}")
    _stopped_early(path, s, "a smaller solver.dt resolves the contact")


def entry() -> None:
    """The ``tikwrc`` console script: :func:`main`, then :func:`tikwrc.runtime.exit_now` (the
    process ends without Python's module teardown)."""
    from tikwrc import runtime

    try:
        main()
    except SystemExit as done:
        runtime.exit_now(done.code)
    runtime.exit_now(0)


class _Commands(click.Group):
    """The command group: every :class:`~tikwrc.base.errors.TikwrcError` a command raises ends as one
    line on stderr and exit status 2, whichever command and layer raised it."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except TikwrcError as err:
            click.echo(f"error: {err}", err=True)
            ctx.exit(2)


#: an output folder option: a plain path, checked by tikwrc.output.outdir (one line, not click's usage error)
OUT_PATH = click.Path(path_type=Path)


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="tikwrc")
@click.option("-v", "--verbose", is_flag=True, help="Log what the library does; `run` prints where its time went.")
@click.pass_context
def main(ctx: click.Context, verbose: bool) -> None:
    """tikwrc: trains crossing railway bridges, with wheel–rail contact elements."""
    import signal

    import tikwrc

    ctx.obj = {"verbose": verbose, "imports": time.perf_counter() - tikwrc.IMPORT_STARTED}

    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if sys.platform != "win32":
        # SIGTERM stops every command as Ctrl-C does: what finished is written
        signal.signal(signal.SIGTERM, signal.default_int_handler)


@main.command()
@click.argument("scenario")
@click.option("--out", "out_dir", type=OUT_PATH, default=None,
              help="Output folder [default: out/<scenario name>].")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario value by its dotted key, e.g. --set speed=30 --set vehicles.0.mass=6000.")
@click.option("--arch", type=click.Choice(BACKENDS.names), default="cpu", show_default=True,
              help="Taichi backend.")
@click.option("--solver", type=click.Choice(LINEAR_SOLVERS.names), default=None,
              help="Linear solver: the Taichi PCG, or the scipy direct reference [default: the scenario's].")
@click.option("--no-plots", is_flag=True, help="Skip the PNG plots.")
@click.pass_obj
def run(obj: dict | None, scenario: str, out_dir: Path | None, overrides: tuple[str, ...], arch: str,
        solver: str | None, no_plots: bool) -> None:
    """Run SCENARIO (a TOML file or a shipped scenario's name); write summary.json, history.csv, plots."""
    from tikwrc import runtime
    from tikwrc.output.plot_worker import plot_worker
    from tikwrc.output.runner import run_into
    from tikwrc.solve import guards

    timings = {"imports": obj["imports"]} if obj else {}
    started = time.perf_counter()
    model, path, frame = _load_any(scenario, overrides)
    # matplotlib imported by a process of its own while Taichi starts here
    with plot_worker(not no_plots) as plotter:
        if frame:
            from tikwrc.config.frame_model import with_linear_solver

            if solver is not None:
                model = with_linear_solver(model, solver)
            if model.scenario.solver.linear_solver == "cg":
                runtime.init(arch)
            _run_frame(model, path, out_dir, no_plots, plotter)
            return
        timings["build"] = time.perf_counter() - started
        out_dir = out_dir or Path("out") / path.stem
        if (solver or model.scenario.solver.linear_solver) == "cg":
            started = time.perf_counter()
            runtime.init(arch)  # the entry point initialises Taichi; the library only asks for it
            timings["Taichi init"] = time.perf_counter() - started
        with _progress(f"{model.scenario.name[:40]}", delay=2.0) as progress:
            result, written = run_into(model, out_dir, solver=solver, arch=arch, progress=progress,
                                       plots=not no_plots, plotter=plotter)
    timings.update(result.timings)
    s = result.summary
    click.echo(f"{s['scenario']}: {s['steps']} steps of {s['dt']:g} s in {s['wall_time']:.2f} s ({s['scheme']}, {s['solver']})")
    click.echo(f"  midspan deflection min {s['midspan_displacement_min']:.6g} m, static {s['static_midspan_displacement']:.6g} m, "
               f"DAF {s['daf']:.4f}" if s["daf"] is not None else "  DAF undefined (no static deflection)")
    click.echo(f"  contact force {s['contact_force_min']:.6g} … {s['contact_force_max']:.6g} N, "
               f"separated: {'yes, first at t = %.4g s' % s['first_separation_time'] if s['separated'] else 'no'}")
    if s["contact_newton_iterations_max"] is not None:
        click.echo(f"  Hertz contact: at most {s['contact_newton_iterations_max']} Newton passes in a step")
    for name in ("cg_unconverged_steps", "contact_unsettled_steps"):
        if s[name]:
            click.echo(f"  warning: {s[name]} steps with {name.replace('_', ' ')}", err=True)
    for line in s["warnings"]:
        click.echo(f"  warning: {line}", err=True)
    if (s["equilibrium_residual_max"] or 0.0) > guards.EQUILIBRIUM_TOLERANCE:
        click.echo(f"  warning: the solution misses the assembled equation of motion by {s['equilibrium_residual_max']:.1e} "
                   f"(relative; {guards.EQUILIBRIUM_TOLERANCE:g} allowed): the model is at the edge of what f64 can solve "
                   f"(a coarser mesh, bridge.elements_per_span, would be more accurate)", err=True)
    click.echo(f"  wrote {', '.join(str(p) for p in written)}")
    if obj and obj["verbose"]:
        parts = ", ".join(f"{name} {seconds:.2f} s" for name, seconds in timings.items())
        click.echo(f"  time: {parts}; {sum(timings.values()):.2f} s in all (summary and checks included in run)")
    _stopped_early(path, s, "a smaller solver.dt or an implicit scheme may cure it")


def _stopped_early(path: Path, summary: dict, cure: str) -> None:
    """Exit as a run that diverged (status 2) or was interrupted says, after its outputs."""
    if summary["diverged"]:
        _fail(f"{path}: the run diverged ({summary['divergence']}); the outputs hold the steps up to there, marked "
              f'"diverged": true; {cure}')
    if summary["interrupted"]:
        _interrupted("the outputs hold the steps finished before Ctrl-C")


@main.command()
@click.argument("scenario")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a scenario value.")
def validate(scenario: str, overrides: tuple[str, ...]) -> None:
    """Check SCENARIO and print what it would run, without running it."""
    from tikwrc.models.bridge import is_wide
    from tikwrc.models.modal import is_modal

    model, path, frame = _load_any(scenario, overrides)
    if frame:
        _validate_frame(model, path)
        return
    sys_ = model.system
    click.echo(f"{path}: ok — {model.scenario.name}")
    bridge = sys_.bridge
    reduced = f", reduced to {bridge.n_modes} modes (up to {bridge.omega[-1] / (2 * np.pi):.4g} Hz)" \
        if is_modal(bridge) else ""
    click.echo(f"  bridge: {len(bridge.span_lengths)} span(s), {bridge.length:g} m, "
               f"{bridge.fe.n_elements} elements{reduced}; f = {', '.join(f'{f:.3f}' for f in model.frequencies[:3])} Hz")
    if is_wide(bridge):
        click.echo(f"  track: {model.scenario.track.model}, {bridge.n_elements} rail elements from "
                   f"{bridge.rail_x[0]:g} to {bridge.rail_x[-1]:g} m, {bridge.n_dof:,} DOFs with the beam's "
                   f"(half-bandwidth {bridge.half_bandwidth})")
    click.echo(f"  vehicles: {len(sys_.vehicles)}, axles: {sys_.n_axles}, DOFs: {sys_.n_dof}")
    click.echo(f"  {model.settings.steps} steps of {model.settings.dt:g} s ({model.duration:g} s), "
               f"scheme {model.settings.scheme}, {model.scenario.bridge.mass} mass")
    if model.stability is not None:
        click.echo(f"  stability limit: {model.stability.describe()}")
    click.echo(f"  size: {model.size.describe()}")
    for line in model.warnings:
        click.echo(f"  warning: {line}", err=True)


def _validate_frame(model, path: Path) -> None:
    frame, system = model.frame, model.system
    click.echo(f"{path}: ok — {model.scenario.name}")
    modes = ", ".join(f"{f:.3f} ({label})" for f, label in zip(model.frequencies[:4], model.labels))
    click.echo(f"  bridge: frame {frame.name}, {model.length:g} m between supports, {frame.n_nodes} nodes, "
               f"{frame.n_elements} elements, {frame.n_dof} DOFs, {frame.total_mass / 1e3:.4g} t; f = {modes} Hz")
    click.echo(f"  rail lines: {', '.join(line.name for line in frame.rail_lines)}")
    click.echo(f"  vehicles: {len(system.vehicles)} (3D), wheels: {system.n_wheels}, DOFs: {system.n_dof}")
    click.echo(f"  {model.steps} steps of {model.dt:g} s ({model.duration:g} s), {model.scenario.solver.scheme}, "
               f"{model.scenario.solver.linear_solver}")


def _band(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        band = (float(lo), float(hi))
    except ValueError:
        raise click.BadParameter(f"expected MIN:MAX in m, e.g. 1:120; got {text!r}") from None
    if not (sep and 0.0 < band[0] < band[1]):
        raise click.BadParameter(f"expected 0 < MIN < MAX, e.g. 1:120; got {text!r}")
    return band


def _scenario_draw(scenario: str, overrides: tuple[str, ...], dx: float):
    """The profile a scenario's run would see, sampled over its rail."""
    import numpy as np

    from tikwrc.config.model import track_extent
    from tikwrc.models.irregularity import ProfileDraw, SineProfile, band_variance, psd_from_csv, psd_model

    model, path = _load(scenario, overrides)
    irr = model.scenario.irregularity
    if irr.kind == "none":
        raise ScenarioError(f"{path}: irregularity.kind: the scenario's rail is smooth (kind = \"none\"): there is "
                            f"no profile to draw")
    lo, hi = track_extent(model.scenario, model.system.bridge)
    x = np.arange(lo, hi + 0.5 * dx, dx)
    f = model.system.profile(x)
    psd, band, target = None, None, None
    if irr.kind == "psd":
        psd = psd_model(irr.psd) if irr.psd else psd_from_csv(Path(irr.psd_file))
        band = (irr.wavelength_min, irr.wavelength_max)
        target = irr.scale * float(np.sqrt(band_variance(psd, 2 * np.pi / band[1], 2 * np.pi / band[0])))
    elif irr.kind == "sines":
        target = SineProfile(np.array(irr.amplitudes), np.array(irr.wavelengths), np.array(irr.phases)).scaled(
            irr.scale).standard_deviation
    return ProfileDraw(x=x, f=f, dx=dx, label=f"{model.scenario.name} ({irr.kind})", target_std=target, psd=psd,
                       band=band, scale=irr.scale)


@main.command()
@click.option("--psd", "psd_name", default=None, help="A PSD model (see --list).")
@click.option("--psd-file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A PSD table (CSV: wavenumber_rad_per_m, psd_m2_per_rad_per_m, or per cycle/m).")
@click.option("--scenario", default=None, help="Draw a scenario's own profile instead.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a value of --scenario.")
@click.option("--length", type=click.FloatRange(min=0.0, min_open=True), default=1000.0, show_default=True,
              help="Profile length (m).")
@click.option("--dx", type=click.FloatRange(min=0.0, min_open=True), default=0.25, show_default=True,
              help="Sampling step (m).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--sample", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--wavelengths", default="1:120", show_default=True, help="Band MIN:MAX (m).")
@click.option("--terms", type=click.IntRange(min=1), default=DEFAULT_TERMS, show_default=True, help="Spectral lines.")
@click.option("--scale", type=click.FloatRange(min=0.0), default=1.0, show_default=True, help="Amplitude factor.")
@click.option("--out", "out_dir", type=OUT_PATH, default=Path("out/irregularity"),
              show_default=True)
@click.option("--list", "list_models", is_flag=True, help="List the PSD models with their parameters.")
def irregularity(psd_name, psd_file, scenario, overrides, length, dx, seed, sample, wavelengths, terms, scale,
                 out_dir, list_models) -> None:
    """Draw a rail profile; write profile.csv (x, f in m) and plots; print σ against the target."""

    from tikwrc.models.irregularity import PSD_MODELS, draw_psd_profile, psd_from_csv, psd_model

    if list_models:
        for name, model in PSD_MODELS.items():
            params = ", ".join(f"{k} = {v}" for k, v in model.parameters.items())
            click.echo(f"{name:12s} {model.description}; {params}  [{model.source}]")
        return
    if sum(x is not None for x in (psd_name, psd_file, scenario)) != 1:
        _fail("give one of --psd, --psd-file or --scenario (or --list)")
    try:
        if scenario is not None:
            draw = _scenario_draw(scenario, overrides, dx)
        else:
            if length < 2.0 * dx:
                raise click.BadParameter(f"--length {length:g} m holds fewer than two steps of --dx {dx:g} m")
            band = _band(wavelengths)
            psd = psd_model(psd_name) if psd_name else psd_from_csv(psd_file)
            draw = draw_psd_profile(psd, length, dx, band[0], band[1], terms, seed, sample, scale)
    except click.BadParameter as err:
        _fail(err.message)
    from tikwrc.base.tables import write_columns
    from tikwrc.output.outdir import output_folder
    from tikwrc.output.plotting import plot_profile

    with output_folder(out_dir, 32 * len(draw.x) + 1_000_000):  # 2 cells of ≤ 16 characters a point
        write_columns(out_dir / "profile.csv", ["x", "f"], [draw.x, draw.f])
        written = [out_dir / "profile.csv"] + plot_profile(draw, out_dir)
    click.echo(f"{draw.label}: {len(draw.x)} points over {draw.x[-1] - draw.x[0]:g} m")
    if draw.target_std is not None:
        band_text = f" over {draw.band[0]:g}–{draw.band[1]:g} m" if draw.band else ""
        click.echo(f"  standard deviation {1e3 * draw.std:.4f} mm; target {1e3 * draw.target_std:.4f} mm{band_text} "
                   f"(ratio {draw.std / draw.target_std:.3f})" if draw.target_std > 0 else
                   f"  standard deviation {1e3 * draw.std:.4f} mm; target 0")
    else:
        click.echo(f"  standard deviation {1e3 * draw.std:.4f} mm (measured profile)")
    click.echo(f"  wrote {', '.join(str(p) for p in written)}")


def _range(text: str) -> tuple[float, float, float]:
    parts = text.split(":")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise click.BadParameter(f"expected START:STOP:STEP, e.g. 20:80:5; got {text!r}") from None
    return start, stop, step


@main.command()
@click.argument("scenario")
@click.option("--speed", "speed_range", default=None, metavar="START:STOP:STEP", help="Speeds to run.")
@click.option("--unit", type=click.Choice(["m/s", "km/h"]), default="m/s", show_default=True,
              help="Unit of --speed (and of the plot's axis; sweep.csv is in m/s).")
@click.option("--speed-ratio", "ratio_range", default=None, metavar="START:STOP:STEP",
              help="Speed ratios c / (2 L f1) instead, L and f1 of the first span.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a scenario value.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Processes [default: the CPU count over --batch; a frame bridge's: the CPU count].")
@click.option("--batch", type=click.IntRange(min=1), default=None,
              help="Neighbouring speeds run together as the batch axis of one kernel, a thread each (2D bridges) "
                   "[default: 4].")
@click.option("--resume", is_flag=True, help="Keep the rows already in DIR/sweep.csv and run the rest.")
@click.option("--arch", type=click.Choice(BACKENDS.names), default="cpu", show_default=True)
@click.option("--out", "out_dir", type=OUT_PATH, default=None,
              help="Output folder [default: out/<scenario name>-sweep].")
def sweep(scenario, speed_range, unit, ratio_range, overrides, workers, batch, resume, arch, out_dir) -> None:
    """Run SCENARIO at each speed; write sweep.csv (a row per speed) and sweep.png.

    Each speed runs until the last axle has left the bridge. Ctrl-C keeps the finished rows;
    --resume completes them.
    """
    import os

    from tikwrc.studies.sweep import (
        DEFAULT_BATCH,
        SweepError,
        SweepPlan,
        frame_columns,
        frame_speed_ratio,
        grid,
        read_table,
        run_sweep,
        speed_ratio,
    )

    if (speed_range is None) == (ratio_range is None):
        _fail("give one of --speed START:STOP:STEP or --speed-ratio START:STOP:STEP")
    try:
        model, path, frame = _load_any(scenario, overrides)
        if speed_range is not None:
            speeds = grid(*_range(speed_range)) / (3.6 if unit == "km/h" else 1.0)
        else:
            ratios = grid(*_range(ratio_range))
            speeds = ratios / (frame_speed_ratio(model, 1.0) if frame else speed_ratio(model.scenario, 1.0))
        if np.any(speeds <= 0.0):
            raise SweepError("every speed must be > 0")
    except click.BadParameter as err:
        _fail(err.message)
    out_dir = out_dir or Path("out") / f"{path.stem}-sweep"
    plan = SweepPlan(scenario=str(path.resolve()), overrides=tuple(overrides), speeds=tuple(float(v) for v in speeds))
    cores = os.cpu_count() or 1
    batch = batch or DEFAULT_BATCH
    workers = workers or (cores if frame else max(1, cores // batch))
    with _progress("speeds") as progress:
        rows, interrupted = run_sweep(plan, out_dir, 0 if frame else len(model.scenario.bridge.spans),
                                      workers=workers, resume=resume, arch=arch, progress=progress,
                                      scenario=model.scenario, header=frame_columns() if frame else None, batch=batch)
    from tikwrc.output.plotting import plot_frame_sweep, plot_sweep

    written = [out_dir / "sweep.csv"]
    if rows:
        header, values = read_table(out_dir / "sweep.csv")
        draw = plot_frame_sweep if frame else plot_sweep
        written.append(draw(header, values, out_dir, unit, title=model.scenario.name,
                            against="speed_ratio" if ratio_range is not None else "speed"))
    click.echo(f"{model.scenario.name}: {len(rows)} of {len(speeds)} speeds; wrote {', '.join(map(str, written))}")
    if interrupted:
        _interrupted("sweep.csv holds the finished speeds; run again with --resume")


@main.command()
@click.argument("scenario")
@click.option("--samples", type=click.IntRange(min=1), required=True, help="Samples in the study (0 … N-1).")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Study seed S; sample k draws its profile from (S, k) [default: the scenario's irregularity.seed].")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Local processes [default: 1].")
@click.option("--batch", type=click.IntRange(min=1), default=None,
              help="Samples advanced together in one set of kernels [default: 4].")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="A Dask scheduler (tcp://host:port) whose workers run the batches (pip install 'tikwrc[dask]').")
@click.option("--resume", is_flag=True, help="Keep the samples already in DIR/samples.csv and run the rest.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a scenario value.")
@click.option("--arch", type=click.Choice(BACKENDS.names), default="cpu", show_default=True)
@click.option("--out", "out_dir", type=OUT_PATH, default=None,
              help="Output folder [default: out/<scenario name>-montecarlo].")
@click.option("--no-plots", is_flag=True, help="Skip the PNG plots.")
def montecarlo(scenario, samples, seed, workers, batch, scheduler, resume, overrides, arch, out_dir, no_plots) -> None:
    """Run SCENARIO on N random rail profiles; write samples.csv, stats.json and plots.

    Ctrl-C (or SIGTERM) keeps the finished samples; --resume completes the study. The rows do
    not depend on --workers, --batch or --scheduler.
    """
    from tikwrc.studies.montecarlo import DEFAULT_BATCH, PLOTTED, Study, check_random, run_study, sample_values

    if scheduler and workers:
        _fail("--workers does not apply with --scheduler (the Dask cluster has its own workers)")
    model, path = _load(scenario, overrides)
    check_random(model.scenario)
    seed = model.scenario.irregularity.seed if seed is None else seed
    study = Study(scenario=str(path.resolve()), overrides=tuple(overrides), seed=seed, samples=samples)
    out_dir = out_dir or Path("out") / f"{path.stem}-montecarlo"
    workers, batch = workers or 1, batch or DEFAULT_BATCH
    if workers <= 1 and not scheduler:
        from tikwrc import runtime

        runtime.init(arch)  # the study's batches run in this process
    with _progress("samples") as progress:
        outcome = run_study(study, model, out_dir, workers=workers, batch=batch, scheduler=scheduler,
                            resume=resume, arch=arch, progress=progress)
    stats = json.loads((out_dir / "stats.json").read_text())
    written = [out_dir / "samples.csv", out_dir / "stats.json"]
    if outcome.rows and not no_plots:
        from tikwrc.output.plotting import plot_study

        values = {name: sample_values(outcome.header, outcome.rows, name) for name in PLOTTED}
        written += plot_study(values, stats, out_dir, model.scenario.name)
    where = f"Dask at {scheduler}" if scheduler else f"{workers} worker{'s' if workers > 1 else ''}"
    rate = outcome.ran / outcome.wall_time if outcome.wall_time > 0 else 0.0
    click.echo(f"{model.scenario.name}: {len(outcome.rows)} of {samples} samples; this run {outcome.ran} in "
               f"{outcome.wall_time:.1f} s ({rate:.3g} samples/s, {where}, batch {batch})")
    for name in PLOTTED:
        s = stats.get(name, {})
        if s.get("mean") is not None:
            low, high = s["mean_ci"]
            click.echo(f"  {name}: mean {s['mean']:.5g} ({100 * stats['study']['confidence']:g} % CI {low:.5g} … "
                       f"{high:.5g}), std {s['std'] if s['std'] is None else format(s['std'], '.4g')}, "
                       f"p5 {s['p5']:.5g}, p95 {s['p95']:.5g}")
    sep = stats["separated"]
    if sep["count"]:
        low, high = sep["ci"]
        click.echo(f"  separation: {sep['successes']} of {sep['count']} samples, probability {sep['probability']:.4g} "
                   f"(CI {low:.4g} … {high:.4g})")
    for name in ("cg_unconverged_steps", "contact_unsettled_steps"):
        bad = sample_values(outcome.header, outcome.rows, name)
        if np.any(bad > 0):
            click.echo(f"  warning: {int(np.sum(bad > 0))} samples with {name.replace('_', ' ')}", err=True)
    click.echo(f"  wrote {', '.join(str(p) for p in written)}")
    if outcome.interrupted:
        _interrupted("samples.csv holds the finished samples; run again with --resume")


@main.command()
@click.argument("scenario")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a scenario value.")
@click.option("--count", type=click.IntRange(min=1), default=None,
              help=f"Modes of an FE bridge [default: up to EN 1990 A2's max(30 Hz, 1.5 f1, f3), at least "
                   f"{MODES_AT_LEAST}].")
@click.option("--out", "out_dir", type=OUT_PATH, default=None,
              help="Output folder [default: out/<scenario name>].")
def modes(scenario: str, overrides: tuple[str, ...], count: int | None, out_dir: Path | None) -> None:
    """Print the bridge's natural frequencies; write modes.csv and mode_shapes.png.

    A modal bridge shows the modes it runs with; an FE bridge its lowest modes, with how many a
    modal bridge would need for EN 1990 A2."""
    from tikwrc.base.tables import write_columns
    from tikwrc.models.modal import (
        FREQUENCY_TOLERANCE,
        ModalError,
        is_modal,
        modal_bridge,
        mode_shape_table,
        modes_up_to,
        simply_supported_frequencies,
    )
    from tikwrc.models.standards import en1990_max_frequency
    from tikwrc.output.outdir import output_folder
    from tikwrc.output.plotting import plot_modes

    model, path, frame = _load_any(scenario, overrides)
    if frame:
        _frame_modes(model, path, count, out_dir)
        return
    system = model.system
    bridge = system.bridge
    modal = is_modal(bridge)
    fe = bridge.fe
    # the FE bridge's lowest frequencies are the model's; a modal bridge may keep fewer than three
    needed = en1990_max_frequency(fe.frequencies(3) if modal else model.frequencies)
    if not modal:
        try:
            bridge = modal_bridge(fe, count, None if count else needed, rayleigh=bridge.fe_rayleigh(system.rayleigh))
            if count is None and bridge.n_modes < MODES_AT_LEAST:
                bridge = modal_bridge(fe, MODES_AT_LEAST, rayleigh=system.bridge.fe_rayleigh(system.rayleigh))
        except ModalError as err:
            _fail(f"{path}: --count: {err}")
    freqs = bridge.omega / (2 * np.pi)
    analytic = simply_supported_frequencies(fe, len(freqs))
    kind = f"modal bridge, {bridge.n_modes} modes" if modal else f"FE bridge, {fe.n_elements} elements"
    click.echo(f"{path}: {model.scenario.name} ({kind})")
    click.echo("  mode   f (Hz)      damping" + ("    simply supported (Hz)   difference" if analytic is not None else ""))
    for j, f in enumerate(freqs):
        line = f"  {j + 1:4d}   {f:<10.5g}  {bridge.damping_ratios[j]:.4g}"
        if analytic is not None:
            line += f"     {analytic[j]:<22.5g}  {f / analytic[j] - 1:+.2e}"
        click.echo(line)
    enough = modes_up_to(freqs, needed)
    click.echo(f"  EN 1990 A2 asks for the modes up to max(30 Hz, 1.5 f1, f3) = {needed:.4g} Hz: "
               f"{enough} mode(s) here" + ("" if freqs[-1] >= needed * (1.0 - FREQUENCY_TOLERANCE) or not modal
                                           else "; the modal bridge stops below it"))
    out_dir = out_dir or Path("out") / path.stem
    with output_folder(out_dir):
        csv = out_dir / "modes.csv"
        write_columns(csv, ["mode", "frequency_hz", "damping_ratio"],
                      [np.arange(1, len(freqs) + 1), freqs, bridge.damping_ratios], formats=["%d", "%.10g", "%.6g"])
        x, shapes = mode_shape_table(bridge)
        png = plot_modes(x, shapes, freqs, fe.support_x, out_dir, f"{model.scenario.name}: {kind}")
    click.echo(f"  wrote {csv}, {png}")


def _frame_modes(model, path: Path, count: int | None, out_dir: Path | None) -> None:
    """``tikwrc modes`` of a frame bridge: frequencies, each mode's dominant motion and its shares."""
    from tikwrc.base.tables import write_columns
    from tikwrc.models.frame import MOTIONS
    from tikwrc.models.standards import en1990_max_frequency
    from tikwrc.output.outdir import output_folder
    from tikwrc.output.plotting import plot_frame_modes

    frame = model.frame
    if count is None:
        needed = en1990_max_frequency(model.frequencies[:3])
        probe = max(MODES_AT_LEAST, 24)
        freqs, shapes = frame.modes(probe)
        while freqs[-1] < needed and probe < frame.n_dof:
            probe = min(2 * probe, frame.n_dof)
            freqs, shapes = frame.modes(probe)
        keep = max(MODES_AT_LEAST, int(np.searchsorted(freqs, needed, side="right")))
        freqs, shapes = freqs[:keep], shapes[..., :keep]
    else:
        freqs, shapes = frame.modes(count)
    shares = frame.motion_shares(shapes)
    click.echo(f"{path}: {model.scenario.name} (frame, {frame.n_elements} elements, {frame.n_dof} DOFs)")
    click.echo("  mode   f (Hz)      motion        share")
    for j, (f, row) in enumerate(zip(freqs, shares)):
        k = int(np.argmax(row))
        click.echo(f"  {j + 1:4d}   {f:<10.5g}  {MOTIONS[k]:<12}  {100 * row[k]:.0f} %")
    out_dir = out_dir or Path("out") / path.stem
    with output_folder(out_dir):
        csv = out_dir / "modes.csv"
        write_columns(csv, ["mode", "frequency_hz", "motion"] + [f"{m}_share" for m in MOTIONS],
                      [np.arange(1, len(freqs) + 1), freqs, np.argmax(shares, axis=1)] + list(shares.T),
                      formats=["%d", "%.10g", "%d"] + ["%.4f"] * len(MOTIONS))
        png = plot_frame_modes(frame, freqs, shapes, [MOTIONS[int(np.argmax(r))] for r in shares], out_dir,
                               f"{model.scenario.name}")
    click.echo(f"  wrote {csv} (motion: {', '.join(f'{i} = {m}' for i, m in enumerate(MOTIONS))}), {png}")


@main.command()
def vehicles() -> None:
    """List the named vehicles and trains with their main parameters and sources."""
    from tikwrc.models.trains import BOX_ASSUMPTIONS, HSLM_ASSUMPTIONS, TRAINS, VEHICLES
    from tikwrc.models.vehicle import static_axle_loads

    click.echo("Vehicles (type = \"car\", preset = NAME; 2D values: both sides together):")
    for name, entry in VEHICLES.items():
        p = entry.parameters
        vehicle = entry.build()
        axle_load = static_axle_loads(vehicle, 9.81).max() / 9.81e3
        total = (p.body_mass + 2 * p.bogie_mass + vehicle.n_axles * p.wheelset_mass) / 1e3
        click.echo(f"  {name}: {entry.description}")
        click.echo(f"      {_count(vehicle.n_axles, 'axle')}, {total:.1f} t, {axle_load:.2f} t/axle, length {p.length:g} m, "
                   f"bogie centres {p.bogie_spacing:g} m, axle spacing {p.axle_spacing:g} m")
        click.echo(f"      body {p.body_mass / 1e3:g} t, bogie {p.bogie_mass / 1e3:g} t, wheelset {p.wheelset_mass / 1e3:g} t; "
                   f"k1 {p.primary_stiffness:.4g} N/m, c1 {p.primary_damping:.4g} N s/m per axle; "
                   f"k2 {p.secondary_stiffness:.4g} N/m, c2 {p.secondary_damping:.4g} N s/m per bogie; "
                   f"kH {p.contact_stiffness:.3g} N/m per axle")
        click.echo(f"      source: {entry.source}")
        if entry.assumptions:
            click.echo(f"      assumptions: {entry.assumptions}")
    click.echo("Trains ([train] name = NAME):")
    for name, train in TRAINS.items():
        cars = train.build(50)
        axles = sum(v.n_axles for v in cars)
        click.echo(f"  {name}: {train.description}; {_count(axles, 'axle')}{' (50 wagons)' if train.takes_wagons else ''}")
        click.echo(f"      source: {train.source}")
    click.echo(f"  on a frame bridge (3D), every car: {BOX_ASSUMPTIONS}")
    click.echo(f"  HSLM assumptions: {HSLM_ASSUMPTIONS}")


@main.command()
def scenarios() -> None:
    """List the shipped scenarios with their descriptions."""
    shipped = shipped_scenarios()
    if not shipped:
        _fail("no shipped scenarios installed")
    width = max(len(n) for n in shipped)
    from tikwrc.config.frame_scenario import load_any_scenario

    for name, path in shipped.items():
        try:
            scenario = load_any_scenario(path)
            line = scenario.description or scenario.name
        except ScenarioError as err:
            line = f"(invalid: {err})"
        click.echo(f"{name.ljust(width)}  {line}")


if __name__ == "__main__":  # pragma: no cover
    main()


@main.command()
@click.argument("scenario")
@click.option("--max-speed", "max_speed", type=float, required=True,
              help="The line's maximum speed (--unit); the check runs to 1.2 × it (EN 1991-2 6.4.6.2(1)).")
@click.option("--unit", type=click.Choice(["m/s", "km/h"]), default="km/h", show_default=True, help="Unit of --max-speed.")
@click.option("--trains", default="hslm", show_default=True, metavar="hslm,real:NAME,…",
              help="The trains: hslm (HSLM-A1 … A10), hslm-aN, and real:NAME for a named train (tikwrc vehicles).")
@click.option("--mass-factors", "mass_factors", default="1", show_default=True, metavar="LOW,HIGH",
              help="Bridge mass cases: factors on its mass (a lower and an upper bound, EN 1991-2 6.4.6.3.2).")
@click.option("--maintenance", type=click.Choice(["careful", "standard"]), default="careful", show_default=True,
              help="Track maintenance: careful (Φ2) or standard (Φ3), EN 1991-2 6.4.5.2.")
@click.option("--track", "track_form", type=click.Choice(["ballasted", "direct"]), default="ballasted",
              show_default=True, help="Ballasted track (3.5 m/s²) or direct fastening (5 m/s²), EN 1990 A2.4.4.2.1.")
@click.option("--alpha", type=float, default=1.0, show_default=True, help="LM71's classification factor α (6.3.2(3)).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Processes [default: all cores].")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a scenario value.")
@click.option("--arch", type=click.Choice(BACKENDS.names), default="cpu", show_default=True, help="Taichi backend.")
@click.option("--out", "out_dir", type=OUT_PATH, default=None, help="Output folder [default: out/<scenario>-check].")
def check(scenario, max_speed, unit, trains, mass_factors, maintenance, track_form, alpha, workers, overrides, arch,
          out_dir) -> None:
    """The EN 1991-2 6.4.6 dynamic check of SCENARIO's bridge: check.json and report.html."""
    import os

    from tikwrc.config.model import build
    from tikwrc.models.influence import InfluenceLines
    from tikwrc.models.standards import LM71_ALPHAS
    from tikwrc.models.trains import TRAINS
    from tikwrc.output.outdir import output_folder
    from tikwrc.output.report import write_check_outputs
    from tikwrc.studies.check import HSLM_TRAINS, CheckError, CheckPlan, assess, run_check, train_scenario

    names: list[str] = []
    for item in (t.strip() for t in trains.split(",") if t.strip()):
        if item == "hslm":
            names += HSLM_TRAINS
        elif item.startswith("real:") and item[5:] in TRAINS:
            names.append(item[5:])
        elif item in HSLM_TRAINS:
            names.append(item)
        else:
            _fail(f"--trains: {item!r} is not hslm, hslm-a1 … hslm-a10 or real:NAME (names: {', '.join(TRAINS)})")
    try:
        factors = tuple(float(f) for f in mass_factors.split(","))
    except ValueError:
        _fail(f"--mass-factors: expected numbers such as 0.9,1.1; got {mass_factors!r}")
    if not factors or any(not f > 0.0 for f in factors):
        _fail(f"--mass-factors: factors must be > 0, got {mass_factors!r}")
    if alpha not in LM71_ALPHAS:
        _fail(f"--alpha: {alpha:g} is not one of EN 1991-2's {', '.join(f'{a:g}' for a in LM71_ALPHAS)}")
    path = resolve_scenario(scenario)
    speed = max_speed / 3.6 if unit == "km/h" else max_speed
    plan = CheckPlan(scenario=str(path.resolve()), overrides=tuple(overrides), max_line_speed=speed,
                     trains=tuple(dict.fromkeys(names)), mass_factors=factors, maintenance=maintenance,
                     track=track_form, alpha=alpha)
    try:
        plan.speeds()
    except CheckError as err:
        _fail(str(err))
    model = build(train_scenario(plan, plan.trains[0], 1.0))  # every input checked before any run
    out_dir = out_dir or Path("out") / f"{path.stem}-check"
    with output_folder(out_dir):
        with _progress("trains") as progress:
            results = run_check(plan, workers=workers or os.cpu_count() or 1, arch=arch, progress=progress)
        beam = model.system.bridge.fe
        lm71 = InfluenceLines(beam).lm71_envelopes(plan.alpha)
        result = assess(plan, results, beam, lm71)
        written = write_check_outputs(result, results, beam, lm71[0], out_dir, model.scenario.name)
    failed = [c["name"] for c in result["checks"] if not c["passed"] and not c["informative"]]
    click.echo(f"{model.scenario.name}: {result['runs']} runs; " + (f"FAIL: {', '.join(failed)}" if failed else "PASS")
               + f"; wrote {', '.join(map(str, written))}")
