"""Results of a run: the summary (peaks, DAF, contact, solver statistics) and its files.

Deck accelerations are reported low-pass filtered to the band EN 1990 A2 (A2.4.4.2.1) asks for,
``max(30 Hz, 1.5 f1, f3)``: the undamped acceleration under a point load does not converge as
modes are added, so unfiltered peaks depend on the mesh and the step. The unfiltered peak is
reported beside it. Files are written atomically (a temporary file renamed into place).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.fft

from tikwrc.base.files import atomic_write_text
from tikwrc.base.tables import write_columns
from tikwrc.base.threads import pinned
from tikwrc.base.version import __version__
from tikwrc.config.model import Model
from tikwrc.models.effects import (
    MOMENT_MAX,
    MOMENT_MIN,
    QUANTITIES,
    REACTION_MAX,
    REACTION_MIN,
    ROTATION_MAX,
    SHEAR_MAX,
    element_end_x,
)
from tikwrc.models.modal import is_modal
from tikwrc.models.standards import en1990_max_frequency
from tikwrc.models.statics import quasi_static_extremes
from tikwrc.solve.guards import rail_scale
from tikwrc.solve.recording import History

FILTER_ORDER = 4


#: EN 1990 A2's upper frequency for deck accelerations, max(30 Hz, 1.5 f1, f3) (Hz)
acceleration_cutoff = en1990_max_frequency


#: signals extended to at least this many samples are padded to a length the FFT is fast on
FAST_TRANSFORM_LENGTH = 4096


def lowpass(values: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass along axis 0 (cutoff in Hz, dt in s).

    Applied in the frequency domain as the gain of the filter run forwards and backwards,
    ``|H(f)|² = 1 / (1 + (f/f_c)^8)``. The signal is extended at both ends by its mirror image
    (even reflection: odd reflection would pin the output to the raw end sample, noise and
    all) over six cutoff periods, the outer
    half of each extension tapered to zero and followed by zeros (a long signal's to a length the
    transform is fast on), so that the transform's periodic wrap joins zero to zero instead of
    ringing back into the signal. Returns the input
    unchanged when the cutoff is at or above the Nyquist frequency.
    """
    values = np.asarray(values, dtype=float)
    nyquist = 0.5 / dt
    n = len(values)
    if cutoff >= nyquist or n < 4:
        return values.copy()
    pad = int(min(n - 1, max(4, np.ceil(6.0 / (cutoff * dt)))))
    shape = (-1,) + (1,) * (values.ndim - 1)
    head = values[pad:0:-1]
    tail = values[-2:-pad - 2:-1]
    half = pad // 2
    taper = np.ones(pad)
    taper[:half] = 0.5 - 0.5 * np.cos(np.pi * np.arange(half) / max(half, 1))
    head = head * taper.reshape(shape)
    tail = tail * taper[::-1].reshape(shape)
    zeros = np.zeros((pad,) + values.shape[1:])
    extended = np.concatenate([zeros, head, values, tail, zeros], axis=0)
    # a long signal: more zeros, to a length whose transform is fast (large prime factors cost
    # 4x: 14,129 = 71 x 199 against 14,400); a short one's transform is cheap whatever its
    # length, and more zeros would move its result (3e-8 on a 201-step run: the period changes)
    length = len(extended)
    if length >= FAST_TRANSFORM_LENGTH:
        length = scipy.fft.next_fast_len(length, real=True)
    f = np.fft.rfftfreq(length, dt)
    gain = 1.0 / (1.0 + (f / cutoff) ** (2 * FILTER_ORDER))
    filtered = np.fft.irfft(np.fft.rfft(extended, n=length, axis=0) * gain.reshape(shape), n=length, axis=0)
    return filtered[2 * pad:2 * pad + n]


@dataclass(frozen=True)
class Result:
    """A finished (or interrupted) run: the model, its history and its summary."""

    model: Model
    history: History
    summary: dict
    #: the static envelopes of the train's axle loads (see :func:`static_load_effects`), where
    #: the run recovered its load effects
    static_effects: np.ndarray | None = None
    #: seconds by phase (``kernel load``: the first launch's compile or offline-cache load beyond
    #: its steps, ``run``: the time loop, ``files``, ``plots``), for ``tikwrc --verbose run``
    timings: dict[str, float] = field(default_factory=dict)


def history_figures(result: Result) -> list[str]:
    """The plots of a run's history, by their functions (``module:function``): ``midspan.png``;
    ``wheels.png`` where wheels were recorded, and then ``contact_along.png`` where the rail has
    defects; ``envelopes.png`` where the run recovered the load effects' envelopes."""
    names = ["plot_midspan"]
    if len(result.history.probes.wheels):
        names.append("plot_wheels")
        if result.model.system.defects:
            names.append("plot_contact_along")
    if result.history.load_effects is not None and result.static_effects is not None \
            and result.model.scenario.output.envelopes:
        names.append("plot_envelopes")
    return [f"tikwrc.output.plotting:{name}" for name in names]


