"""Plots of a run (matplotlib, and only here). Axes in mm, m/s² and kN for legibility."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from tikwrc.base.files import atomic_write
from tikwrc.models.effects import MOMENT_MAX, MOMENT_MIN, SHEAR_MAX, SHEAR_MIN, element_end_x
from tikwrc.output.plot_worker import draw_here
from tikwrc.output.results import Result, acceleration_cutoff, history_figures, lowpass

DPI = 100


def _figure(figsize, rows=1):
    """A figure on its own Agg canvas (no pyplot state) and its axes."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, 1, sharex=rows > 1)


def _layout(fig, left: float = 1.0, right: float = 0.25, bottom: float = 0.55, top: float = 0.4) -> None:
    """Fixed margins in inches, room for two-line axis labels: Matplotlib's tight_layout
    measures every tick label first and took a third of a second per figure."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(left=left / width, right=1.0 - right / width, bottom=bottom / height,
                        top=1.0 - top / height, hspace=0.12 if len(fig.axes) > 1 else 0.2)

MAX_SPANS_PLOTTED = 6
#: plotted points per line: longer histories are drawn as their min/max envelope per bin
MAX_POINTS = 4000


def _envelope(t, values):
    """``t`` and ``values`` reduced to the min and max of each of MAX_POINTS/2 bins, in time order:
    a long history draws the same picture from far fewer points."""
    t = np.asarray(t)
    values = np.asarray(values)
    if len(t) <= MAX_POINTS:
        return t, values
    bins = MAX_POINTS // 2
    edges = np.linspace(0, len(t), bins + 1).astype(int)
    out_t, out_v = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        chunk = values[lo:hi]
        i, j = lo + int(np.argmin(chunk)), lo + int(np.argmax(chunk))
        for k in sorted((i, j)):
            out_t.append(t[k])
            out_v.append(values[k])
    return np.array(out_t), np.array(out_v)


def _save(fig, path: Path) -> Path:
    """Save atomically (see :mod:`tikwrc.base.files`)."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=DPI, format="png"))


def _finish(fig, axes, path: Path, legend: str = "best") -> Path:
    """Grid and legend on each of ``axes``, the layout, and the figure saved to ``path``."""
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc=legend)
    _layout(fig)
    return _save(fig, path)


def plot_history(result: Result, out_dir: Path) -> list[Path]:
    """Every plot of the run's history (see :func:`tikwrc.output.results.history_figures`), one by one."""
    return draw_here(history_figures(result), result, out_dir)


def plot_midspan(result: Result, out_dir: Path) -> Path:
    """``midspan.png``: each span's midspan deflection and filtered acceleration (at most
    :data:`MAX_SPANS_PLOTTED` spans)."""
    h = result.history
    model = result.model
    n_spans = len(model.system.bridge.span_lengths)
    shown = min(n_spans, MAX_SPANS_PLOTTED)
    cutoff = acceleration_cutoff(model.frequencies)
    acc = lowpass(h.acceleration[:, :shown], model.settings.dt, cutoff)
    fig, (ax_d, ax_a) = _figure((8, 6), 2)
    for s in range(shown):
        label = h.probes.labels[s]
        ax_d.plot(*_envelope(h.t, 1e3 * h.displacement[:, s]), label=label)
        ax_a.plot(*_envelope(h.t, acc[:, s]), label=label)
    summary = result.summary
    if summary.get("static_midspan_displacement") is not None:
        ax_d.axhline(1e3 * summary["static_midspan_displacement"], color="k", lw=0.8, ls="--",
                     label="static extreme, span 1")
    ax_d.set_ylabel("midspan deflection (mm)")
    ax_a.set_ylabel(f"acceleration (m/s²)\nlow-pass {cutoff:.0f} Hz")
    ax_a.set_xlabel("time (s)")
    ax_d.set_title(model.scenario.name, fontsize=10)
    return _finish(fig, (ax_d, ax_a), Path(out_dir) / "midspan.png")


