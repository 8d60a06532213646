"""A wheelset running over a track: build the model of a scenario, find its static equilibrium on
the rails, integrate, and stream the results to HDF5 as the run proceeds.

The results file is written under ``TARGET.partial`` while the run goes on (flushed every block of
samples, readable at any time, root attribute ``complete = False``) and renamed onto the target
when the run ends, so a run that is stopped keeps what it computed and never leaves a partial file
under the target's name or overwrites an earlier result.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import h5py
import numpy as np

from wheelflex.errors import InputError, SolverError

from .body import Body
from .contact import CoRunningTrack, WheelRailContact
from .creep import CreepLaw, hertz_ellipse
from .defects import Combined, HaversineFlat, Polygon, TrackIrregularity
from .floating_frame import FloatingFrame, State
from .integrator import GeneralizedAlpha, StepControl, adaptive_step, initial_acceleration, step
from .model import BodyModel, BodyTorque, Gravity, PointSpringDamper
from .rail_beam import RailBeamTrack, beam_layout
from .safety import running_safety, wheel_forces
from .scenario import Scenario
from .track import Alignment, BogieSpringDamper

GRAVITY = 9.81


@dataclass(frozen=True, eq=False)
class WheelsetModel:
    """The assembled model: body equations with its elements, the contacts (one per wheel), the
    suspension elements (one per journal) and the rolling initial state."""

    model: BodyModel
    contacts: tuple[WheelRailContact, ...]
    suspension: tuple[PointSpringDamper, ...]
    wheel_names: tuple[str, ...]
    journal_names: tuple[str, ...]
    rolling_radius: float
    alignment: Alignment = Alignment()


def build_model(body: Body, scenario: Scenario) -> WheelsetModel:
    """The scenario's wheelset model. Raises InputError for a body without journals or rings."""
    names = [p.name for p in body.interfaces]
    journals = [n for n in ("journal_left", "journal_right") if n in names]
    if len(journals) != 2:
        raise InputError("a wheelset run needs interfaces journal_left and journal_right", body.path, "interfaces")
    if not body.rings:
        raise InputError("a wheelset run needs the tread rings (/rings)", body.path, "rings")
    frame = FloatingFrame(body, stiffening=scenario.stiffening and body.geometric_stiffness is not None and body.n_modes > 0)
    journal_load = 0.5 * (scenario.axle_load - body.mass * GRAVITY)
    if journal_load < 0:
        raise InputError(f"{scenario.axle_load / 1e3:g} kN is less than the wheelset's own weight "
                         f"({body.mass * GRAVITY / 1e3:.3g} kN)", scenario.source, "vehicle.axle_load_kn")
    V = scenario.speed
    radius = float(np.mean([r.radius for r in body.rings]))
    alignment = Alignment(scenario.curve_radius, scenario.cant, scenario.curve_entry, scenario.transition,
                          rail_depth=radius)
    suspension = []
    for name in journals:
        point = body.interface(name)
        if alignment.straight:
            suspension.append(PointSpringDamper(point.x, point.translation, scenario.suspension_stiffness,
                                                scenario.suspension_damping, anchor=tuple(point.x),
                                                anchor_velocity=(V, 0.0, 0.0), preload=(0.0, 0.0, -journal_load)))
        else:
            suspension.append(BogieSpringDamper(point.x, point.translation, scenario.suspension_stiffness,
                                                scenario.suspension_damping, alignment, V, anchor=tuple(point.x),
                                                carried_mass=journal_load / GRAVITY, gravity=GRAVITY))
    ring_names = {r.name for r in body.rings}
    for d in scenario.defects:
        if d.wheel not in ring_names:
            raise InputError(f"no tread ring {d.wheel!r} (rings: {', '.join(sorted(ring_names))})", scenario.source, "defect.wheel")
    contacts, masses, elements = [], [], [Gravity((0.0, 0.0, -GRAVITY)), *suspension]
    for i, ring in enumerate(body.rings):
        parts = []
        for d in scenario.defects:
            if d.wheel != ring.name:
                continue
            if d.kind == "flat":
                if not d.length < ring.radius:
                    raise InputError(f"a flat of {d.length:g} m on a wheel of radius {ring.radius:g} m", scenario.source,
                                     "defect.length")
                parts.append(HaversineFlat(d.length, ring.radius, np.radians(d.centre_deg)))
            else:
                parts.append(Polygon(d.order, d.amplitude, np.radians(d.phase_deg)))
        defect = None if not parts else parts[0] if len(parts) == 1 else Combined(tuple(parts))
        irregularity = None
        if scenario.irregularity is not None:
            irr = scenario.irregularity
            irregularity = TrackIrregularity(seed=irr["seed"] + i, scale=irr["scale"], shortest=irr["shortest"],
                                             longest=irr["longest"])
        rail = beam = None
        if scenario.track == "co-running":
            rail = len(masses)
            masses += [scenario.track_parameters.rail_mass, scenario.track_parameters.sleeper_mass]
            elements.append(CoRunningTrack(scenario.track_parameters, rail, rail + 1))
        elif scenario.track == "beam":
            # one beam per rail on the sleepers' grid, over the stretch the run covers and the
            # same length beyond it at each end
            distance = V * scenario.duration
            margin = 0.5 * (scenario.rail_beam_length - distance)
            start, spans = beam_layout(scenario.rail_beam, -margin, distance + margin)
            beam = RailBeamTrack(scenario.rail_beam, scenario.track_parameters, start, spans, len(masses))
            masses += list(beam.masses)
            elements.append(beam)
        # relative curvatures: the rolling circle along x; the rail head (and a hollow tread) across
        curvature_x = 0.5 / ring.radius
        curvature_y = 0.5 / scenario.rail_head_radius - (0.5 / scenario.wheel_profile_radius
                                                         if scenario.wheel_profile_radius else 0.0)
        c_h = scenario.hertz
        if c_h == "ellipse":
            c_h = hertz_ellipse(curvature_x, curvature_y, 1e5, scenario.young, scenario.poisson).hertz_constant
        creep = None
        if scenario.creep and V > 0:
            creep = CreepLaw(curvature_x, curvature_y, scenario.friction, scenario.young, scenario.poisson)
        flange = None if scenario.flange_clearance is None else (scenario.flange_clearance, scenario.flange_stiffness)
        contacts.append(WheelRailContact(ring, c_h, defect, irregularity, rail, creep, V, alignment, scenario.conicity,
                                         flange, beam))
    if scenario.traction_torque or scenario.torque_at:  # names checked even with no torque yet
        elements += _torques(body, scenario)
    elements += contacts
    model = BodyModel(frame, elements, masses)
    return WheelsetModel(model, tuple(contacts), tuple(suspension), tuple(r.name for r in body.rings), tuple(journals),
                         radius, alignment)


