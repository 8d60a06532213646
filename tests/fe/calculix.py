"""Run CalculiX (ccx) on our meshes: deck writing and output parsing for the cross-check tests."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp


def require_ccx() -> str:
    ccx = shutil.which("ccx")
    if ccx is None:
        if os.environ.get("CI"):
            pytest.fail("ccx (Debian calculix-ccx) is not installed; .ci/run must install it")
        pytest.skip("ccx not installed (apt-get install calculix-ccx)")
    return ccx


def rounded_nodes(nodes: np.ndarray) -> np.ndarray:
    """Coordinates as the deck stores them (ccx fields hold 20 characters: 13 digits)."""
    return np.array([[float(f"{v:.12e}") for v in row] for row in nodes])


def write_deck(path: Path, nodes: np.ndarray, cells: np.ndarray, E: float, nu: float, rho: float, step: str) -> None:
    lines = ["*NODE, NSET=NALL"]
    lines += [f"{i},{x:.12e},{y:.12e},{z:.12e}" for i, (x, y, z) in enumerate(nodes, 1)]
    lines.append("*ELEMENT, TYPE=C3D10, ELSET=EALL")
    for i, c in enumerate(cells + 1, 1):  # our Tet10 order is C3D10's; 16 numbers per line at most
        lines.append(f"{i}," + ",".join(map(str, c[:7])) + ",")
        lines.append(",".join(map(str, c[7:])))
    lines += [
        "*MATERIAL, NAME=M1", "*ELASTIC", f"{E!r}, {nu!r}", "*DENSITY", f"{rho!r}",
        "*SOLID SECTION, ELSET=EALL, MATERIAL=M1", "*STEP", step, "*END STEP",
    ]
    path.write_text("\n".join(lines) + "\n")


def run(ccx: str, folder: Path, job: str) -> None:
    result = subprocess.run([ccx, job], cwd=folder, capture_output=True, text=True, timeout=600)
    if result.returncode != 0 or "*ERROR" in result.stdout:
        raise AssertionError(f"ccx failed:\n{result.stdout[-2000:]}")


def frequencies(ccx: str, folder: Path, nodes, cells, E, nu, rho, n: int) -> np.ndarray:
    """All n eigenfrequencies (Hz) ccx's *FREQUENCY step reports, rigid modes included."""
    write_deck(folder / "freq.inp", nodes, cells, E, nu, rho, f"*FREQUENCY\n{n}")
    run(ccx, folder, "freq")
    text = (folder / "freq.dat").read_text()
    block = text.split("E I G E N V A L U E   O U T P U T")[1].split("P A R T I C I P A T I O N")[0]
    rows = re.findall(r"^\s*(\d+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s*$", block, re.M)
    return np.array([float(r[3]) for r in rows])


def matrices(ccx: str, folder: Path, nodes, cells, E, nu, rho) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """ccx's own K and M (SOLVER=MATRIXSTORAGE), in our node-interleaved DOF order."""
    write_deck(folder / "mats.inp", nodes, cells, E, nu, rho, "*FREQUENCY, SOLVER=MATRIXSTORAGE\n1")
    run(ccx, folder, "mats")
    dof_labels = np.loadtxt(folder / "mats.dof", dtype=str)
    node_dir = np.array([lbl.split(".") for lbl in dof_labels], dtype=np.int64)
    ours = 3 * (node_dir[:, 0] - 1) + (node_dir[:, 1] - 1)
    n = 3 * len(nodes)
    out = []
    for suffix in ("sti", "mas"):
        data = np.loadtxt(folder / f"mats.{suffix}")
        r, c, v = ours[data[:, 0].astype(int) - 1], ours[data[:, 1].astype(int) - 1], data[:, 2]
        upper = sp.coo_matrix((v, (r, c)), shape=(n, n)).tocsr()
        out.append((upper + upper.T - sp.diags(upper.diagonal())).tocsr())
    return out[0], out[1]
