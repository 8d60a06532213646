"""Shared benchmark helpers: a wheelset-like test body, child-process runs with peak memory, results."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "bench" / "cache"
RESULTS = ROOT / "bench" / "results"


def wheelset_like_mesh(size: float, path: Path) -> Path:
    """A wheelset-like solid of revolution about y, meshed with Tet10 of size ``size`` (m).

    Axle D 0.19 m x 2.2 m; each wheel a hub (D 0.26 m, 0.18 m wide), a 30 mm web up to
    D 0.82 m and a rim (D 0.82-0.92 m, 0.135 m wide), roughly the proportions of a 920 mm wheel
    (about 330 kg). A stand-in for the parametric wheelset of the meshes issue: the thin web, not
    a solid disc, is what sets the size of the factor in a sparse direct solve.
    """
    if path.exists():
        return path
    sys.path.insert(0, str(ROOT))
    from meshes.primitives import gmsh_session

    path.parent.mkdir(parents=True, exist_ok=True)
    with gmsh_session("wheelset_like") as gmsh:
        occ = gmsh.model.occ
        parts = [(3, occ.addCylinder(0, -1.1, 0, 0, 2.2, 0, 0.095))]
        for centre in (-0.7175, 0.7175):
            parts.append((3, occ.addCylinder(0, centre - 0.09, 0, 0, 0.18, 0, 0.13)))  # hub
            parts.append((3, occ.addCylinder(0, centre - 0.015, 0, 0, 0.03, 0, 0.41)))  # web
            outer = occ.addCylinder(0, centre - 0.0675, 0, 0, 0.135, 0, 0.46)
            inner = occ.addCylinder(0, centre - 0.0675, 0, 0, 0.135, 0, 0.40)
            rim, _ = occ.cut([(3, outer)], [(3, inner)])
            parts.extend(rim)
        fused, _ = occ.fuse(parts[:1], parts[1:])
        occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [t for _, t in fused], name="wheelset")
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.option.setNumber("Mesh.Algorithm3D", 10)  # HXT: parallel, fast for large meshes
        gmsh.option.setNumber("General.NumThreads", 2)
        gmsh.model.mesh.generate(3)
        tmp = path.with_suffix(".part.msh")
        gmsh.write(str(tmp))
        os.replace(tmp, path)
    return path


def run_child(code: str, timeout: float = 3600) -> dict:
    """Run Python ``code`` in a fresh process (so peak memory is its own); it prints one JSON line
    as its last output, which is returned with the process wall time added."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=ROOT)
    t0 = time.perf_counter()
    out, err = proc.communicate(timeout=timeout)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"error": err.strip().splitlines()[-1] if err.strip() else f"exit {proc.returncode}", "wall_s": wall}
    result = json.loads(out.strip().splitlines()[-1])
    result["process_wall_s"] = wall
    return result


PEAK_SNIPPET = """
import resource as _r
def peak_gib():
    return _r.getrusage(_r.RUSAGE_SELF).ru_maxrss / 1024**2
"""


def _cpu_model() -> str | None:
    """/proc/cpuinfo's model name: this machine has been an Intel Xeon and then an AMD EPYC, and
    figures are only comparable on the same model."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def environment() -> dict:
    info = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "cpu_model": _cpu_model(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    # threadpoolctl (a dependency of wheelflex) sees only loaded libraries: without numpy's and
    # scipy's OpenBLAS loaded first the record was empty
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    info["blas"] = [
        {k: p.get(k) for k in ("internal_api", "version", "num_threads", "architecture")}
        for p in threadpool_info()
    ]
    return info


def mesh_path(size: float) -> Path:
    """Cache path of the test body at one element size (the geometry version is in the name)."""
    return CACHE / f"wheelset_web_{size:g}.msh"


def write_results(name: str, payload: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    target = RESULTS / f"{name}.json"
    tmp = target.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"environment": environment(), **payload}, indent=2) + "\n")
    os.replace(tmp, target)
    return target