def plot_wheels(result: Result, out_dir: Path) -> Path:
    """``wheels.png``: the recorded wheels' displacement, acceleration and contact force."""
    h = result.history
    fig, axes = _figure((8, 7), 3)
    for j, w in enumerate(h.probes.wheels):
        axes[0].plot(*_envelope(h.t, 1e3 * h.wheel_displacement[:, j]), label=f"wheel {w}")
        axes[1].plot(*_envelope(h.t, h.wheel_acceleration[:, j]), label=f"wheel {w}")
        axes[2].plot(*_envelope(h.t, 1e-3 * h.wheel_force[:, j]), label=f"wheel {w}")
    axes[0].set_ylabel("displacement (mm)")
    axes[1].set_ylabel("acceleration (m/s²)")
    axes[2].set_ylabel("contact force (kN)")
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"{result.model.scenario.name}: recorded wheels", fontsize=10)
    return _finish(fig, axes, Path(out_dir) / "wheels.png")


def plot_contact_along(result: Result, out_dir: Path) -> Path:
    """``contact_along.png``: each recorded wheel's contact force against its position, with the
    rail defects' profile beneath (the defects are where the forces are)."""
    h = result.history
    system = result.model.system
    x = system.axle_positions(h.t)
    fig, (ax_f, ax_p) = _figure((8, 6), 2)
    for j, w in enumerate(h.probes.wheels):
        ax_f.plot(x[:, w], 1e-3 * h.wheel_force[:, j], lw=0.8, label=f"wheel {w}")
    along = np.linspace(float(x.min()), float(x.max()), 4000)
    ax_p.plot(along, 1e3 * system.defects.along(along), color="k", lw=0.8, label="rail defects")
    for flat in system.defects.flats:
        ax_p.plot([], [], " ", label=f"axle {flat.axle}: a {1e3 * flat.length:.0f} mm flat, "
                                     f"{1e3 * flat.depth:.2f} mm deep")
    ax_f.set_ylabel("contact force (kN)")
    ax_p.set_ylabel("defects' profile (mm)")
    ax_p.set_xlabel("x (m)")
    ax_f.set_title(f"contact force along the track — {result.model.scenario.name[:60]}", fontsize=9)
    return _finish(fig, (ax_f, ax_p), Path(out_dir) / "contact_along.png")


def plot_envelopes(result: Result, out_dir: Path) -> Path:
    """``envelopes.png``: the bending moment and shear envelopes along the bridge, dynamic
    against the static envelopes of the axle loads."""
    bridge = result.model.system.bridge.fe
    x = element_end_x(bridge).ravel()
    dynamic, static = result.history.load_effects, result.static_effects
    assert dynamic is not None and static is not None
    fig, (ax_m, ax_v) = _figure((8, 6), 2)
    for env, style, label in ((dynamic, "-", "dynamic"), (static, "--", "static")):
        for ax, (hi, lo), scale in ((ax_m, (MOMENT_MAX, MOMENT_MIN), 1e-3), (ax_v, (SHEAR_MAX, SHEAR_MIN), 1e-3)):
            ax.plot(x, scale * env[..., hi].ravel(), style, color="C0" if style == "-" else "k", lw=0.9,
                    label=f"{label} max/min")
            ax.plot(x, scale * env[..., lo].ravel(), style, color="C0" if style == "-" else "k", lw=0.9)
    ax_m.set_ylabel("bending moment (kN·m)\nsagging positive")
    ax_v.set_ylabel("shear force (kN)")
    ax_v.set_xlabel("x along the bridge (m)")
    ax_m.set_title(f"{result.model.scenario.name}: load effects", fontsize=10)
    return _finish(fig, (ax_m, ax_v), Path(out_dir) / "envelopes.png", legend="upper right")



