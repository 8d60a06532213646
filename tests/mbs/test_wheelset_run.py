"""A flexible wheelset rolling on its rails: static equilibrium, the wheel-flat impact pattern of
seeds 002/003 (once per revolution, growing with the flat's length, lower for the flexible than
for the rigid wheelset), the results file written as the run goes, and the scenario's checks."""

import dataclasses
import json

import h5py
import numpy as np
import pytest

from mbs.body import load_body
from mbs.scenario import DefectSpec, read_scenario
from mbs.simulate import GRAVITY, build_model, simulate, steady_rolling
from spinning_bodies import wheelset_file
from wheelflex.cli import main
from wheelflex.errors import InputError

pytestmark = pytest.mark.slow

SCENARIO = """
[run]
duration = {duration}
step = 1e-5
output_every = 2
[vehicle]
speed_kmh = {speed}
axle_load_kn = 140
[track]
model = "{track}"
{defects}
"""


def scenario(tmp_path, speed=300.0, duration=0.01, track="co-running", flat=None, centre=170.0, name="s.toml"):
    defects = "" if flat is None else (f'[[defect]]\nwheel = "tread_ring_right"\ntype = "flat"\nlength = {flat}\n'
                                       f"centre_deg = {centre}\n")
    path = tmp_path / name
    path.write_text(SCENARIO.format(duration=duration, speed=speed, track=track, defects=defects))
    return read_scenario(path)


@pytest.fixture(scope="module")
def body():
    return load_body(wheelset_file())


@pytest.fixture(scope="module")
def rigid():
    return load_body(wheelset_file(), modes=[])


@pytest.mark.parametrize("track, speed", [("rigid", 0.0), ("co-running", 0.0), ("co-running", 300.0)])
def test_static_equilibrium_carries_the_axle_load(body, tmp_path, track, speed):
    """At rest the two contacts carry the axle load (journal loads + weight) and the settled
    suspension exactly its preload; rolling, the vertical balance includes the centrifugal force of
    the coarse mesh's mass unbalance (its centre of mass sits 0.11 mm off the axle)."""
    sc = scenario(tmp_path, track=track, speed=speed if speed else 100.0)
    wm, state = steady_rolling(build_model(body, sc), speed / 3.6)
    forces = []
    for c in wm.contacts:
        c.evaluate(wm.model, 0.0, state)
        forces.append(c.last.force)
        assert c.last.force == pytest.approx(c.c_h * c.last.penetration ** 1.5)
    springs = sum(s.evaluate(wm.model, 0.0, state)[0][2] for s in wm.suspension)
    inertial = wm.model.frame.terms(state).forces[2]
    weight = wm.model.frame.body.mass * GRAVITY
    # rolling, the suspension dampers see what is left of the journals' velocity after the rotating
    # bending's q̇ (estimated from turned equilibria): a few tens of N
    assert sum(forces) + springs - weight - inertial == pytest.approx(0.0, abs=(1e-6 if speed == 0 else 1e-3) * 140e3)
    assert -springs == pytest.approx(140e3 - weight, rel=1e-4 if speed == 0 else 1e-3)
    if speed == 0.0:
        assert sum(forces) == pytest.approx(140e3, rel=1e-4)
    assert forces[0] == pytest.approx(forces[1], rel=0.02)


def test_static_equilibrium_matches_the_full_fe_model(body, tmp_path):
    """At rest on rigid rails: the contact forces equal the statics of the full FE body (vertical
    force and moment about x with its own centre of mass), and the elastic deflection of each
    journal relative to its wheel's contact point equals the full FE static solution under the same
    loads (RBE3 journal loads, gravity, the contact forces at the contact nodes) within 2 %. The
    wheel's position is its ring's mean: the full FE also sinks locally under a point force at one
    node, which Hertz theory already counts and the tread-harmonic basis does not carry."""
    from fe.mass_properties import mass_properties, rigid_body_modes
    from fe.solvers import free_modes
    from reduction.inertia_relief import InertiaRelief, statically_determinate_support
    from reduction.interfaces import distribution, mesh_interface
    from spinning_bodies import coarse_wheelset

    built, fem = coarse_wheelset()
    mesh = built.mesh
    sc = scenario(tmp_path, track="rigid")
    wm, state = steady_rolling(build_model(body, sc), 0.0)
    frame = wm.model.frame
    P = -wm.suspension[0].preload[2]
    N = []
    for c in wm.contacts:
        c.evaluate(wm.model, 0.0, state)
        N.append(c.last.force)
    # statics of the FE body: ΣN = 2P + W, moment about x through the origin
    props = mass_properties(mesh, built.materials)
    W = props.mass * GRAVITY
    y = [ring.y for ring in body.rings]
    yj = [body.interface(name).x[1] for name in wm.journal_names]
    # N0 + N1 = 2P + W;  N0 y0 + N1 y1 = P (yj0 + yj1) + W y_cm
    A = np.array([[1.0, 1.0], [y[0], y[1]]])
    expected = np.linalg.solve(A, [2 * P + W, P * sum(yj) + W * props.centre_of_mass[1]])
    print(f"contact forces {np.round(np.array(N) / 1e3, 3)} kN, FE statics {np.round(expected / 1e3, 3)} kN")
    assert np.allclose(N, expected, rtol=0.02)
    # full FE under the same loads
    f = (fem.M @ np.tile([0.0, 0.0, -GRAVITY], mesh.n_nodes))
    journal_nodes = []
    for name in wm.journal_names:
        itf = mesh_interface(mesh, name, name, "rbe3")
        dofs = (3 * itf.nodes[:, None] + np.arange(3)).ravel()
        unit = distribution(itf, mesh.nodes)[:, 2]  # nodal forces of a unit master force along z
        f[dofs] += -P * unit
        journal_nodes.append((dofs, unit))
    contact_nodes = []
    for c, force in zip(wm.contacts, N):
        ring = c.ring
        k = int(np.argmin(np.abs(np.abs(ring.theta) - np.pi)))
        node = int(np.argmin(np.linalg.norm(mesh.nodes - ring.coordinates[k], axis=1)))
        assert np.linalg.norm(mesh.nodes[node] - ring.coordinates[k]) < 1e-9
        f[3 * node + 2] += force
        contact_nodes.append((node, k))
    rigid = free_modes(fem.K, fem.M, 1, rigid_modes=rigid_body_modes(mesh.nodes)).rigid_shapes
    relief = InertiaRelief(fem.K, fem.M, rigid, statically_determinate_support(mesh.nodes))
    u = relief.solve(f)
    relief.close()
    for (dofs, unit), (node, k), name, c in zip(journal_nodes, contact_nodes, wm.journal_names, wm.contacts):
        # the RBE3 master's motion is the work conjugate of its force: unit · u
        ring_nodes = [int(np.argmin(np.linalg.norm(mesh.nodes - x, axis=1))) for x in c.ring.coordinates]
        fe_rel = unit @ u[dofs] - u[3 * np.array(ring_nodes) + 2].mean()
        point = body.interface(name)
        reduced_rel = (point.translation @ state.q)[2] - (c.ring.shapes @ state.q)[:, 2].mean()
        print(f"{name}: journal minus wheel (ring mean) deflection, reduced {reduced_rel * 1e6:.2f} um, full FE {fe_rel * 1e6:.2f} um")
        assert reduced_rel == pytest.approx(fe_rel, rel=0.02)