def _torques(body: Body, scenario: Scenario) -> list[BodyTorque]:
    """The traction or braking torque: on the rigid rotation, or shared equally by the interface
    master nodes of ``vehicle.torque_at`` through their rotation shapes."""
    torque = scenario.traction_torque
    if not scenario.torque_at:
        return [BodyTorque(lambda t: torque)]
    names = [p.name for p in body.interfaces if p.rotation is not None]
    share = torque / len(scenario.torque_at)
    torques = []
    for name in scenario.torque_at:
        point = next((p for p in body.interfaces if p.name == name), None)
        if point is None or point.rotation is None:
            what = "has no rotations (a node set)" if point is not None else "is not in the body file"
            raise InputError(f"interface {name!r} {what}; master nodes with rotations: {', '.join(names) or 'none'}",
                             scenario.source, "vehicle.torque_at")
        torques.append(BodyTorque(lambda t: share, rotation=point.rotation))
    return torques


#: steps per period of the wheel-on-rail contact resonance at least: fewer cannot follow the
#: impact of a flat or the P2 force (generalized-alpha would damp it away, not blow up)
STEPS_PER_CONTACT_PERIOD = 10


def contact_frequency(wm: WheelsetModel, scenario: Scenario) -> float:
    """Frequency (Hz) of a wheel (half the wheelset's mass) on its linearised Hertz spring at the
    static wheel load, against the co-running rail mass where there is one, one sleeper span of a
    rail beam, else a rigid rail."""
    load = 0.5 * scenario.axle_load
    wheel = 0.5 * wm.model.frame.body.mass
    rail = math.inf
    if scenario.track == "co-running":
        rail = scenario.track_parameters.rail_mass
    elif scenario.track == "beam":
        rail = scenario.rail_beam.mass_per_length * scenario.rail_beam.sleeper_spacing
    stiffness = max(1.5 * c.c_h ** (2.0 / 3.0) * load ** (1.0 / 3.0) for c in wm.contacts)
    return math.sqrt(stiffness * (1.0 / wheel + 1.0 / rail)) / (2 * math.pi)


