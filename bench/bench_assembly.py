"""Benchmark: assembly of Tet10 K and M at about 1.1 M DOF, wheelflex against scikit-fem, same run.

Each contender runs in its own process on the same mesh file, so the peak memory reported is its
own. Target (foundation issue): at least 8x faster than scikit-fem, peak under 6 GiB.

    python bench/bench_assembly.py [--size 0.0142]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import PEAK_SNIPPET, mesh_path, run_child, wheelset_like_mesh, write_results  # noqa: E402

OURS = PEAK_SNIPPET + """
import json, time
from fe.mesh import read_mesh
from fe.assembly import assemble
from fe.materials import STEEL
mesh = read_mesh({path!r})
t0 = time.perf_counter()
fem = assemble(mesh, STEEL)
M = fem.M  # the DOF-expanded mass (made on first use): what scikit-fem assembles too
t = time.perf_counter() - t0
print(json.dumps({{"seconds": t, "peak_gib": peak_gib(), "n_dofs": mesh.n_dofs, "n_elements": mesh.n_elements,
                  "nnz_K": int(fem.K.nnz), "nnz_M": int(fem.M.nnz), "mass": float(fem.scalar_mass.sum()),
                  "K_frobenius": float((fem.K.data ** 2).sum() ** 0.5)}}))
"""

SKFEM = PEAK_SNIPPET + """
import json, time
import numpy as np
import skfem
from skfem import Basis, BilinearForm, ElementTetP2, ElementVector, MeshTet2, asm
from skfem.helpers import dot
from skfem.models.elasticity import lame_parameters, linear_elasticity
mesh = MeshTet2.load({path!r})
t0 = time.perf_counter()
basis = Basis(mesh, ElementVector(ElementTetP2()))
K = asm(linear_elasticity(*lame_parameters(210e9, 0.3)), basis)

@BilinearForm
def mass(u, v, w):
    return 7850.0 * dot(u, v)

M = asm(mass, basis)
t = time.perf_counter() - t0
print(json.dumps({{"seconds": t, "peak_gib": peak_gib(), "n_dofs": int(K.shape[0]), "nnz_K": int(K.nnz),
                  "mass": float(M.sum() / 3), "K_frobenius": float((K.data ** 2).sum() ** 0.5),
                  "version": skfem.__version__}}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", type=float, default=0.0142, help="element size of the test body, m (0.0142: about 1.1 M DOF)")
    parser.add_argument("--skip-skfem", action="store_true")
    args = parser.parse_args()
    path = wheelset_like_mesh(args.size, mesh_path(args.size))
    ours = run_child(OURS.format(path=str(path)))
    print("wheelflex:", json.dumps(ours))
    theirs = {} if args.skip_skfem else run_child(SKFEM.format(path=str(path)))
    print("scikit-fem:", json.dumps(theirs))
    summary = {"mesh": path.name, "wheelflex": ours, "scikit_fem": theirs}
    if "seconds" in ours and "seconds" in theirs:
        summary["speedup"] = theirs["seconds"] / ours["seconds"]
        summary["same_matrices"] = {
            "mass_rel_diff": abs(ours["mass"] - theirs["mass"]) / theirs["mass"],
            "K_frobenius_rel_diff": abs(ours["K_frobenius"] - theirs["K_frobenius"]) / theirs["K_frobenius"],
        }
        summary["targets"] = {"speedup_at_least_8": summary["speedup"] >= 8, "peak_under_6_gib": ours["peak_gib"] < 6}
    print("written", write_results("assembly", summary))


if __name__ == "__main__":
    main()