def run(body, sc, path=None):
    return simulate(body, sc, path)


def test_flat_impact_once_per_revolution_and_flexible_below_rigid(body, rigid, tmp_path):
    """300 km/h, 50 mm flat, co-running track, 1.3 revolutions: the contact force of the flat wheel
    peaks when the flat is under it, once per revolution; the flexible wheelset's peak is lower than
    the rigid wheelset's (seed 003: 275 against 320 kN)."""
    speed = 300.0
    radius = body.rings[0].radius
    period = 2 * np.pi * radius / (speed / 3.6)
    sc = scenario(tmp_path, speed=speed, duration=1.3 * period, flat=0.05, centre=175.0)
    out = tmp_path / "flat.h5"
    summary = run(body, sc, out)
    with h5py.File(out) as f:
        assert f.attrs["complete"]
        t = f["time"][:]
        N = f["contact/normal_force"][:, 1]
        theta = f["contact/theta"][:, 1]
        assert f["q"].shape == (t.size, body.n_modes) and f["journal_force"].shape == (t.size, 2, 3)
    static = summary["static_force_n"][1]
    high = N > 2 * static
    # impacts: groups of samples above twice the static load
    starts = np.flatnonzero(high[1:] & ~high[:-1]) + 1
    first, second = t[starts[0]], t[starts[-1]]
    print(f"impacts at {first * 1e3:.2f} and {second * 1e3:.2f} ms, revolution {period * 1e3:.2f} ms; "
          f"peak {N.max() / 1e3:.1f} kN, static {static / 1e3:.1f} kN")
    assert len(starts) >= 2
    assert second - first == pytest.approx(period, rel=0.02)
    # the flat is under the wheel at each impact (within its 50 mm arc plus the landing after it)
    for k in (starts[0], starts[-1]):
        assert abs(np.degrees((theta[k] - np.radians(175.0) + np.pi) % (2 * np.pi) - np.pi)) < 25
    rigid_summary = run(rigid, dataclasses.replace(sc, duration=0.5 * period))
    flexible_peak, rigid_peak = summary["peak_force_n"][1], rigid_summary["peak_force_n"][1]
    print(f"50 mm flat at 300 km/h: flexible {flexible_peak / 1e3:.1f} kN, rigid {rigid_peak / 1e3:.1f} kN")
    assert flexible_peak < rigid_peak


def test_impact_grows_with_flat_length_and_speed_table(body, rigid, tmp_path):
    """Peaks for 30 and 50 mm at 300 km/h (longer flat, higher peak), and the 50 mm flat at
    100-400 km/h for the flexible and the rigid wheelset, printed as a table."""
    radius = body.rings[0].radius

    def peak(b, speed, flat):
        spin = speed / 3.6 / radius
        duration = np.radians(180.0 - 170.0) / spin + 0.004
        return run(b, scenario(tmp_path, speed=speed, duration=duration, flat=flat))["peak_force_n"][1]

    short, long = peak(body, 300.0, 0.03), peak(body, 300.0, 0.05)
    print(f"300 km/h: 30 mm flat {short / 1e3:.1f} kN, 50 mm flat {long / 1e3:.1f} kN")
    assert long > short > 1.2 * 70e3
    print("50 mm flat, co-running track: speed km/h, flexible kN, rigid kN")
    for speed in (100.0, 200.0, 300.0, 400.0):
        print(f"  {speed:5.0f}  {peak(body, speed, 0.05) / 1e3:7.1f}  {peak(rigid, speed, 0.05) / 1e3:7.1f}")