def check_step(wm: WheelsetModel, scenario: Scenario) -> None:
    """InputError when the scenario's (largest) step cannot resolve the contact resonance."""
    f = contact_frequency(wm, scenario)
    largest = 1.0 / (STEPS_PER_CONTACT_PERIOD * f)
    if scenario.step > largest * (1 + 1e-9):
        raise InputError(f"{scenario.step:g} s is too large for the contact stiffness: the wheel on its Hertz "
                         f"spring rings at {f:.0f} Hz, which needs steps of at most {largest:.2g} s "
                         f"({STEPS_PER_CONTACT_PERIOD} per period)", scenario.source, "run.step")


def static_wheel_load(wm: WheelsetModel) -> float:
    """N: the load each wheel carries at rest, the journals' preloads and the wheelset's weight
    shared by the contacts."""
    return (wm.model.frame.body.mass * GRAVITY + sum(abs(s.preload[2]) for s in wm.suspension)) / len(wm.contacts)


def static_equilibrium(wm: WheelsetModel, speed: float = 0.0, turned: float = 0.0, tol: float = 1e-10,
                       max_iter: int = 60, spin: float | None = None) -> State:
    """The wheelset on its contacts under gravity and the journal loads, rolling steadily at
    ``speed`` (m/s; centrifugal loads included, accelerations zero) and turning at ``spin`` rad/s
    (default speed over the rolling radius): Newton on the translation, the elastic and the track
    coordinates, the orientation held (turned by ``turned`` rad about y)."""
    model = wm.model
    m = model.frame.m
    nz = model.other_masses.size
    nb = model.frame.n
    # a first guess: the Hertz and track deflections under the static wheel load
    wheel_load = static_wheel_load(wm)
    c = wm.contacts[0]
    sink = (wheel_load / c.c_h) ** (2.0 / 3.0)
    z = np.zeros(nz)
    rail_sink = 0.0
    for element in model.elements:
        if isinstance(element, CoRunningTrack):
            p = element.p
            z[element.sleeper] = -wheel_load / p.ballast_stiffness
            z[element.rail] = z[element.sleeper] - wheel_load / p.pad_stiffness
            rail_sink = max(rail_sink, -z[element.rail])
        elif isinstance(element, RailBeamTrack):  # the wheels start at s = 0
            z[element.coordinates] = element.deflection([(0.0, wheel_load)])
            rail_sink = max(rail_sink, -float(element.under(0.0)[0] @ z[element.deflection_coordinates]))
    sink += rail_sink
    p0 = np.array([np.cos(turned / 2), 0.0, np.sin(turned / 2), 0.0])
    state = rolling(State(np.array([0.0, 0.0, -sink]), p0, np.zeros(m), np.zeros(3),
                          np.zeros(3), np.zeros(m), z, np.zeros(nz)), speed, wm.rolling_radius, spin)
    free = np.r_[0:3, 6:nb + nz]
    for iteration in range(max_iter):
        _, F, _, K = model.evaluate(0.0, state)
        Kf = K[np.ix_(free, free)]
        delta = np.zeros(model.n)
        delta[free] = np.linalg.lstsq(Kf, -F[free], rcond=None)[0]
        # Hertz contact is stiffening: limit the vertical step so the contact is not jumped over
        scale = min(1.0, 2e-4 / max(abs(delta[2]), 1e-300))
        delta *= scale
        state = State(state.r + delta[:3], state.p, state.q + delta[6:nb], state.v, state.omega, state.qd,
                      state.z + delta[nb:], state.zd)
        if scale == 1.0 and np.abs(F[free]).max() <= tol * max(wheel_load, 1.0):
            return state
    raise SolverError(f"no static equilibrium on the rails after {max_iter} Newton steps "
                      f"(residual {np.abs(F[free]).max():.3g} N)")


