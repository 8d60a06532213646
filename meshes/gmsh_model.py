"""What the parametric and the CAD paths share once a gmsh model holds the volumes: looking at
entities (sample points, which volumes a surface bounds), mesh sizing, meshing with quality control,
and turning the result into a :class:`fe.mesh.Mesh`.
"""

from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from fe.mesh import Mesh, read_mesh
from fe.progress import step
from wheelflex.errors import InputError, signals_deferred

@contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence what OCC's STEP and IGES translators print straight to stdout (file descriptor 1)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


#: gmsh element type numbers of the 4- and 10-node tetrahedra
TET_TYPES = {1: 4, 2: 11}


def entity_points(gmsh, dim: int, tag: int, n: int = 7) -> np.ndarray:
    """Points on an entity, shape (k, 3): its mesh nodes (with those of its boundary), plus, for
    a CAD entity, a sample of its parametrisation kept where it lies on the entity (a trimmed
    face's parameter box reaches outside the face). Boundary nodes alone cannot tell a disc from
    the cylinder around it: both hold the circle between them."""
    nodes = gmsh.model.mesh.getNodes(dim, tag, includeBoundary=True, returnParametricCoord=False)[1]
    points = [np.asarray(nodes).reshape(-1, 3)]
    if gmsh.model.getType(dim, tag) != "Discrete":
        lo, hi = gmsh.model.getParametrizationBounds(dim, tag)
        s = (np.arange(n) + 0.5) / n
        if dim == 1:
            params = lo[0] + s * (hi[0] - lo[0])
        else:
            u, v = np.meshgrid(lo[0] + s * (hi[0] - lo[0]), lo[1] + s * (hi[1] - lo[1]))
            params = np.column_stack([u.ravel(), v.ravel()]).ravel()
        xyz = np.asarray(gmsh.model.getValue(dim, tag, params)).reshape(-1, 3)
        inside = [bool(gmsh.model.isInside(dim, tag, list(p), parametric=True))
                  for p in np.asarray(params).reshape(len(xyz), -1)]
        points.append(xyz[inside])
    return np.vstack(points)


def bounding_volumes(gmsh, surface: int) -> list[int]:
    """Volumes a surface bounds (one on the outside, two on an interface between parts)."""
    up, _ = gmsh.model.getAdjacencies(2, surface)
    return [int(v) for v in up]


@dataclass(frozen=True)
class QualityReport:
    """Scaled-Jacobian quality (gmsh minSICN, 1 = ideal, <= 0 inverted) of the tetrahedra."""

    minimum: float
    percentiles: dict[str, float]
    histogram: dict[str, int]
    elements_by_part: dict[str, int]
    worst: list[tuple[int, float, tuple[float, float, float]]]  # (gmsh element tag, SICN, centroid)
    straightened: int = 0  # Tet10 elements left straight-sided because curving inverted them

    def to_json(self) -> dict:
        return {
            "min_sicn": self.minimum, "percentiles": self.percentiles, "histogram": self.histogram,
            "elements_by_part": self.elements_by_part,
            "worst": [{"element": t, "sicn": q, "centroid": list(c)} for t, q, c in self.worst],
            "straightened_elements": self.straightened,
        }


def mesh_volumes(
    gmsh,
    size: float,
    order: int,
    volume_names: dict[int, str],
    min_quality: float,
    source: str,
    quality_field: str,
    size_at: Callable[[float, float, float], float] | None = None,
    progress: bool = False,
    after_curves: Callable[[], None] | None = None,
    elements_per_circle: int = 0,
) -> QualityReport:
    """Mesh the model's volumes with tetrahedra and check their quality.

    Parameters
    ----------
    size
        Largest element size, m.
    order
        1 or 2; second-order nodes are placed on the true curved geometry.
    volume_names
        gmsh volume tag -> part name, for the element count by part.
    min_quality
        Smallest accepted minSICN; a worse mesh raises :class:`InputError` naming the worst
        elements, reported against ``source`` and ``quality_field``.
    size_at
        Optional local size (m) at a point (x, y, z); the smaller of it and ``size`` is used.
    after_curves
        Called once the curves are meshed, before the surfaces: faces can then be told apart by
        the nodes on their boundary (see :func:`entity_points`) and physical groups added.
    elements_per_circle
        Size curved faces and edges from their curvature (this many elements per full turn);
        0 leaves the size to ``size`` and ``size_at`` alone.
    """
    opt = gmsh.option.setNumber
    opt("Mesh.MeshSizeMax", size)
    opt("Mesh.MeshSizeMin", 0.0)
    opt("Mesh.MeshSizeFromCurvature", elements_per_circle)
    opt("Mesh.MeshSizeExtendFromBoundary", 1)
    opt("Mesh.MeshSizeFromPoints", 0)
    opt("Mesh.Algorithm", 6)  # Frontal-Delaunay surfaces
    opt("Mesh.Algorithm3D", 1)  # Delaunay volumes
    opt("Mesh.Optimize", 1)
    opt("Mesh.ElementOrder", 1)
    if size_at is not None:
        gmsh.model.mesh.setSizeCallback(lambda dim, tag, x, y, z, lc: min(lc, size_at(x, y, z)))
    # gmsh calls back into Python (the size callback) through ctypes, which would drop a stop
    # signal's exception: a stop during a gmsh call is acted on when the call returns
    with signals_deferred():
        gmsh.model.mesh.generate(1)
    if after_curves is not None:
        after_curves()
    with step("meshing surfaces", progress), signals_deferred():
        gmsh.model.mesh.generate(2)
    with step("meshing volumes", progress), signals_deferred():
        gmsh.model.mesh.generate(3)
        # slivers (a near-zero volume under a fair shape) are harmless straight but invert once
        # curved onto the geometry: improve the linear mesh first
        gmsh.model.mesh.optimize("Netgen")
    if order == 2:
        with step("second-order nodes on the geometry", progress):
            opt("Mesh.SecondOrderLinear", 0)
            # Curving faces onto the geometry can invert the elements behind them. gmsh's
            # high-order optimiser can untangle them but takes minutes on a wheelset and, when it
            # fails, aborts the process from C++; instead, the worst elements are made
            # straight-sided (mid-edge nodes back on the chords), which is always valid for a
            # valid linear tetrahedron and changes the geometry only by the chord height there.
            with signals_deferred():
                gmsh.model.mesh.setOrder(2)
            straightened = straighten_bad_elements(gmsh, 2 * min_quality)
    report = quality_report(gmsh, order, volume_names)
    if order == 2:
        from dataclasses import replace

        report = replace(report, straightened=straightened)
    if report.minimum < min_quality:
        worst = "; ".join(f"element {t} (SICN {q:.3f} at {c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f} m)" for t, q, c in report.worst[:3])
        raise InputError(
            f"mesh quality {report.minimum:.3f} is below the accepted {min_quality:g}: {worst}; "
            "use a smaller size or local refinement", source, quality_field,
        )
    return report