def test_a_stopped_run_keeps_its_samples_and_leaves_the_target_alone(body, tmp_path, capsys):
    """The samples a stopped run computed stay readable in RESULT.partial; ``wheelflex stress``
    refuses them unless told ``--partial``, and then recovers the stresses of exactly those samples
    and says the run is incomplete."""
    sc = scenario(tmp_path, duration=0.004)
    target = tmp_path / "run.h5"
    target.write_bytes(b"an earlier result")

    def stop(k, n):
        if k == 1500 // 5:
            raise KeyboardInterrupt

    sc = dataclasses.replace(sc, output_every=1)
    with pytest.raises(KeyboardInterrupt):
        simulate(body, sc, target, progress=stop)
    assert target.read_bytes() == b"an earlier result"
    partial = str(target) + ".partial"
    with h5py.File(partial) as f:
        assert not f.attrs["complete"] and f.attrs["stopped"] == "KeyboardInterrupt"
        assert f["time"].shape[0] >= 256 and np.all(np.diff(f["time"][:]) > 0)
        times, q = f["time"][:], f["q"][:]
    out, summary = tmp_path / "stress.h5", tmp_path / "stress.json"
    capsys.readouterr()
    assert main(["stress", str(wheelset_file()), partial, "-o", str(out)]) == 2
    assert "give --partial" in capsys.readouterr().err and not out.exists()
    assert main(["stress", str(wheelset_file()), partial, "-o", str(out), "--partial", "--json", str(summary)]) == 0
    assert "an incomplete run (stopped by KeyboardInterrupt)" in capsys.readouterr().out
    data = json.loads(summary.read_text())
    assert data["complete"] is False and data["stopped"] == "KeyboardInterrupt"
    assert data["duration_s"] == pytest.approx(times[-1] - times[0])
    with h5py.File(out) as f:
        assert np.array_equal(f["time"][:], times)
        mid = f["sections/mid_span/axial"][:]
    assert mid.shape[0] == q.shape[0] and np.ptp(mid) > 0  # the axle bends as it turns


def test_a_stop_that_compiled_code_turned_into_another_error_is_still_a_stop(body, tmp_path):
    """numba's dispatcher reports a KeyboardInterrupt raised while it calls back into Python
    (the signal handler firing there) as SystemError, with the interrupt as its cause: the run
    is stopped all the same, raises the interrupt and says so in RESULT.partial."""
    sc = dataclasses.replace(scenario(tmp_path, duration=0.002), output_every=1)
    target = tmp_path / "run.h5"

    def stop(k, n):
        if k == 50:
            try:
                raise KeyboardInterrupt("SIGTERM")
            except KeyboardInterrupt as exc:
                raise SystemError("CPUDispatcher(<function floating_frame_terms>) returned a result with an "
                                  "exception set") from exc

    with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
        simulate(body, sc, target, progress=stop)
    with h5py.File(str(target) + ".partial") as f:
        assert not f.attrs["complete"] and f.attrs["stopped"] == "KeyboardInterrupt: SIGTERM"
    assert not target.exists()


def test_simulate_command(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(duration=0.001, speed=200, track="rigid", defects=""))
    out, summary = tmp_path / "r.h5", tmp_path / "r.json"
    assert main(["simulate", str(wheelset_file()), str(path), "-o", str(out), "--json", str(summary)]) == 0
    data = json.loads(summary.read_text())
    # within the centrifugal force of the coarse mesh's unbalance (0.15 kg m at 121 rad/s: 2.2 kN)
    assert data["steps"] == 100 and sum(data["static_force_n"]) == pytest.approx(140e3, abs=2.2e3)
    assert "static" in capsys.readouterr().out
    with h5py.File(out) as f:
        assert f.attrs["complete"] and f["time"].shape == (51,)


def test_bad_scenario_against_the_body(body, tmp_path):
    sc = scenario(tmp_path)
    with pytest.raises(InputError, match="defect.wheel: no tread ring 'middle'"):
        build_model(body, dataclasses.replace(sc, defects=(DefectSpec("middle", "flat", length=0.05),)))
    with pytest.raises(InputError, match="vehicle.axle_load_kn: 5 kN is less than the wheelset's own weight"):
        build_model(body, dataclasses.replace(sc, axle_load=5e3))