def settle_suspension(wm: WheelsetModel, state: State) -> WheelsetModel:
    """The model with the suspension anchors moved to where the journals sit in ``state``, so the
    bogie frame stands at its own static position and the springs carry the journal loads only.
    On a curve the bogie frame follows the centreline, so only the anchors' heights move: the
    springs along and across the track take the wheelset's attack angle and lateral shift."""
    moved = []
    for spring in wm.suspension:
        p = wm.model.frame.point_position(state, spring.x, spring.shape)
        if isinstance(spring, BogieSpringDamper):
            # the bogie frame runs on the centreline: its journal points stay at their nominal
            # offsets along and across the track, and settle in height only
            s0, y, _ = spring.anchor
            height = spring.alignment.frame_at(s0).local(p)[2]
            moved.append(dataclasses.replace(spring, anchor=(s0, y, float(height))))
        else:
            moved.append(dataclasses.replace(spring, anchor=tuple(p)))
    by_id = {id(old): new for old, new in zip(wm.suspension, moved)}
    elements = [by_id.get(id(e), e) for e in wm.model.elements]
    model = BodyModel(wm.model.frame, elements, wm.model.other_masses)
    return dataclasses.replace(wm, model=model, suspension=tuple(moved))


def steady_rolling(wm: WheelsetModel, speed: float, step_angle: float = 1e-3) -> tuple[WheelsetModel, State]:
    """The wheelset rolling steadily at ``speed`` (m/s): the static equilibrium with the rolling
    velocities, the suspension settled there (two passes), plus the elastic velocities of a
    deformation that stays still in space while the body turns under it (rotating bending):
    q̇ = dq/dθ · θ̇, from equilibria turned by ±step_angle. Returns the settled model and the state.

    With creep forces the spin is then set so that the wheels roll without longitudinal creepage
    on average (the loaded rolling radius is a little smaller than the ring's), and the
    equilibrium is found again at that spin.
    """
    spin = speed / wm.rolling_radius
    creeping = speed > 0 and any(c.creep is not None for c in wm.contacts)
    for attempt in range(2 if creeping else 1):
        state = static_equilibrium(wm, speed, spin=spin)
        for _ in range(2):
            wm = settle_suspension(wm, state)
            state = static_equilibrium(wm, speed, spin=spin)
        qd = state.qd
        if wm.model.frame.m:
            ahead = static_equilibrium(wm, speed, step_angle, spin=spin)
            behind = static_equilibrium(wm, speed, -step_angle, spin=spin)
            qd = spin * (ahead.q - behind.q) / (2 * step_angle)
        state = State(state.r, state.p, state.q, state.v, state.omega, qd, state.z, _convected_rail(wm, state, speed))
        if creeping and attempt == 0:
            spin = _free_rolling_spin(wm, state, speed)
    return wm, state


def _convected_rail(wm: WheelsetModel, state: State, speed: float) -> np.ndarray:
    """The track velocities zd of the static deflection travelling with the wheels at ``speed``
    (:meth:`RailBeamTrack.travelling_velocity` under each wheel's normal force), which starts a
    rail beam moving as the quasi-static bowl under a rolling wheel does; the co-running track
    moves with the wheel and stays at rest."""
    zd = state.zd.copy()
    for c in wm.contacts:
        if c.rail_beam is None:
            continue
        c.evaluate(wm.model, 0.0, state)
        zd[c.rail_beam.coordinates] += c.rail_beam.travelling_velocity(c.last.x, c.last.force, speed)
    return zd


