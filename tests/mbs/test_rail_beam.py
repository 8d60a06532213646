"""The rail as a Timoshenko beam on discrete sleepers: its statics against the Winkler beam on a
continuous elastic foundation, its pinned-pinned mode against Timoshenko's frequency equation of
the simply supported span, and a wheelset rolling over it: the contact force varies at the
sleeper-passing frequency V/d and repeats span after span."""

import dataclasses
import math

import h5py
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from mbs.body import load_body
from mbs.contact import TrackParameters
from mbs.rail_beam import RailBeam, RailBeamTrack, pinned_pinned_frequency
from mbs.scenario import read_scenario
from mbs.simulate import build_model, simulate, steady_rolling
from spinning_bodies import wheelset_file
from wheelflex.cli import main


def winkler_deflection(x: np.ndarray, force: float, EI: float, foundation: float) -> np.ndarray:
    """Deflection (m, down) of an infinite Euler-Bernoulli beam on a Winkler foundation of modulus
    k (N/m²) under a point load F at x = 0 (Zimmermann; Hetényi 1946):
    w = F β/(2k) e^(−β|x|) (cos β|x| + sin β|x|), β = (k/(4 EI))^(1/4)."""
    beta = (foundation / (4 * EI)) ** 0.25
    a = beta * np.abs(x)
    return force * beta / (2 * foundation) * np.exp(-a) * (np.cos(a) + np.sin(a))


def test_static_deflection_is_the_winkler_beam_when_the_sleepers_are_dense():
    """Sleepers 0.1 m apart (β d = 0.16), shear made stiff: the beam on discrete supports is the
    Euler-Bernoulli beam on a continuous foundation of the pads and ballast in series spread over
    the spacing; under 70 kN the deflection under the load and the bowl around it within 1 % of
    the load point's deflection."""
    d = 0.1
    beam = RailBeam(sleeper_spacing=d, shear_modulus=8.1e10 * 1e4)
    pads = TrackParameters(pad_stiffness=6.5e8 * d / 0.6, ballast_stiffness=1.2e8 * d / 0.6)
    track = RailBeamTrack(beam, pads, start=-8.0, spans=160, offset=0)
    foundation = 1.0 / (1.0 / pads.pad_stiffness + 1.0 / pads.ballast_stiffness) / d
    EI = beam.young * beam.second_moment
    force = 70e3
    z = track.deflection([(0.05, force)])  # between two sleepers
    x = np.linspace(-3.0, 3.0, 61)
    w = -track.displacement(z, x + 0.05 - track.start)
    reference = winkler_deflection(x, force, EI, foundation)
    assert w[30] == pytest.approx(reference[30], rel=0.01)
    assert np.abs(w - reference).max() < 0.01 * reference[30]
    # the sleepers carry the load: ballast forces sum to it, but for what reaches the beam's
    # pinned ends 8 m away (e^(-βx) = 3e-6 there)
    K = track.n_modes
    assert pads.ballast_stiffness * -z[2 * K:].sum() == pytest.approx(force, rel=2e-5)


def test_uic60_deflection_on_sleepers_against_the_winkler_estimate_and_its_convergence():
    """The default UIC 60 track (0.6 m, pads 650 MN/m, ballast 120 MN/m): discrete sleepers and
    shear make the rail deflect more than the continuous Euler-Bernoulli estimate, more between
    two sleepers than over one. The sine series converges as 1/K under a point load (the shear
    strain jumps there): the error halves from 6 to 12 to 24 modes per span, and the default three
    per span is within 0.7 % over a sleeper and 1.8 % between two of the extrapolated limit."""
    pads = TrackParameters()
    beam = RailBeam()
    foundation = 1.0 / (1.0 / pads.pad_stiffness + 1.0 / pads.ballast_stiffness) / beam.sleeper_spacing
    reference = winkler_deflection(np.zeros(1), 70e3, beam.young * beam.second_moment, foundation)[0]
    deflections = {}
    for per_span in (3, 6, 12, 24):
        track = RailBeamTrack(dataclasses.replace(beam, modes_per_span=per_span), pads, start=-6.0, spans=20, offset=0)
        for where, s in (("sleeper", 0.0), ("mid-span", 0.3)):
            z = track.deflection([(s, 70e3)])
            deflections[per_span, where] = -track.displacement(z, [s - track.start])[0]
    for where, within in (("sleeper", 0.0075), ("mid-span", 0.019)):
        w3, w6, w12, w24 = (deflections[k, where] for k in (3, 6, 12, 24))
        assert 1.6 < (w12 - w6) / (w24 - w12) < 2.6  # first order in 1/K
        limit = 2 * w24 - w12  # Richardson, first order
        assert abs(w3 - limit) < within * limit
        deflections["limit", where] = limit
    on, between = deflections["limit", "sleeper"], deflections["limit", "mid-span"]
    assert 1.0 < on / reference < between / reference < 1.25
    print(f"\nUIC 60 under 70 kN: {on * 1e3:.4f} mm over a sleeper, {between * 1e3:.4f} mm between two, "
          f"Winkler {reference * 1e3:.4f} mm")


