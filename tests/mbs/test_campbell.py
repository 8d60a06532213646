"""Campbell diagrams: spin terms from the invariants equal the reduction's, a slender shaft's
bending pairs split by about ±Ω in the body frame and barely move in the fixed frame (gyroscopic
stiffening of the forward whirl only), modes are tracked, and the command writes JSON and a plot."""

import json

import numpy as np
import pytest

from formats.body_file import read_body
from mbs.body import load_body
from mbs.campbell import campbell, nodal_diameter, spin_terms
from spinning_bodies import cylinder_along_y_file
from wheelflex.cli import main


@pytest.fixture(scope="module")
def body():
    return load_body(cylinder_along_y_file())


def test_spin_terms_from_invariants_equal_the_reductions(body):
    """G, C and L from the invariants (∫ρ φᵢ×φⱼ, ∫ρ φᵢ·φⱼ, S) against /rotating, which the reduction
    projected from the full mass matrix's operators."""
    rot = read_body(cylinder_along_y_file()).rotating
    G, C, L = spin_terms(body)
    for mine, theirs in ((G, rot["gyroscopic"]), (C, rot["softening"]), (L, rot["centrifugal_load"])):
        assert np.abs(mine - theirs).max() <= 1e-9 * np.abs(theirs).max()


def test_slender_shaft_bending_pairs_split_by_the_spin(body):
    speeds = np.linspace(0.0, 300.0, 13)
    d = campbell(body, speeds)
    spin_hz = speeds / (2 * np.pi)
    bending = [k for k in range(body.n_modes) if d.nodal_diameters[k] == 1 and d.body_hz[0, k] < 700]
    assert len(bending) == 4
    for k in bending:
        assert d.whirl[k] in ("forward", "backward")
        f0 = d.body_hz[0, k]
        sign = -1 if d.whirl[k] == "forward" else 1
        # body frame: the forward wave slows by about Ω/2π, the backward one speeds up
        assert np.allclose(d.body_hz[:, k], f0 + sign * spin_hz, rtol=0, atol=0.1 * spin_hz.max())
        # fixed frame: within 2 % of the non-spinning value; forward whirl stiffens, backward softens
        assert np.all(np.abs(d.inertial_hz[:, k] / f0 - 1) < 0.02)
        assert (d.inertial_hz[-1, k] - f0) * (1 if d.whirl[k] == "forward" else -1) > 0
    # n = 0 modes see no shift between the frames
    for k in range(body.n_modes):
        if d.nodal_diameters[k] == 0:
            assert np.allclose(d.inertial_hz[:, k], d.body_hz[:, k])
    # tracked curves are smooth: no jumps between neighbouring speeds beyond the spin step
    assert np.all(np.abs(np.diff(d.body_hz, axis=0)) <= 1.2 * np.diff(spin_hz)[0] + 1e-9)
    assert np.all(d.mac_min > 0.45)


def test_nodal_diameter_from_labels():
    assert nodal_diameter("wheel nodal diameter 3") == 3
    assert nodal_diameter("bending 2 (yz)") == 1 and nodal_diameter("disc swing") == 1
    assert nodal_diameter("umbrella") == 0 and nodal_diameter("gear torsion") == 0
    assert nodal_diameter("rigid") is None


def test_campbell_command_writes_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "c.json", tmp_path / "c.png"
    assert main(["campbell", str(cylinder_along_y_file()), "--speeds", "0:250:6", "--modes", "0-4",
                 "--json", str(out), "--plot", str(png)]) == 0
    data = json.loads(out.read_text())
    assert data["frame"] == "inertial" and len(data["speeds_rad_s"]) == 6
    assert len(data["modes"]) == 5
    assert {m["whirl"] for m in data["modes"]} == {"forward", "backward", "none"}
    assert all(len(m["frequencies_hz"]) == 6 for m in data["modes"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "torsion" in capsys.readouterr().out


@pytest.mark.parametrize("speeds, message", [("3:1:4", "--speeds: expected A:B:N"), ("0,2,1", "--speeds: speeds must be ascending"),
                                             ("x", "--speeds: expected A:B:N")])
def test_campbell_command_rejects_bad_speeds(tmp_path, capsys, speeds, message):
    out = tmp_path / "c.json"
    assert main(["campbell", str(cylinder_along_y_file()), "--speeds", speeds, "--json", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
