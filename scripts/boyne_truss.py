"""Generate the representative Boyne Viaduct centre span (paper §4.3) as a tikwrc structure file.

    python scripts/boyne_truss.py [--out scenarios/structures/boyne_truss.toml] [--spans N]

The paper gives the span's clear length (80.77 m), its self-weight (275 t) and its first
natural frequency (3.14 Hz, read as the first vertical mode), and no member sizes. The layout
here is design-3d.md §2's, from public descriptions of the 1932 span: two Pratt through trusses
5.5 m apart, ten 8.077 m panels, inclined end posts, a parabolic top chord 7.0 m high at the
first interior panel points and 10.0 m at midspan; cross girders at the 11 bottom panel points;
two stringer lines (the rails) at ±0.8 m, four elements to a panel; X bracing in the bottom and
top chords' planes, top struts at the top panel points (with the end posts, the portals), every
joint rigid. Bearings (design-3d.md §2): fixed at x = 0, guided at x = L (held up and sideways at
both ends, along at x = 0 only), the same under both trusses, so the span is symmetric about its
centre plane; the stringers' ends bear on the abutments, up and sideways (so the rigid approach
and exit rails meet the rail lines without a step). The member sections below are assumptions; one scale factor on the
chords' and end posts' sections sets the first vertical mode to 3.14 Hz, and non-structural
deck steel on the stringers makes 275 t with every member's steel × 1.10 (gussets, rivets).
Everything in the file is *representative*, not the real bridge's. ``--spans N`` writes a
viaduct of N such spans end to end (each simply supported on its own bearings; the stringers
run on across the piers, their shared node there held up and sideways), for the benchmarks.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tikwrc.models.frame import Frame, Section

PANELS, PANEL, WIDTH, RAILS = 10, 8.077, 5.5, 0.8
HEIGHT_END, HEIGHT_MID = 7.0, 10.0
STRINGER_ELEMENTS = 4
E, NU, DENSITY, STEEL_FACTOR = 2.05e11, 0.3, 7850.0, 1.10
TARGET_FREQUENCY, TARGET_MASS = 3.14, 275e3
#: significant digits of the calibrated scale factor: the first vertical mode then lies within
#: 1e-8 Hz of the target, and the eigen solver's round-off (about 1e-15) cannot change them
SCALE_DIGITS = 9
#: assumed sections before calibration (A m², Iy, Iz, J m⁴); "scaled" ones take the factor
SECTIONS = {
    "top_chord": (0.040, 2.3e-3, 2.3e-3, 1.2e-3, True),
    "bottom_chord": (0.036, 2.1e-3, 2.1e-3, 1.0e-3, True),
    "end_post": (0.036, 2.1e-3, 2.1e-3, 1.0e-3, True),
    "vertical": (0.012, 2.7e-4, 2.7e-4, 1.0e-5, False),
    "diagonal": (0.010, 1.4e-4, 1.4e-4, 8.0e-6, False),
    "cross_girder": (0.030, 2.0e-4, 7.0e-3, 1.0e-5, False),
    "stringer": (0.020, 1.2e-4, 3.0e-3, 6.0e-6, False),
    "bracing": (0.004, 4.0e-6, 4.0e-6, 2.0e-7, False),
    "strut": (0.008, 2.0e-4, 2.0e-4, 5.0e-6, False),
}
UP, ACROSS = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def layout():
    """Nodes {id: (x, y, z)}, elements [(id, i, j, section, orientation)], supports
    {node: six fixities}, rail lines {name: element ids}."""
    nodes: dict[int, tuple[float, float, float]] = {}
    elements: list[tuple[int, int, int, str, tuple[float, float, float]]] = []

    def add(i: int, j: int, section: str, orientation) -> int:
        elements.append((len(elements) + 1, i, j, section, orientation))
        return len(elements)

    def height(k: int) -> float:
        return HEIGHT_MID - (HEIGHT_MID - HEIGHT_END) * ((k - PANELS / 2) / (PANELS / 2 - 1)) ** 2

    for base, z in ((0, -WIDTH / 2), (100, WIDTH / 2)):  # the left and the right truss
        for k in range(PANELS + 1):
            nodes[base + 1 + k] = (k * PANEL, 0.0, z)
        for k in range(1, PANELS):
            nodes[base + 11 + k] = (k * PANEL, height(k), z)
    for base, z in ((200, -RAILS), (300, RAILS)):  # the stringers
        for k in range(PANELS * STRINGER_ELEMENTS + 1):
            nodes[base + 1 + k] = (k * PANEL / STRINGER_ELEMENTS, 0.0, z)

    def bottom(side: int, k: int) -> int:
        return side + 1 + k

    def top(side: int, k: int) -> int:
        return side + 11 + k

    for side in (0, 100):
        for k in range(PANELS):
            add(bottom(side, k), bottom(side, k + 1), "bottom_chord", ACROSS)
        for k in range(1, PANELS - 1):
            add(top(side, k), top(side, k + 1), "top_chord", ACROSS)
        add(bottom(side, 0), top(side, 1), "end_post", ACROSS)
        add(bottom(side, PANELS), top(side, PANELS - 1), "end_post", ACROSS)
        for k in range(1, PANELS):
            add(bottom(side, k), top(side, k), "vertical", ACROSS)
        for k in range(1, PANELS - 1):  # Pratt: the diagonals fall towards midspan
            if k < PANELS // 2:
                add(top(side, k), bottom(side, k + 1), "diagonal", ACROSS)
            else:
                add(top(side, k + 1), bottom(side, k), "diagonal", ACROSS)
    for k in range(PANELS + 1):  # cross girders through the stringers
        left, right = 201 + STRINGER_ELEMENTS * k, 301 + STRINGER_ELEMENTS * k
        add(bottom(0, k), left, "cross_girder", UP)
        add(left, right, "cross_girder", UP)
        add(right, bottom(100, k), "cross_girder", UP)
    rails = {}
    for name, base in (("left", 200), ("right", 300)):
        rails[name] = [add(base + 1 + k, base + 2 + k, "stringer", UP) for k in range(PANELS * STRINGER_ELEMENTS)]
    for k in range(PANELS):  # bottom X bracing
        add(bottom(0, k), bottom(100, k + 1), "bracing", UP)
        add(bottom(100, k), bottom(0, k + 1), "bracing", UP)
    for k in range(1, PANELS - 1):  # top X bracing
        add(top(0, k), top(100, k + 1), "bracing", UP)
        add(top(100, k), top(0, k + 1), "bracing", UP)
    for k in range(1, PANELS):  # top struts (portals at the ends)
        add(top(0, k), top(100, k), "strut", UP)
    free, held = "free", "fixed"
    supports = {bottom(0, 0): (held, held, held, free, free, free), bottom(100, 0): (held, held, held, free, free, free),
                bottom(0, PANELS): (free, held, held, free, free, free),
                bottom(100, PANELS): (free, held, held, free, free, free)}
    for base in (200, 300):  # the stringers' ends bear on the abutments, where the approach rails meet them
        for node in (base + 1, base + 1 + PANELS * STRINGER_ELEMENTS):
            supports[node] = (free, held, held, free, free, free)
    return nodes, elements, supports, rails


def viaduct_layout(spans: int):
    """``spans`` of the span end to end, simply supported, each on its own bearings; the
    stringers (the rails) run on across the piers, their shared node there held up and sideways.
    Span s's node ids are the span's + 1000 s."""
    one_nodes, one_elements, one_supports, one_rails = layout()
    length = PANELS * PANEL
    last = {200: 201 + PANELS * STRINGER_ELEMENTS, 300: 301 + PANELS * STRINGER_ELEMENTS}
    nodes: dict[int, tuple[float, float, float]] = {}
    elements: list[tuple[int, int, int, str, tuple[float, float, float]]] = []
    supports: dict[int, tuple[str, ...]] = {}
    rails: dict[str, list[int]] = {name: [] for name in one_rails}
    rail_elements = {e for ids in one_rails.values() for e in ids}
    for span in range(spans):
        def renumber(node: int) -> int:
            # a span's first stringer node is the span before's last
            if span and node in (201, 301):
                return last[node - 1] + 1000 * (span - 1)
            return node + 1000 * span

        for node, (x, y, z) in one_nodes.items():
            if renumber(node) not in nodes:
                nodes[renumber(node)] = (x + span * length, y, z)
        for node, fixities in one_supports.items():
            supports[renumber(node)] = fixities
        numbers = {}
        for e, i, j, section, orientation in one_elements:
            numbers[e] = len(elements) + 1
            elements.append((numbers[e], renumber(i), renumber(j), section, orientation))
        for name, ids in one_rails.items():
            rails[name] += [numbers[e] for e in ids if e in rail_elements]
    return nodes, elements, supports, rails


def sections(scale: float, deck_mass: float) -> dict[str, Section]:
    """The sections, the chords' and end posts' scaled, the deck's mass (kg/m) on the stringers."""
    out = {}
    for name, (a, iy, iz, j, scaled) in SECTIONS.items():
        s = scale if scaled else 1.0
        out[name] = Section(name=name, E=E, G=E / (2 * (1 + NU)), A=s * a, Iy=s * iy, Iz=s * iz, J=s * j,
                            density=DENSITY * STEEL_FACTOR, added_mass=deck_mass if name == "stringer" else 0.0)
    return out