def _free_rolling_spin(wm: WheelsetModel, state: State, speed: float) -> float:
    """The spin (rad/s) at which the contact points' mean longitudinal velocity is zero. That
    velocity is V plus a part proportional to the spin (q̇ of the rotating bending scales with it)."""
    slip = []
    for c in wm.contacts:
        L = c.geometry(wm.model, state).jacobian
        slip.append(float(L[0] @ state.velocity))
    turning = (np.mean(slip) - speed) / state.omega[1]  # m per rad/s
    return -speed / turning


def rolling(state: State, speed: float, radius: float, spin: float | None = None) -> State:
    """The state rolling forward (+x) at ``speed`` m/s: ṙ = (V, 0, 0), ω = (0, Ω, 0) with Ω = V/R
    unless ``spin`` (rad/s) is given."""
    omega = speed / radius if spin is None else spin
    return State(state.r, state.p, state.q, np.array([speed, 0.0, 0.0]), np.array([0.0, omega, 0.0]),
                 state.qd, state.z, state.zd)


class ResultWriter:
    """Streams samples to ``target.partial``; :meth:`finish` marks the file complete and renames
    it onto ``target``. Datasets (k samples): ``time`` (k,) s; ``r`` (k, 3) m; ``orientation``
    (k, 4) unit quaternion (w, x, y, z); ``q`` (k, m); ``v`` (k, 3) m/s; ``omega`` (k, 3) rad/s,
    body frame; ``qd`` (k, m); ``z``/``zd`` (k, n_z) track coordinates (m, m/s), on a track model;
    ``contact/normal_force`` (k, wheels) N; ``contact/penetration`` (k, wheels) m;
    ``contact/theta`` (k, wheels) rad, body angle of the contact point; ``contact/x`` (k, wheels) m;
    with creep forces ``contact/creepage`` (k, wheels, 3) (ξx, ξy, φ in -, -, 1/m) and
    ``contact/tangential_force`` (k, wheels, 3) (Fx, Fy in N, Mz in N m) on the wheel;
    ``journal_force`` (k, journals, 3) N, the suspension force on the wheelset; with
    ``lateral`` (the full model), ``contact/lateral_offset`` (k, wheels) m, the wheel's shift to
    the left from its rail, and ``contact/flange_force`` (k, wheels) N. Datasets with no columns
    (q of a rigid wheelset, z of a rigid track) are left out. The ``contact`` group's attributes
    ``wheels`` and ``sides`` (σ, +1 left, −1 right) are JSON lists."""

    def __init__(self, target: str | Path, wm: WheelsetModel, attrs: dict, block: int = 256,
                 lateral: bool = True) -> None:
        self.target = os.fspath(target)
        self.partial = self.target + ".partial"
        folder = os.path.dirname(os.path.abspath(self.target))
        os.makedirs(folder, exist_ok=True)
        self.file = h5py.File(self.partial, "w", track_order=True)
        f = self.file
        f.attrs["format"] = "wheelflex-result"
        f.attrs["version"] = "1.0.0"
        f.attrs["complete"] = False
        for key, value in attrs.items():
            f.attrs[key] = value
        m = wm.model.frame.m
        nz = wm.model.other_masses.size
        w, j = len(wm.contacts), len(wm.suspension)
        shapes = {"time": (), "r": (3,), "orientation": (4,), "q": (m,), "v": (3,), "omega": (3,), "qd": (m,),
                  "z": (nz,), "zd": (nz,), "contact/normal_force": (w,), "contact/penetration": (w,),
                  "contact/theta": (w,), "contact/x": (w,), "journal_force": (j, 3)}
        if any(c.creep is not None for c in wm.contacts):
            shapes.update({"contact/creepage": (w, 3), "contact/tangential_force": (w, 3)})
        if lateral:
            shapes.update({"contact/lateral_offset": (w,), "contact/flange_force": (w,)})
        # no empty datasets: a rigid track moves nothing else, a rigid wheelset has no q
        shapes = {name: shape for name, shape in shapes.items() if 0 not in shape}
        f.create_group("contact", track_order=True)
        self.datasets = {name: f.create_dataset(name, (0, *shape), maxshape=(None, *shape), dtype="f8",
                                                chunks=(block, *shape)) for name, shape in shapes.items()}
        f["contact"].attrs["wheels"] = json.dumps(list(wm.wheel_names))
        f["contact"].attrs["sides"] = json.dumps([c.side for c in wm.contacts])  # σ: +1 left, −1 right
        f.attrs["journals"] = json.dumps(list(wm.journal_names))
        self.block = block
        self.buffer: dict[str, list] = {name: [] for name in shapes}
        self.count = 0

    def add(self, t: float, state: State, wm: WheelsetModel) -> None:
        readings = [c.last for c in wm.contacts]
        row = {"time": t, "r": state.r, "orientation": state.p, "q": state.q, "v": state.v, "omega": state.omega,
               "qd": state.qd, "z": state.z, "zd": state.zd,
               "contact/normal_force": [r.force for r in readings],
               "contact/penetration": [r.penetration for r in readings],
               "contact/theta": [r.theta for r in readings], "contact/x": [r.x for r in readings],
               "contact/creepage": [r.creepages for r in readings],
               "contact/tangential_force": [r.tangential for r in readings],
               "contact/lateral_offset": [r.lateral for r in readings],
               "contact/flange_force": [r.flange for r in readings],
               "journal_force": [s.evaluate(wm.model, t, state)[0][:3] for s in wm.suspension]}
        for name, rows in self.buffer.items():
            rows.append(row[name])
        if len(self.buffer["time"]) >= self.block:
            self.flush()

    def add_samples(self, samples: dict[str, np.ndarray]) -> None:
        """Append a block of samples given as arrays (k rows each) under the datasets' names."""
        self.flush()
        k = len(samples["time"])
        for name, ds in self.datasets.items():
            ds.resize(self.count + k, axis=0)
            ds[self.count:] = np.asarray(samples[name], float).reshape((k, *ds.shape[1:]))
        self.count += k
        self.file.flush()

    def flush(self) -> None:
        n = len(self.buffer["time"])
        if not n:
            return
        for name, rows in self.buffer.items():
            ds = self.datasets[name]
            ds.resize(self.count + n, axis=0)
            ds[self.count:] = np.asarray(rows, float).reshape((n, *ds.shape[1:]))
            rows.clear()
        self.count += n
        self.file.flush()

    def finish(self) -> None:
        self.flush()
        self.file.attrs["complete"] = True
        self.file.close()
        os.replace(self.partial, self.target)

    def abandon(self, reason: str | BaseException) -> None:
        """Keep what was computed in ``target.partial``, marked incomplete with the reason (a
        text, or the exception that stopped the run)."""
        if isinstance(reason, BaseException):
            reason = f"{type(reason).__name__}: {reason}" if str(reason) else type(reason).__name__
        try:
            self.flush()
            self.file.attrs["stopped"] = reason
            self.file.close()
        except Exception:  # the file may already be unusable; the samples flushed so far stay
            pass


