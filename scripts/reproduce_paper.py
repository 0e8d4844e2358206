"""Draw the equivalents of the paper's Figs. 8–19 (§4.1): this solver against independent references.

    python scripts/reproduce_paper.py --out docs/figures

- Figs. 8–9, sprung load (§4.1.1): midspan deflection and acceleration against the moving-force
  modal series (Biggs/Frýba), accelerations low-pass filtered to EN 1990 A2's band on both sides.
- Figs. 11–15, sprung mass (§4.1.2): midspan deflection and acceleration, mass displacement and
  acceleration, contact force against a modal solution of the coupled system (scipy solve_ivp).
- Figs. 17–19, travelling bouncing wheel (§4.1.3): midspan deflection, wheel displacement and
  contact force against a modal solution that switches contact exactly where the spring's
  extension crosses zero.
- Figs. 21–22, two-mass vehicle (§4.2): DAF against speed ratio c / (2 L f1) for the hard and
  the soft Hertzian spring (ratio 500), smooth rail and irregular rail (L/λ = 10, amplitude
  0.05 × static deflection), against Olsson's unsprung-mass modal solution.

- Figs. 25–28, the Boyne Viaduct in 3D (§4.3; the representative truss): midspan deflection,
  front wheel displacement, its contact force, the locomotive body's lateral displacement, smooth
  and out-of-phase rails, at the shipped step (2 ms), and the peaks' convergence in dt printed
  (13.4 ms, the paper's 500 steps, with Newmark and with HHT-α; 5, 2 and 1 ms).

Each run uses the shipped scenario (the paper's 200-step Newmark for §4.1.1–4.1.2).

    python scripts/reproduce_paper.py --only boyne     # the §4.3 figures alone
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tikwrc import runtime  # noqa: E402
from tikwrc.config.model import build  # noqa: E402
from tikwrc.config.scenario import load_scenario  # noqa: E402
from tikwrc.models.reference import (  # noqa: E402
    SineTerms,
    modal_bouncing_wheel,
    modal_frequencies,
    modal_vehicle_response,
    moving_force_modal,
    unsprung_mass_modal,
)
from tikwrc.models.vehicle import sprung_mass  # noqa: E402
from tikwrc.output.results import acceleration_cutoff, lowpass  # noqa: E402
from tikwrc.output.runner import run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
L, EI, M, C = 25.0, 2.87e9 * 2.9, 2303.0, 27.78


def figure(path: Path, t, curves, ylabel: str, title: str, scale: float = 1.0) -> Path:
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for values, label, style in curves:
        ax.plot(t, scale * values, style, label=label, lw=1.2)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sprung_load(out: Path) -> list[Path]:
    model = build(load_scenario(ROOT / "scenarios" / "sprung_load.toml", ["solver.duration=1.2"]))
    h = run(model).history
    dt = model.settings.dt
    fk = modal_frequencies(L, EI, M, 400) / (2 * np.pi)
    y, _ = moving_force_modal(12.5, h.t, L, EI, M, 56.4e3, C, modes=200)
    _, a = moving_force_modal(12.5, h.t, L, EI, M, 56.4e3, C, modes=int(np.sum(fk <= 0.25 / dt)))
    cut = acceleration_cutoff(model.frequencies)
    return [
        figure(out / "fig08_sprung_load_deflection.png", h.t, [(h.displacement[:, 0], "WRC element (tikwrc)", "-"),
               (y, "modal series, 200 modes", "--")], "midspan deflection (mm)", "Fig. 8: sprung load, midspan", 1e3),
        figure(out / "fig09_sprung_load_acceleration.png", h.t, [
            (lowpass(h.acceleration[:, 0], dt, cut), "WRC element (tikwrc)", "-"),
            (lowpass(a, dt, cut), "modal series (modes below Nyquist/2)", "--")],
            f"midspan acceleration (m/s²), low-pass {cut:.0f} Hz", "Fig. 9: sprung load, midspan"),
    ]


def sprung_mass_figs(out: Path) -> list[Path]:
    model = build(load_scenario(ROOT / "scenarios" / "sprung_mass.toml"))
    h = run(model).history
    ref = modal_vehicle_response(sprung_mass(5750.0, 1.595e6), 0.0, C, L, EI, M, h.t, 12.5, modes=20)
    cut = acceleration_cutoff(model.frequencies)
    dt = model.settings.dt
    wrc, modal = "WRC element (tikwrc)", "modal solve_ivp, 20 modes"
    return [
        figure(out / "fig11_sprung_mass_deflection.png", h.t, [(h.displacement[:, 0], wrc, "-"),
               (ref["deflection"], modal, "--")], "midspan deflection (mm)", "Fig. 11: sprung mass, midspan", 1e3),
        figure(out / "fig12_sprung_mass_acceleration.png", h.t, [(lowpass(h.acceleration[:, 0], dt, cut), wrc, "-"),
               (lowpass(ref["acceleration"], dt, cut), modal, "--")],
               f"midspan acceleration (m/s²), low-pass {cut:.0f} Hz", "Fig. 12: sprung mass, midspan"),
        figure(out / "fig13_sprung_mass_displacement.png", h.t, [(h.wheel_displacement[:, 0], wrc, "-"),
               (ref["u"][:, 0], modal, "--")], "mass displacement (mm)", "Fig. 13: sprung mass", 1e3),
        figure(out / "fig14_sprung_mass_acceleration.png", h.t, [(h.wheel_acceleration[:, 0], wrc, "-"),
               (ref["a"][:, 0], modal, "--")], "mass acceleration (m/s²)", "Fig. 14: sprung mass"),
        figure(out / "fig15_sprung_mass_contact_force.png", h.t, [(h.wheel_force[:, 0], wrc, "-"),
               (ref["force"][:, 0], modal, "--")], "contact force (kN)", "Fig. 15: sprung mass", 1e-3),
    ]


def bouncing_figs(out: Path) -> list[Path]:
    model = build(load_scenario(ROOT / "scenarios" / "bouncing_wheel.toml"))
    h = run(model).history
    ref = modal_bouncing_wheel(5750.0, 1.595e6, -25.0, 0.01, C, L, EI, M, h.t, 12.5, modes=20)
    wrc, modal = "WRC element (tikwrc)", "modal with exact contact switching, 20 modes"
    return [
        figure(out / "fig17_bouncing_wheel_deflection.png", h.t, [(h.displacement[:, 0], wrc, "-"),
               (ref["deflection"], modal, "--")], "midspan deflection (mm)", "Fig. 17: travelling bouncing wheel", 1e3),
        figure(out / "fig18_bouncing_wheel_displacement.png", h.t, [(h.wheel_displacement[:, 0], wrc, "-"),
               (ref["u"], modal, "--")], "wheel displacement (mm)", "Fig. 18: travelling bouncing wheel", 1e3),
        figure(out / "fig19_bouncing_wheel_contact_force.png", h.t, [(h.wheel_force[:, 0], wrc, "-"),
               (ref["force"], modal, "--")], "contact force (kN)", "Fig. 19: travelling bouncing wheel", 1e-3),
    ]


F1 = (np.pi / L) ** 2 * np.sqrt(EI / M) / (2 * np.pi)
STATIC_42 = (5757.5 + 23030.0) * 9.81 * L**3 / (48 * EI)
SINE_42 = dict(amplitudes=[5.523e-4], wavelengths=[2.5], phases=[0.0])


def daf_curves(out: Path, irregular: bool, ratios: np.ndarray) -> Path:
    """DAF against speed ratio: WRC hard and soft springs against the unsprung-mass reference."""
    scenario = ROOT / "scenarios" / ("two_mass_irregular.toml" if irregular else "two_mass.toml")
    profile = SineTerms(**SINE_42) if irregular else None
    curves = {"hard": [], "soft": [], "reference": []}
    for ratio in ratios:
        speed = ratio * 2 * L * F1
        for label, kh in (("hard", 1.5e9), ("soft", 3.0e6)):
            model = build(load_scenario(scenario, [f"speed={speed}", "solver.dt=0.0005",
                                                   f"vehicles.0.contact_stiffness={kh}"]))
            curves[label].append(run(model).summary["daf"])
        t = np.linspace(0.0, L / speed, 1001)
        ref = unsprung_mass_modal(5757.5, 23030.0, 2.306e6, 5.761e4, speed, L, EI, M, t, 12.5, modes=5,
                                  profile=profile, rtol=1e-8, atol=1e-12)
        curves["reference"].append(-ref["deflection"].min() / STATIC_42)
        print(f"  ratio {ratio:.2f}: " + ", ".join(f"{k} {v[-1]:.4f}" for k, v in curves.items()))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(ratios, curves["reference"], "k-", lw=1.5, label="Olsson-style unsprung mass (modal)")
    ax.plot(ratios, curves["hard"], "o--", ms=4, label="WRC, hard Hertzian spring (1.5 GN/m)")
    ax.plot(ratios, curves["soft"], "s:", ms=4, label="WRC, soft Hertzian spring (3 MN/m)")
    ax.set_xlabel("vehicle speed / critical speed, c / (2 L f1)")
    ax.set_ylabel("dynamic / static midspan deflection")
    number = 22 if irregular else 21
    ax.set_title(f"Fig. {number}: two-mass vehicle, {'irregular' if irregular else 'smooth'} rail", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / f"fig{number}_two_mass_daf_{'irregular' if irregular else 'smooth'}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def boyne_run(*overrides: str):
    """The shipped Boyne scenario's 3D run (the Taichi kernel) with ``overrides``."""
    from tikwrc.config.frame_scenario import load_any_model
    from tikwrc.output.frame_outputs import run_frame

    model = load_any_model(ROOT / "scenarios" / "boyne_viaduct.toml", overrides)
    return model, run_frame(model)


