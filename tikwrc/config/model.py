"""From a validated :class:`~tikwrc.config.scenario.Scenario` to everything a run needs.

The checks that need the built models — a wheel that never reaches the bridge, a vehicle that
starts off the approach rail or runs off the exit rail, a probe off the bridge — happen here,
before any time step, and name the scenario key at fault.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tikwrc.base.threads import pinned
from tikwrc.config.scenario import EXPLICIT_SCHEMES, IrregularitySpec, MotionSpec, Scenario, VehicleSpec
from tikwrc.models.beam import Beam, BeamError, build_beam, rayleigh_coefficients
from tikwrc.models.bridge import Bridge, Rayleigh
from tikwrc.models.conditioning import STATIC_ACCURACY, coarser_mesh_that_holds, static_solve_error
from tikwrc.models.contact import ContactLaw
from tikwrc.models.irregularity import (
    Profile,
    ProfileError,
    SineProfile,
    for_kernels,
    measured_profile,
    psd_from_csv,
    psd_model,
    random_profile,
    smooth,
    tabulate,
)
from tikwrc.models.modal import ModalBridge, ModalError, is_modal, modal_bridge
from tikwrc.models.motion import Motion, MotionError
from tikwrc.models.settings import Newmark, SolverSettings
from tikwrc.models.stability import StabilityLimit
from tikwrc.models.system import CoupledSystem, couple
from tikwrc.models.trackbridge import TrackBridge, build_track_bridge
from tikwrc.models.trains import TrainError, named_train, named_vehicle, place
from tikwrc.models.vehicle import (
    CarParameters,
    Vehicle,
    car,
    moving_force,
    sprung_load,
    sprung_mass,
    two_mass,
    with_contact,
)
from tikwrc.solve.guards import PROFILE_POINTS
from tikwrc.solve.recording import Probes, default_probes
from tikwrc.solve.runsize import MAX_STEPS, RunSize, available_memory, estimate, format_bytes, free_disk

#: how many bridge frequencies a run reports
N_FREQUENCIES = 6


@dataclass(frozen=True)
class Model:
    """A scenario built: the coupled system, the solver settings, the probes and the bridge's
    lowest natural frequencies (Hz)."""

    scenario: Scenario
    system: CoupledSystem
    settings: SolverSettings
    probes: Probes
    frequencies: np.ndarray
    #: an explicit scheme's stability limit for this model (None for the implicit schemes)
    stability: StabilityLimit | None = None
    #: steps, DOFs and memory of a run (see :mod:`tikwrc.solve.runsize`)
    size: RunSize | None = None
    #: physics that the inputs make dubious, one line each (reported, not refused)
    warnings: tuple[str, ...] = ()

    @property
    def duration(self) -> float:
        return self.settings.steps * self.settings.dt


def build_vehicle(spec: VehicleSpec) -> Vehicle:
    """The vehicle model of one ``[[vehicles]]`` table, on its contact law."""
    vehicle = _build_vehicle(spec)
    return vehicle if spec.contact == ContactLaw() else with_contact(vehicle, spec.contact)


def _build_vehicle(spec: VehicleSpec) -> Vehicle:
    p = spec.parameters
    name = spec.name or spec.preset or spec.type.replace("_", " ")
    if spec.type == "car":
        if spec.preset is not None:
            return named_vehicle(spec.preset).build(**p)
        return car(CarParameters(**p), name=name)  # type: ignore[arg-type]  # axles_per_bogie: an int
    if spec.type == "moving_force":
        return moving_force(p["force"], name=name)
    if spec.type == "sprung_load":
        return sprung_load(p["force"], p["contact_stiffness"], name=name)
    if spec.type == "sprung_mass":
        return sprung_mass(p["mass"], p["contact_stiffness"], name=name)
    if spec.type == "two_mass":
        return two_mass(p["wheel_mass"], p["body_mass"], p["suspension_stiffness"], p["suspension_damping"],
                        p["contact_stiffness"], name=name)
    raise ValueError(f"no builder for vehicle type {spec.type!r}")  # the schema admits only the above


def build_beam_from(scenario: Scenario) -> Beam:
    return _beam_with(scenario, scenario.bridge.elements_per_span)


def _beam_with(scenario: Scenario, elements_per_span: int) -> Beam:
    b = scenario.bridge
    try:
        return build_beam(b.spans, b.E, b.I, b.mass_per_length, elements_per_span, b.continuous,
                          lumped_mass=b.mass == "lumped", supports=b.supports, sections=b.sections, damage=b.damage)
    except BeamError as err:
        raise scenario.error(f"bridge.{err.part}", str(err)) from None


def build_profile(scenario: Scenario, track: tuple[float, float], travel: tuple[float, float],
                  sample: int | None = None, seed: int | None = None) -> Profile:
    """The rail profile of ``scenario`` as the solvers evaluate it (see :func:`for_kernels`).

    ``track`` is the rail's extent (m), over which many-term profiles are tabulated; ``travel``
    the extent the wheels run over, which a measured profile must cover. ``sample`` and
    ``seed`` override the scenario's (Monte Carlo draws sample k of study S).
    """
    return rail_profile(scenario.irregularity, "irregularity", scenario.error, track, travel, sample, seed)


def rail_profile(irr: IrregularitySpec, key: str, error: Callable[[str, str], Exception], track: tuple[float, float],
                 travel: tuple[float, float], sample: int | None = None, seed: int | None = None) -> Profile:
    """The profile of one ``[irregularity]`` table ``irr`` (its scenario key ``key``; ``error``
    makes the scenario's error about a key), as :func:`build_profile` says."""
    if irr.kind == "none":
        return smooth()
    if irr.kind == "sines":
        profile = SineProfile(np.array(irr.amplitudes), np.array(irr.wavelengths), np.array(irr.phases))
        return for_kernels(profile.scaled(irr.scale), *track)
    if irr.kind == "psd":
        try:
            psd = psd_model(irr.psd) if irr.psd is not None else psd_from_csv(Path(str(irr.psd_file)))
            profile = random_profile(psd, irr.wavelength_min, irr.wavelength_max, irr.terms,
                                     seed=irr.seed if seed is None else seed,
                                     sample=irr.sample if sample is None else sample)
        except ProfileError as err:
            raise error(f"{key}.psd_file" if irr.psd_file else f"{key}.psd", str(err)) from None
        return tabulate(profile.scaled(irr.scale), *track)
    try:
        measured = measured_profile(Path(str(irr.path)))
    except ProfileError as err:
        raise error(f"{key}.path", str(err)) from None
    if not measured.covers(*travel):
        raise error(f"{key}.path", f"the profile covers x = {measured.x0:g} … {measured.x_end:g} m, "
                                   f"but the wheels travel x = {travel[0]:g} … {travel[1]:g} m")
    return measured.scaled(irr.scale)


@dataclass(frozen=True)
class Placement:
    """The run's vehicles in scenario order, each with its front-axle position (m), initial gap
    (m), the scenario key that places it, its motion and its direction (+1 or −1)."""

    vehicles: list[Vehicle]
    positions: list[float]
    gaps: list[float]
    keys: list[str]
    motions: list[Motion]
    directions: list[int]


def _motion(scenario: Scenario, spec: MotionSpec, key: str) -> Motion:
    try:
        return spec.build()
    except MotionError as err:  # (checked when read; a --set can still combine keys badly)
        raise scenario.error(key, str(err)) from None


def scenario_vehicles(scenario: Scenario) -> Placement:
    """The ``[train]``'s (or each ``[[train]]``'s) cars first (coupled end to end, trailing
    behind the front axle against the direction of travel), then the ``[[vehicles]]``."""
    place_ = Placement([], [], [], [], [], [])
    common = _motion(scenario, scenario.motion, "speed")
    for spec in scenario.trains:
        key = spec.key
        try:
            if spec.name is not None:
                cars = named_train(spec.name).build(spec.wagons)
            else:
                cars = [named_vehicle(v).build() for v, count in spec.consist for _ in range(count)]
        except TrainError as err:
            raise scenario.error(key, str(err)) from None
        if spec.contact != ContactLaw():
            if not any(np.any(car.axle_dof >= 0) for car in cars):
                raise scenario.error(f"{key}.contact_law", f"the train's axles are moving forces ({spec.name}): "
                                                           f"it has no wheels on contact springs")
            cars = [with_contact(car, spec.contact) for car in cars]
        own = spec.motion if spec.motion is not None else scenario.motion
        moving = common if spec.motion is None else _motion(scenario, own, f"{key}.speed")
        fronts = place(cars, spec.position)
        if own.direction < 0:  # the consist mirrored about its front axle
            fronts = 2.0 * spec.position - fronts
        place_.vehicles.extend(cars)
        place_.positions.extend(float(x) for x in fronts)
        place_.gaps.extend([0.0] * len(cars))
        place_.keys.extend([f"{key}.position"] * len(cars))
        place_.motions.extend([moving] * len(cars))
        place_.directions.extend([own.direction] * len(cars))
    for i, vehicle_spec in enumerate(scenario.vehicles):
        try:
            place_.vehicles.append(build_vehicle(vehicle_spec))
        except ValueError as err:
            raise scenario.error(f"vehicles.{i}", str(err)) from None
        place_.positions.append(vehicle_spec.position)
        place_.gaps.append(vehicle_spec.initial_gap)
        place_.keys.append(f"vehicles.{i}.position")
        if vehicle_spec.motion is None:
            place_.motions.append(common)
            place_.directions.append(scenario.motion.direction)
        else:
            place_.motions.append(_motion(scenario, vehicle_spec.motion, f"vehicles.{i}.speed"))
            place_.directions.append(vehicle_spec.motion.direction)
    return place_


def _is_train(key: str) -> bool:
    return key.startswith("train")


def _what(system: CoupledSystem, keys: list[str], i: int) -> str:
    key = keys[i]
    return f"car {keys[:i].count(key) + 1} of the train ({system.vehicles[i].name})" if _is_train(key) else "the vehicle"


def _each_vehicle(system: CoupledSystem, keys: list[str]) -> Iterator[tuple[int, str, np.ndarray, bool]]:
    """Each vehicle with axles: its index, scenario key, axle mask and whether it runs towards +x."""
    for i, key in enumerate(keys):
        mine = system.axle_vehicle == i
        if np.any(mine):
            yield i, key, mine, float(system.axle_direction[mine][0]) > 0.0


def _check_start(scenario: Scenario, system: CoupledSystem, keys: list[str]) -> None:
    """Refuse a vehicle that starts off the rails or past the bridge it runs away from. A
    vehicle running towards −x enters from the exit rail and leaves by the approach."""
    beam_length = system.bridge.length
    approach, exit_ = scenario.track.approach, scenario.track.exit
    for i, key, mine, forward in _each_vehicle(system, keys):
        x0, what = system.axle_x0[mine], _what(system, keys, i)
        if x0.min() < -approach - 1e-9:
            raise scenario.error(key, f"{what}: an axle starts at x = {x0.min():g} m, before the start of "
                                      f"the approach rail (track.approach = {approach:g} m)")
        if x0.max() > beam_length + exit_ + 1e-9:
            raise scenario.error(key, f"{what}: an axle starts at x = {x0.max():g} m, past the end of the exit "
                                      f"rail ({beam_length:g} + track.exit = {exit_:g} m)")
        if forward and x0.min() >= beam_length:
            raise scenario.error(key, f"{what} starts at x = {x0.min():g} m, at or past the bridge's end "
                                      f"({beam_length:g} m): it never reaches the bridge")
        if not forward and x0.max() <= 0.0:
            raise scenario.error(key, f"{what} runs towards -x from x = {x0.max():g} m, at or before the "
                                      f"bridge's start: it never reaches the bridge")


def _check_track(scenario: Scenario, system: CoupledSystem, duration: float, keys: list[str]) -> list[str]:
    """Refuse a vehicle that runs off the rails; warn of one that does not reach the bridge
    within the run (a run shortened for a quick look), refusing only a run in which no axle ever
    does."""
    beam_length = system.bridge.length
    late = []
    approach, exit_ = scenario.track.approach, scenario.track.exit
    ends = system.axle_positions(float(duration))
    for i, key, mine, forward in _each_vehicle(system, keys):
        x0, what = system.axle_x0[mine], _what(system, keys, i)
        motion = system.motions[int(system.axle_motion[mine][0])]
        arrival = motion.time_to_travel(float(-x0.max() if forward else x0.min() - beam_length))
        leads = not _is_train(key) or i == keys.index(key)  # a train must reach it with its front
        if leads and arrival > duration:
            reached = f"t = {arrival:g} s" if math.isfinite(arrival) else "no time (its train stops before)"
            late.append((key, f"{what}: its front axle reaches the bridge at {reached}, after the end of "
                              f"the run (solver.duration = {duration:g} s)"))
        owner = "the train" if _is_train(key) else key.rsplit(".", 1)[0]
        if forward and ends[mine].max() > beam_length + exit_ + 1e-9:
            raise scenario.error("track.exit", f"the front axle of {owner} runs to x = {ends[mine].max():g} m, past the "
                                               f"end of the exit rail ({beam_length:g} + {exit_:g} m); lengthen "
                                               f"track.exit or shorten solver.duration")
        if not forward and ends[mine].min() < -approach - 1e-9:
            raise scenario.error("track.approach", f"the front axle of {owner} runs to x = {ends[mine].min():g} m, past "
                                                   f"the start of the approach rail (-{approach:g} m); lengthen "
                                                   f"track.approach or shorten solver.duration")
    x0 = system.axle_x0
    reaches = np.where(system.axle_direction > 0.0, (ends >= 0.0) & (x0 <= beam_length),
                       (ends <= beam_length) & (x0 >= 0.0))
    if late and not np.any(reaches):
        key, problem = late[0]
        raise scenario.error(key, problem + ": it never reaches the bridge, nor does any axle of the run")
    return [f"{key}: {problem}: it never reaches the bridge" for key, problem in late]


def track_extent(scenario: Scenario, beam: Bridge) -> tuple[float, float]:
    """x range of the rail (m): approach, bridge and exit."""
    return -scenario.track.approach, beam.length + scenario.track.exit


def default_duration(system: CoupledSystem) -> float:
    """Time (s) for the last axle to leave the bridge (``inf`` where a train stops on it)."""
    return system.time_to_leave(0.0, system.bridge.length)


def build_bridge(scenario: Scenario) -> tuple[Beam | ModalBridge | TrackBridge, Rayleigh, np.ndarray]:
    """The bridge model of ``scenario`` (FE beam, its modes, or the beam under a modelled
    track), the FE beam's Rayleigh ``(α, β)`` (a modal bridge holds its damping in its modal
    ratios; a track's, over its DOFs) and the beam's lowest :data:`N_FREQUENCIES` frequencies (Hz)."""
    beam = build_beam_from(scenario)
    b = scenario.bridge
    error = static_solve_error(beam)
    if not error <= STATIC_ACCURACY:
        raise scenario.error("bridge.elements_per_span", f"{b.elements_per_span:,} elements per span make the "
                             f"bridge's stiffness matrix too ill-conditioned for f64: a static solve keeps a "
                             f"relative accuracy of {error:.1e} ({STATIC_ACCURACY:g} needed); "
                             f"{coarser_mesh_that_holds(lambda n: _beam_with(scenario, n), b.elements_per_span):,} "
                             f"keep it")
    freqs = beam.frequencies(N_FREQUENCIES)
    f_pair = b.damping_frequencies or _first_distinct(beam, freqs)
    # a chain of spans that differ (length, section, mass or ratio) is damped span by span; a
    # chain of equal spans has one fit that is every span's own (the first two distinct
    # frequencies of the chain are a span's first two)
    # (a bridge with its own supports, sections or damage has one fit: its spans are not the
    # simply supported prismatic ones a span-by-span fit is for)
    per_span = (not b.continuous and len(set(zip(b.spans, b.E, b.I, b.mass_per_length, b.damping_ratio))) > 1
                and b.supports is None and b.sections is None and not b.damage)
    rayleigh: Rayleigh
    if per_span:
        rayleigh = _rayleigh_per_span(scenario, beam)
    else:
        # one beam: one fit, at its first two distinct frequencies, to the lowest of the spans'
        # ratios (EN 1991-2's lower bounds are the safe side)
        rayleigh = rayleigh_coefficients(min(b.damping_ratio), *f_pair)
    if b.model == "fe" and scenario.track.model != "rigid":
        tracked = _on_track(scenario, beam)
        return tracked, tracked.rayleigh_from_beam(rayleigh), freqs
    if b.model == "fe":
        return beam, rayleigh, freqs
    try:
        modes = modal_bridge(beam, b.modes, b.max_frequency, b.modal_damping, rayleigh)
    except ModalError as err:
        raise scenario.error("bridge.modes" if b.modes is not None else "bridge.max_frequency", str(err)) from None
    if b.damping_frequencies is None and b.modal_damping is None and not per_span:
        # one source: fit at the modal bridge's own frequencies where it has them, so that its
        # ratio at a fit frequency is the one asked for to round-off, not to the ~1e-9 at which
        # two eigen-solves of a chain's repeated frequency agree
        own = modes.omega / (2.0 * np.pi)
        rayleigh = rayleigh_coefficients(min(b.damping_ratio), float(own[0]), _second_distinct(own, f_pair[1]))
        alpha, beta = rayleigh
        modes = dataclasses.replace(modes, damping_ratios=alpha / (2.0 * modes.omega) + 0.5 * beta * modes.omega)
    return modes, rayleigh, modes.frequencies(N_FREQUENCIES)


def _on_track(scenario: Scenario, beam: Beam) -> TrackBridge:
    """The beam under the scenario's modelled track."""
    track = scenario.track
    assert track.parameters is not None
    return build_track_bridge(track.parameters, beam, track.approach, track.exit, track.elements_per_bay,
                              track.zones, track.model)


@pinned
def build(scenario: Scenario, like: Model | None = None) -> Model:
    """Build the models of ``scenario`` and check that they can run; raise ScenarioError if not.

    ``like``: a model of the same scenario but for its speed and duration (a sweep's other
    speed, which the caller makes sure of): its bridge, Rayleigh damping and frequencies, and
    its rail profile where that is not read from a file (whose coverage of the travel is
    checked anew), are the same objects here, not built again.
    """
    if like is not None:
        beam, rayleigh, freqs = like.system.bridge, like.system.rayleigh, like.frequencies
    else:
        beam, rayleigh, freqs = build_bridge(scenario)
    placed = scenario_vehicles(scenario)
    keys = placed.keys
    system = couple(beam, placed.vehicles, placed.positions, placed.motions, gravity=scenario.solver.gravity,
                    rayleigh=rayleigh, profile=smooth(), gaps=placed.gaps, directions=placed.directions)
    solver = scenario.solver
    _check_start(scenario, system, keys)
    duration = solver.duration if solver.duration is not None else default_duration(system)
    if not math.isfinite(duration):
        raise scenario.error("solver.duration", "a train is braked to rest before its last axle leaves the bridge, "
                                                "so the run has no natural end: give solver.duration (s)")
    if solver.dt > duration:
        raise scenario.error("solver.dt", f"the step ({solver.dt:g} s) is longer than the run ({duration:g} s)")
    steps = max(1, math.ceil(duration / solver.dt - 1e-9))
    size = check_size(scenario, system, steps)
    late = _check_track(scenario, system, steps * solver.dt, keys)
    _check_overlap(scenario, system, keys)
    if like is not None and scenario.irregularity.kind != "file":
        profile = like.system.profile  # drawn or tabulated over the rail, whatever the speed
    else:
        profile = build_profile(scenario, track_extent(scenario, beam), system.travel_extent(steps * solver.dt))
    defects = scenario.irregularity.defects
    for j, flat in enumerate(defects.flats):
        if flat.axle >= system.n_axles or not system.is_wheel[flat.axle]:
            what = "is a moving force, which has no wheel" if flat.axle < system.n_axles else \
                f"does not exist (the run has {system.n_axles} axles, numbered from 0)"
            raise scenario.error(f"irregularity.wheel_flats.{j}.axle", f"axle {flat.axle} {what}")
    system = dataclasses.replace(system, profile=profile, defects=defects)
    output = scenario.output
    for key in ("probes", "moment_probes", "shear_probes"):
        for j, x in enumerate(getattr(output, key)):
            if not 0.0 <= x <= beam.length:
                raise scenario.error(f"output.{key}[{j}]", f"x = {x:g} m is not on the bridge (0 … {beam.length:g} m)")
    for j, w in enumerate(scenario.output.wheels):
        if w >= system.n_axles:
            raise scenario.error(f"output.wheels[{j}]", f"wheel {w} does not exist (the run has {system.n_axles} "
                                                        f"axles, numbered from 0)")
    settings = SolverSettings(
        dt=solver.dt, steps=steps, scheme=solver.scheme, psi=solver.psi, phi=solver.phi,
        newmark=Newmark(gamma=solver.gamma, beta=solver.beta, alpha=solver.alpha),
        cg_tolerance=solver.cg_tolerance, cg_max_iterations=solver.cg_max_iterations,
        contact_max_iterations=solver.contact_max_iterations, preconditioner=solver.preconditioner,
        newton_tolerance=solver.newton_tolerance)
    probes = default_probes(system, output.probes, output.wheels, output.moment_probes, output.shear_probes,
                            output.track_probes)
    limit = _check_explicit(scenario, system, settings, keys) if solver.scheme in EXPLICIT_SCHEMES else None
    warnings = late + contact_period_warnings(scenario, system) + profile_warnings(scenario, system, steps * solver.dt)
    return Model(scenario=scenario, system=system, settings=settings, probes=probes, frequencies=freqs,
                 stability=limit, size=size, warnings=tuple(warnings))


def _check_overlap(scenario: Scenario, system: CoupledSystem, keys: list[str]) -> None:
    """Two vehicles may not stand inside each other: the axles of a multi-axle vehicle span an
    interval no other vehicle's axle may lie in."""
    spans = []
    for i in range(len(system.vehicles)):
        x0 = system.axle_x0[system.axle_vehicle == i]
        if len(x0):
            spans.append((float(x0.min()), float(x0.max()), i))
    spans.sort()
    for (lo_a, hi_a, a), (lo_b, hi_b, b) in zip(spans, spans[1:]):
        if lo_b < hi_a - 1e-9 or (lo_b == lo_a and hi_a > lo_a):
            late, early = max(a, b), min(a, b)  # the one listed later is the one placed wrong
            where = {i: f"{system.vehicles[i].name} (axles at x = {lo:g} … {hi:g} m)" for lo, hi, i in spans}
            raise scenario.error(keys[late], f"{where[late]} overlaps {where[early]}; place the vehicles one "
                                             f"behind the other")


#: fewer steps than this per contact period is a contact the time step does not resolve
#: (Newmark's period error Ω²/12 is then above 20 %; see contact_period_warnings)
STEPS_PER_CONTACT_PERIOD = 4.0


def contact_period_warnings(scenario: Scenario, system: CoupledSystem) -> list[str]:
    """A warning when ``solver.dt`` does not resolve the shortest contact period 2π √(m_w/k_H)
    of a wheel (its own mass on its contact spring): the contact forces then depend on dt."""
    wheel = system.is_wheel & ~system.axle_massless
    if not np.any(wheel):
        return []
    _, vehicle_mass, _ = system.vehicle_matrices()
    wheel_mass = vehicle_mass.diagonal()[system.axle_dof[wheel] - system.n_beam]
    period = 2.0 * np.pi * np.sqrt(wheel_mass / system.axle_stiffness[wheel])
    shortest = float(period.min())
    if scenario.solver.dt * STEPS_PER_CONTACT_PERIOD <= shortest:
        return []
    return [f"solver.dt = {scenario.solver.dt:g} s is longer than a quarter of the shortest contact period "
            f"({shortest:.3g} s, a wheel on its contact spring): the contact forces will depend on dt; use "
            f"dt <= {shortest / 10:.3g} s to resolve it"]


def profile_warnings(scenario: Scenario, system: CoupledSystem, duration: float) -> list[str]:
    """A warning when the rail profile is far beyond what a wheel can follow in contact: a slope
    above 0.1 anywhere the axles travel (real track stays below 0.01)."""
    irr = scenario.irregularity
    if irr.kind == "none":
        return []
    x = np.linspace(*system.travel_extent(duration), PROFILE_POINTS)
    f = system.profile(x)
    slope = np.abs(np.gradient(f, x)).max() if len(x) > 1 else 0.0
    if slope <= 0.1:
        return []
    return [f"the rail profile's slope reaches {slope:.2g} (amplitude {np.abs(f).max():.3g} m): far beyond the "
            f"linear range of the contact model (real track: below 0.01); check irregularity.scale and its amplitudes"]


def check_size(scenario: Scenario, system: CoupledSystem, steps: int, batch: int = 1) -> RunSize:
    """The run's size; refuse a run whose steps the kernels cannot count or whose arrays and
    histories would not fit in this machine's available memory, naming the keys to change."""
    if steps > MAX_STEPS:
        raise scenario.error("solver.dt", f"{steps:.4g} steps of {scenario.solver.dt:g} s ({steps * scenario.solver.dt:.4g} s "
                                          f"of run), more than the {MAX_STEPS:,} a run can take; raise solver.dt or "
                                          f"shorten solver.duration (check speed: {scenario.speed:g} m/s)")
    size = estimate(system.n_dof, system.n_beam, system.n_axles, len(system.bridge.span_lengths) + len(scenario.output.probes),
                    len(scenario.output.wheels), steps, batch=batch, modal=is_modal(system.bridge),
                    n_effect_probes=len(scenario.output.moment_probes) + len(scenario.output.shear_probes))
    available, free = available_memory(), free_disk()
    advice = ("raise solver.dt, shorten solver.duration, record fewer probes (output.probes, output.wheels) "
              "or use fewer elements")
    if available is not None and size.memory_bytes > available:
        key = "bridge.elements_per_span" if 2 * size.array_bytes > size.memory_bytes else "solver.dt"
        raise scenario.error(key, f"the run needs {size.describe()}, but this machine has "
                                  f"{format_bytes(available)} of memory available; {advice}")
    if free is not None and size.disk_bytes > free:
        raise scenario.error("solver.dt", f"the run needs {size.describe()}, but the temporary folder has "
                                          f"{format_bytes(free)} free; {advice}")
    return size


def _check_explicit(scenario: Scenario, system: CoupledSystem, settings: SolverSettings,
                    keys: list[str]) -> StabilityLimit:
    """An explicit scheme needs a mass on every DOF and a step under its stability limit."""
    from tikwrc.models.stability import stability_limit

    for i, v in enumerate(system.vehicles):
        if v.n_dof and np.any(np.linalg.eigvalsh(v.mass) <= 0.0):
            key = keys[i].rsplit(".", 1)[0]
            raise scenario.error(key, f"{v.name}: a massless DOF (a sprung_load wheel) has no equation of "
                                      f"motion for scheme = {settings.scheme!r}; use an implicit scheme "
                                      f"(newmark, hht) or give the wheel a mass (sprung_mass, two_mass)")
    limit = stability_limit(system, settings)
    if settings.dt > limit.dt:
        raise scenario.error("solver.dt", f"{settings.dt:g} s is above the stability limit of scheme "
                                          f"{settings.scheme!r} for this model, {limit.describe()}; use "
                                          f"dt <= {limit.dt:.4g} s (or a modal bridge, or an implicit scheme)")
    return limit


def _rayleigh_per_span(scenario: Scenario, beam: Beam) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh's ``(α, β)`` per DOF of a chain of simply supported spans, each span's fitted at
    that span's own first two frequencies (its FE beam alone; ``bridge.damping_frequencies`` for
    every span where given) to its own ratio. The spans share no DOF, so ``C = α M + β K`` row by
    row is each span's own Rayleigh matrix."""
    b = scenario.bridge
    alpha, beta = np.zeros(beam.n_dof), np.zeros(beam.n_dof)
    for s, length in enumerate(b.spans):
        span = build_beam([length], [b.E[s]], [b.I[s]], [b.mass_per_length[s]], b.elements_per_span,
                          lumped_mass=b.mass == "lumped")
        pair = b.damping_frequencies or _first_distinct(span, span.frequencies(N_FREQUENCIES))
        dofs = (beam.elem_dof[beam.elem_span == s][:, None] + np.arange(4)).ravel()
        alpha[dofs], beta[dofs] = rayleigh_coefficients(b.damping_ratio[s], *pair)
    return alpha, beta