def test_polygon_order_20_resonates_with_an_axle_mode(tmp_path):
    """Seed 002 §5: a 20th-order polygon (20 µm) on one wheel excites an axle bending mode when its
    passing frequency 20 V/(2πR) meets the mode. With the second bending pair (138.6 Hz here), the
    pair's modal amplitude at the matching speed is more than twice that at 0.8 and 1.25 times it,
    on a frictionless contact (the modal resonance alone). The creep forces damp the pair strongly
    (its wheels tilt, so the contact points slide sideways against f22/V): with them the
    resonant amplitude is several times lower."""
    sub = load_body(wheelset_file(), modes="fmax=400")
    target = [i for i, label in enumerate(sub.labels) if label.startswith("bending 2")]
    assert len(target) == 2
    f_mode = sub.frequencies_hz[target].mean()
    radius = sub.rings[0].radius
    base = dataclasses.replace(scenario(tmp_path, track="rigid"), creep=False)
    rms = {}

    def bending_2_rms(ratio, sc):
        speed = ratio * f_mode * 2 * np.pi * radius / 20
        sc = dataclasses.replace(sc, speed=speed, duration=0.2, step=5e-5, output_every=1,
                                 defects=(DefectSpec("tread_ring_right", "polygon", order=20, amplitude=2e-5),))
        out = tmp_path / f"polygon_{ratio}.h5"
        simulate(sub, sc, out)
        with h5py.File(out) as f:
            t = f["time"][:]
            amplitude = np.linalg.norm(f["q"][:, target], axis=1)
        value = np.sqrt(np.mean(amplitude[t > 0.1] ** 2))
        print(f"passing frequency {ratio:.2f} x {f_mode:.1f} Hz ({speed * 3.6:.1f} km/h), creep {sc.creep}: "
              f"bending-2 rms {value:.3e}")
        return value

    for ratio in (0.8, 1.0, 1.25):
        rms[ratio] = bending_2_rms(ratio, base)
    assert rms[1.0] > 2 * rms[0.8] and rms[1.0] > 2 * rms[1.25]
    with_creep = bending_2_rms(1.0, dataclasses.replace(base, creep=True))
    assert with_creep < 0.5 * rms[1.0]


def test_contact_frf_of_the_rigid_wheelset_is_the_mass_on_hertz_springs(rigid, body, tmp_path):
    """Rigid wheelset on rigid rails, both rails moving in phase: m ẍ + (k_L + k_R + 2k_s + 2iωc) x
    = (k_L + k_R) η and ΔN_w = k_w (η − x), with k_w the linearised Hertz stiffnesses and k_s, c the
    suspension's vertical stiffness and damping. The flexible wheelset agrees at low frequency."""
    from mbs.frf import contact_frf

    sc = scenario(tmp_path, track="rigid", speed=100.0)
    freqs = np.array([5.0, 50.0, 150.0, 300.0, 1000.0])
    wm, state = steady_rolling(build_model(rigid, sc), sc.speed)
    frf = contact_frf(wm, state, freqs)
    k = []
    for c in wm.contacts:
        c.evaluate(wm.model, 0.0, state)
        k.append(1.5 * c.c_h * np.sqrt(c.last.penetration))
    ks, cs = sc.suspension_stiffness[2], sc.suspension_damping[2]
    w = 2 * np.pi * freqs
    x = sum(k) / (sum(k) + 2 * ks + 2j * w * cs - w ** 2 * rigid.mass)
    for i in range(2):
        expected = k[i] * (1 - x)
        assert np.allclose(frf.contact_force[:, i], expected, rtol=1e-3), (frf.contact_force[:, i], expected)
    resonance = np.sqrt(sum(k) / rigid.mass) / (2 * np.pi)
    print(f"rigid wheelset on Hertz springs: {resonance:.1f} Hz; |dN/d eta| at 50 Hz {abs(frf.contact_force[1, 0]) / 1e6:.1f} MN/m")
    wm_f, state_f = steady_rolling(build_model(body, sc), sc.speed)
    flexible = contact_frf(wm_f, state_f, freqs[:1])
    assert np.allclose(flexible.contact_force[0], frf.contact_force[0], rtol=0.02)


def test_frf_command(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(duration=0.01, speed=200, track="co-running", defects=""))
    out, png = tmp_path / "frf.json", tmp_path / "frf.png"
    assert main(["frf", str(wheelset_file()), str(path), "--freqs", "10:1000:12", "--json", str(out), "--plot", str(png)]) == 0
    data = json.loads(out.read_text())
    assert len(data["frequencies_hz"]) == 12 and set(data["contact_force_n_per_m"]) == {"tread_ring_left", "tread_ring_right"}
    assert all(m > 0 for m in data["contact_force_n_per_m"]["tread_ring_left"]["magnitude"])
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["frf", str(wheelset_file()), str(path), "--freqs", "5:1"]) == 2
    assert "--freqs: expected A:B:N" in capsys.readouterr().err


def test_step_control_keeps_the_impact_with_fewer_steps(body, tmp_path):
    """50 mm flat at 300 km/h over 4 ms: steps up to 50 µs under a 1e-8 m local error keep the peak
    within 1 % of the fixed 5 µs run with less than half its steps, and shrink only near the impact."""
    sc = scenario(tmp_path, speed=300.0, duration=0.004, flat=0.05, centre=175.0)
    fixed = run(body, dataclasses.replace(sc, step=5e-6))
    adaptive = run(body, dataclasses.replace(sc, step=5e-5, step_control=True, tolerance=1e-8))
    print(f"peak: fixed 5 us {fixed['peak_force_n'][1] / 1e3:.2f} kN in {fixed['steps']} steps; adaptive "
          f"{adaptive['peak_force_n'][1] / 1e3:.2f} kN in {adaptive['steps']} steps ({adaptive['rejected_steps']} rejected, "
          f"{adaptive['smallest_step_s'] * 1e6:.1f}..{adaptive['largest_step_s'] * 1e6:.1f} us)")
    assert adaptive["peak_force_n"][1] == pytest.approx(fixed["peak_force_n"][1], rel=0.01)
    assert adaptive["steps"] < 0.5 * fixed["steps"]
    assert adaptive["largest_step_s"] == pytest.approx(5e-5) and adaptive["smallest_step_s"] < 2e-5
    assert adaptive["final_time_s"] == pytest.approx(0.004, rel=1e-9)


