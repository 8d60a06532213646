"""Curving: the track frame of a canted circular curve, steady curving of a wheelset on conical
treads against the classical results (the pure-rolling line, the linear theory of a yaw-stiff
wheelset), seed 004's saturated adhesion in a 100 m curve, the flange contact, and steady curving
as an exact motion of the equations the runs integrate."""

import dataclasses
import json
import math

import h5py
import numpy as np
import pytest

from mbs.body import load_body
from mbs.curving import curving_accelerations, curving_velocities, steady_curving
from mbs.floating_frame import State
from mbs.integrator import GeneralizedAlpha, initial_acceleration, step
from mbs.model import BodyModel
from mbs.rotation import quaternion_about, quaternion_multiply
from mbs.scenario import read_scenario
from mbs.simulate import GRAVITY, build_model, simulate
from mbs.track import Alignment, cant_angle
from spinning_bodies import wheelset_file
from wheelflex.cli import main
from wheelflex.errors import InputError

SCENARIO = """
[run]
duration = {duration}
step = 5e-5
output_every = 20
model = "{model}"
[vehicle]
speed_kmh = {speed}
axle_load_kn = 140
[suspension]
stiffness = [{kx}, {ky}, 2.9e6]
damping = [0.0, 0.0, 4.0e4]
[contact]
conicity = {conicity}
friction = {friction}
flange_clearance = {clearance}
[curve]
radius = {radius}
cant_mm = {cant}
"""

E_Z = np.array([0.0, 0.0, 1.0])


def balanced_cant_mm(speed_kmh: float, radius: float) -> float:
    """The cant (mm) at which gravity balances the centripetal acceleration: tan φ = V²/(g R)."""
    V = speed_kmh / 3.6
    return 1500.0 * math.sin(math.atan(V ** 2 / (GRAVITY * abs(radius))))


def scenario(tmp_path, speed=80.0, radius=1000.0, cant=None, conicity=0.1, kx=1.0e4, ky=0.0, friction=5.0,
             clearance="0.0075", duration=0.01, model="full"):
    cant = balanced_cant_mm(speed, radius) if cant is None else cant
    path = tmp_path / "curve.toml"
    path.write_text(SCENARIO.format(speed=speed, radius=radius, cant=cant, conicity=conicity, kx=kx, ky=ky,
                                    friction=friction, clearance=clearance, duration=duration, model=model))
    return read_scenario(path)


def curving(body, sc):
    wm, state = steady_curving(build_model(body, sc), sc.speed)
    for c in wm.contacts:
        c.evaluate(wm.model, 0.0, state)
    return wm, state


def attack_angle(wm, state) -> float:
    """Yaw of the axle from the track's radial line, rad, positive nose-left (about n)."""
    frame = wm.alignment.locate(state.r)
    return -float(state.rotation[:, 1] @ frame.tangent)


@pytest.fixture(scope="module")
def rigid():
    return load_body(wheelset_file(), modes=[])


def test_track_frame_of_a_canted_curve():
    """The track frame is orthonormal and right-handed, locating a point returns its arc length,
    cant tilts the normal towards the curve's centre by the cant angle, and frame points move at
    the velocity the frame's motion gives them (against central differences)."""
    for radius in (300.0, -300.0):
        align = Alignment(radius, cant_angle(0.150))
        for s in (0.0, 12.0, -40.0, 500.0):
            f = align.frame_at(s)
            assert np.allclose(f.axes.T @ f.axes, np.eye(3), atol=1e-14)
            assert np.allclose(np.cross(f.tangent, f.lateral), f.normal, atol=1e-14)
            point = f.origin + 0.7 * f.lateral - 0.4 * f.normal
            assert align.locate(point).s == pytest.approx(s, abs=1e-9)
            assert np.allclose(f.local(point), [0.0, 0.7, -0.4], atol=1e-12)
            # the normal leans to the centre, by the cant angle
            inwards = np.sign(radius) * np.array([-math.sin(s / radius), math.cos(s / radius), 0.0])
            assert math.asin(f.normal @ inwards) == pytest.approx(math.asin(0.150 / 1.5), rel=1e-12)
            V, h = 30.0, 1e-4
            ahead, behind = align.frame_at(s + V * h), align.frame_at(s - V * h)
            moved = [(g.origin + 0.7 * g.lateral - 0.4 * g.normal) for g in (ahead, behind)]
            assert np.allclose(align.point_velocity(f, point, V), (moved[0] - moved[1]) / (2 * h), rtol=1e-7)
    straight = Alignment()
    f = straight.frame_at(3.0)
    assert straight.straight and np.allclose(f.axes, np.eye(3)) and np.allclose(f.origin, [3.0, 0.0, 0.0])


