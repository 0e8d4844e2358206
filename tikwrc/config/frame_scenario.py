"""Scenarios on a 3D frame bridge (``[bridge] model = "frame"``): the keys a 3D crossing reads,
checked before any work, each problem one line naming the file and the key.

The file is a scenario like any other (design.md §8): ``name``, ``speed``, ``[bridge]``,
``[[vehicles]]`` or ``[train]``, ``[irregularity]``, ``[solver]``, ``[output]``, read by the same
readers, so a key means what it means in 2D. What is the frame's own:

- ``[bridge]``: ``model = "frame"``, ``path`` (the structure file, relative to the scenario;
  :mod:`tikwrc.config.structure`), ``damping_ratio`` (Rayleigh, at ``damping_frequencies`` or
  the frame's first two modes);
- vehicles are cars (``type = "car"``, a preset or every 2D key) or trains of them, built in 3D
  (:mod:`tikwrc.models.vehicle3d`); a car table also takes the 3D keys of
  :class:`~tikwrc.models.vehicle3d.Car3DParameters` (``body_roll_inertia``, ``wheel_spacing`` …);
- ``[irregularity]`` is one profile for both rails, or ``[irregularity.left]`` and
  ``[irregularity.right]``, each any of the 2D kinds (two PSD draws are independent where their
  seed or sample differ, the same profile where not); ``[irregularity.cross_level]`` (any kind)
  splits the one profile into the two rails, the left ``f + c/2``, the right ``f − c/2`` (the
  average and cross-level split); ``[irregularity.left_alignment]``,
  ``[irregularity.right_alignment]`` (or ``[irregularity.alignment]`` for both) add the rails'
  lateral profiles;
- ``[output] probes``: node ids of the structure file or ``[x, y, z]`` points at its nodes
  (within 1 cm; default: each rail line's node nearest its middle) and ``wheels``: axle
  indices, front first.

A position is x along the track from the bridge's start (its first support). The 3D crossing
runs at constant speed with Newmark's average acceleration or HHT-α (``scheme = "hht"``,
``alpha``), stepped by the Taichi kernel (``solver.linear_solver = "cg"``, the default: PCG on
the contact springs, ``cg_tolerance`` and ``cg_max_iterations`` its controls) or by scipy's
direct solve of every contact pass (``"direct"``, the reference).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from tikwrc.config.scenario import (
    _MISSING,
    POSITIVE,
    IrregularitySpec,
    Scenario,
    ScenarioError,
    SolverSpec,
    TrainSpec,
    VehicleSpec,
    _error,
    _existing_file,
    _parse_irregularity,
    _parse_solver,
    _parse_train,
    _parse_vehicle,
    _split_override,
    _Table,
    load_scenario_data,
    scenario_from_dict,
)
from tikwrc.models.vehicle3d import Car3DParameters

#: the 3D keys a car table may add to its 2D ones
CAR3D_KEYS = tuple(f.name for f in dataclasses.fields(Car3DParameters) if f.name != "car")
#: the rails' profile tables under [irregularity]
RAIL_TABLES = ("left", "right", "cross_level", "alignment", "left_alignment", "right_alignment")


@dataclass(frozen=True)
class FrameBridgeSpec:
    """``[bridge]`` of a frame: the structure file and its Rayleigh damping."""

    path: str
    damping_ratio: float = 0.0
    damping_frequencies: tuple[float, float] | None = None


@dataclass(frozen=True)
class FrameOutputSpec:
    """``[output]`` of a frame: probes, node ids or (x, y, z) points at nodes (None: the rail
    lines' middle nodes), recorded axles, and history.csv's every N-th step."""

    probes: tuple[int | tuple[float, float, float], ...] | None = None
    wheels: tuple[int, ...] = (0,)
    every: int = 1


@dataclass(frozen=True)
class FrameScenario:
    """A scenario on a frame bridge. ``rails``: the left and right rails' vertical profiles;
    ``alignments``: their lateral ones; ``car3d``: each vehicle's 3D keys (by index)."""

    name: str
    speed: float
    bridge: FrameBridgeSpec
    vehicles: tuple[VehicleSpec, ...]
    trains: tuple[TrainSpec, ...]
    rails: tuple[IrregularitySpec, IrregularitySpec]
    alignments: tuple[IrregularitySpec, IrregularitySpec]
    solver: SolverSpec
    output: FrameOutputSpec
    description: str = ""
    car3d: tuple[dict[str, float], ...] = ()
    source: str = "<scenario>"
    overrides: tuple[str, ...] = ()
    rail_keys: tuple[str, str] = ("irregularity", "irregularity")
    #: the keys of the rails' lateral profiles (for messages)
    alignment_keys: tuple[str, str] = ("irregularity.alignment", "irregularity.alignment")
    #: ``[irregularity.cross_level]``: the left rail's height above the right one, split half and
    #: half about the one [irregularity] profile (None: both rails follow that profile)
    cross_level: IrregularitySpec | None = None

    def error(self, key: str, problem: str) -> ScenarioError:
        return _error(self.source, key, problem, dict(_split_override(o) for o in self.overrides))


def is_frame(data: dict) -> bool:
    """Whether a raw scenario table puts its vehicles on a frame bridge."""
    bridge = data.get("bridge")
    return isinstance(bridge, dict) and bridge.get("model") == "frame"


def _car3d_keys(table: _Table, raw: dict) -> tuple[dict, dict[str, float]]:
    """The vehicle's table without its 3D keys, and those keys checked (positive numbers)."""
    plain, extra = {}, {}
    for key, value in raw.items():
        if key in CAR3D_KEYS:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
                raise table.error(f"{table.key}.{key}", f"must be a positive number, got {value!r}")
            extra[key] = float(value)
        else:
            plain[key] = value
    return plain, extra


def _rails(table: _Table, extent: tuple[float, float]) -> tuple[tuple[IrregularitySpec, IrregularitySpec],
                                                                  IrregularitySpec | None,
                                                                  tuple[IrregularitySpec, IrregularitySpec], tuple[str, str],
                                                                  tuple[str, str]]:
    """The rails' vertical profiles, the cross level (None: none), the lateral profiles and the
    vertical and lateral profiles' keys, from ``[irregularity]`` and its rail tables."""
    data = table.data
    own = [k for k in RAIL_TABLES if k in data]
    shared = {k: v for k, v in data.items() if k not in RAIL_TABLES}
    if ("left" in data) != ("right" in data):
        missing = "right" if "left" in data else "left"
        raise table.error(table.path(missing), "give both rails' profiles ([irregularity.left] and "
                                               "[irregularity.right]), or one [irregularity] for both")
    if "left" in data and shared:
        raise table.error(table.path(next(iter(shared))), "with [irregularity.left] / [irregularity.right] each "
                                                          "rail's profile is in its own table; move this key there")
    if "left" in data and "cross_level" in data:
        raise table.error(table.path("cross_level"), "a cross level splits the one [irregularity] profile between "
                                                     "the rails; with [irregularity.left] / [irregularity.right] "
                                                     "give each rail's own")
    if "alignment" in data and ("left_alignment" in data or "right_alignment" in data):
        raise table.error(table.path("alignment"), "give [irregularity.alignment] (both rails) or the rails' own "
                                                   "[irregularity.left_alignment] / [irregularity.right_alignment]")
    table.used.update(own)

    def spec(name: str) -> IrregularitySpec:
        if name not in data:
            return IrregularitySpec()
        return _parse_irregularity(_Table(data[name], table.path(name), table.source, table.overrides), extent)

    if "left" in data:
        rails = (spec("left"), spec("right"))
        keys = (table.path("left"), table.path("right"))
    else:
        both = _parse_irregularity(_Table(shared, table.key, table.source, table.overrides), extent)
        table.used.update(shared)
        rails, keys = (both, both), ("irregularity", "irregularity")
    cross = spec("cross_level") if "cross_level" in data else None
    lateral = ("alignment", "alignment") if "alignment" in data else ("left_alignment", "right_alignment")
    alignments = (spec(lateral[0]), spec(lateral[1]))
    return rails, cross, alignments, keys, (table.path(lateral[0]), table.path(lateral[1]))


def frame_scenario_from_dict(data: dict, source: str = "<scenario>", overrides: tuple[str, ...] = ()) -> FrameScenario:
    """Validate a raw scenario table whose bridge is a frame into a :class:`FrameScenario`."""
    table = _Table(data, "", source, dict(_split_override(o) for o in overrides))
    name = table.string("name")
    description = table.string("description", "")
    speed = table.number("speed", check=POSITIVE)
    for key in ("acceleration", "direction"):
        if key in data:
            raise table.error(key, "the 3D crossing runs at constant speed; remove it")
    b = table.table("bridge", required=True)
    b.string("model", choices=("frame",))
    path = _existing_file(b, "path", b.string("path"))
    bridge = FrameBridgeSpec(path=path, damping_ratio=b.number("damping_ratio", 0.0, low=0.0, high=0.99),
                             damping_frequencies=b.numbers("damping_frequencies", None, check=POSITIVE, count=2))
    others = [k for k in b.data if k not in ("model", "path", "damping_ratio", "damping_frequencies")]
    if others:
        raise b.error(b.path(others[0]), "not a key of a frame bridge (its members and supports are in its structure "
                                         "file, bridge.path)")
    b.finish()

    raw_trains = data.get("train", [])
    raw_trains = raw_trains if isinstance(raw_trains, list) else [raw_trains]
    one = not isinstance(data.get("train"), list)
    trains = []
    for i, raw in enumerate(raw_trains):
        t = _Table(raw, "train" if one else f"train.{i}", source, table.overrides)
        if any(k in raw for k in ("speed", "acceleration", "direction")):
            raise t.error(t.path("speed"), "every train runs at the scenario's speed in 3D; remove it")
        trains.append(_parse_train(t, None))
    table.used.add("train")
    raw_vehicles = table.get("vehicles", [] if trains else _MISSING)
    raw_vehicles = [] if raw_vehicles is _MISSING else raw_vehicles
    if not isinstance(raw_vehicles, list) or (not raw_vehicles and not trains):
        raise table.error("vehicles", "expected one or more [[vehicles]] tables, or a [train]")
    vehicles, extras = [], []
    for i, raw in enumerate(raw_vehicles):
        t = _Table(raw, f"vehicles.{i}", source, table.overrides)
        if not isinstance(raw, dict):
            raise t.error(t.key, "expected a table")
        plain, extra = _car3d_keys(t, raw)
        spec = _parse_vehicle(_Table(plain, f"vehicles.{i}", source, table.overrides), None)
        if spec.type != "car":
            raise t.error(t.path("type"), f'a frame bridge (3D) carries cars (type = "car") and trains of them; '
                                          f'"{spec.type}" runs on 2D bridges')
        for key, bad in (("speed", spec.motion is not None), ("initial_gap", spec.initial_gap > 0.0)):
            if bad:
                raise t.error(t.path(key), "not in the 3D crossing yet (every vehicle at the scenario's speed, "
                                           "on the rails at t = 0); remove it")
        vehicles.append(spec)
        extras.append(extra)
    contacts = [(f"vehicles.{i}", v.contact) for i, v in enumerate(vehicles)] + [(t.key, t.contact) for t in trains]
    for key, contact in contacts:
        if contact.law != "linear" or contact.damping > 0.0:
            raise table.error(f"{key}.contact_law", "the 3D crossing has the paper's linear WRC spring (no Hertz "
                                                    "law, no contact damper) for now")

    irregularity = table.table("irregularity")
    rails, cross_level, alignments, rail_keys, alignment_keys = _rails(irregularity, (-1e9, 1e9))
    for key, rail in zip(rail_keys, rails):
        if rail.defects:
            raise table.error(key, "local defects and wheel flats are for the 2D runs")
    solver_table = table.table("solver", required=True)
    if "preconditioner" in solver_table.data:
        raise table.error("solver.preconditioner", "the 3D kernel's preconditioner is the contact springs' own (the "
                                                   "2D band's choices do not apply): leave the key out")
    solver = _parse_solver(solver_table)
    if solver.scheme not in ("newmark", "hht") or (solver.scheme == "newmark"
                                                   and (solver.beta, solver.gamma) != (0.25, 0.5)):
        raise table.error("solver.scheme", "the 3D crossing steps with Newmark's average acceleration (scheme = "
                                           "\"newmark\", beta = 1/4, gamma = 1/2) or HHT-alpha (scheme = \"hht\")")
    output = _parse_frame_output(table.table("output"))
    table.finish()
    return FrameScenario(name=name, description=description, speed=speed, bridge=bridge, vehicles=tuple(vehicles),
                         trains=tuple(trains), rails=rails, alignments=alignments, solver=solver, output=output,
                         car3d=tuple(extras), source=source, overrides=tuple(overrides), rail_keys=rail_keys,
                         alignment_keys=alignment_keys,
                         cross_level=cross_level)


def _parse_frame_output(t: _Table) -> FrameOutputSpec:
    probes = t.get("probes", None)
    probes = None if probes is _MISSING else probes

    def probe(p: Any) -> bool:
        if isinstance(p, list):
            return len(p) == 3 and all(not isinstance(c, bool) and isinstance(c, (int, float)) for c in p)
        return not isinstance(p, bool) and isinstance(p, int)

    if probes is not None and (not isinstance(probes, list) or not probes or not all(probe(p) for p in probes)):
        raise t.error(t.path("probes"), f"on a frame bridge, a list of node ids of its structure file or [x, y, z] "
                                        f"points (m) at its nodes, got {probes!r}")
    wheels = t.get("wheels", [0])
    wheels = [0] if wheels is _MISSING else wheels
    if not isinstance(wheels, list) or any(isinstance(w, bool) or not isinstance(w, int) or w < 0 for w in wheels):
        raise t.error(t.path("wheels"), f"expected a list of axle indices (integers >= 0), got {wheels!r}")
    spec = FrameOutputSpec(probes=None if probes is None else tuple(tuple(p) if isinstance(p, list) else p
                                                                     for p in probes), wheels=tuple(wheels),
                           every=t.integer("every", 1, low=1))
    t.finish()
    return spec


def load_any_scenario(path, overrides=()) -> Scenario | FrameScenario:
    """A scenario file (or a shipped scenario's name), 2D or on a frame bridge, validated."""
    overrides = tuple(overrides)
    data, source = load_scenario_data(path, overrides)
    if is_frame(data):
        return frame_scenario_from_dict(data, source=source, overrides=overrides)
    return scenario_from_dict(data, source=source, overrides=overrides)


def load_any_model(path, overrides=()):
    """A scenario file (or a shipped scenario's name) read once and built: a 2D
    :class:`~tikwrc.config.model.Model`, or on a frame bridge a
    :class:`~tikwrc.config.frame_model.FrameModel` (whose modules are imported only then)."""
    scenario = load_any_scenario(path, overrides)
    if isinstance(scenario, FrameScenario):
        from tikwrc.config.frame_model import build_frame_model

        return build_frame_model(scenario)
    from tikwrc.config.model import build

    return build(scenario)


__all__ = ["CAR3D_KEYS", "FrameBridgeSpec", "FrameOutputSpec", "FrameScenario", "frame_scenario_from_dict", "is_frame",
           "load_any_model", "load_any_scenario"]