def test_linear_model_matches_the_full_model_on_a_flat_impact(body, tmp_path):
    """The wheelset linearised about steady rolling (run.model = "linear") against the full floating
    frame on the same 50 mm flat impact at 100 km/h (co-running track, creep forces), sample by sample.
    Measured at 10 ms on a Zen 4 EPYC: peaks within 2e-5, the normal force within 1.8e-4 of its
    peak, q within 1.0e-3 of its largest value and the longitudinal creep force within 1.5 % of its
    rms; on a Zen 3 EPYC (2026-12-22), the same code: peaks within 2.8e-4, the normal force 2.6e-4,
    q 1.1e-3, creep force 1.7 %. The peaks are held to the bound of the samples they are the
    largest of (1e-3): a bound of 1e-4 on them alone held on the first machine only (6.7 %
    before the linear model kept the Coriolis couplings of the elastic velocities with the roll
    and yaw rates: the yaw rates then drifted 3e-4 rad/s apart while the flat wheel was off the
    rail, 240 N of creep force at the wheels' 0.75 m lever)."""
    results = {}
    for model in ("full", "linear"):
        sc = dataclasses.replace(scenario(tmp_path, speed=100.0, duration=0.01, flat=0.05, centre=175.0), model=model)
        out = tmp_path / f"{model}.h5"
        results[model] = (run(body, sc, out), out)
    (full, full_path), (linear, linear_path) = results["full"], results["linear"]
    assert linear["model"] == "linear" and linear["steps"] == full["steps"]
    with h5py.File(full_path) as f, h5py.File(linear_path) as g:
        # the linear model has no lateral geometry: no lateral shifts or flange forces
        assert g.attrs["complete"] and set(g) == set(f)
        assert set(f["contact"]) - set(g["contact"]) == {"lateral_offset", "flange_force"}
        assert set(g["contact"]) < set(f["contact"])
        assert np.array_equal(f["time"][:], g["time"][:])
        N_full, N_lin = f["contact/normal_force"][:], g["contact/normal_force"][:]
        q_full, q_lin = f["q"][:], g["q"][:]
        Fx_full, Fx_lin = f["contact/tangential_force"][:, :, 0], g["contact/tangential_force"][:, :, 0]
        journal_full, journal_lin = f["journal_force"][:], g["journal_force"][:]
        r_full, r_lin = f["r"][:], g["r"][:]
        w_full, w_lin = f["omega"][:], g["omega"][:]
        o_full, o_lin = f["orientation"][:], g["orientation"][:]
    print(f"r {np.abs(r_lin - r_full).max():.2e} m, omega {np.abs(w_lin - w_full).max(axis=0)} of "
          f"{np.abs(w_full - w_full[0]).max(axis=0)} rad/s, orientation {np.abs(np.abs(np.sum(o_lin * o_full, axis=1)) - 1).max():.2e}")
    peak = N_full.max()
    print(f"flat impact, full against linear: peaks {np.round(full['peak_force_n'], 1)} and "
          f"{np.round(linear['peak_force_n'], 1)} N; normal force {np.abs(N_lin - N_full).max() / peak:.2e} of the "
          f"peak; q {np.abs(q_lin - q_full).max() / np.abs(q_full).max():.2e}; Fx rms "
          f"{np.sqrt(np.mean((Fx_lin - Fx_full) ** 2)) / np.sqrt(np.mean(Fx_full ** 2)):.2e}")
    assert N_full.max() > 3 * full["static_force_n"][1]  # the impact is in the window
    assert np.abs(np.subtract(linear["peak_force_n"], full["peak_force_n"])).max() <= 1e-3 * peak
    assert np.abs(N_lin - N_full).max() <= 1e-3 * peak
    assert np.abs(q_lin - q_full).max() <= 5e-3 * np.abs(q_full).max()
    assert np.abs(journal_lin - journal_full).max() <= 2e-4 * np.abs(journal_full).max()
    # the rigid motion, the linear model's roll and yaw turned back from its turning frame (measured
    # on a Zen 3 EPYC, 2026-12-23: r within 4.8e-7 m, ω within 1.9e-3, 1.1e-3 and 1.2e-2 of its
    # change per component, the orientations' quaternions within 2e-13)
    assert np.abs(r_lin - r_full).max() <= 5e-6
    assert np.all(np.abs(w_lin - w_full).max(axis=0) <= 0.05 * np.abs(w_full - w_full[0]).max(axis=0))
    assert np.abs(np.abs(np.sum(o_lin * o_full, axis=1)) - 1).max() <= 1e-10
    assert np.sqrt(np.mean((Fx_lin - Fx_full) ** 2)) <= 0.04 * np.sqrt(np.mean(Fx_full ** 2))