@contextmanager
def streamed(writer: "ResultWriter | None"):
    """Around a run that streams to ``writer`` (or None): finish the file when the block ends,
    keep the samples as ``.partial`` marked incomplete when it raises. A stop (Ctrl-C, or a
    signal handler's KeyboardInterrupt) that compiled code turned into another error is raised
    as the stop again: numba's dispatcher reports an exception raised while it calls back into
    Python as ``SystemError``, with the interrupt only in the error's cause."""
    try:
        yield
    except BaseException as exc:
        stop = _interrupt_behind(exc)
        if writer is not None:
            writer.abandon(stop if stop is not None else exc)
        if stop is not None and stop is not exc:
            raise stop from exc
        raise
    if writer is not None:
        writer.finish()


def _interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt that ``exc`` is, or that caused it (through ``__cause__`` or
    ``__context__``), else None."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ if exc.__cause__ is not None else exc.__context__
    return None


def _attributes(body: Body, scenario: Scenario) -> dict:
    return {"body": body.path, "scenario": json.dumps(asdict(scenario), default=str),
            "labels": json.dumps(list(body.labels))}


class _WheelForces:
    """Each wheel's Y and Q (:func:`mbs.safety.wheel_forces`) at every step of a run (the full
    model) or every recorded sample (the linear one, whose kernel keeps no history), for the
    running safety figures: (N, F_y, F_flange) per wheel in an array that doubles as it fills
    (48 bytes a step for two wheels: a 10 s run at 10 µs holds 48 MB)."""

    def __init__(self, wm: WheelsetModel) -> None:
        self.sides = np.array([c.side for c in wm.contacts])
        self.conicity = np.array([c.conicity for c in wm.contacts])
        self.size = 0
        self.t = np.zeros(1024)
        self.rows = np.zeros((1024, self.sides.size, 3))

    def _room(self, count: int) -> None:
        if self.size + count > self.t.size:
            capacity = max(2 * self.t.size, self.size + count)
            self.t = np.resize(self.t, capacity)
            self.rows = np.resize(self.rows, (capacity, *self.rows.shape[1:]))

    def add(self, t: float, readings) -> None:
        self._room(1)
        self.t[self.size] = t
        self.rows[self.size] = [(r.force, r.tangential[1], r.flange) for r in readings]
        self.size += 1

    def add_samples(self, samples: dict[str, np.ndarray]) -> None:
        normal = samples["contact/normal_force"]
        lateral = samples["contact/tangential_force"][..., 1] if "contact/tangential_force" in samples else np.zeros_like(normal)
        flange = samples.get("contact/flange_force", np.zeros_like(normal))
        count = normal.shape[0]
        self._room(count)
        self.t[self.size:self.size + count] = samples["time"]
        self.rows[self.size:self.size + count] = np.stack([normal, lateral, flange], axis=-1)
        self.size += count

    def safety(self, scenario: Scenario) -> dict:
        rows = self.rows[:self.size]
        Y, Q = wheel_forces(rows[..., 0], rows[..., 1], rows[..., 2], self.sides, self.conicity)
        return running_safety(scenario.speed * self.t[:self.size], Y, Q, self.sides, scenario.axle_load,
                              scenario.flange_angle_deg, scenario.friction)