def _daf(dynamic_min: float, dynamic_max: float, static_min: float, static_max: float) -> tuple[float, float | None]:
    """Static extreme (the larger in magnitude) and dynamic over static in its direction."""
    static = static_min if abs(static_min) >= abs(static_max) else static_max
    if static == 0.0:
        return static, None
    dynamic = dynamic_min if static < 0.0 else dynamic_max
    return static, dynamic / static


def static_extremes(model: Model, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min and max (m) over ``times`` of each midspan's quasi-static deflection (the DAF's base;
    it depends on the train and the bridge, not on the rail profile)."""
    system = model.system
    fastest = system.speed_range(float(times[-1]) if len(times) else 0.0)[1]
    stride = max(1, int(0.25 * system.bridge.elem_length.min() / (fastest * model.settings.dt)))
    s_min, s_max, _, _ = quasi_static_extremes(system, system.bridge.midspans, times, stride)
    return s_min, s_max


@pinned
def static_load_effects(model: Model, history: History) -> np.ndarray:
    """The envelopes (n_el, 2, 4) of the train's static axle loads moved over the distance the
    run travelled: the static reference of the load effects (EN 1991-2's static effect)."""
    from tikwrc.models.effects import static_envelopes

    system = model.system
    fe = system.bridge.fe
    positions = system.swept_positions(float(history.t[-1]), 0.25 * float(fe.elem_length.min()))
    return static_envelopes(fe, positions, system.axle_static_load)


def span_load_effects(model: Model, dynamic: np.ndarray, static: np.ndarray) -> list[dict]:
    """Per span: the extreme moments and shears, dynamic and static, the dynamic increments
    ``φ'dyn = max|dynamic| / max|static| − 1`` on each (None where the static effect is zero),
    the extreme reactions of its two supports and the largest rotation of its ends."""
    bridge = model.system.bridge.fe
    last = bridge.n_elements - 1
    rows = []
    for s in range(len(bridge.span_lengths)):
        mine = np.flatnonzero(bridge.elem_span == s)
        first_element, last_element = int(mine[0]), int(mine[-1])
        # a continuous beam's support between spans carries its reaction at the next element's left end
        right = (last_element + 1, 0) if (last_element < last and bridge.elem_dof[last_element + 1]
                                          == bridge.elem_dof[last_element] + 2) else (last_element, 1)

        def peak(env, column):
            return float(max(env[mine][..., column].max(), -env[mine][..., column + 1].min()))

        row: dict = {}
        for kind, env in (("", dynamic), ("static_", static)):
            row[f"{kind}moment_max_abs"] = peak(env, MOMENT_MAX)
            row[f"{kind}shear_max_abs"] = peak(env, SHEAR_MAX)
            for side, (element, end) in (("left", (first_element, 0)), ("right", right)):
                row[f"{kind}reaction_{side}_max"] = float(env[element, end, REACTION_MAX])
                row[f"{kind}reaction_{side}_min"] = float(env[element, end, REACTION_MIN])
            rotations = slice(ROTATION_MAX, ROTATION_MAX + 2)
            row[f"{kind}end_rotation_max_abs"] = float(max(np.abs(env[first_element, 0, rotations]).max(),
                                                           np.abs(env[last_element, 1, rotations]).max()))
        row["moment_max"] = float(dynamic[mine][..., MOMENT_MAX].max())
        row["moment_min"] = float(dynamic[mine][..., MOMENT_MIN].min())
        for name in ("moment", "shear"):
            static_peak = row[f"static_{name}_max_abs"]
            row[f"{name}_dynamic_increment"] = row[f"{name}_max_abs"] / static_peak - 1.0 if static_peak > 0 else None
        rows.append(row)
    return rows


def summarize(model: Model, history: History, wall_time: float, solver: str, arch: str | None,
              static: tuple[np.ndarray, np.ndarray] | None = None, static_effects: np.ndarray | None = None) -> dict:
    """The ``summary.json`` dictionary (SI units; keys are a public format: add, never rename).

    ``static`` is :func:`static_extremes` over ``history.t`` when the caller has it already.
    """
    system = model.system
    n_spans = len(system.bridge.span_lengths)
    dt = model.settings.dt
    speeds = system.speed_range(float(history.t[-1]))
    cutoff = acceleration_cutoff(model.frequencies)
    disp = history.displacement[:, :n_spans]
    acc_raw = history.acceleration[:, :n_spans]
    acc = lowpass(acc_raw, dt, cutoff)
    s_min, s_max = static if static is not None else static_extremes(model, history.t)
    spans = []
    for s in range(n_spans):
        static_disp, daf = _daf(float(disp[:, s].min()), float(disp[:, s].max()), float(s_min[s]), float(s_max[s]))
        spans.append(dict(
            span=s + 1, midspan_x=float(system.bridge.midspans[s]),
            midspan_displacement_min=float(disp[:, s].min()), midspan_displacement_max=float(disp[:, s].max()),
            midspan_acceleration_max_abs=float(np.abs(acc[:, s]).max()),
            midspan_acceleration_max_abs_unfiltered=float(np.abs(acc_raw[:, s]).max()),
            static_midspan_displacement=static_disp, daf=daf,
        ))
    if history.load_effects is not None and static_effects is not None:
        for span, effects in zip(spans, span_load_effects(model, history.load_effects, static_effects)):
            span.update(effects)
    first = spans[0]
    wheels = [dict(wheel=int(w), displacement_min=float(history.wheel_displacement[:, j].min()),
                   displacement_max=float(history.wheel_displacement[:, j].max()),
                   displacement_final=float(history.wheel_displacement[-1, j]),
                   contact_force_min=float(history.wheel_force[:, j].min()),
                   contact_force_max=float(history.wheel_force[:, j].max()))
              for j, w in enumerate(history.probes.wheels)]
    lead = wheels[0] if wheels else {}
    unloading = float(history.unloading.max())
    steps = history.steps
    iters = history.cg_iterations[1:] if steps else np.zeros(1)
    passes = history.contact_passes[1:] if steps else np.zeros(1)
    loaded_most = int(np.argmax(history.force_max))  # the step of the largest contact force
    return dict(
        scenario=model.scenario.name,
        tikwrc_version=__version__,
        steps=steps,
        dt=dt,
        duration=float(history.t[-1]),
        speed=system.speed,
        speed_min=speeds[0],
        speed_max=speeds[1],
        interrupted=bool(history.interrupted),
        diverged=history.diverged is not None,
        divergence=history.diverged,
        equilibrium_residual_max=history.equilibrium_residual_max,
        warnings=list(model.warnings) + response_warnings(model, history, first["static_midspan_displacement"]),
        midspan_displacement_min=first["midspan_displacement_min"],
        midspan_displacement_max=first["midspan_displacement_max"],
        midspan_acceleration_max_abs=first["midspan_acceleration_max_abs"],
        midspan_acceleration_max_abs_unfiltered=first["midspan_acceleration_max_abs_unfiltered"],
        acceleration_cutoff_hz=cutoff,
        static_midspan_displacement=first["static_midspan_displacement"],
        daf=first["daf"],
        contact_force_min=float(history.force_min.min()),
        contact_force_max=float(history.force_max.max()),
        contact_force_max_time=float(history.t[loaded_most]),
        contact_force_max_axle=int(history.force_max_axle[loaded_most]),
        contact_unloading_max=unloading if unloading > -1e299 else None,
        wheel_displacement_min=lead.get("displacement_min"),
        wheel_displacement_max=lead.get("displacement_max"),
        wheel_displacement_final=lead.get("displacement_final"),
        separated=history.first_separation_time is not None,
        first_separation_time=history.first_separation_time,
        wall_time=float(wall_time),
        solver=solver,
        arch=arch,
        scheme=model.settings.scheme,
        stability_limit_dt=model.stability.dt if model.stability is not None else None,
        bridge_mass=model.scenario.bridge.mass,
        bridge_model=model.scenario.bridge.model,
        bridge_modes=system.bridge.n_modes if is_modal(system.bridge) else None,
        bridge_highest_mode_hz=float(system.bridge.omega[-1] / (2 * np.pi))
        if is_modal(system.bridge) else None,
        axles=system.n_axles,
        dofs=system.n_dof,
        bridge_frequencies_hz=[float(f) for f in model.frequencies],
        preconditioner=history.preconditioner,
        cg_iterations_mean=float(np.mean(iters)) if solver == "cg" else None,
        cg_iterations_max=int(np.max(iters)) if solver == "cg" else None,
        cg_unconverged_steps=int(np.sum(history.cg_unconverged)),
        contact_passes_max=int(np.max(passes)),
        # a Hertz law's contact passes are its Newton iterations (the status settled in the same passes)
        contact_newton_iterations_max=int(np.max(passes)) if system.nonlinear_contact else None,
        contact_unsettled_steps=int(np.sum(history.unsettled)),
        spans=spans,
        wheels=wheels,
        track_model=model.scenario.track.model,
        track_probes=track_probe_extremes(history),
    )


def track_probe_extremes(history: History) -> list[dict]:
    """Per track probe: its x and its sleeper's, and each of its quantities' min and max over
    the run (SI; forces compression positive)."""
    track = history.probes.track
    if track is None:
        return []
    values = history.track()
    return [dict(x=float(x), sleeper_x=float(track.sleeper_x[j]),
                 **{f"{name}_{end}": float(getattr(np, end)(values[name][:, j]))
                    for name in track.quantities for end in ("min", "max")})
            for j, x in enumerate(track.x)]


#: a wheel rising this many times what its rail, gap and springs account for left the linear range
LIFT_FACTOR = 10.0


def response_warnings(model: Model, history: History, static_deflection: float | None) -> list[str]:
    """A warning when a recorded wheel rose far above where it started: more than
    :data:`LIFT_FACTOR` times the rail profile's amplitude, its initial gap, its static
    compression and the bridge's static deflection together (a wheel launched off the rail)."""
    system = model.system
    if history.steps == 0 or len(history.probes.wheels) == 0:
        return []
    scale = rail_scale(system, [system.profile], float(history.t[-1])) + abs(static_deflection or 0.0)
    rise = history.wheel_displacement - history.wheel_displacement[0]
    highest = float(np.nanmax(rise)) if np.isfinite(rise).any() else 0.0
    if scale <= 0.0 or highest <= LIFT_FACTOR * scale:
        return []
    return [f"a recorded wheel rose {highest:.3g} m above where it started, {highest / scale:.0f} times what its rail "
            f"profile, gap, static compression and the bridge's deflection account for ({scale:.3g} m): the response "
            f"is far beyond the linear range of the model"]


def history_columns(history: History) -> tuple[list[str], list[np.ndarray]]:
    """Column names and columns of ``history.csv`` (SI units): views, not copies, but for the
    track probes' quantities, which are computed from their rows."""
    names = ["t"]
    cols = [history.t]
    for j, label in enumerate(history.probes.labels):
        names += [f"{label}_displacement", f"{label}_acceleration"]
        cols += [history.displacement[:, j], history.acceleration[:, j]]
    for j, w in enumerate(history.probes.wheels):
        names += [f"wheel{w}_displacement", f"wheel{w}_acceleration", f"wheel{w}_contact_force"]
        cols += [history.wheel_displacement[:, j], history.wheel_acceleration[:, j], history.wheel_force[:, j]]
    for quantity, xs in (("moment", history.probes.moment_x), ("shear", history.probes.shear_x)):
        for j, x in enumerate(xs):
            names.append(f"x{float(x):g}_{quantity}")
            cols.append(getattr(history, quantity)[:, j])
    if history.probes.track is not None:
        values = history.track()
        for j, x in enumerate(history.probes.track.x):
            for name in history.probes.track.quantities:
                names.append(f"track_x{float(x):g}_{name}")
                cols.append(values[name][:, j])
    return names, cols


def history_table(history: History) -> tuple[list[str], np.ndarray]:
    """Column names and values of ``history.csv`` (SI units), as one array."""
    names, cols = history_columns(history)
    return names, np.column_stack(cols)


def write_history_csv(history: History, path: Path, every: int = 1) -> None:
    """``history.csv``: a ``t`` column, then each probe's and each recorded wheel's columns;
    every ``every``-th step from t = 0, and the last step. Written block by block."""
    names, cols = history_columns(history)
    n = len(history.t)
    kept = np.unique(np.concatenate([np.arange(0, n, every), [n - 1]])) if every > 1 else None
    write_columns(path, names, cols, rows=kept)


def write_envelopes_csv(result: Result, path: Path) -> None:
    """``envelopes.csv``: at both ends of every element (x, m), the extremes over the run of
    the bending moment (N·m, sagging positive), shear force (N), rotation (rad) and nodal
    reaction (N, a support's reaction), dynamic and static."""
    bridge = result.model.system.bridge.fe
    dynamic, static = result.history.load_effects, result.static_effects
    assert dynamic is not None and static is not None
    x = element_end_x(bridge).ravel()
    columns = [x] + [env[..., k].ravel() for env in (dynamic, static) for k in range(8)]
    names = ["x"] + [f"{kind}{quantity}_{bound}" for kind in ("", "static_") for quantity in QUANTITIES
                     for bound in ("max", "min")]
    write_columns(path, names, columns)


def write_summary(summary: dict, path: Path) -> None:
    """``summary.json``, indented."""
    atomic_write_text(path, json.dumps(summary, indent=2) + "\n")