def test_pinned_pinned_mode_is_timoshenkos_simply_supported_span():
    """The track's eigenmodes (beam, pads, sleepers, ballast) hold the pinned-pinned mode: every
    span bending between sleepers that stand still, at the frequency of a simply supported
    Timoshenko span of length d (UIC 60 at 0.6 m: 1068 Hz; Euler-Bernoulli would say 1420 Hz)
    from Timoshenko's frequency equation in its textbook form (Han, Benaroya and Wei 1999),
    EI α⁴ − ρA ω² − ρI α² ω² (1 + E/(κG)) + ρ² I ω⁴ / (κG) = 0."""
    beam = RailBeam()
    track = RailBeamTrack(beam, TrackParameters(), start=0.0, spans=12, offset=0)
    E, G, rho, I, A, kappa = beam.young, beam.shear_modulus, beam.density, beam.second_moment, beam.area, beam.shear_factor
    a = math.pi / beam.sleeper_spacing

    def equation(omega):
        return (E * I * a ** 4 - rho * A * omega ** 2 - rho * I * a * a * omega ** 2 * (1 + E / (kappa * G))
                + rho ** 2 * I * omega ** 4 / (kappa * G))

    omega = brentq(equation, 1.0, math.sqrt(E * I * a ** 4 / (rho * A)))  # below Euler-Bernoulli's
    assert omega / (2 * math.pi) == pytest.approx(1068, abs=1)
    assert pinned_pinned_frequency(beam) == pytest.approx(omega / (2 * math.pi), rel=1e-12)
    values, vectors = scipy.linalg.eigh(track.stiffness, np.diag(track.masses))
    freqs = np.sqrt(values) / (2 * math.pi)
    K = track.n_modes
    # the mode that bends the rail between still sleepers: its sleepers' share of the motion is nil
    sleeper_share = np.linalg.norm(vectors[2 * K:], axis=0) / np.linalg.norm(vectors[:K], axis=0)
    near = np.argmin(np.abs(freqs - omega / (2 * math.pi)))
    assert freqs[near] == pytest.approx(omega / (2 * math.pi), rel=1e-9)
    assert sleeper_share[near] < 1e-9
    x = track.sleepers
    assert np.abs(track.displacement(vectors[:, near], x)).max() < 1e-9 * np.abs(vectors[:K, near]).max()


SCENARIO = """
[run]
duration = {duration}
step = 4e-5
output_every = 1
[vehicle]
speed_kmh = {speed}
axle_load_kn = 140
[contact]
creep = "none"
[track]
model = "beam"
modes_per_span = 2
length = {length}
"""


def balanced(body):
    """The coarse mesh's rigid wheelset with its 0.11 mm mass unbalance taken out (its first
    moment zeroed), so that only the sleepers excite the run (the unbalance would add a 2 kN force
    once per revolution)."""
    return dataclasses.replace(body, first_moment=np.zeros(3))