def _first_distinct(beam: Beam, lowest: np.ndarray) -> tuple[float, float]:
    """The first two distinct frequencies (Hz) from the ``lowest`` ones. A chain of n equal simply
    supported spans has its first frequency n times, so when those are all one, the lowest n + 1
    are looked at; one frequency only if even those are (then Rayleigh's split, see
    rayleigh_coefficients)."""
    freqs = lowest
    if np.all(freqs[1:] <= freqs[0] * (1.0 + 1e-6)) and len(beam.span_lengths) + 1 > len(freqs):
        freqs = beam.frequencies(len(beam.span_lengths) + 1)
    return float(freqs[0]), _second_distinct(freqs, float(freqs[0]))


def _second_distinct(freqs: np.ndarray, otherwise: float) -> float:
    """The first of the ascending ``freqs`` (Hz) distinct from the lowest (1e-6 apart), or
    ``otherwise`` if none is."""
    distinct = freqs[freqs > freqs[0] * (1.0 + 1e-6)]
    return float(distinct[0]) if len(distinct) else float(otherwise)


@pinned
def sample_profile(model: Model, sample: int, seed: int) -> Profile:
    """The rail profile of Monte Carlo sample ``sample`` of study ``seed`` (the scenario's own
    profile for a deterministic irregularity)."""
    scenario, system = model.scenario, model.system
    return build_profile(scenario, track_extent(scenario, system.bridge), system.travel_extent(model.duration),
                         sample=sample, seed=seed)
