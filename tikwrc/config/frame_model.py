"""Build the 3D crossing of a frame scenario (:mod:`tikwrc.config.frame_scenario`): the frame from
its structure file, the cars in 3D, the rails' profiles, the step count and the probes."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tikwrc.base.threads import pinned
from tikwrc.config.frame_scenario import FrameScenario
from tikwrc.config.model import rail_profile
from tikwrc.config.structure import read_structure
from tikwrc.models.beam import rayleigh_coefficients
from tikwrc.models.crossing3d import FrameCrossing
from tikwrc.models.frame import Frame
from tikwrc.models.trains import TrainError, car3d_parameters, named_train, named_vehicle, place
from tikwrc.models.vehicle import CarParameters, Vehicle
from tikwrc.models.vehicle3d import Vehicle3D, car3d
from tikwrc.solve.runsize import MAX_STEPS

#: the frame's lowest frequencies reported (Hz)
N_FREQUENCIES = 6
#: the most memory the 3D history (every DOF at every step) may take
HISTORY_BYTES = 4 * 2 ** 30
#: an (x, y, z) probe is the node within this distance (m)
PROBE_TOLERANCE = 0.01


@dataclass(frozen=True)
class FrameModel:
    """A frame scenario, built: ``system`` (the coupled 3D crossing, x global in the structure
    file's axes), ``start`` (m, the bridge's start: x of its first support), ``dt`` (s),
    ``steps``, ``probes`` (node indices), ``frequencies`` (Hz, the frame's lowest) and
    ``labels`` (their motions)."""

    scenario: FrameScenario
    frame: Frame
    system: FrameCrossing
    start: float
    dt: float
    steps: int
    probes: np.ndarray
    frequencies: np.ndarray
    labels: tuple[str, ...]

    @property
    def duration(self) -> float:
        return self.steps * self.dt

    @property
    def length(self) -> float:
        """m, between the first and the last support."""
        stations = self.frame.support_stations
        return float(stations[-1] - stations[0])


def with_linear_solver(model: FrameModel, linear_solver: str) -> FrameModel:
    """The model with its scenario's ``solver.linear_solver`` set (a command line's or an API
    call's choice over the scenario's)."""
    solver = dataclasses.replace(model.scenario.solver, linear_solver=linear_solver)
    return dataclasses.replace(model, scenario=dataclasses.replace(model.scenario, solver=solver))


def _car_parameters(vehicle: Vehicle) -> CarParameters:
    fields = {f.name for f in dataclasses.fields(CarParameters)}
    return CarParameters(**{k: v for k, v in vehicle.parameters.items() if k in fields})


def _vehicles(scenario: FrameScenario) -> tuple[list[Vehicle3D], list[float]]:
    """The cars in 3D and their front axles' positions (m from the bridge's start)."""
    vehicles: list[Vehicle3D] = []
    positions: list[float] = []
    for train in scenario.trains:
        try:
            cars = (named_train(train.name).build(train.wagons) if train.name is not None else
                    [named_vehicle(name).build() for name, count in train.consist for _ in range(count)])
        except TrainError as err:
            raise scenario.error(f"{train.key}.name", str(err)) from None
        if any(c.kind != "car" for c in cars):
            raise scenario.error(f"{train.key}.name", "a frame bridge (3D) carries trains of cars; this one is of "
                                                      "moving forces (2D only)")
        built = [car3d(car3d_parameters(_car_parameters(c)), name=c.name) for c in cars]
        positions += list(place(built, train.position))  # type: ignore[arg-type]  # duck-typed consist
        vehicles += built
    for j, (spec, extra) in enumerate(zip(scenario.vehicles, scenario.car3d)):
        try:
            if spec.preset is not None:
                vehicle = named_vehicle(spec.preset).build3d(**spec.parameters, **extra)
            else:
                vehicle = car3d(car3d_parameters(CarParameters(**spec.parameters), **extra),  # type: ignore[arg-type]
                                name=spec.name or "car")
        except (TypeError, ValueError) as err:
            raise scenario.error(f"vehicles.{j}", str(err)) from None
        vehicles.append(vehicle)
        positions.append(spec.position)
    return vehicles, positions


@dataclass(frozen=True)
class _Shifted:
    """A profile along the scenario's x (from the bridge's start) read at global x, with
    ``side`` (±1) times half a cross-level profile added where there is one (a class, not a
    closure, so that a model pickles: a plot worker receives it)."""

    profile: Callable[[np.ndarray], np.ndarray]
    start: float
    cross_level: Callable[[np.ndarray], np.ndarray] | None = None
    side: float = 1.0

    def __call__(self, x) -> np.ndarray:
        along = np.asarray(x, dtype=float) - self.start
        if self.cross_level is None:
            return self.profile(along)
        return self.profile(along) + 0.5 * self.side * self.cross_level(along)


@pinned
def build_frame_model(scenario: FrameScenario) -> FrameModel:
    """The 3D crossing of ``scenario``, checked: the structure file, the vehicles, the duration
    and the probes."""
    frame = read_structure(scenario.bridge.path)
    if not frame.rail_lines:
        raise scenario.error("bridge.path", f"the structure file {scenario.bridge.path} has no [[rail_lines]] for the "
                                            "wheels")
    if len(frame.rail_lines) > 2:
        raise scenario.error("bridge.path", f"the structure has {len(frame.rail_lines)} rail lines; a track has two "
                                            "(left, right), or one for both wheels")
    stations = frame.support_stations
    start, length = float(stations[0]), float(stations[-1] - stations[0])
    vehicles, positions = _vehicles(scenario)
    offsets = [float(v.wheel_offset.min()) for v in vehicles]
    speed, dt = scenario.speed, scenario.solver.dt
    if scenario.solver.duration is None:
        duration = (length - min(p + o for p, o in zip(positions, offsets))) / speed
    else:
        duration = scenario.solver.duration
    if duration <= 0.0:
        raise scenario.error("vehicles", "every axle has already left the bridge at t = 0")
    steps = int(math.ceil(duration / dt - 1e-9))
    if steps > MAX_STEPS:
        raise scenario.error("solver.dt", f"{steps:,} steps are more than {MAX_STEPS:,}; a larger solver.dt")
    travel = (min(p + o for p, o in zip(positions, offsets)), max(positions) + speed * steps * dt)
    track = (travel[0] - 10.0, travel[1] + 10.0)
    left, right = (_Shifted(rail_profile(spec, key, scenario.error, track, travel), start)
                   for spec, key in zip(scenario.rails, scenario.rail_keys))
    if scenario.cross_level is not None:
        cross = rail_profile(scenario.cross_level, "irregularity.cross_level", scenario.error, track, travel)
        left, right = _Shifted(left.profile, start, cross, 1.0), _Shifted(left.profile, start, cross, -1.0)
    left_alignment, right_alignment = (_Shifted(rail_profile(spec, key, scenario.error, track, travel), start)
                                       for spec, key in zip(scenario.alignments, scenario.alignment_keys))
    freqs, shapes = frame.modes(N_FREQUENCIES)
    labels = tuple(frame.mode_labels(shapes))
    ratio = scenario.bridge.damping_ratio
    pair = scenario.bridge.damping_frequencies or (float(freqs[0]), float(freqs[1]))
    rayleigh = rayleigh_coefficients(ratio, *pair)
    system = FrameCrossing(frame, tuple(vehicles), start + np.array(positions), speed, profiles=(left, right),
                           alignments=(left_alignment, right_alignment), rayleigh=(float(rayleigh[0]), float(rayleigh[1])),
                           gravity=scenario.solver.gravity)
    history_bytes = 8 * (steps + 1) * system.n_dof
    if history_bytes > HISTORY_BYTES:
        raise scenario.error("solver.duration", f"the 3D run keeps every DOF at every step: {steps + 1:,} steps × "
                                                f"{system.n_dof:,} DOFs would take {history_bytes / 2 ** 30:.1f} GiB "
                                                f"(at most {HISTORY_BYTES / 2 ** 30:g}); a shorter solver.duration or "
                                                f"a larger solver.dt")
    index = {int(n): k for k, n in enumerate(frame.node_ids)}
    if scenario.output.probes is None:
        probes = [int(line.nodes[np.argmin(np.abs(frame.coordinates[line.nodes, 0] - (start + 0.5 * length)))])
                  for line in frame.rail_lines]
        probes = list(dict.fromkeys(probes))
    else:
        probes = []
        for j, node in enumerate(scenario.output.probes):
            if isinstance(node, tuple):
                distance = np.linalg.norm(frame.coordinates - np.array(node), axis=1)
                nearest = int(np.argmin(distance))
                if distance[nearest] > PROBE_TOLERANCE:
                    raise scenario.error(f"output.probes[{j}]", f"no node within {PROBE_TOLERANCE:g} m of {list(node)}: "
                                                                f"the nearest is node {frame.node_ids[nearest]}, "
                                                                f"{distance[nearest]:.3g} m away")
                probes.append(nearest)
            elif node not in index:
                raise scenario.error(f"output.probes[{j}]", f"no node {node} in the structure file")
            else:
                probes.append(index[node])
    n_axles = sum(v.n_wheels // 2 for v in vehicles)
    for j, axle in enumerate(scenario.output.wheels):
        if axle >= n_axles:
            raise scenario.error(f"output.wheels[{j}]", f"axle {axle}: the run has {n_axles} axles (0 … {n_axles - 1})")
    return FrameModel(scenario=scenario, frame=frame, system=system, start=start, dt=dt, steps=steps,
                      probes=np.array(probes), frequencies=freqs, labels=labels)


__all__ = ["FrameModel", "build_frame_model", "with_linear_solver"]
