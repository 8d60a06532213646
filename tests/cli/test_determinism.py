"""Determinism: the same inputs give identical numeric datasets, bit for bit, in the body file
(``wheelflex reduce``) and in the results file (``wheelflex simulate``), on repeated runs and with
one or two threads (BLAS, MKL/PARDISO, OpenMP and numba all limited through their variables).
Each run is a separate process, as a user would start it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "mbs"))

BAR = Path(__file__).resolve().parents[1] / "bad_inputs" / "files" / "bar.msh"
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def _run(argv: list[str], folder: Path, threads: int) -> None:
    env = dict(os.environ, **{v: str(threads) for v in THREAD_VARIABLES})
    subprocess.run([sys.executable, "-m", "wheelflex.cli", *argv], cwd=folder, env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return {k: np.asarray(v) for k, v in out.items() if np.asarray(v).dtype.kind in "fiuc"}


def _assert_identical(a: Path, b: Path) -> int:
    da, db = _datasets(a), _datasets(b)
    assert da.keys() == db.keys()
    differ = [k for k in da if da[k].shape != db[k].shape or da[k].tobytes() != db[k].tobytes()]
    assert not differ, f"{b.name} differs from {a.name} in {differ}"
    return len(da)


def test_reduction_is_bit_identical_over_runs_and_threads(tmp_path):
    shutil.copy(BAR, tmp_path / "bar.msh")
    argv = ["reduce", "bar.msh", "--order", "2", "--no-default-interfaces", "--interface", "end:end_left:rbe3",
            "--modes", "8", "-q"]
    for name, threads in (("one.h5", 1), ("again.h5", 1), ("two.h5", 2)):
        _run(argv + ["-o", name], tmp_path, threads)
    n = _assert_identical(tmp_path / "one.h5", tmp_path / "again.h5")
    assert _assert_identical(tmp_path / "one.h5", tmp_path / "two.h5") == n > 30


@pytest.mark.slow
def test_wheelset_reduction_is_bit_identical_with_one_or_two_threads(tmp_path):
    """A body of revolution (degenerate mode pairs) at 102 k DOF: the last digits of threaded
    OpenBLAS sums and of PARDISO's solves of some block widths once rotated the pairs and
    changed 29 of 56 datasets; see wheelflex.threads."""
    from meshes.spec import SPEC_DIR

    spec = (SPEC_DIR / "standard.toml").read_text()
    for old, new in (("size = 0.04", "size = 0.25"), ("local_factor = 0.5", "local_factor = 0.6"),
                     ("ring_nodes = 120", "ring_nodes = 24")):
        assert old in spec
        spec = spec.replace(old, new)
    (tmp_path / "small.toml").write_text(spec)
    _run(["mesh", "small.toml", "--max-mass-error", "0.01", "-o", "small.msh", "-q"], tmp_path, 2)
    argv = ["reduce", "small.msh", "--tread-harmonics", "2", "--modes", "20", "--check-modes", "0", "-q"]
    for name, threads in (("one.h5", 1), ("two.h5", 2)):
        _run(argv + ["-o", name], tmp_path, threads)
    assert _assert_identical(tmp_path / "one.h5", tmp_path / "two.h5") > 50


def test_pardiso_solves_are_the_same_bits_with_one_or_two_threads():
    """Blocks of 1 to 17 right-hand sides, double and single precision (widths that are not a
    multiple of 8 are padded, see REPRODUCIBLE_RHS_MULTIPLE; unpadded, an AMD EPYC differed at 2,
    4-7, 9-14 and 17)."""
    pytest.importorskip("pypardiso")
    from threadpoolctl import threadpool_limits

    from fe.assembly import assemble
    from fe.materials import STEEL
    from fe.mesh import elevate_order, read_mesh
    from fe.solvers.linear import PardisoFactorization

    fem = assemble(elevate_order(read_mesh(BAR)), STEEL)
    A = (fem.K + 1e3 * fem.M).tocsr()
    B = np.random.default_rng(3).standard_normal((A.shape[0], 17))
    PardisoFactorization(A).free()  # load MKL first: threadpoolctl limits only what is loaded
    for precision, dtype in (("double", np.float64), ("single", np.float32)):
        results = {}
        for threads in (1, 2):
            with threadpool_limits(threads, user_api="blas"):  # MKL's threads, which PARDISO uses
                factor = PardisoFactorization(A, precision=precision)
                results[threads] = [factor.solve(B[:, :k].astype(dtype)) for k in range(1, 18)]
                factor.free()
        differ = [k + 1 for k, (a, b) in enumerate(zip(results[1], results[2])) if a.tobytes() != b.tobytes()]
        assert not differ, f"{precision} PARDISO solves of {differ} right-hand sides differ between 1 and 2 threads"


def test_openblas_is_held_to_one_thread_in_the_solvers_and_commands(monkeypatch):
    from types import SimpleNamespace

    import wheelflex.cli as cli
    from fe.solvers import free_modes
    from reduction.craig_bampton import craig_bampton
    from reduction.pipeline import reduce_model
    from wheelflex.threads import _openblas

    def openblas_threads() -> list[int]:
        return [i["num_threads"] for i in _openblas().info()]

    before = openblas_threads()
    assert before, "threadpoolctl finds no OpenBLAS"
    assert all(hasattr(f, "__wrapped__") for f in (free_modes, craig_bampton, reduce_model))  # the hold's decorator
    seen = []
    command = SimpleNamespace(run=lambda args: seen.append(openblas_threads()) or 0)
    monkeypatch.setattr(cli, "build_parser", lambda: SimpleNamespace(parse_args=lambda argv: command))
    assert cli.main([]) == 0
    assert seen == [[1] * len(before)]
    assert openblas_threads() == before


def test_the_basis_follows_the_sign_rule():
    """The orthogonalised basis (what every body file stores) has each vector's largest-magnitude
    entry positive, and flipping the input vectors does not change it."""
    from fe.assembly import assemble
    from fe.mass_properties import mass_properties, rigid_body_modes
    from fe.materials import STEEL
    from fe.mesh import elevate_order, read_mesh
    from reduction.basis import orthogonalise

    mesh = elevate_order(read_mesh(BAR))
    fem = assemble(mesh, STEEL)
    rng = np.random.default_rng(7)
    R = rigid_body_modes(mesh.nodes, mass_properties(mesh, STEEL).centre_of_mass)
    Phi = np.hstack([R, rng.standard_normal((mesh.n_dofs, 10))])
    first = orthogonalise(Phi, fem.K, fem.M, "test", expected_rigid=6).vectors
    idx = np.argmax(np.abs(first), axis=0)
    assert np.all(first[idx, np.arange(first.shape[1])] > 0)
    flipped = orthogonalise(Phi * np.where(rng.random(16) < 0.5, -1.0, 1.0), fem.K, fem.M, "test", expected_rigid=6)
    elastic = slice(6, None)  # the rigid split is the eigen solve's; the elastic vectors are unique
    assert np.allclose(flipped.vectors[:, elastic], first[:, elastic], atol=1e-8 * np.abs(first).max())


@pytest.mark.slow
def test_simulation_is_bit_identical_over_runs_and_threads(tmp_path):
    from spinning_bodies import wheelset_file

    (tmp_path / "flat.toml").write_text(
        "[run]\nduration = 0.01\nstep = 5e-5\noutput_every = 1\n[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\n"
        "[track]\nmodel = \"co-running\"\n[[defect]]\nwheel = \"tread_ring_right\"\ntype = \"flat\"\nlength = 0.04\n"
        "centre_deg = 5\n")
    body = str(wheelset_file())
    for name, threads in (("one.h5", 1), ("again.h5", 1), ("two.h5", 2)):
        _run(["simulate", body, "flat.toml", "-o", name, "-q"], tmp_path, threads)
    n = _assert_identical(tmp_path / "one.h5", tmp_path / "again.h5")
    assert _assert_identical(tmp_path / "one.h5", tmp_path / "two.h5") == n >= 10
