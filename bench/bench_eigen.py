"""Benchmark: 60 free-free modes of a Tet10 wheelset-like body at about 0.33 M and 1.1 M DOF.

Contenders, each in its own process on the same mesh (so each peak memory is its own):
- wheelflex (``block``, the default): block shift-invert Lanczos on a single-precision PARDISO
  factor, then Rayleigh-Ritz/Davidson refinement with the true K and M, rigid modes deflated;
- wheelflex in double precision (``block-double``): the same Lanczos on a double factor;
- arpack+pardiso: scipy ``eigsh`` on the same PARDISO factor, one solve per Lanczos vector;
- scipy default: ``eigsh(K, M=M, sigma=...)`` with its own SuperLU factorisation, run only where
  it fits in memory (it exceeded 15 GiB at 0.33 M DOF on this machine);
- issue-reference: not a contender but the machine's speed. The foundation issue gives its figures
  as measured here at 1.1 M DOF, among them "PARDISO factorisation 52 s"
  (`../shared/design/install-and-solver-notes.md`: 52.2 s, PARDISO SPD, mtype 2). This step makes
  that measurement again in the same run: pypardiso with mtype 2 and PARDISO's defaults factorising
  the upper triangle of K - sigma M (sigma = -(2 pi 1 Hz)^2, the mesh's DOF order, double
  precision). Its time over 52.2 s is how much slower the machine runs than when the issue's figures
  were taken, and the results give wheelflex's time scaled by it beside the raw one.
Target (foundation issue): 60 modes at 1.1 M DOF in under 90 s, peak under 12 GiB.

    python bench/bench_eigen.py [--sizes 0.0218,0.0142] [--contenders block,block-double,arpack]
                                [--scipy-default-size 0.035 | --scipy-default-size 0 (skip)]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import PEAK_SNIPPET, mesh_path, run_child, wheelset_like_mesh, write_results  # noqa: E402

N_MODES = 60
#: the foundation issue's "PARDISO factorisation 52 s" at 1.1 M DOF, as the install notes give it
ISSUE_FACTORISATION_S = 52.2

CHILD = PEAK_SNIPPET + """
import json, time
import numpy as np
from fe.mesh import read_mesh
from fe.assembly import assemble
from fe.materials import STEEL
from fe.mass_properties import rigid_body_modes
from fe.solvers import free_modes
mesh = read_mesh({path!r})
fem = assemble(mesh, STEEL)
K, M = fem.K, fem.M  # (M is expanded to DOFs on first use: part of assembly, timed in bench_assembly)
method = {method!r}
t0 = time.perf_counter()
if method == "issue-reference":
    import scipy.sparse as sp
    from pypardiso import PyPardisoSolver
    U = sp.triu((K - (-(2 * np.pi) ** 2) * M).tocsr(), format="csr")
    U.sort_indices()
    solver = PyPardisoSolver(mtype=2)
    t0 = time.perf_counter()  # (the factorisation alone: the issue's figure)
    solver.factorize(U)
    freqs, n_solves, solver, timings = [], None, "pypardiso mtype 2, PARDISO's defaults", {{}}
elif method == "scipy-default":
    import scipy.sparse.linalg as spla
    sigma = -(2 * np.pi) ** 2
    vals, _ = spla.eigsh(K.tocsc(), k={n} + 6, M=M.tocsc(), sigma=sigma)
    freqs = np.sort(np.sqrt(np.abs(vals)) / (2 * np.pi))[6:]
    n_solves = None
    solver = "superlu (scipy default)"
    timings = {{}}
else:
    kw = dict(rigid_modes=rigid_body_modes(mesh.nodes)) if method.startswith("block") else {{}}
    if method == "block-double":
        kw["precision"] = "double"
    # block-threaded-blas: the same solve without wheelflex.threads' hold on OpenBLAS (what
    # bit-identical results with any thread count cost)
    solve = free_modes.__wrapped__ if method == "block-threaded-blas" else free_modes
    modes = solve(K, M, {n}, method=method.split("-")[0], **kw)
    freqs, n_solves, solver, timings = modes.frequencies_hz, modes.n_solves, modes.solver, modes.timings
t = time.perf_counter() - t0
print(json.dumps({{"seconds": t, "peak_gib": peak_gib(), "n_dofs": mesh.n_dofs, "n_solves": n_solves,
                  "solver": solver, "timings_s": timings, "frequencies_hz": [float(f) for f in freqs]}}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", default="0.0218,0.0142", help="element sizes, m (about 0.33 M and 1.1 M DOF)")
    parser.add_argument("--scipy-default-size", type=float, default=0.035, help="size at which scipy's default runs")
    parser.add_argument("--contenders", default="block,block-double,arpack,issue-reference",
                        help="what runs at each size; 'block' (ours, the default solver) always runs first; "
                             "also block-threaded-blas (ours with OpenBLAS on every thread); issue-reference "
                             "is the machine-speed step (see above)")
    parser.add_argument("--name", default="eigen", help="results file bench/results/NAME.json")
    args = parser.parse_args()
    cases = []
    others = [c for c in args.contenders.split(",") if c and c != "block"]
    plan = [(float(s), ["block"] + others) for s in args.sizes.split(",")]
    if args.scipy_default_size > 0:
        plan.append((args.scipy_default_size, ["block", "scipy-default"]))
    for size, methods in plan:
        path = wheelset_like_mesh(size, mesh_path(size))
        row = {"mesh": path.name, "size_m": size}
        for method in methods:
            result = run_child(CHILD.format(path=str(path), method=method, n=N_MODES))
            print(size, method, {k: v for k, v in result.items() if k != "frequencies_hz"}, flush=True)
            row[method] = result
        ours = row["block"]
        for method in methods[1:]:
            other = row[method]
            if method == "issue-reference":
                continue
            if "seconds" in ours and "seconds" in other:
                row[f"speedup_vs_{method}"] = other["seconds"] / ours["seconds"]
                a, b = ours["frequencies_hz"], other["frequencies_hz"]
                row[f"max_rel_freq_diff_vs_{method}"] = max(abs(x / y - 1) for x, y in zip(a, b))
        cases.append(row)
    sized = cases[:-1] if args.scipy_default_size > 0 else cases
    biggest = max(sized, key=lambda c: c["block"].get("n_dofs", 0))
    largest = biggest["block"]
    targets = {"n_dofs": largest.get("n_dofs"), "under_90_s": largest.get("seconds", 1e9) < 90,
               "peak_under_12_gib": largest.get("peak_gib", 1e9) < 12}
    reference = biggest.get("issue-reference", {}).get("seconds")
    if reference and "seconds" in largest:
        # the machine's speed against the issue's own measurement, and our time at that speed
        at_issue_speed = largest["seconds"] * ISSUE_FACTORISATION_S / reference
        targets.update(issue_reference_factorisation_s=ISSUE_FACTORISATION_S, reference_factorisation_s=reference,
                       machine_slower_by=reference / ISSUE_FACTORISATION_S, seconds_at_issue_speed=at_issue_speed,
                       under_90_s_at_issue_speed=at_issue_speed < 90)
    summary = {"n_modes": N_MODES, "cases": cases, "targets_at_largest": targets}
    print("written", write_results(args.name, summary))


if __name__ == "__main__":
    main()