def plot_profile(draw, out_dir: Path) -> list[Path]:
    """``profile.png`` (f against x) and ``profile_psd.png`` (Welch estimate over the target)."""
    fig, ax = _figure((8, 3.2))
    ax.plot(*_envelope(draw.x, 1e3 * draw.f), lw=0.7)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("f (mm)")
    ax.set_title(f"{draw.label}: σ = {1e3 * draw.std:.3f} mm", fontsize=10)
    ax.grid(True, alpha=0.3)
    _layout(fig)
    paths = [_save(fig, Path(out_dir) / "profile.png")]
    omega, s = draw.welch()
    fig, ax = _figure((6.4, 4.2))
    ax.loglog(omega, s, lw=0.8, label="Welch estimate of the drawn profile")
    if draw.psd is not None:
        lo, hi = 2 * 3.141592653589793 / draw.band[1], 2 * 3.141592653589793 / draw.band[0]
        inside = (omega >= lo) & (omega <= hi)
        target = draw.target_psd(omega[inside])
        ax.loglog(omega[inside], target, "k--", lw=1.2, label=f"target {draw.psd.name}")
        ax.set_ylim(target.min() / 1e3, target.max() * 10.0)
    ax.set_xlabel("angular wavenumber Ω (rad/m)")
    ax.set_ylabel("one-sided PSD S(Ω) (m²/(rad/m))")
    ax.set_title(f"{draw.label}: PSD", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    _layout(fig)
    paths.append(_save(fig, Path(out_dir) / "profile_psd.png"))
    return paths


#: mode shapes drawn by plot_modes
MAX_MODES_PLOTTED = 8


def plot_modes(x: np.ndarray, shapes: np.ndarray, frequencies: np.ndarray, supports: np.ndarray,
               out_dir: Path, title: str) -> Path:
    """``mode_shapes.png``: the first modes' shapes along the bridge (peak 1), frequencies in
    the legend, supports marked."""
    count = min(shapes.shape[1], MAX_MODES_PLOTTED)
    fig, ax = _figure((8, 0.9 * count + 1.6))
    for j in range(count):
        offset = -2.4 * j
        ax.axhline(offset, color="0.8", lw=0.6)
        ax.plot(x, offset + shapes[:, j], lw=1.2, label=f"mode {j + 1}: {frequencies[j]:.3f} Hz")
        ax.text(x[-1], offset + 0.3, f" {j + 1}: {frequencies[j]:.3g} Hz", fontsize=8, va="bottom", ha="left")
    ax.plot(supports, np.zeros_like(supports), "k^", ms=7, clip_on=False)
    ax.set_yticks([])
    ax.set_xlabel("x (m)")
    ax.set_title(title, fontsize=10)
    ax.set_xlim(x[0], x[-1])
    _layout(fig, left=0.3, right=1.1)
    return _save(fig, Path(out_dir) / "mode_shapes.png")


def plot_frame_modes(frame, frequencies: np.ndarray, shapes: np.ndarray, labels: list[str], out_dir: Path,
                     title: str) -> Path:
    """``mode_shapes.png`` of a frame: its first modes drawn in 3D (the undeformed frame in grey,
    the mode scaled to a tenth of the structure's size), frequency and motion in each title.
    ``shapes`` is (nodes, 6, modes)."""
    count = min(shapes.shape[-1], MAX_MODES_PLOTTED)
    columns = 2
    rows = (count + columns - 1) // columns
    fig = Figure(figsize=(10, 3.0 * rows + 0.4))
    FigureCanvasAgg(fig)
    xyz = frame.coordinates
    size = float(np.ptp(xyz, axis=0).max())
    ends = frame.element_nodes
    for j in range(count):
        ax = fig.add_subplot(rows, columns, j + 1, projection="3d")
        moved = shapes[:, :3, j]
        scale = 0.1 * size / max(float(np.abs(moved).max()), 1e-300)
        for points, style in ((xyz, dict(color="0.75", lw=0.5)), (xyz + scale * moved, dict(color="C0", lw=0.9))):
            for a, b in ends:  # matplotlib's vertical axis is its z: draw (x, z, y)
                ax.plot([points[a, 0], points[b, 0]], [points[a, 2], points[b, 2]], [points[a, 1], points[b, 1]],
                        **style)
        ax.set_title(f"mode {j + 1}: {frequencies[j]:.3g} Hz, {labels[j]}", fontsize=9)
        # the cross-section drawn at least a third of the length wide and high (not to scale)
        ax.set_box_aspect((1.0, max(np.ptp(xyz[:, 2]) / size, 0.33), max(np.ptp(xyz[:, 1]) / size, 0.33)))
        ax.view_init(elev=22, azim=-58)
        ax.set_xlabel("x (m)", fontsize=7, labelpad=-4)
        ax.set_yticklabels([])
        ax.set_zticklabels([])
        ax.set_ylabel("z", fontsize=7, labelpad=-12)
        ax.set_zlabel("y", fontsize=7, labelpad=-12)
        ax.tick_params(labelsize=6, pad=-2)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.93, wspace=0.0, hspace=0.05)
    fig.suptitle(f"{title} (cross-section not to scale)", fontsize=10)
    return _save(fig, Path(out_dir) / "mode_shapes.png")