def test_linear_model_rigid_rotation_is_the_inertial_one_turned(body, tmp_path):
    """Roll and yaw in the turning frame: the rigid rotation's block (Id η̈ + iΩ(Ip − 2Id) η̇ +
    Ω²(Ip − Id) η) has the eigenvalues of the inertial Id ξ̈ + i Ip Ω ξ̇ = 0 (0 and the nutation
    Ip Ω / Id) shifted by the frame's turn Ω: ±iΩ and ±iΩ (1 − Ip/Id)."""
    from mbs import linear_rolling

    sc = dataclasses.replace(scenario(tmp_path, speed=300.0, duration=0.001), model="linear")
    wm, state = steady_rolling(build_model(body, sc), sc.speed)
    lin = linear_rolling.linearise(wm, state, sc)
    tilt = [3, 5]
    M, C, K = (A[np.ix_(tilt, tilt)] for A in (lin.mass, lin.damping, lin.stiffness))
    Id, Ip, omega = M[0, 0], lin.mass[4, 4], lin.omega
    companion = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    values, vectors = np.linalg.eig(companion)
    found = np.sort(np.abs(values.imag))
    # and they whirl as η = φx + i φz ∝ e^{+iλt}: (φx, φz) ∝ (1, −i) for Im λ > 0 (the inertial
    # fixed tilt and the backward nutation, ξ = e^{-iΩt} η); a gyroscopic term of the wrong sign
    # has the same frequencies but the opposite whirl
    forward = values.imag > 0
    assert forward.sum() == 2
    assert np.allclose(vectors[1, forward] / vectors[0, forward], -1j, atol=1e-6)
    expected = np.sort([omega, omega, abs(omega * (1 - Ip / Id)), abs(omega * (1 - Ip / Id))])
    print(f"turning-frame whirl {found} rad/s, expected {expected} (Ip/Id = {Ip / Id:.4f})")
    # (the journals' axial springs add a trace: their points sit within meshing noise of the axle)
    assert np.allclose(found, expected, rtol=1e-7)


def test_linear_model_refuses_what_it_does_not_model(body, tmp_path):
    """A body whose transverse inertias differ is not a wheelset the linear model can spin."""
    from mbs import linear_rolling

    sc = dataclasses.replace(scenario(tmp_path, speed=100.0, duration=0.001), model="linear")
    wm, state = steady_rolling(build_model(body, sc), sc.speed)
    frame = wm.model.frame
    original = frame.body
    frame.body = dataclasses.replace(original, inertia_origin=original.inertia_origin @ np.diag([1.0, 1.0, 1.05]))
    try:
        with pytest.raises(InputError, match="axisymmetric wheelset: its transverse inertias"):
            linear_rolling.linearise(wm, state, sc)
    finally:
        frame.body = original


def _dense_steps(lin, x, v, sc, n_steps):
    """The linear model's generalized-α steps solved over all its coordinates: a dense Newton for
    the step's acceleration A with the laws' derivatives, rows taken at the predicted spin angle
    as the kernel does. Returns the coordinates and normal forces after each step."""
    import math

    from mbs import linear_rolling
    from mbs.integrator import GeneralizedAlpha
    from mbs.rolling_kernels import point_laws

    am, af, beta, gamma = GeneralizedAlpha(rho_inf=sc.rho_inf).coefficients
    h = sc.step
    ratio = (1 - af) / (1 - am)
    cx, cv = h * h * beta * ratio, h * gamma
    M, C, K, f, d = lin.mass, lin.damping, lin.stiffness, lin.force, lin.data
    vdot = linear_rolling.acceleration(lin, 0.0, x, v)
    accel = vdot.copy()
    out_x, out_n = [], []
    for step in range(1, n_steps + 1):
        t = step * h
        base = (af * vdot - am * accel) / (1 - am)
        X0 = x + h * v + h * h * (0.5 - beta) * accel + h * h * beta * base
        V0 = v + h * (1 - gamma) * accel
        psi_nominal = lin.psi0 + lin.omega * t
        psi = psi_nominal + X0[4]
        L, Lt, w0, levers = linear_rolling.rows(lin, psi)
        k = L.shape[0]
        unbalance = math.cos(psi) * d["unbalance"][0] + math.sin(psi) * d["unbalance"][1]
        A = vdot.copy()
        for _ in range(30):
            x1, v1 = X0 + cx * A, V0 + cv * A
            g, Gu, Gw, readings = np.zeros(k), np.zeros((k, k)), np.zeros((k, k)), np.zeros((len(lin.data["contact"]), 10))
            point_laws(L @ x1, L @ v1 + Lt @ x1 + w0, t, psi_nominal, d["contact"], d["defect_v"], d["defect_d"],
                       d["irr_v"], d["irr_d"], d["irr_grid"], d["creep"], d["creep_on"], d["speed"], d["journal"], levers,
                       d["anchor_velocity"], g, Gu, Gw, readings)
            residual = M @ A + C @ v1 + K @ x1 - f - unbalance - L.T @ g
            jacobian = M + cv * C + cx * K - L.T @ (Gu @ (cx * L) + Gw @ (cv * L + cx * Lt))
            dA = np.linalg.solve(jacobian, -residual)
            A = A + dA
            if np.abs(dA).max() <= 1e-14 * np.abs(A).max():
                break
        x, v = X0 + cx * A, V0 + cv * A
        accel, vdot = base + ratio * A, A
        out_x.append(x)
        out_n.append(readings[:, 0])
    return np.array(out_x), np.array(out_n)


