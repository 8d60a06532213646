"""``wheelflex reduce`` and ``wheelflex check``: a coarse freight wheelset end to end, the JSON of the
check, the body file read back, and one-line errors with nothing written for bad input."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from meshes.spec import preset_path
from formats.body_file import read_body as load_body
from wheelflex.cli import main


@pytest.fixture(scope="module")
def coarse_spec(tmp_path_factory):
    """The freight preset with a coarse mesh (71 k DOF) and 16-node rolling circles."""
    text = Path(preset_path("freight")).read_text()
    text = re.sub(r"(?m)^size = .*$", "size = 0.2", text)
    text = re.sub(r"(?m)^local_factor = .*$", "local_factor = 0.9", text)
    text = re.sub(r"(?m)^ring_nodes = .*$", "ring_nodes = 16", text)
    path = tmp_path_factory.mktemp("spec") / "freight_coarse.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def reduced(coarse_spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("body")
    body, check = out / "freight.h5", out / "check.json"
    code = main(["reduce", "--spec", str(coarse_spec), "--method", "cb", "--modes", "12", "--check-modes", "8",
                 "--damping", "0.02", "-o", str(body), "--json", str(check), "-q"])
    return code, body, check


def test_reduce_writes_a_body_and_the_check_json(reduced):
    code, body, check = reduced
    assert code == 0
    data = json.loads(check.read_text())
    assert set(data) == {"modes", "max_error_pct", "pass"}
    assert len(data["modes"]) == 8 and data["pass"] is True
    assert set(data["modes"][0]) == {"fe_hz", "reduced_hz", "error_pct", "mac", "label"}
    assert data["modes"][0]["label"] == "torsion"
    b = load_body(body)
    assert b.method == "craig-bampton" and b.n_rigid == 6
    assert [i.name for i in b.interfaces] == ["journal_left", "journal_right", "tread_ring_left", "tread_ring_right"]
    shapes = {i.name: i.shapes for i in b.interfaces}
    assert shapes["tread_ring_left"].shape == (3 * 32, b.eigenvalues.size)
    omega = 2 * np.pi * b.frequencies_hz
    assert np.allclose(np.diag(b.modal_damping), 2 * 0.02 * omega)
    assert b.flexibility["torsion_stiffness"] > 0 and b.rotating["gyroscopic"].shape == (b.eigenvalues.size - 6,) * 2
    assert b.stress_modes.shape[0] == b.stress_nodes.size > 0


def test_check_prints_the_table_and_fails_on_a_tight_threshold(reduced, capsys, tmp_path):
    _, body, _ = reduced
    assert main(["check", str(body), "--json", str(tmp_path / "c.json")]) == 0
    out = capsys.readouterr().out
    assert "full FE Hz" in out and "torsion" in out and "pass" in out
    assert main(["check", str(body), "--threshold", "1e-9"]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_tread_harmonics_replace_the_ring_interfaces(coarse_spec, tmp_path, capsys):
    body = tmp_path / "h.h5"
    code = main(["reduce", "--spec", str(coarse_spec), "--modes", "8", "--tread-harmonics", "2", "--no-rotating",
                 "-o", str(body), "-q"])
    assert code == 0
    b = load_body(body)
    assert [i.name for i in b.interfaces] == ["journal_left", "journal_right"]
    assert len(b.load_labels) == 2 * 3 * 5 and b.load_labels[0] == "tread_ring_left radial cos 0"
    assert {r.name: r.shapes for r in b.rings}["tread_ring_right"].shape[0] == 3 * 32
    assert b.rotating is None


@pytest.mark.parametrize("args, message", [
    (["--interface", "x:nowhere:rbe3"], "no group named 'nowhere'"),
    (["--interface", "j:journal_left:rbe3"], "nodes with interface 'journal_left' (groups journal_left and journal_left); interfaces may not overlap"),
    (["--interface", "x:tread_left:rbe9"], "unknown kind 'rbe9'"),
    (["--modes", "0"], "--modes: must be at least 1"),
    (["--rayleigh", "1"], "--rayleigh: expected ALPHA,BETA"),
    (["--tread-harmonics", "9"], "needs more than the ring's 32 nodes"),
    (["--method", "cb", "--no-default-interfaces"], "Craig-Bampton needs at least one interface"),
])
def test_bad_input_is_one_line_and_writes_nothing(coarse_spec, tmp_path, capsys, args, message):
    body = tmp_path / "bad.h5"
    code = main(["reduce", "--spec", str(coarse_spec), "-o", str(body), "-q", "--no-rotating", *args])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1, err
    assert not body.exists() and list(tmp_path.iterdir()) == []


def test_info_prints_the_summary(reduced, capsys):
    _, body, _ = reduced
    assert main(["info", str(body)]) == 0
    out = capsys.readouterr().out
    assert "journal_left: rbe3" in out and "torsion" in out and "check" in out and "kg" in out


def test_check_of_a_broken_or_foreign_file(tmp_path, capsys):
    import h5py

    broken = tmp_path / "broken.h5"
    broken.write_bytes(b"\x89HDF\r\n\x1a\n not really hdf5")
    assert main(["check", str(broken)]) == 2
    assert "not a readable HDF5 file" in capsys.readouterr().err
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["a"] = np.zeros(3)
    assert main(["check", str(foreign)]) == 2
    assert "not a wheelflex flexible-body file" in capsys.readouterr().err
    assert main(["check", str(tmp_path / "absent.h5")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["reduce", "x.msh", "-o", str(tmp_path / "b.npz")]) == 2
    assert "give a name ending in .h5" in capsys.readouterr().err