def frame_of(scale: float, deck_mass: float) -> Frame:
    nodes, elements, supports, _ = layout()
    ids = list(nodes)
    index = {n: k for k, n in enumerate(ids)}
    table = sections(scale, deck_mass)
    names = list(table)
    fixed = np.zeros((len(ids), 6), dtype=bool)
    for node, fixities in supports.items():
        fixed[index[node]] = [f == "fixed" for f in fixities]
    return Frame(name="Boyne", node_ids=np.array(ids), coordinates=np.array([nodes[n] for n in ids]),
                 element_ids=np.array([e[0] for e in elements]),
                 element_nodes=np.array([(index[e[1]], index[e[2]]) for e in elements]),
                 element_section=np.array([names.index(e[3]) for e in elements]),
                 orientation=np.array([e[4] for e in elements]), sections=tuple(table.values()),
                 fixed=fixed, springs=np.zeros((len(ids), 6)))


def stringer_length() -> float:
    return 2 * PANELS * PANEL


def first_vertical(frame: Frame) -> float:
    freqs, shapes = frame.modes(12)
    return float(freqs[frame.mode_labels(shapes).index("vertical")])


def calibrate() -> tuple[float, float, Frame]:
    """The scale factor and the deck's mass per length of stringer that give 3.14 Hz and 275 t."""

    def deck_for(scale: float) -> float:
        steel = frame_of(scale, 0.0).total_mass
        return (TARGET_MASS - steel) / stringer_length()

    def error(scale: float) -> float:
        return first_vertical(frame_of(scale, deck_for(scale))) - TARGET_FREQUENCY

    a, b = 0.8, 1.2
    fa, fb = error(a), error(b)
    for _ in range(50):  # secant, to the eigen solver's round-off
        if fb == 0.0 or fb == fa or abs(b - a) <= 4.0 * np.finfo(float).eps * abs(b):
            break
        c = b - fb * (b - a) / (fb - fa)
        a, fa, b, fb = b, fb, c, error(c)
    # LAPACK's last digits differ between machines and thread counts: the factor is rounded to
    # SCALE_DIGITS, far above them, so the file written is the same wherever it is generated
    b = float(f"{b:.{SCALE_DIGITS}g}")
    deck = deck_for(b)
    if deck < 0.0:
        raise SystemExit(f"the members alone weigh more than {TARGET_MASS / 1e3:g} t: lighten the sections")
    return b, deck, frame_of(b, deck)