@pytest.mark.slow
@pytest.mark.parametrize("speed", [200.0, 250.0])
def test_a_wheelset_rolling_over_the_sleepers_feels_them_at_v_over_d(tmp_path, speed):
    """A rigid wheelset over the default track at 200 and 250 km/h: static equilibrium on the
    beam (the rail under each wheel sunk by the beam's own deflection under the wheel's load, the
    contacts carrying the axle load), then the contact force swings by kilonewtons as the wheels
    pass the sleepers, the largest peak of its spectrum at the sleeper-passing frequency
    V/d (92.6 and 115.7 Hz) within 2 % (the next is the wheelset bouncing on the track, near
    66 Hz)."""
    V, d = speed / 3.6, 0.6
    spans_run = 8
    path = tmp_path / "beam.toml"
    path.write_text(SCENARIO.format(duration=spans_run * d / V, speed=speed, length=spans_run * d + 6.0))
    sc = read_scenario(path)
    body = balanced(load_body(wheelset_file(), modes=[]))
    wm, state = steady_rolling(build_model(body, sc), V)
    loads = []
    for c in wm.contacts:
        c.evaluate(wm.model, 0.0, state)
        beam = c.rail_beam
        sink = -beam.displacement(state.z[beam.coordinates], [c.last.x - beam.start])[0]
        alone = -beam.displacement(beam.deflection([(c.last.x, c.last.force)]), [c.last.x - beam.start])[0]
        assert sink == pytest.approx(alone, rel=1e-6)
        loads.append(c.last.force)
    # the vertical dampers see a few tens of N of the rolling state's journal velocities, as on a
    # rigid rail (tests/mbs/test_wheelset_run.py)
    assert sum(loads) == pytest.approx(140e3, rel=1e-3)
    out = tmp_path / "beam.h5"
    summary = simulate(body, sc, out)
    assert summary["steps"] == sc.n_steps
    with h5py.File(out) as f:
        t = f["time"][:]
        N = f["contact/normal_force"][:, 0]
        assert f["z"].shape[1] == wm.model.other_masses.size
    settled = t > d / V  # after the first span
    swing = N[settled].max() - N[settled].min()
    assert swing > 2e3
    n = int(settled.sum())
    padded = 16 * n
    spectrum = np.abs(np.fft.rfft((N[settled] - N[settled].mean()) * np.hanning(n), padded))
    freqs = np.fft.rfftfreq(padded, t[1] - t[0])
    peak = freqs[np.argmax(spectrum)]
    assert peak == pytest.approx(V / d, rel=0.02)
    print(f"\n{speed:g} km/h over sleepers 0.6 m apart: contact force {N[settled].min() / 1e3:.2f}-"
          f"{N[settled].max() / 1e3:.2f} kN, spectral peak {peak:.1f} Hz against V/d = {V / d:.1f} Hz")


def test_the_frf_refuses_a_rail_beam(tmp_path, capsys):
    path = tmp_path / "beam.toml"
    path.write_text(SCENARIO.format(duration=0.01, speed=100.0, length=10.0))
    out = tmp_path / "frf.json"
    assert main(["frf", str(wheelset_file()), str(path), "--freqs", "10:100:3", "--json", str(out)]) != 0
    assert "track.model: the FRF linearises about steady rolling on the rigid or co-running track" in capsys.readouterr().err
    assert not out.exists()


FLAT = """
[run]
duration = 0.0045
step = {step}
output_every = 1
[vehicle]
speed_kmh = 100
axle_load_kn = 140
[track]
model = "beam"
modes_per_span = {per_span}
length = 8.0
sleeper_offset = {offset}
[[defect]]
wheel = "tread_ring_right"
type = "flat"
length = 0.05
centre_deg = 170
"""


@pytest.mark.slow
def test_a_flat_impact_on_the_beam_is_stronger_over_a_sleeper_and_has_converged(tmp_path):
    """A 50 mm flat at 100 km/h (rigid wheelset) lands on the rail 84 mm into the run. Over a
    sleeper the peak force (232 kN) exceeds that at mid-span (181 kN) by more than
    10 %, where the rail is softer; over the sleeper it moves by less than 1 % from three to six
    terms per span and by less than 0.2 % when the step is halved."""
    body = load_body(wheelset_file(), modes=[])
    peaks = {}
    for where, offset, per_span, step in (("sleeper", 0.084, 3, 1e-5), ("sleeper", 0.084, 6, 1e-5),
                                          ("sleeper", 0.084, 3, 5e-6), ("mid-span", 0.384, 3, 1e-5)):
        path = tmp_path / "flat.toml"
        path.write_text(FLAT.format(step=step, per_span=per_span, offset=offset))
        summary = simulate(body, read_scenario(path), tmp_path / "flat.h5")
        peaks[where, per_span, step] = summary["peak_force_n"][1]
    over, between = peaks["sleeper", 3, 1e-5], peaks["mid-span", 3, 1e-5]
    assert 150e3 < over < 300e3  # an impact: well above the static 70 kN
    assert peaks["sleeper", 6, 1e-5] == pytest.approx(over, rel=0.01)
    assert peaks["sleeper", 3, 5e-6] == pytest.approx(over, rel=0.002)
    assert over > 1.1 * between
    print(f"\n50 mm flat at 100 km/h on the rail beam: {over / 1e3:.1f} kN over a sleeper (6 terms per span "
          f"{peaks['sleeper', 6, 1e-5] / 1e3:.1f}, half step {peaks['sleeper', 3, 5e-6] / 1e3:.1f}), "
          f"{between / 1e3:.1f} kN at mid-span")