def boyne_peaks(model, result) -> dict[str, float]:
    """Fig. 25–28 peaks (mm, kN): midspan, front wheel on rail A, its contact force on the bridge,
    the locomotive body's lateral displacement."""
    from tikwrc.output.frame_outputs import node_series

    h, system = result.history, model.system
    midspan = node_series(model, h.u, model.probes[0], 1)
    on = (h.x[:, 0] >= model.start) & (h.x[:, 0] <= model.start + model.length)
    lateral = h.u[:, system.vehicle_dof(0, "body lateral")]
    force = h.contact_force[:, 0]
    return {"midspan min (mm)": 1e3 * midspan.min(), "wheel min (mm)": 1e3 * h.u[:, system.wheel_dof[0]].min(),
            "wheel max (mm)": 1e3 * h.u[:, system.wheel_dof[0]].max(),
            "force on bridge min (kN)": 1e-3 * force[on].min(), "force on bridge max (kN)": 1e-3 * force[on].max(),
            "force max (kN)": 1e-3 * force.max(), "body lateral min (mm)": 1e3 * lateral.min(),
            "body lateral max (mm)": 1e3 * lateral.max()}


def boyne_figs(out: Path) -> list[Path]:
    """Figs. 25–28 (smooth and out-of-phase rails, the shipped 2 ms step) and the convergence in dt."""
    from tikwrc.output.frame_outputs import node_series

    runs = {"smooth rails": boyne_run("irregularity.left.amplitudes=[0.0]", "irregularity.right.amplitudes=[0.0]"),
            "rails out of phase, a = 10 mm, λ = 40 m": boyne_run()}
    panels = [("fig25_boyne_midspan.png", "midspan vertical displacement (mm)", "Fig. 25: deck at midspan (rail A)"),
              ("fig26_boyne_wheel.png", "front wheel W1 vertical (mm)", "Fig. 26: front wheel on rail A"),
              ("fig27_boyne_contact_force.png", "W1 contact force (kN)", "Fig. 27: front wheel's contact force"),
              ("fig28_boyne_body_lateral.png", "V1 body lateral (mm)", "Fig. 28: locomotive body, lateral")]
    paths = []
    for k, (name, ylabel, title) in enumerate(panels):
        curves = []
        for label, (model, result) in runs.items():
            h, system = result.history, model.system
            series = [node_series(model, h.u, model.probes[0], 1) * 1e3,
                      h.u[:, system.wheel_dof[0]] * 1e3, h.contact_force[:, 0] * 1e-3,
                      h.u[:, system.vehicle_dof(0, "body lateral")] * 1e3][k]
            curves.append((series, label, "-" if "phase" in label else "--"))
        paths.append(figure(out / name, runs["smooth rails"][1].history.t, curves, ylabel,
                            f"{title} (representative truss, tikwrc 3D, dt = 2 ms)"))
    print("Boyne peaks against dt (rails out of phase):")
    cases = [(f"Newmark, dt = {dt:g} s", (f"solver.dt={dt}",)) for dt in (0.0134, 0.005, 0.002, 0.001)]
    cases += [(f"HHT-alpha {alpha:g}, dt = 0.0134 s (the paper's 500 steps)",
               ("solver.dt=0.0134", 'solver.scheme="hht"', f"solver.alpha={alpha}")) for alpha in (-0.1, -0.3)]
    for label, overrides in cases:
        model, result = boyne_run(*overrides)
        if result.history.divergence is not None:
            print(f"  {label}: diverged, {result.history.divergence}")
            continue
        peaks = boyne_peaks(model, result)
        print(f"  {label}: " + ", ".join(f"{k} {v:.2f}" for k, v in peaks.items()))
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--only", choices=("boyne",), default=None, help="draw only these figures")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    runtime.init("cpu")
    if args.only != "boyne":
        for path in sprung_load(args.out) + sprung_mass_figs(args.out) + bouncing_figs(args.out):
            print(path)
        ratios = np.round(np.arange(0.05, 1.0001, 0.05), 2)
        for irregular in (False, True):
            print(daf_curves(args.out, irregular, ratios))
    for path in boyne_figs(args.out):
        print(path)


if __name__ == "__main__":
    main()
