"""ParaView export: the body's display surface with every elastic vector as point data (VTU).

Open the file in ParaView, colour by a ``mode_...`` array and apply *Warp By Vector* with a
scale factor to animate the mode; the arrays are the mass-normalised shapes (m per unit modal
coordinate), so a factor of 1e-3 to 1e-2 is about right for a wheelset.
"""

from __future__ import annotations

import re
from pathlib import Path

import meshio
import numpy as np

from wheelflex.io import atomic_path

from .body_file import FlexibleBody


def mode_name(k: int, frequency_hz: float, label: str) -> str:
    """Point-data name of elastic vector k (1-based): ``mode_07_226.77Hz_bending_3_xy``."""
    tail = re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_")
    return f"mode_{k:02d}_{frequency_hz:.2f}Hz" + (f"_{tail}" if tail else "")


def export_vtu(body: FlexibleBody, path: str | Path) -> list[str]:
    """Write the display surface and mode shapes to ``path`` (.vtu) atomically; returns the array names."""
    n = body.surface_nodes.size
    shapes = np.asarray(body.surface_shapes, dtype=np.float64).reshape(n, 3, -1)
    data, names = {}, []
    for k, j in enumerate(range(body.n_rigid, body.n_vectors), start=1):
        name = mode_name(k, float(body.frequencies_hz[k - 1]), body.labels[j])
        data[name] = shapes[:, :, j]
        names.append(name)
    data["fe_node_id"] = np.asarray(body.surface_nodes, dtype=np.int64)
    mesh = meshio.Mesh(np.asarray(body.surface_coordinates, dtype=float), [("triangle", np.asarray(body.surface_triangles))],
                       point_data=data)
    with atomic_path(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
    return names
