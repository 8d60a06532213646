"""Scenario files: every wrong field is named with its file."""

import pytest

from mbs.scenario import read_scenario
from wheelflex.errors import InputError

RUN = "[run]\nduration = 0.1\nstep = 1e-5\n"
BASE = RUN + "[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\n"


@pytest.mark.parametrize("text, message", [
    ("[run]\nduration = 0.1\nstep = 1e-5\n[vehicle]\nspeed_kmh = 300\naxle_load_kn = 140\n[track]\nmodel = 'soft'\n",
     "s.toml: track.model: must be \"rigid\", \"co-running\" or \"beam\""),
    (BASE + "[track]\nmodel = 'co-running'\nsleeper_spacing = 0.6\n",
     "s.toml: track.sleeper_spacing: is a rail beam's (model = \"beam\"), not the co-running track's"),
    (BASE + "[track]\nmodel = 'beam'\nrail_mass = 60\n", "s.toml: track.rail_mass: is the co-running track's"),
    (BASE + "[track]\nmodel = 'beam'\nlength = 5\n", "s.toml: track.length: must be at least the run's 2.77778 m"),
    (BASE + "[track]\nmodel = 'beam'\nmodes_per_span = 0\n", "s.toml: track.modes_per_span: must be a positive integer"),
    (BASE + "[track]\nmodel = 'beam'\nrail_area = -1\n", "s.toml: track.rail_area: must be positive"),
    (BASE + "[track]\nmodel = 'beam'\nsleeper_offset = 0.6\n", "s.toml: track.sleeper_offset: must be below the sleeper spacing"),
    (BASE + "[track]\nmodel = 'beam'\n[curve]\nradius = 600\n", "s.toml: track.model: the rail beam lies on straight track"),
    (RUN + "model = 'linear'\n[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\n[track]\nmodel = 'beam'\n",
     "s.toml: track.model: the linear model has a rigid rail or the co-running track"),
    ("[run]\nduration = 0.1\nstep = 0.01\n[vehicle]\nspeed_kmh = 300\naxle_load_kn = 140\n",
     "s.toml: run.step: 0.01 s cannot resolve a wheel-rail contact"),
    ("[run]\nduration = 0.1\nstep = 1e-5\n[vehicle]\nspeed_kmh = 300\n", "s.toml: vehicle.axle_load_kn: missing"),
    ("[run]\nduration = 0.1\nstep = 1e-5\nstpe = 3\n[vehicle]\nspeed_kmh = 300\naxle_load_kn = 140\n",
     "s.toml: run.stpe: unknown field"),
    ("[run]\nduration = 0.1\nstep = 1e-5\n[vehicle]\nspeed_kmh = -3\naxle_load_kn = 140\n",
     "s.toml: vehicle.speed_kmh: must be positive"),
    ("[run]\nduration = 0.1\nstep = 1e-5\n[vehicle]\nspeed_kmh = 300\naxle_load_kn = 140\n[[defect]]\nwheel = 'x'\n"
     "type = 'crack'\n", "s.toml: defect[0].type: must be \"flat\" or \"polygon\""),
    ("[run\n", "s.toml: not valid TOML"),
    (BASE + "[fatigue]\nbelow_limit = 'goodman'\n", "s.toml: fatigue.below_limit: must be \"none\" or \"haibach\""),
    (BASE + "[fatigue]\nslope = -3\n", "s.toml: fatigue.slope: must be positive"),
    (BASE + "[contact]\ncreep = 'fastsim'\n", "s.toml: contact.creep: must be \"kalker\" or \"none\""),
    (BASE + "[contact]\npoisson = 0.7\n", "s.toml: contact.poisson: must be in [0, 0.5]"),
    (BASE + "[contact]\nfriction = 0\n", "s.toml: contact.friction: must be positive"),
    (BASE + "[contact]\nwheel_profile_radius = 0.2\n", "s.toml: contact.wheel_profile_radius: a hollow tread"),
    (BASE + "[contact]\nhertz = 'elipse'\n", "s.toml: contact.hertz: must be a number"),
    (RUN + "[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\ntraction_torque_knm = 'high'\n", "s.toml: vehicle.traction_torque_knm: must be a number"),
    (BASE + "[contact]\ncreep = 'none'\n[suspension]\nstiffness = [0, 1e6, 1e6]\n",
     "s.toml: suspension.stiffness: must be positive along z, and along x and y without creep forces"),
    (RUN + "model = 'fast'\n[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\n", "s.toml: run.model: must be \"full\" or \"linear\""),
    (RUN + "model = 'linear'\nstep_control = true\n[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\n",
     "s.toml: run.step_control: the linear model runs at a fixed step"),
    (BASE + "torque_at = [3]\n", "s.toml: vehicle.torque_at: must be a list of interface names"),
])
def test_bad_scenarios_are_named(tmp_path, text, message):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_scenario(path)
    assert message in str(err.value)




def test_creep_fields_are_read(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(RUN + "[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\ntraction_torque_knm = 7.5\n"
                    "[contact]\nhertz = 'ellipse'\nfriction = 0.25\nrail_head_radius = 0.5\n"
                    "wheel_profile_radius = 0.8\n[suspension]\nstiffness = [0, 0, 1e6]\n")
    sc = read_scenario(path)
    assert (sc.creep, sc.friction, sc.rail_head_radius, sc.wheel_profile_radius, sc.hertz, sc.traction_torque) == \
        (True, 0.25, 0.5, 0.8, "ellipse", 7.5e3)
    assert sc.fatigue == (240e6, 1e7, 10.0, "none")


def test_the_model_is_read(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(RUN + "model = 'linear'\n[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\n")
    assert read_scenario(path).model == "linear"
    path.write_text(BASE)
    assert read_scenario(path).model == "full"