#: EN 1990 A2 (A2.4.4.2.1) peak deck acceleration limit for ballasted track (m/s²)
DECK_ACCELERATION_LIMIT_BALLASTED = 3.5


def plot_sweep(header: list[str], values, out_dir: Path, unit: str = "m/s", title: str = "",
               against: str = "speed") -> Path:
    """``sweep.png``: DAF and peak deck acceleration of each span against speed (``unit``), or
    against the speed ratio c / (2 L f1) when ``against`` is ``"speed_ratio"``."""
    col = {name: i for i, name in enumerate(header)}
    factor = 3.6 if unit == "km/h" else 1.0
    speed = values[:, col["speed_ratio"]] if against == "speed_ratio" else values[:, col["speed"]] * factor
    fig, (ax_d, ax_a) = _figure((7, 6), 2)
    spans = sorted({name.split("_")[0] for name in header if name.startswith("span") and name.endswith("_daf")},
                   key=lambda s: int(s[4:]))
    for span in spans[:MAX_SPANS_PLOTTED]:
        ax_d.plot(speed, values[:, col[f"{span}_daf"]], ".-", label=span)
        ax_a.plot(speed, values[:, col[f"{span}_midspan_acceleration_max_abs"]], ".-", label=span)
    ax_a.axhline(DECK_ACCELERATION_LIMIT_BALLASTED, color="r", lw=0.8, ls="--",
                 label="EN 1990 A2 limit, ballasted track")
    ax_d.set_ylabel("DAF (midspan deflection)")
    ax_a.set_ylabel("peak deck acceleration (m/s²)")
    ax_a.set_xlabel("speed ratio c / (2 L f1), span 1" if against == "speed_ratio" else f"speed ({unit})")
    if title:
        ax_d.set_title(title, fontsize=10)
    for ax in (ax_d, ax_a):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    _layout(fig)
    return _save(fig, Path(out_dir) / "sweep.png")


def plot_frame_sweep(header: list[str], values, out_dir: Path, unit: str = "m/s", title: str = "",
                     against: str = "speed") -> Path:
    """``sweep.png`` of a 3D sweep: the midspan deflection's extremes, the contact forces'
    extremes and the bodies' largest roll against speed (or the speed ratio c / (2 L f_v))."""
    col = {name: i for i, name in enumerate(header)}
    factor = 3.6 if unit == "km/h" else 1.0
    speed = values[:, col["speed_ratio"]] if against == "speed_ratio" else values[:, col["speed"]] * factor
    fig, (ax_d, ax_f, ax_r) = _figure((7, 8), 3)
    for name, label in (("midspan_displacement_min", "min"), ("midspan_displacement_max", "max")):
        ax_d.plot(speed, 1e3 * values[:, col[name]], ".-", label=label)
    for name, label in (("contact_force_min", "min"), ("contact_force_max", "max")):
        ax_f.plot(speed, 1e-3 * values[:, col[name]], ".-", label=label)
    ax_r.plot(speed, 1e3 * values[:, col["body_roll_max_abs"]], ".-", label="largest body roll")
    ax_d.set_ylabel("midspan vertical (mm)")
    ax_f.set_ylabel("contact force (kN)")
    ax_r.set_ylabel("body roll (mrad)")
    ax_r.set_xlabel("speed ratio c / (2 L f_v)" if against == "speed_ratio" else f"speed ({unit})")
    if title:
        ax_d.set_title(title, fontsize=10)
    return _finish(fig, (ax_d, ax_f, ax_r), Path(out_dir) / "sweep.png")