def steady_curving_summary(wm: WheelsetModel, state: State, scenario: Scenario) -> dict:
    """The steady curving state's figures, from the contacts' last readings: {"steady_curving":
    {"attack_angle_rad", "lateral_offset_m" per wheel, "flange_force_n", "adhesion_used" (|F|/μN,
    1 saturated)}}."""
    frame = wm.alignment.locate(state.r)
    load_factor = math.sqrt(1.0 + scenario.conicity ** 2)
    adhesion = [math.hypot(*c.last.tangential[:2]) / (scenario.friction * c.last.force * load_factor)
                if c.creep is not None and c.last.force > 0 else 0.0 for c in wm.contacts]
    return {"steady_curving": {"attack_angle_rad": -float(state.rotation[:, 1] @ frame.tangent),
                               "lateral_offset_m": [c.last.lateral for c in wm.contacts],
                               "flange_force_n": [c.last.flange for c in wm.contacts],
                               "adhesion_used": adhesion}}


def _simulate_linear(body: Body, scenario: Scenario, wm: WheelsetModel, state: State, static_forces: list[float],
                     output: str | Path | None, progress: Callable[[int, int], None] | None) -> dict:
    """:func:`simulate` with the model linearised about the steady rolling ``state``."""
    from . import linear_rolling

    lin = linear_rolling.linearise(wm, state, scenario)
    x, v = linear_rolling.coordinates(lin, state)
    writer = None
    if output is not None:
        writer = ResultWriter(output, wm, _attributes(body, scenario), lateral=False)
        writer.add_samples(linear_rolling.first_sample(lin, x, v))
    n = scenario.n_steps

    forces = _WheelForces(wm)
    forces.add(0.0, [c.last for c in wm.contacts])

    def on_chunk(samples, done):
        if samples is not None:
            forces.add_samples(samples)
        if writer is not None and samples is not None:
            writer.add_samples(samples)
        if progress is not None:
            progress(done, n)

    started = time.perf_counter()
    with streamed(writer):
        summary = linear_rolling.run(lin, x, v, scenario, on_chunk=on_chunk)
    wall = time.perf_counter() - started
    h = scenario.step
    return {"static_force_n": static_forces, "peak_force_n": summary["peak_force_n"], "steps": n, "run_wall_s": wall,
            "rejected_steps": 0, "smallest_step_s": h, "largest_step_s": h,
            "newton_iterations": summary["newton_iterations"], "final_time_s": n * h,
            "wheels": list(wm.wheel_names), "model": "linear", "running_safety": forces.safety(scenario)}