def test_linear_model_kernel_is_its_generalized_alpha_step(body, tmp_path):
    """The compiled step (point forces alone, the journal rows condensed onto the
    contacts', the pieces' table gathered when the contact passes a ring node, extrapolated
    starting forces) against the same generalized-α step solved densely over every coordinate,
    150 steps through a 50 mm flat's impact at 400 km/h, co-running track and creep forces."""
    from mbs import linear_rolling

    sc = dataclasses.replace(scenario(tmp_path, speed=400.0, duration=150e-5, flat=0.05, centre=176.0),
                             model="linear", output_every=1)
    wm, state = steady_rolling(build_model(body, sc), sc.speed)
    lin = linear_rolling.linearise(wm, state, sc)
    x, v = linear_rolling.coordinates(lin, state)
    chunks = []
    linear_rolling.run(lin, x, v, sc, chunk_records=64, on_chunk=lambda s, done: chunks.append(s))
    kernel_x = np.concatenate([np.column_stack([c["r"], c["q"], c["z"]]) for c in chunks])
    kernel_n = np.concatenate([c["contact/normal_force"] for c in chunks])
    theta = np.concatenate([c["contact/theta"] for c in chunks])
    dense_x, dense_n = _dense_steps(lin, x, v, sc, sc.n_steps)
    times = sc.step * np.arange(1, sc.n_steps + 1)
    dense_x = np.column_stack([linear_rolling.inertial(lin, times, dense_x, np.zeros_like(dense_x))[0], dense_x[:, 6:]])
    ring = body.rings[0].theta
    assert np.ptp(theta[:, 0]) > 2 * np.max(np.diff(ring))  # the contacts passed ring nodes
    assert kernel_n.max() > 2 * kernel_n[0].max()  # and the flat's impact
    moved = np.abs(dense_x - dense_x[0]).max(axis=0) + 1e-300
    print(f"kernel against dense step: normal force {np.abs(kernel_n - dense_n).max() / dense_n.max():.2e} of the "
          f"peak, coordinates {(np.abs(kernel_x - dense_x).max(axis=0) / moved).max():.2e} of their motion")
    assert np.abs(kernel_n - dense_n).max() <= 1e-6 * dense_n.max()
    assert np.all(np.abs(kernel_x - dense_x).max(axis=0) <= 1e-5 * moved + 1e-12)


def test_torque_at_an_interface_does_its_work_and_twists_the_axle(body):
    """A torque T(t) about the axle at the left journal's master node of the free wheelset at rest
    (no spin, no contact): the energy it gives the body equals its work ∫ T e_y·(ω + Ψ q̇) dt
    within 1e-4 of the energy, and a real share of it is strain energy (the axle twists between
    that node and the wheels' inertia); on the rigid rotation alone (no shapes) none is."""
    from mbs.floating_frame import FloatingFrame, State
    from mbs.integrator import GeneralizedAlpha, integrate
    from mbs.model import BodyModel, BodyTorque

    rotation = body.interface("journal_left").rotation
    m = body.n_modes

    def torque(t):
        return 2.0e4 * np.sin(2 * np.pi * 150.0 * t)

    shares = {}
    for name, shapes in (("node", rotation), ("rigid", None)):
        frame = FloatingFrame(body)
        model = BodyModel(frame, [BodyTorque(torque, rotation=shapes)])
        s0 = State(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(m), np.zeros(3), np.zeros(3), np.zeros(m))
        times, power, energy, strain = [], [], [], []

        def record(t, s, vdot):
            rate = s.omega[1] + (rotation[1] @ s.qd if shapes is not None else 0.0)
            times.append(t)
            power.append(torque(t) * rate)
            energy.append(model.energy(s))
            strain.append(frame.strain_energy(s))

        integrate(model, s0, 0.01, 5e-6, GeneralizedAlpha(rho_inf=1.0, rtol=1e-12), record=record)
        work = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(times) * (np.array(power[1:]) + np.array(power[:-1])))])
        energy = np.array(energy) - energy[0]
        mismatch = np.abs(energy - work).max() / energy.max()
        shares[name] = max(strain) / energy.max()
        print(f"torque at {name}: energy against work {mismatch:.2e}, largest strain energy "
              f"{shares[name]:.2e} of the energy")
        assert mismatch <= 1e-4
    assert shares["node"] > 1e-3 and shares["rigid"] < 1e-9


def test_linear_model_takes_the_torque_at_an_interface(body, tmp_path):
    """The linear model carries a torque at an interface master node as the full model does: the
    twist between the journals agrees within 1e-3 on a 2 ms run with 10 kN m at the left journal."""
    from mbs import linear_rolling

    twists = {}
    for model in ("full", "linear"):
        sc = dataclasses.replace(scenario(tmp_path, speed=100.0, duration=0.002, track="rigid"), model=model,
                                 traction_torque=1.0e4, torque_at=("journal_left",))
        out = tmp_path / f"{model}.h5"
        run(body, sc, out)
        with h5py.File(out) as f:
            q = f["q"][:]
        difference = body.interface("journal_left").rotation[1] - body.interface("journal_right").rotation[1]
        twists[model] = q @ difference
    print(f"twist between the journals: full {twists['full'].mean():.4e} rad, linear {twists['linear'].mean():.4e} rad")
    assert abs(twists["full"].mean()) > 1e-6
    assert np.abs(twists["linear"] - twists["full"]).max() <= 1e-3 * np.abs(twists["full"]).max()