#: Tet10 mid-edge node index -> its two corner indices (gmsh order: edges 01, 12, 20, 30, 32, 31)
_GMSH_TET10_EDGES = {4: (0, 1), 5: (1, 2), 6: (2, 0), 7: (3, 0), 8: (3, 2), 9: (3, 1)}


def straighten_bad_elements(gmsh, min_quality: float, rounds: int = 3) -> int:
    """Put the mid-edge nodes of Tet10 elements whose minSICN is below ``min_quality`` back on
    their straight edges; returns how many elements were straightened."""
    tags, nodes = gmsh.model.mesh.getElementsByType(11)
    tags = np.asarray(tags)
    nodes = np.asarray(nodes, dtype=np.int64).reshape(len(tags), 10)
    done = 0
    for _ in range(rounds):
        q = np.asarray(gmsh.model.mesh.getElementQualities(tags.tolist(), "minSICN"))
        bad = np.flatnonzero(q < min_quality)
        if len(bad) == 0:
            break
        done += len(bad)
        for e in bad:
            for k, (a, b) in _GMSH_TET10_EDGES.items():
                xa = gmsh.model.mesh.getNode(int(nodes[e, a]))[0]
                xb = gmsh.model.mesh.getNode(int(nodes[e, b]))[0]
                gmsh.model.mesh.setNode(int(nodes[e, k]), list(0.5 * (np.asarray(xa) + np.asarray(xb))), [])
    return done


def quality_report(gmsh, order: int, volume_names: dict[int, str]) -> QualityReport:
    etype = TET_TYPES[order]
    tags_all, q_all, centroids, by_part = [], [], [], {}
    for _, vol in gmsh.model.getEntities(3):
        types, tags, nodes = gmsh.model.mesh.getElements(3, vol)
        for t, tg, nd in zip(types, tags, nodes):
            if t != etype:
                continue
            tg = np.asarray(tg)
            q = np.asarray(gmsh.model.mesh.getElementQualities(tg.tolist(), "minSICN"))
            tags_all.append(tg)
            q_all.append(q)
            name = volume_names.get(vol, f"volume_{vol}")
            by_part[name] = by_part.get(name, 0) + len(tg)
            nd = np.asarray(nd).reshape(len(tg), -1)[:, :4]
            centroids.append(nd)
    tags = np.concatenate(tags_all)
    q = np.concatenate(q_all)
    corner_nodes = np.concatenate(centroids)
    worst_idx = np.argsort(q)[:5]
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    lookup = np.zeros(int(np.max(node_tags)) + 1, dtype=np.int64)
    lookup[np.asarray(node_tags, dtype=np.int64)] = np.arange(len(node_tags))
    xyz = np.asarray(coords).reshape(-1, 3)
    worst = [(int(tags[i]), float(q[i]), tuple(float(c) for c in xyz[lookup[corner_nodes[i]]].mean(axis=0))) for i in worst_idx]
    edges = [-np.inf, 0.0, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0 + 1e-9]
    counts, _ = np.histogram(q, bins=edges)
    labels = ["<=0", "0-0.1", "0.1-0.2", "0.2-0.3", "0.3-0.5", "0.5-0.7", "0.7-1"]
    return QualityReport(
        minimum=float(q.min()),
        percentiles={f"p{p}": float(np.percentile(q, p)) for p in (1, 5, 50)},
        histogram={lab: int(c) for lab, c in zip(labels, counts)},
        elements_by_part=by_part,
        worst=worst,
    )


def read_back(gmsh, source: str) -> Mesh:
    """The meshed model as a :class:`Mesh` with its physical groups (through a .msh 4.1 file)."""
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    # binary: the same mesh read in half the time (a 1.1 M-DOF wheelset, 1.3 against 2.5 s, in a
    # file of 32 against 41 MB); the caller's own .msh file, written after this, is binary too
    gmsh.option.setNumber("Mesh.Binary", 1)
    gmsh.option.setNumber("Mesh.SaveAll", 0)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "model.msh")
        gmsh.write(path)
        mesh = read_mesh(path)
    return type(mesh)(**{**mesh.__dict__, "source": source})