#: axis labels and scale factors of a study's plotted quantities (SI → shown unit)
STUDY_AXES = {
    "daf": ("DAF (midspan, span 1)", 1.0),
    "midspan_acceleration_max_abs": ("peak deck acceleration (m/s², filtered)", 1.0),
    "contact_unloading_max": ("largest wheel unloading 1 − F/Q0", 1.0),
    "midspan_displacement_min": ("midspan deflection, min (mm)", 1e3),
    "contact_force_min": ("contact force, min (kN)", 1e-3),
}
#: the values a quantity can take (SI): an interval band is drawn within them
STUDY_BOUNDS = {"contact_unloading_max": (-np.inf, 1.0), "contact_force_min": (0.0, np.inf)}


def plot_study(values: dict[str, np.ndarray], stats: dict, out_dir: Path, label: str) -> list[Path]:
    """A histogram per quantity in ``values`` (sample order) with its mean and 95th percentile,
    and ``running_mean.png``: the mean of the first n samples against n, with its confidence
    band, so that a reader sees whether the study had samples enough."""
    from tikwrc.base.statistics import running_mean

    out_dir = Path(out_dir)
    written = []
    shown = {name: v[np.isfinite(v)] for name, v in values.items() if np.isfinite(v).sum() > 0}
    for name, v in shown.items():
        title, scale = STUDY_AXES.get(name, (name, 1.0))
        fig, ax = _figure((6.4, 4.0))
        ax.hist(v * scale, bins=max(5, min(40, int(np.sqrt(len(v))) + 1)), color="tab:blue", alpha=0.8)
        s = stats.get(name, {})
        for key, style in (("mean", "-"), ("p95", "--")):
            if s.get(key) is not None:
                ax.axvline(s[key] * scale, color="k", linestyle=style, label=f"{key} {s[key] * scale:.4g}")
        ax.set_xlabel(title)
        ax.set_ylabel("samples")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(f"{label}: {len(v)} samples", fontsize=9)
        ax.legend(fontsize=8)
        _layout(fig)
        written.append(_save(fig, out_dir / f"histogram_{name}.png"))
    if shown:
        confidence = stats.get("study", {}).get("confidence", 0.95)
        fig, axes = _figure((6.4, 2.2 * len(shown) + 0.6), rows=len(shown))
        axes = np.atleast_1d(axes)
        for ax, (name, v) in zip(axes, shown.items()):
            title, scale = STUDY_AXES.get(name, (name, 1.0))
            n, mean, half = running_mean(v, confidence)
            low, high = STUDY_BOUNDS.get(name, (-np.inf, np.inf))
            ax.plot(n, mean * scale, color="tab:blue")
            ax.fill_between(n, np.clip(mean - half, low, high) * scale, np.clip(mean + half, low, high) * scale,
                            color="tab:blue", alpha=0.25,
                            label=f"{100 * confidence:g} % interval of the mean")
            ax.set_ylabel(title, fontsize=8)
            ax.legend(fontsize=7)
        axes[-1].set_xlabel("samples")
        axes[0].set_title(f"{label}: running mean", fontsize=9)
        _layout(fig)
        written.append(_save(fig, out_dir / "running_mean.png"))
    return written
