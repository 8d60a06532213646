"""Bodies for the solver tests: the reference cylinder (L = 2 m, D = 0.2 m) turned so that its axis
is the wheelset's spin axis y, and the coarse wheelset, each reduced once per test run and written
as a body file that the pytest-xdist workers share."""

from __future__ import annotations

import dataclasses
import functools
import os
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np
from filelock import FileLock

from conftest import coarse_wheelset, reference_cylinder
from fe.assembly import assemble
from fe.materials import STEEL
from formats.body_file import write_body
from reduction.pipeline import ReductionOptions, reduce_model

#: z → y: a proper rotation (x, y, z) → (x, z, −y), then centred on the origin
Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def shared_file(name: str, build: Callable[[Path], None]) -> Path:
    """The file ``name``, made by ``build(path)`` once per test run: under pytest-xdist the workers
    share one folder of the run (its ``PYTEST_XDIST_TESTRUNUID``) and a file lock, so the first
    worker to ask builds it and the other waits for it and reads it (the coarse wheelset's body
    is a minute of meshing and reduction); in one process, a fresh folder."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if run is None:
        path = Path(tempfile.mkdtemp(prefix="wheelflex-mbs-")) / name
        build(path)
        return path
    folder = Path(tempfile.gettempdir()) / f"wheelflex-tests-{run}"
    folder.mkdir(exist_ok=True)
    path = folder / name
    with FileLock(str(path) + ".lock"):
        if not path.exists():  # (write_body renames a complete file into place)
            build(path)
    return path


@functools.cache
def cylinder_along_y_file(size: float = 0.06, n_modes: int = 10) -> Path:
    """Body file of the free cylinder along y: free-free modes plus the attachment modes of an
    RBE3 on one end face (the spin terms, invariants and geometric stiffness included)."""
    def build(path: Path) -> None:
        mesh = reference_cylinder(size)
        nodes = mesh.nodes @ Z_TO_Y.T - np.array([0.0, 1.0, 0.0])
        mesh = dataclasses.replace(mesh, nodes=nodes)
        fem = assemble(mesh, STEEL)
        options = ReductionOptions(method="irm", n_modes=n_modes, interfaces=("end:end_top:rbe3",),
                                   default_interfaces=False)
        write_body(reduce_model(fem, STEEL, options), path, fem.mesh.nodes)

    return shared_file(f"cylinder_y_{size:g}_{n_modes}.h5", build)


@functools.cache
def wheelset_file(n_modes: int = 20, tread_harmonics: int = 2) -> Path:
    """Body file of the coarse `standard` wheelset: free-free modes, the journals' RBE3
    attachment modes and the tread-harmonic attachment modes up to n = 2."""
    def build(path: Path) -> None:
        built, fem = coarse_wheelset()
        options = ReductionOptions(method="irm", n_modes=n_modes, tread_harmonics=tread_harmonics, check_modes=0)
        write_body(reduce_model(fem, built.materials, options), path, fem.mesh.nodes)

    return shared_file(f"wheelset_{n_modes}_{tread_harmonics}.h5", build)