@pytest.mark.parametrize("radius, entry, transition", [(-300.0, 5.0, 40.0), (200.0, 3.0, 0.0), (500.0, 0.0, 25.0)])
def test_track_frame_through_a_transition(radius, entry, transition):
    """Straight, then a clothoid, then the circle: the centreline's derivative is the tangent
    everywhere (so the pieces join without a kink), the curvature and cant grow linearly along the
    transition, locating a point returns its arc length, and frame points move as the frame does
    (central differences, away from the joints where the cant rate jumps)."""
    cant, depth = cant_angle(0.1), 0.46
    align = Alignment(radius, cant, entry, transition, rail_depth=depth)
    assert not align.uniform and align.curve_start == entry + transition

    def rail(s, side):
        f = align.frame_at(s)
        return f.origin - depth * f.normal + side * 0.75 * f.lateral

    for s in np.linspace(-5.0, 150.0, 32):
        f = align.frame_at(s)
        h = 1e-5
        # the rails' mid-point follows the planar curve, and the rails run along the track as the
        # cant grows (turned about their mid-point, they do not swing sideways)
        assert np.allclose((rail(s + h, 0) - rail(s - h, 0)) / (2 * h), f.tangent, atol=1e-8)
        for side in (1, -1):
            assert abs((rail(s + h, side) - rail(s - h, side)) @ f.lateral) / (2 * h) < 1e-8
        point = f.origin + 0.7 * f.lateral - 0.3 * f.normal
        assert align.locate(point).s == pytest.approx(s, abs=1e-8)
        ramp = min(max((s - entry) / transition, 0.0), 1.0) if transition else float(s > entry)
        assert align.curvature_at(s) == pytest.approx(ramp / radius, abs=1e-15)
        assert math.asin(abs(f.lateral[2])) == pytest.approx(ramp * cant, abs=1e-12)
        if min(abs(s - entry), abs(s - align.curve_start)) > 1e-3:
            V, dt = 20.0, 1e-6
            moved = [g.origin + 0.7 * g.lateral - 0.3 * g.normal for g in (align.frame_at(s + V * dt), align.frame_at(s - V * dt))]
            assert np.allclose(align.point_velocity(f, point, V), (moved[0] - moved[1]) / (2 * dt), rtol=1e-6, atol=1e-6)
    # on the circle the centre is where the curve's points are R from
    for s in (align.curve_start + 1.0, align.curve_start + 80.0):
        assert np.linalg.norm(rail(s, 0)[:2] - align.centre[:2]) == pytest.approx(abs(radius), rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("radius, conicity", [(1000.0, 0.1), (-600.0, 0.2)])
def test_a_free_wheelset_finds_the_pure_rolling_line(rigid, tmp_path, radius, conicity):
    """With nothing stiff in yaw and the cant balanced, a wheelset on conical treads moves out of
    the curve until the rolling-radius difference covers the two rails' path difference:
    Δ = −r₀ a / (λ R) (r₀ the rolling radius, a half the contact spacing), its wheels then roll
    without longitudinal creepage."""
    sc = scenario(tmp_path, radius=radius, conicity=conicity)
    wm, state = curving(rigid, sc)
    r0, a = wm.rolling_radius, abs(wm.contacts[0].ring.y)
    expected = -r0 * a / (conicity * radius)
    for c in wm.contacts:
        assert c.last.lateral == pytest.approx(expected, rel=0.01)
        assert abs(c.last.creepages[0]) < 0.01 * a / abs(radius)  # against a/R without the shift
        assert c.last.flange == 0.0


@pytest.mark.slow
def test_a_yaw_stiff_wheelset_takes_the_linear_theory_shift_and_attack_angle(rigid, tmp_path):
    """With the primary suspension stiff in yaw (2 k_x b²) and laterally (2 k_y) to a bogie frame
    on the centreline, the steady lateral shift Δ and attack angle ψ solve the linear equations of
    steady curving (Kalker's coefficients at the static wheel load, the spin creepages of the curve
    φ = 1/R, the axle's centre shifted by Δ(1 − λ r₀/a) as the conical wheels roll it):

        2 f₂₂ ψ − 2 f₂₃ / R − 2 k_y Δ (1 − λ r₀/a) = 0
        −2 a f₁₁ (a/R + λ Δ / r₀) − 2 f₂₃ ψ − 2 f₃₃ / R − 2 k_x b² ψ = 0."""
    kx = ky = 1.0e6
    radius, conicity = 1000.0, 0.1
    sc = scenario(tmp_path, radius=radius, conicity=conicity, kx=kx, ky=ky)
    wm, state = curving(rigid, sc)
    law = wm.contacts[0].creep
    K = law.kalker_matrix(0.5 * sc.axle_load * math.sqrt(1 + conicity ** 2))
    f11, f22, f23, f33 = K[0, 0], K[1, 1], K[1, 2], K[2, 2]
    r0, a = wm.rolling_radius, abs(wm.contacts[0].ring.y)
    b = abs(wm.suspension[0].x[1])
    matrix = np.array([[-2 * ky * (1 - conicity * r0 / a), 2 * f22],
                       [-2 * a * f11 * conicity / r0, -2 * f23 - 2 * kx * b * b]])
    shift, psi = np.linalg.solve(matrix, [2 * f23 / radius, 2 * a * f11 * a / radius + 2 * f33 / radius])
    for c in wm.contacts:
        assert c.last.lateral == pytest.approx(shift, rel=0.02)
    assert attack_angle(wm, state) == pytest.approx(psi, rel=0.03)


@pytest.mark.slow
def test_a_tight_curve_saturates_the_adhesion_as_in_seed_004(rigid, tmp_path):
    """Seed 004 §4.2 (Fig. 9): in a 100 m curve at 50 km/h the wheelset on its primary suspension
    (Table 1) runs at the adhesion limit, μ = 0.3; in a 1200 m curve it stays far below it."""
    ratios = {}
    for radius, speed in ((100.0, 50.0), (1200.0, 80.0)):
        sc = scenario(tmp_path, speed=speed, radius=radius, cant=0.0, kx=3.6e7, ky=4.8e6, friction=0.3)
        wm, state = curving(rigid, sc)
        ratios[radius] = [math.hypot(*c.last.tangential[:2]) / (0.3 * c.last.force * math.sqrt(1 + 0.1 ** 2))
                          for c in wm.contacts]
    print(f"\nadhesion used |F|/(mu N) per wheel: R = 100 m: {np.round(ratios[100.0], 3)}, "
          f"R = 1200 m: {np.round(ratios[1200.0], 3)}")
    assert max(ratios[100.0]) > 0.97 and min(ratios[100.0]) > 0.9
    assert max(ratios[1200.0]) < 0.5


@pytest.mark.slow
def test_the_outer_wheel_flanges_under_cant_deficiency(rigid, tmp_path):
    """Without cant and with a soft lateral suspension, the centripetal load pushes the wheelset
    out of a 200 m curve until the outer wheel's flange (right in a left curve) meets its rail:
    the flange force is k (|Δ| − clearance) there and zero on the inner wheel; without a flange
    the wheelset goes further out."""
    common = dict(speed=80.0, radius=200.0, cant=0.0, kx=3.6e7, ky=1.0e6, friction=0.3)
    wm, state = curving(rigid, scenario(tmp_path, **common))
    left, right = wm.contacts
    assert right.ring.y < 0 < left.ring.y
    clearance, k = right.flange
    assert right.last.lateral < -clearance
    assert right.last.flange == pytest.approx(k * (-right.last.lateral - clearance), rel=1e-12)
    assert right.last.flange > 5e3 and left.last.flange == 0.0
    free_wm, _ = curving(rigid, scenario(tmp_path, clearance='"none"', **common))
    assert free_wm.contacts[1].last.lateral < right.last.lateral - 1e-3
    print(f"\nR = 200 m, 80 km/h, no cant: outer flange {right.last.flange / 1e3:.2f} kN at a shift of "
          f"{right.last.lateral * 1e3:.2f} mm; {free_wm.contacts[1].last.lateral * 1e3:.2f} mm without a flange")


def _balanced(body, wm):
    """The rigid wheelset without the coarse mesh's unbalance (centre of mass and journal master
    nodes off the axle, products of inertia), which turn with the spin and so are not steady."""
    first = body.first_moment.copy()
    first[[0, 2]] = 0.0
    J = np.diag(np.diag(body.inertia_origin))
    J[0, 0] = J[2, 2] = 0.5 * (J[0, 0] + J[2, 2])
    wm.model.frame.body = dataclasses.replace(body, first_moment=first, inertia_origin=J)
    springs = [dataclasses.replace(s, x=np.array([0.0, s.x[1], 0.0]), anchor=(0.0, s.x[1], 0.0)) for s in wm.suspension]
    by_id = {id(old): new for old, new in zip(wm.suspension, springs)}
    model = BodyModel(wm.model.frame, [by_id.get(id(e), e) for e in wm.model.elements], wm.model.other_masses)
    return dataclasses.replace(wm, model=model, suspension=tuple(springs))


@pytest.mark.slow
def test_steady_curving_is_a_motion_of_the_equations(tmp_path):
    """Turned round the curve's centre by Ψ̇t and spun by Ωt, the steady state meets the equations
    of motion at every t (residual below 1e-8 of the wheel load), and generalized-α started from
    it stays there (lateral shift within 1 nm, normal force within 1e-6 of it, over 200 steps)."""
    body = load_body(wheelset_file(), modes=[])
    sc = scenario(tmp_path, radius=1200.0, cant=30.0, conicity=0.1, kx=3.6e7, ky=4.8e6, friction=0.3)
    wm = _balanced(body, build_model(body, sc))
    wm, state = steady_curving(wm, sc.speed)
    V = sc.speed
    yaw_rate = wm.alignment.yaw_rate(V)
    spin = state.omega[1] - yaw_rate * (state.rotation.T @ E_Z)[1]
    centre = wm.alignment.centre
    load = 0.5 * sc.axle_load
    for t in (0.0, 0.003, 0.05):
        angle = yaw_rate * t
        turn = np.array([[math.cos(angle), -math.sin(angle), 0.0], [math.sin(angle), math.cos(angle), 0.0], [0, 0, 1]])
        p = quaternion_multiply(quaternion_multiply(quaternion_about(E_Z, angle), state.p),
                                quaternion_about(np.array([0.0, 1.0, 0.0]), spin * t))
        moved = curving_velocities(wm, State(centre + turn @ (state.r - centre), p, state.q, state.v, state.omega,
                                             state.qd, state.z, state.zd), V, spin)
        M, F, _, _ = wm.model.evaluate(t, moved)
        assert np.abs(F + M @ curving_accelerations(wm, moved, V)).max() < 1e-8 * load
    for c in wm.contacts:
        c.evaluate(wm.model, 0.0, state)
    before = [(c.last.lateral, c.last.force) for c in wm.contacts]
    scheme = GeneralizedAlpha(rho_inf=0.9, rtol=1e-8)
    vdot = initial_acceleration(wm.model, 0.0, state)
    accel, t, h = vdot.copy(), 0.0, 5e-5
    for _ in range(200):
        result = step(wm.model, t, h, state, vdot, accel, scheme)
        state, vdot, accel, t = result.state, result.vdot, result.accel, t + h
    for c, (lateral, force) in zip(wm.contacts, before):
        c.evaluate(wm.model, t, state)
        assert abs(c.last.lateral - lateral) < 1e-9
        assert c.last.force == pytest.approx(force, rel=1e-6)


@pytest.mark.slow
def test_a_curve_run_writes_the_lateral_results(rigid, tmp_path):
    """``simulate`` on a curve starts from steady curving and writes the wheels' lateral shifts
    and flange forces; the run keeps them near the steady values (the coarse mesh's unbalance
    shakes them a little)."""
    sc = scenario(tmp_path, radius=300.0, cant=50.0, kx=3.6e7, ky=4.8e6, friction=0.3, duration=0.005)
    wm, state = curving(rigid, sc)
    steady = [c.last.lateral for c in wm.contacts]
    simulate(rigid, sc, tmp_path / "r.h5")
    with h5py.File(tmp_path / "r.h5") as f:
        lateral = f["contact/lateral_offset"][:]
        assert f["contact/flange_force"].shape == lateral.shape == (len(f["time"]), 2)
        assert f["contact/creepage"].shape[1:] == (2, 3)
    assert np.allclose(lateral, steady, atol=2e-5)
    assert np.all(lateral < 0)  # out of the left curve


def test_curve_scenario_fields(tmp_path):
    sc = scenario(tmp_path, radius=-450.0, cant=120.0, conicity=0.15, clearance='"none"')
    assert sc.curve_radius == -450.0 and sc.cant == pytest.approx(math.asin(0.12 / 1.5))
    assert sc.curve_entry == 0.0 and sc.transition == 0.0
    text = open(sc.source).read() + "entry = 2.0\ntransition = 45.0\n"
    open(sc.source, "w").write(text)
    sc = read_scenario(sc.source)
    assert (sc.curve_entry, sc.transition) == (2.0, 45.0)
    open(sc.source, "w").write(text.replace("transition = 45.0", "transition = -1.0"))
    with pytest.raises(InputError, match=r"curve\.transition"):
        read_scenario(sc.source)
    assert sc.conicity == 0.15 and sc.flange_clearance is None
    for kwargs, field in ((dict(radius=30.0), "curve.radius"), (dict(cant=250.0), "curve.cant_mm"),
                          (dict(kx=0.0), "suspension.stiffness"), (dict(conicity=0.8), "contact.conicity"),
                          (dict(clearance="-0.01"), "contact.flange_clearance"),
                          (dict(model="linear"), "curve")):
        with pytest.raises(InputError, match=field.replace(".", r"\.")):
            scenario(tmp_path, **kwargs)
    straight = tmp_path / "straight.toml"
    straight.write_text(SCENARIO.split("[curve]")[0].format(speed=80, conicity=0.1, kx=1e6, ky=1e6, friction=0.3,
                                                            clearance=0.0075, duration=0.01, model="linear"))
    with pytest.raises(InputError, match=r"contact\.conicity"):
        read_scenario(straight)


@pytest.mark.slow
def test_commands_on_a_curve(tmp_path, capsys):
    """``wheelflex simulate`` runs a curve and ``wheelflex report`` draws it (with the lateral
    shifts); ``wheelflex frf`` refuses one (it linearises about a
    state, and steady curving is a motion) with the field named, writing nothing."""
    sc = scenario(tmp_path, radius=500.0, cant=80.0, kx=3.6e7, ky=4.8e6, friction=0.3, duration=0.001)
    out, summary = tmp_path / "r.h5", tmp_path / "r.json"
    assert main(["simulate", str(wheelset_file()), sc.source, "-o", str(out), "-q", "--json", str(summary)]) == 0
    steady = json.loads(summary.read_text())["steady_curving"]
    assert all(-0.01 < shift < 0 for shift in steady["lateral_offset_m"]) and steady["flange_force_n"] == [0.0, 0.0]
    assert all(0 < used < 1 for used in steady["adhesion_used"])
    printed = capsys.readouterr().out
    assert "curve     R = 500 m, attack angle" in printed
    # a 0.001 s run is 2.2 cm of track: Y/Q and ΣY are shown as peaks, not judged on 2 m means
    assert "safety    Y/Q tread_ring_left" in printed and "not judged: the run is shorter than 2 m" in printed
    with h5py.File(out) as f:
        assert f.attrs["complete"] and np.all(f["contact/lateral_offset"][:] < 0)
    report = tmp_path / "report.html"
    assert main(["report", str(wheelset_file()), str(out), "-o", str(report)]) == 0
    page = report.read_text()
    assert "data:image/png;base64" in page
    # the running safety of the recorded samples: peaks, as the run is shorter than 2 m
    assert "Y/Q (peak; the run is shorter than 2 m), tread_ring_right" in page and "Nadal 1.34" in page
    assert "track shift force" in page and "not judged" in page
    capsys.readouterr()
    assert main(["frf", str(wheelset_file()), sc.source, "--json", str(tmp_path / "frf.json")]) == 2
    assert "curve: the FRF linearises about steady rolling on straight track" in capsys.readouterr().err
    assert not (tmp_path / "frf.json").exists()


@pytest.mark.slow
def test_a_run_through_a_transition_settles_into_steady_curving(rigid, tmp_path):
    """Entering the curve from the straight through a 20 m transition, the wheelset's lateral shift
    follows the curvature out of the curve, without the sideways jolt rails turned about the axle
    height would give (they would meet the wheels at d β' = 1.5e-3 rad), and half a second
    into the curve the run sits in the steady curving state: the lateral shift within 5 % and the
    longitudinal creep forces within 3 % (mean over the last revolution: the coarse mesh's
    unbalance shakes the wheelset once a revolution)."""
    common = dict(speed=80.0, radius=600.0, cant=100.0, kx=3.6e7, ky=4.8e6, friction=0.3)
    steady_wm, _ = curving(rigid, scenario(tmp_path, **common))
    path = tmp_path / "entry.toml"
    text = open(scenario(tmp_path, duration=1.45, **common).source).read()
    path.write_text(text.replace("step = 5e-5", "step = 4e-4").replace("output_every = 20", "output_every = 2")
                    + "entry = 1.0\ntransition = 20.0\n")
    sc = read_scenario(path)
    simulate(rigid, sc, tmp_path / "entry.h5")
    with h5py.File(tmp_path / "entry.h5") as f:
        t, lateral = f["time"][:], f["contact/lateral_offset"][:]
        Fx = f["contact/tangential_force"][:, :, 0]
    on_transition = t < 21.0 / sc.speed
    print(f"\nlateral shift on the straight and transition: {lateral[on_transition].max() * 1e3:+.3f} to "
          f"{lateral[on_transition].min() * 1e3:+.3f} mm")
    assert lateral[on_transition].max() < 0.5e-3
    last = t > t[-1] - 2 * math.pi * steady_wm.rolling_radius / sc.speed
    for i, c in enumerate(steady_wm.contacts):
        assert lateral[last, i].mean() == pytest.approx(c.last.lateral, rel=0.05)
        assert Fx[last, i].mean() == pytest.approx(c.last.tangential[0], rel=0.03)