def write(path: Path, scale: float, deck: float, frame: Frame, spans: int = 1) -> None:
    nodes, elements, supports, rails = layout() if spans == 1 else viaduct_layout(spans)
    table = sections(scale, deck)
    freqs, shapes = frame.modes(12)
    labels = frame.mode_labels(shapes)
    modes = ", ".join(f"{f:.3g} Hz {label}" for f, label in zip(freqs[:6], labels[:6]))
    what = "the Boyne Viaduct's centre span" if spans == 1 else f"{spans} spans of the Boyne Viaduct's centre span"
    lines = [
        f"# tikwrc structure file: {what}, REPRESENTATIVE (the paper gives no member",
        "# sizes): generated by scripts/boyne_truss.py, which says how; do not edit by hand.",
        f"# Calibrated: chord and end-post sections x {scale:.6f}, deck steel {deck:.2f} kg/m on each stringer;",
        f"# {'' if spans == 1 else 'one span '}{frame.total_mass / 1e3:.2f} t, first modes {modes}.",
        "# Axes: x along the track, y up, z lateral (to the right looking along x); SI units.",
        'name = "Boyne Viaduct centre span (representative 10-panel Pratt truss)"' if spans == 1 else
        f'name = "A viaduct of {spans} representative Boyne truss spans"',
        'description = "80.77 m, 275 t, first vertical mode 3.14 Hz (paper §4.3); member sizes assumed"',
        "nodes = [",
        "  # id, x, y, z (m)",
    ]
    lines += [f"  [{n}, {x:.6f}, {y:.6f}, {z:.6f}]," for n, (x, y, z) in nodes.items()]
    lines += ["]", "elements = [", "  # id, node i, node j, section, orientation vector (into the local x'-y' plane)"]
    lines += [f'  [{e}, {i}, {j}, "{s}", {v[0]:g}, {v[1]:g}, {v[2]:g}],' for e, i, j, s, v in elements]
    lines += ["]", "supports = [", "  # node, ux, uy, uz, rx, ry, rz"]
    lines += ["  [" + ", ".join([str(n)] + [f'"{f}"' for f in fixities]) + "]," for n, fixities in supports.items()]
    lines += ["]"]
    for name, s in table.items():
        lines += [f"[sections.{name}]", f"E = {s.E:.6g}", f"G = {s.G:.10g}", f"A = {s.A:.10g}", f"Iy = {s.Iy:.10g}",
                  f"Iz = {s.Iz:.10g}", f"J = {s.J:.10g}", f"density = {s.density:.10g}"]
        if s.added_mass:
            lines.append(f"added_mass = {s.added_mass:.10g}  # kg/m: the deck's steel")
    for name, ids in rails.items():
        lines += ["[[rail_lines]]", f'name = "{name}"', "elements = [" + ", ".join(map(str, ids)) + "]",
                  "railhead = 0.0"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "scenarios" / "structures"
                        / "boyne_truss.toml")
    parser.add_argument("--spans", type=int, default=1, help="a viaduct of this many spans, the rails continuous")
    args = parser.parse_args()
    scale, deck, frame = calibrate()
    write(args.out, scale, deck, frame, args.spans)
    freqs, shapes = frame.modes(12)
    print(f"wrote {args.out} ({args.spans} span(s)); a span: {frame.n_nodes} nodes, {frame.n_elements} elements, "
          f"{frame.n_dof} free DOFs; "
          f"{frame.total_mass / 1e3:.2f} t; scale {scale:.4f}, deck {deck:.1f} kg/m per stringer")
    for f, label in zip(freqs, frame.mode_labels(shapes)):
        print(f"  {f:8.4f} Hz  {label}")


if __name__ == "__main__":
    main()