def test_linear_model_takes_rings_of_different_node_counts(body, tmp_path):
    """Tread rings meshed differently (the right ring with every other node, as a CAD wheelset's
    two treads may come out of the mesher): the linear model runs and follows the full model on
    the same body, 3 ms at 300 km/h on the co-running track, as closely as it does with the rings
    left equal (within a tenth more) and within 5e-3 of the normal force. Measured on a Zen 4
    EPYC: 1.20e-3 with either; on a Zen 3 EPYC (2026-12-22): 2.50e-3 thinned, 2.48e-3 equal. That
    is the linearisation's own difference at this speed, which is why the bound is set by the
    equal rings' run (a fixed 2e-3 held on the first machine only)."""
    ring = body.rings[1]
    thinned = dataclasses.replace(ring, theta=ring.theta[::2], coordinates=ring.coordinates[::2],
                                  shapes=ring.shapes[::2])
    uneven = dataclasses.replace(body, rings=(body.rings[0], thinned))
    assert len(uneven.rings[0].theta) != len(uneven.rings[1].theta)
    gaps = {}
    for name, rings in (("equal", body), ("uneven", uneven)):
        forces = {}
        for model in ("full", "linear"):
            sc = dataclasses.replace(scenario(tmp_path, speed=300.0, duration=0.003), model=model)
            out = tmp_path / f"{name}_{model}.h5"
            run(rings, sc, out)
            with h5py.File(out) as f:
                forces[model] = f["contact/normal_force"][:]
        gaps[name] = np.abs(forces["linear"] - forces["full"]).max() / forces["full"].max()
    print(f"rings of {len(uneven.rings[0].theta)} and {len(uneven.rings[1].theta)} nodes: normal force "
          f"{gaps['uneven']:.2e} of its largest, {gaps['equal']:.2e} with equal rings")
    assert gaps["uneven"] <= 1.1 * gaps["equal"] + 1e-5
    assert gaps["uneven"] <= 5e-3


def test_linear_model_stretch_tables_hold_every_angles_pieces(body, tmp_path):
    """The linear model's tables of the stretches between ring nodes (uneven rings, so the two
    rings' nodes cut the turn apart): at any contact angle, the rows' active pieces are one
    stretch's, found in ascending angle, and the stretch's parts give H = G_a Cᵀ of the rows at
    that angle, G_a = E_aᵀ S⁻¹ E_a formed here from the model's own S (the parts are linear in
    cos ψ, sin ψ and the position in the stretch)."""
    from mbs import linear_rolling
    from mbs.integrator import GeneralizedAlpha
    from mbs.rolling_kernels import piece_rows

    ring = body.rings[1]
    thinned = dataclasses.replace(ring, theta=ring.theta[::2], coordinates=ring.coordinates[::2],
                                  shapes=ring.shapes[::2])
    uneven = dataclasses.replace(body, rings=(body.rings[0], thinned))
    sc = dataclasses.replace(scenario(tmp_path, speed=300.0, duration=1e-4), model="linear")
    wm, state = steady_rolling(build_model(uneven, sc), sc.speed)
    lin = linear_rolling.linearise(wm, state, sc)
    d = lin.data
    ids, tables = d["segment_ids"], d["segment_rows"]
    nz = lin.mass.shape[0] - 6 - lin.m
    counts = [int(c) for c in d["ring_geometry"][:, 2]]
    assert len(ids) == len(np.unique(np.concatenate([d["ring_theta"][i, :c] for i, c in enumerate(counts)])))
    assert len({tuple(row) for row in ids}) == len(ids)
    assert np.all(np.diff(d["segment_start"]) > 0) and np.isclose(d["segment_width"].sum(), 2 * np.pi)
    am, af, beta, gamma = GeneralizedAlpha(rho_inf=sc.rho_inf).coefficients
    h = sc.step
    S = lin.mass + h * gamma * lin.damping + h * h * beta * (1 - af) / (1 - am) * lin.stiffness
    vectors = d["piece_vectors"]
    found, errors = [], []
    thetas = np.sort(np.append(np.random.default_rng(3).uniform(-np.pi, np.pi, 40), [-np.pi, np.pi - 1e-9]))
    for theta in thetas:
        psi = np.pi - theta
        active, C = piece_rows(psi, lin.omega, nz, d["ring_theta"], d["ring_geometry"], d["rail_index"],
                               d["journal_points"])[:2]
        match = [i for i, row in enumerate(ids) if np.array_equal(row, active)]
        assert len(match) == 1
        i = match[0]
        found.append(i)
        E = vectors[:, active]
        expected = (E.T @ np.linalg.solve(S, E)) @ C.T  # H = G_a Cᵀ (a, k)
        tau = ((theta - d["segment_start"][i]) % (2 * np.pi)) / d["segment_width"][i]
        assert -1e-12 <= tau <= 1 + 1e-12
        c, s = np.cos(psi), np.sin(psi)
        H = (np.array([1.0, c, s, tau, c * tau, s * tau]) @ tables[i]).reshape(expected.shape)
        errors.append(np.abs(H - expected).max() / np.abs(expected).max())
    print(f"stretch tables: H within {max(errors):.1e} of G_a C^T over {len(thetas)} angles")
    assert max(errors) <= 1e-10
    inside = (thetas >= d["segment_start"][0]) & (thetas < d["segment_start"][-1])  # (the last wraps past π)
    assert np.all(np.diff(np.array(found)[inside]) >= 0)  # ascending angle, ascending stretch
    assert found[0] == found[-1] == len(ids) - 1  # -π and just below π: the stretch that wraps