def simulate(body: Body, scenario: Scenario, output: str | Path | None = None,
             progress: Callable[[int, int], None] | None = None) -> dict:
    """Run a scenario. Returns a summary (peak and static contact forces per wheel, steps,
    Newton iterations, the wall time of the time integration with its output ``run_wall_s``, the
    running safety of :func:`mbs.safety.running_safety`) and, with ``output``, writes the results
    file."""
    wm = build_model(body, scenario)
    check_step(wm, scenario)
    # a run on a curve from the start starts in steady curving; one with a straight before the
    # curve (an entry or a transition) in steady rolling on it
    in_curve = wm.alignment.uniform and not wm.alignment.straight
    if in_curve:
        from .curving import steady_curving  # curving builds on this module

        wm, state = steady_curving(wm, scenario.speed)
    else:
        wm, state = steady_rolling(wm, scenario.speed)
    for c in wm.contacts:  # the static readings
        c.evaluate(wm.model, 0.0, state)
    static_forces = [c.last.force for c in wm.contacts]
    curving = steady_curving_summary(wm, state, scenario) if in_curve else {}
    if scenario.model == "linear":
        return _simulate_linear(body, scenario, wm, state, static_forces, output, progress)
    scheme = GeneralizedAlpha(rho_inf=scenario.rho_inf, rtol=1e-8)
    h = scenario.step
    vdot = initial_acceleration(wm.model, 0.0, state)
    accel = vdot.copy()
    writer = None
    if output is not None:
        writer = ResultWriter(output, wm, _attributes(body, scenario))
        writer.add(0.0, state, wm)
    peak = np.zeros(len(wm.contacts))
    forces = _WheelForces(wm)
    forces.add(0.0, [c.last for c in wm.contacts])
    iterations = 0
    n = scenario.n_steps
    control = None
    if scenario.step_control:
        control = StepControl(scenario.tolerance, h_min=h / 1000, h_max=h,
                              modal_weight=1.0 / np.sqrt(body.mass))
    steps = rejected = 0
    h_used = []
    t = 0.0
    started = time.perf_counter()
    with streamed(writer):
        while t < scenario.duration * (1 - 1e-12):
            if control is None:
                result = step(wm.model, t, h, state, vdot, accel, scheme)
                h_step = h
            else:
                trial = min(h_next if steps else h, scenario.duration - t)
                adaptive = adaptive_step(wm.model, t, trial, state, vdot, accel, scheme, control)
                result, h_step, h_next = adaptive.result, adaptive.h, adaptive.h_next
                rejected += adaptive.rejected
            state, vdot, accel = result.state, result.vdot, result.accel
            iterations += result.iterations
            steps += 1
            t = steps * h if control is None else t + h_step
            h_used.append(h_step)
            # the readings of the converged step
            for c in wm.contacts:
                c.evaluate(wm.model, t, state, derivatives=False)
            peak = np.maximum(peak, [c.last.force for c in wm.contacts])
            forces.add(t, [c.last for c in wm.contacts])
            if writer is not None and steps % scenario.output_every == 0:
                writer.add(t, state, wm)
            if progress is not None:
                progress(min(steps, n) if control is None else int(round(t / scenario.duration * n)), n)
            if control is None and steps >= n:
                break
    wall = time.perf_counter() - started
    return {"static_force_n": static_forces, "peak_force_n": peak.tolist(), "steps": steps, "run_wall_s": wall,
            "rejected_steps": rejected, "smallest_step_s": float(min(h_used)), "largest_step_s": float(max(h_used)),
            "newton_iterations": iterations, "final_time_s": t, "wheels": list(wm.wheel_names), **curving,
            "running_safety": forces.safety(scenario)}
