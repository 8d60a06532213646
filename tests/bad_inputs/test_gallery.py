"""The bad-input gallery (``gallery.toml``): every case runs the ``wheelflex`` command as a user
would, in a folder of its own, and must print exactly its one-line error on stderr, exit with its
status, and leave every file in the folder as it was (nothing created, nothing changed).

Each case's input files come from ``files/``; cases on flexible-body files start from a body the
test suite builds (``body = "wheelset"`` or ``"cylinder"``) and damage it as ``damage`` says (the
functions in ``DAMAGE`` below), or have files made by those functions (``make``); ``previous`` names outputs of an earlier run that must survive.
In ``error``, ``{*}`` stands for text that depends on rounding (the frequencies of rigid modes).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
FILES = HERE / "files"
GALLERY = tomllib.loads((HERE / "gallery.toml").read_text())["case"]
sys.path.insert(0, str(HERE.parent / "mbs"))  # the shared body files of the solver tests


def _body_path(kind: str) -> Path:
    import spinning_bodies

    if kind == "wheelset":
        return spinning_bodies.wheelset_file()
    if kind == "cylinder":
        return spinning_bodies.cylinder_along_y_file()
    raise ValueError(kind)


# --- ways to damage a body file (h5py on a copy) -------------------------------------------------


def _truncated(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _newer_major_version(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        f.attrs["version"] = "2.0.0"


def _not_a_body(path: Path) -> None:
    with h5py.File(path, "w") as f:
        f["displacement"] = np.zeros(3)


def _nan_eigenvalue(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        f["modes/eigenvalues"][8] = np.nan


def _stress_modes_missing(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        del f["stress/modes"]


def _external_link(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        del f["inertia/mass"]
        f["inertia/mass"] = h5py.ExternalLink("/etc/other.h5", "/mass")


def _claims_terabytes(path: Path) -> None:
    # a chunked dataset never written: 8 TB of fill value behind a few bytes of metadata, where
    # any length is allowed (the node count sets the shapes of what follows)
    with h5py.File(path, "r+") as f:
        del f["surface/nodes"]
        f.create_dataset("surface/nodes", shape=(10**12,), dtype="i8", chunks=(2**20,))


def _interface_shapes_wrong_shape(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        name = next(iter(f["interfaces"]))
        data = f[f"interfaces/{name}/shapes"][()]
        del f[f"interfaces/{name}/shapes"]
        f[f"interfaces/{name}/shapes"] = data[:, :-1]


def _modal_mass_indefinite(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        f["modes/modal_mass"][0, 0] = -1.0


def _incomplete_run(path: Path) -> None:
    """A results file as a run stopped midway leaves it (written by h5py here)."""
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "wheelflex-result"
        f.attrs["complete"] = False
        f.attrs["stopped"] = "KeyboardInterrupt"
        f["time"] = np.linspace(0.0, 1e-3, 5)


DAMAGE = {f.__name__.lstrip("_"): f for f in (
    _truncated, _newer_major_version, _not_a_body, _nan_eigenvalue, _stress_modes_missing, _external_link,
    _claims_terabytes, _interface_shapes_wrong_shape, _modal_mass_indefinite, _incomplete_run)}


# --- the test ------------------------------------------------------------------------------------


def _snapshot(folder: Path) -> dict[str, str]:
    """Every file under the folder (hidden ones too: temporary files) with its SHA-256."""
    out = {}
    for root, _, names in os.walk(folder):
        for name in names:
            p = Path(root) / name
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _matches(expected: str, actual: str) -> bool:
    pattern = ".*?".join(re.escape(part) for part in expected.split("{*}"))
    return re.fullmatch(pattern, actual) is not None


def _prepare(case: dict, folder: Path) -> None:
    for name in case.get("files", []):
        shutil.copy(FILES / name, folder / name)
    if "body" in case:
        target = folder / case.get("body_name", "body.h5")
        shutil.copy(_body_path(case["body"]), target)
        if "damage" in case:
            DAMAGE[case["damage"]](target)
    for name, how in case.get("make", {}).items():
        DAMAGE[how](folder / name)
    for name in case.get("previous", []):
        (folder / name).write_bytes(b"the result of an earlier run, which must survive\n")


@pytest.mark.parametrize("case", GALLERY, ids=[c["id"] for c in GALLERY])
def test_bad_input(case, tmp_path, monkeypatch, capsys):
    from wheelflex.cli import main

    _prepare(case, tmp_path)
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    try:
        code = main(case["argv"])
    except SystemExit as exc:  # argparse
        code = exc.code
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and _matches(case["error"], lines[0]), f"stderr was:\n{captured.err}"
    assert code == case.get("exit", 2)
    assert _snapshot(tmp_path) == before, "files were created or changed"


def test_the_gallery_covers_what_the_issue_lists():
    """At least 30 cases, among them each kind of fault named in issue 8, and every file used."""
    ids = {c["id"] for c in GALLERY}
    assert len(GALLERY) == len(ids) >= 30
    for needed in ("mesh-in-millimetres", "inverted-element", "zero-volume-element", "disconnected-parts",
                   "empty-interface-group", "eigen-solve-does-not-converge", "step-too-large-for-contact",
                   "body-from-newer-major-version", "broken-cad-file", "corrupt-body-file"):
        assert needed in ids, needed
    used = {name for c in GALLERY for name in c.get("files", [])}
    assert used == {p.name for p in FILES.iterdir()}
    assert set(DAMAGE) == {c["damage"] for c in GALLERY if "damage" in c} | {
        how for c in GALLERY for how in c.get("make", {}).values()}
