"""From an assembled FE model to a reduced, checked body: the one verb ``reduce_model``.

Steps: interfaces (wheelset defaults: RBE3 journals and tread-ring node sets) -> coupled model
u = T q -> (with fmax: a Sturm count of the modes below it) -> one inertia-relief factorisation (of
the assembled K where T is invertible, no RBE2) ->
basis (Craig-Bampton or modal + residual flexibility, plus tread-harmonic attachment modes) ->
frequency check against the full model (paired by MAC, labelled) -> static checks -> centrifugal
displacement -> three-body wheelset parameters -> (factor freed) stress modes -> spin terms.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.sparse as sp

from fe.assembly import FEModel, Materials, lumped_mass
from fe.mass_properties import mass_properties
from fe.mesh import Mesh
from fe.progress import step
from fe.solvers import free_modes
from fe.solvers.linear import default_solver
from fe.solvers.ordering import node_nested_dissection, permute_symmetric
from fe.solvers.dense import tall_gram
from fe.solvers.products import block_product
from fe.solvers.eigen import STURM_GUARD, check_sturm_count, eigenvalues_below
from wheelflex.errors import InputError
from wheelflex.threads import reproducible_dense_algebra

from .basis import orthogonalise
from .check import DEFAULT_THRESHOLD_PCT, FrequencyCheck, frequency_check
from .craig_bampton import craig_bampton
from .inertia_relief import InertiaRelief, frequency_response_modes, rigid_support, unit_loads, unit_loads_sparse
from .interfaces import CoupledModel, Interface, couple, distributing_interface, mesh_interface, parse_interface
from .invariants import MassInvariants, mass_invariants
from .labels import mode_labels, node_blocks
from .rotating import RotatingTerms, centrifugal_load_q, rotating_terms
from .static_checks import StaticPair, WheelsetFlexibility, static_check, three_body_loads, wheelset_flexibility
from .stress_modes import block_surface_nodes, boundary_triangles, stress_modes
from .tread import TreadRing, harmonic_loads, point_load, tread_ring

METHODS = ("cb", "irm")
#: static loads solved as one block right-hand side, at most (the solve's temporaries, some six
#: blocks of that width beside the factor, were 3 GB of the peak with all 66 attachment loads of a
#: wheelset at 958 k DOF)
BLOCK_SOLVE_COLUMNS = 40
#: wheelset groups written by ``wheelflex mesh`` that the default interfaces use
JOURNALS = ("journal_left", "journal_right")
TREAD_RINGS = ("tread_ring_left", "tread_ring_right")
#: Craig-Bampton keeps fixed-interface modes up to this multiple of the frequency range asked for.
#: The usual 1.5-2 is not enough for a wheelset whose tread rings are held: that clamps the rims,
#: and the clamped-web modes the free nodal-diameter and umbrella modes are built from lie at about
#: 3.5 times the free frequencies (standard wheelset: free n = 2 at 372 Hz, clamped 1305-1930 Hz;
#: with modes to 2 x 500 Hz the 500 Hz check showed 0.64 %, with modes to 4 x 500 Hz 0.11 %).
CB_FMAX_FACTOR = 4.0
#: relative Lanczos residual of the free-free search on the double-precision inertia-relief
#: flexibility: eigenvalues to about its square, vectors with relative residuals about itself
#: (the mixed-precision solve of ``wheelflex modes`` leaves residuals up to 1.5e-3 at 1.1 M DOF).
#: Measured at 1.1 M DOF, 60 modes, against the search to 1e-5 (224 solves): 208 solves at 1e-4,
#: frequencies within 1.0e-9 and each vector's MAC with its own above 1 - 1.4e-9; 192 at 3e-4,
#: within 5.3e-8 and above 1 - 1.1e-7 (the check's errors are printed to 1e-4 %, its limit 0.5 %)
FREE_MODES_LANCZOS_TOL = 3e-4


@dataclass(frozen=True)
class ReductionOptions:
    """What to reduce to.

    method : 'cb' (Craig-Bampton) or 'irm' (free modes + inertia-relief attachment modes).
    n_modes : fixed-interface (cb) or free-free (irm) normal modes; fmax_hz instead keeps all below it.
    interfaces : extra ``NAME:GROUP:KIND`` interfaces; default_interfaces adds the wheelset ones.
    tread_harmonics : harmonic tread loads up to this order (the tread rings are then loaded by
        harmonics instead of being node-set interfaces); None for none.
    stress_groups : node groups or volume blocks (a block means its surface) for stress modes;
        None means the axle's surface if there is an axle block.
    check_modes : full free-free modes to check against (0: no check); default n_modes.
    damping_ratio, rayleigh : modal damping (one ratio for all modes, or Rayleigh alpha, beta).
    frequency_response : irm only: attachment modes at omega^2 = this shift (rad^2/s^2), or 'auto' for half
        the first elastic eigenvalue, instead of static inertia-relief modes (S. Dietz).
    full_field : also keep every vector and its stress modes at every FE node (``FullField``), for
        full-field display, stress maps and exports that need the whole mesh.
    eigen_method, rhs_block : 'block' Lanczos or 'arpack' (scipy eigsh), and how many right-hand
        sides a static solve takes at once (1: one solve per load) -- the benchmark's baseline.
    """

    method: str = "irm"
    n_modes: int | None = 30
    fmax_hz: float | None = None
    interfaces: tuple[str, ...] = ()
    default_interfaces: bool = True
    tread_harmonics: int | None = None
    stress_groups: tuple[str, ...] | None = None
    check_modes: int | None = None
    threshold_pct: float = DEFAULT_THRESHOLD_PCT
    damping_ratio: float = 0.0
    rayleigh: tuple[float, float] | None = None
    rotating: bool = True
    solver: str | None = None
    eigen_method: str = "block"
    rhs_block: int = 128
    frequency_response: float | str | None = None
    full_field: bool = False


@dataclass(frozen=True, eq=False)
class FullField:
    """Every vector at every FE node: shapes (3N, m) m per unit coordinate, node-interleaved;
    stress_modes (N, 6, m) float32 Pa per unit coordinate, averaged at nodes over every element around
    them; cells (E, 4 or 10) the volume elements (node indices), for display; the free body's
    scalar consistent mass M_s (N, N), kg (M = M_s (x) I3), and stiffness K (3N, 3N), N/m, for tools
    that take the whole FE model (Exudyn's FEMinterface)."""

    shapes: np.ndarray
    stress_modes: np.ndarray
    cells: np.ndarray
    scalar_mass: sp.csr_matrix | None = None
    stiffness: sp.csr_matrix | None = None


@dataclass(frozen=True, eq=False)
class ReducedBody:
    """A reduced, checked flexible body (the content of the flexible-body file).

    Shapes are given at the points the multibody model needs: interface DOFs (master DOFs or the
    x, y, z of node-set nodes), tread-ring nodes and stress nodes; m vectors, rigid ones first.
    """

    source: str
    method: str
    n_dofs: int
    mass: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray  # (3, 3) about the centre of mass, kg m^2
    eigenvalues: np.ndarray  # (m,), rad^2/s^2
    n_rigid: int
    labels: tuple[str, ...]
    damping_ratios: np.ndarray  # (m - n_rigid,)
    dropped: int
    dependence_tolerance: float
    interfaces: tuple[Interface, ...]
    interface_shapes: dict[str, np.ndarray]  # name -> (interface DOFs, m)
    rings: tuple[TreadRing, ...]
    ring_shapes: dict[str, np.ndarray]  # name -> (3 r, m)
    stress_nodes: np.ndarray
    stress_coordinates: np.ndarray
    stress_modes: np.ndarray  # (k, 6, m) Pa per modal unit
    centrifugal_stress: np.ndarray | None  # (k, 6) Pa per (rad/s)^2
    rotating: RotatingTerms | None
    check: FrequencyCheck | None
    static: tuple[StaticPair, ...]
    flexibility: WheelsetFlexibility | None
    load_labels: tuple[str, ...] = field(default=())
    node_ids: np.ndarray | None = None  # (N,) the FE file's id of every node index used above
    surface_triangles: np.ndarray | None = None  # (f, 3) indices into surface_nodes, for display
    surface_nodes: np.ndarray | None = None
    surface_shapes: np.ndarray | None = None  # (3 s, m) float32, every vector at the surface nodes
    parameters: dict = field(default_factory=dict)  # the reduction options, solver and residuals
    invariants: MassInvariants | None = None  # floating-frame mass invariants of the elastic vectors
    full_field: FullField | None = None  # with ReductionOptions.full_field
    # the full model's free-free modes used for the check (coupled DOFs; not written to the file):
    # another reduction of the same mesh and interfaces can be checked against them without a solve
    reference_modes: object | None = field(default=None, repr=False)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return np.sqrt(np.abs(self.eigenvalues[self.n_rigid:])) / (2 * np.pi)


def default_interfaces(mesh: Mesh, tread_harmonics: int | None) -> list[Interface]:
    """RBE3 on the journals and, unless harmonics stand for them, node sets on the tread rings."""
    out = []
    if all(g in mesh.facet_groups for g in JOURNALS):
        out += [mesh_interface(mesh, g, g, "rbe3") for g in JOURNALS]
    if tread_harmonics is None and all(g in mesh.node_groups for g in TREAD_RINGS):
        out += [mesh_interface(mesh, g, g, "nodes") for g in TREAD_RINGS]
    return out


def _available_bytes() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float("inf")


def _check_memory(n_q: int, n_vectors: int) -> None:
    """Refuse, before the long steps, a basis that cannot fit: (nq, m) doubles, about twice over
    with the constraint modes or attachment solves and the factor around it."""
    need = 2.0 * 8 * n_q * n_vectors
    have = _available_bytes()
    if need > 0.7 * have:
        raise InputError(
            f"a basis of about {n_vectors} vectors on {n_q} DOFs needs ~{need / 2**30:.1f} GiB and "
            f"{have / 2**30:.1f} GiB are available; load the tread rings with --tread-harmonics N instead "
            "of holding every ring node, or mesh fewer ring nodes (mesh.ring_nodes)", "--interface", "memory")


def _rows(T: sp.csr_matrix, nodes: np.ndarray) -> sp.csr_matrix:
    return T[(3 * np.asarray(nodes)[:, None] + np.arange(3)).ravel()]


def _stress_nodes(mesh: Mesh, groups: tuple[str, ...] | None) -> tuple[np.ndarray, tuple[str, ...] | None]:
    if groups is None:
        groups = ("axle",) if "axle" in mesh.block_names else ()
    nodes, blocks = [], []
    for g in groups:
        if g in mesh.block_names:
            nodes.append(block_surface_nodes(mesh, g))
            blocks.append(g)
        else:
            nodes.append(mesh.group_nodes(g))
    if not nodes:
        return np.zeros(0, dtype=np.int64), None
    # a block's surface is averaged over that block only; plain groups over every element around them
    return np.unique(np.concatenate(nodes)), (tuple(blocks) if len(blocks) == len(groups) else None)


def _free_modes_to(K, M, R, n_modes: int | None, fmax_hz: float | None, solver, progress, method="block",
                   flexibility=None, below: int | None = None):
    """Free-free modes: n_modes of them, or every one below fmax_hz.

    Without ``below`` it asks for n_modes (at least 20), doubling until the highest lies above
    fmax_hz; ``below``, the Sturm count of eigenvalues below fmax_hz, rigid modes included
    (:func:`fe.solvers.eigen.eigenvalues_below`), makes the one request all of those plus
    STURM_GUARD (and at least n_modes), and checks the result."""
    kw = dict(solver=solver, rigid_modes=R, progress=progress, method=method, flexibility=flexibility,
              lanczos_tol=FREE_MODES_LANCZOS_TOL)
    if fmax_hz is None:
        return free_modes(K, M, n_modes, **kw)
    n = max(n_modes or 0, 20 if below is None else below - R.shape[1] + STURM_GUARD)
    while True:
        modes = free_modes(K, M, n, **kw)
        if modes.frequencies_hz[-1] > fmax_hz or n >= 400:
            break
        n *= 2
    check_sturm_count(modes.frequencies_hz, fmax_hz, None if below is None else below - R.shape[1], "free-free")
    return modes


@reproducible_dense_algebra()
def reduce_model(
    fem: FEModel | list[FEModel], materials: Materials, options: ReductionOptions = ReductionOptions(),
    progress: bool = False, reference_modes=None,
) -> ReducedBody:
    """Reduce an assembled free body to a checked :class:`ReducedBody`.

    ``fem``: the assembled model, or a one-element list holding it that the reduction empties
    (``reduce_model([assemble(mesh, materials)], ...)``). Handed over so, the assembled mass is
    dropped once the interfaces are coupled and the assembled stiffness once it is factored (or,
    where the coupled K is factored, once coupled), unless ``full_field`` writes them: the assembled
    K is 1.0 GB at 1.1 M DOF, held through the eigen solve beside the factor otherwise.

    ``reference_modes``: the full model's free-free modes from an earlier reduction of the same
    mesh and interfaces (its ``reference_modes``), used for the frequency check instead of a new
    eigen solve when they reach far enough."""
    if isinstance(fem, list):
        if len(fem) != 1:
            raise ValueError("hand the assembled model over as a list of one")
        fem = fem.pop()
    mesh = fem.mesh
    scalar_mass = fem.scalar_mass
    pattern = fem.pattern
    if options.method not in METHODS:
        raise InputError(f"unknown method {options.method!r} (one of {', '.join(METHODS)})", "--method")
    if options.fmax_hz is None and (options.n_modes is None or options.n_modes < 1):
        raise InputError("give a positive number of modes or a maximum frequency", "--modes")
    if options.fmax_hz is not None and not options.fmax_hz > 0:
        raise InputError(f"must be positive, got {options.fmax_hz}", "--fmax")
    interfaces = default_interfaces(mesh, options.tread_harmonics) if options.default_interfaces else []
    interfaces += [parse_interface(text, mesh) for text in options.interfaces]
    if options.frequency_response is not None and options.method != "irm":
        raise InputError("frequency-response modes belong to the irm basis", "--frequency-response")
    if options.method == "cb" and not interfaces:
        raise InputError("Craig-Bampton needs at least one interface (--interface NAME:GROUP:KIND)", "--interface")
    rings = [tread_ring(mesh, g) for g in TREAD_RINGS if g in mesh.node_groups]
    harmonic, load_labels = None, []
    if options.tread_harmonics is not None:
        if not rings:
            raise InputError("the mesh has no tread rings (tread_ring_left/right) to load", mesh.source, "--tread-harmonics")
        parts = [harmonic_loads(r, mesh.n_nodes, options.tread_harmonics) for r in rings]
        harmonic = sp.hstack([p[0] for p in parts]).tocsc()
        load_labels = [lab for p in parts for lab in p[1]]
    props = fem.properties if fem.properties is not None else mass_properties(mesh, materials)
    nodal_mass = fem.lumped_nodal_mass if fem.lumped_nodal_mass is not None else lumped_mass(mesh, materials)[0::3]
    solver = options.solver

    with step(f"coupling {len(interfaces)} interfaces", progress):
        mass = fem.expanded_mass()
        model = couple(fem.K, mass, mesh.nodes, interfaces)
        # the shared factor is of the assembled K where the coupling is a change of variables
        # (no RBE2: model.T_inverse), without the dense blocks an RBE3 adds to the coupled K; the
        # Sturm count takes the pencil in the same DOFs (T^T (K - s M) T has the inertia of the
        # assembled K - s M where T is invertible: Sylvester's law). The coupled matrices stay
        # as their parts (model.stiffness, model.mass) for everything else: products, diagonals
        factored, factored_mass = ((model.stiffness.tocsr(), model.mass.tocsr()) if model.T_inverse is None
                                   else (fem.K, mass))
        del mass
        # a fill-reducing order of its node blocks, for the shared factor and the Sturm count
        fill_order = node_nested_dissection(factored) if (solver or default_solver()) == "pardiso" else None
        assembled_stiffness = fem.K if options.full_field else None
        del fem  # the last reference if it was handed over: its K goes with the factor's matrix, M after the Sturm count
        R = model.rigid_modes(mesh.nodes, props.centre_of_mass)
        R = R @ np.linalg.inv(np.linalg.cholesky(R.T @ (block_product(model.mass) @ R)).T)  # M-orthonormal
        n_interface = model.all_interface_dofs.size
        if n_interface >= model.n_dofs // 2:
            raise InputError(f"{n_interface} interface DOFs for a model of {model.n_dofs}", "--interface")
        n_vectors = 6 + n_interface + (0 if harmonic is None else harmonic.shape[1]) + 2 * (options.n_modes or 60)
        _check_memory(model.n_dofs, n_vectors)
    Tt = model.T.T.tocsr()
    below = None
    # the count checks the free-free modes up to fmax: the irm basis's, or cb's for the check
    full_modes_to_fmax = options.method == "irm" or (options.check_modes is None and reference_modes is None)
    if options.fmax_hz is not None and full_modes_to_fmax:
        # before the shared factor, so that the two are never held at once
        with step(f"Sturm count of the modes below {options.fmax_hz:g} Hz", progress):
            below = eigenvalues_below(factored, factored_mass, (2 * np.pi * options.fmax_hz) ** 2, solver, fill_order)
    del factored_mass
    # one factorisation of K on a 3-2-1 support serves every static solve (one solve per load)
    # and the free-free eigen solves (the inertia-relief flexibility is their operator at shift 0)
    with step("factorising K on a 3-2-1 support (eigen and inertia-relief solves)", progress):
        support = rigid_support(R if model.T_inverse is None else model.T @ R)  # (in the factored K's DOFs)
        relief = InertiaRelief(factored, model.mass, R, support, solver, options.rhs_block, fill_order, model.T_inverse)
        del fill_order, factored
    try:
        extra_loads = None if harmonic is None else Tt @ harmonic
        fe_modes = None
        # the full model's deflection at each interface DOF under its own unit load, where the
        # attachment modes solve for it anyway: the static check then solves only its other loads
        own_deflections: dict[int, float] = {}
        # the load cases of the checks and of the spin terms, solved in the same block solves as
        # the basis's own loads (the attachment loads, or Craig-Bampton's tread harmonics)
        static_loads = _static_loads(model, Tt, mesh, rings)
        cases = _SolvedCases.of(
            model, mesh, scalar_mass, rings, static_loads,
            static_known=options.method == "irm" and options.frequency_response is None,
            rotating=options.rotating,
        )
        if options.method == "irm":
            with step("free-free modes", progress):
                fe_modes = _free_modes_to(model.stiffness, model.mass, R, options.n_modes, options.fmax_hz, solver, progress,
                                          options.eigen_method, relief, below)
            keep = fe_modes.frequencies_hz <= options.fmax_hz if options.fmax_hz else slice(None)
            n_loads = n_interface + (0 if harmonic is None else harmonic.shape[1])
            with step(f"inertia-relief attachment modes ({n_loads} loads{cases.label})", progress):
                # sparse: the relief densifies one block of columns at a time (a dense (n, 66) F
                # was half a gigabyte at the peak of a 958 k-DOF reduction)
                F = unit_loads_sparse(model.n_dofs, model.all_interface_dofs)
                if extra_loads is not None:
                    F = sp.hstack([F, extra_loads], format="csc")
                shapes = fe_modes.shapes[:, keep]
                # one (nq, m) array for the whole basis: filled here, orthogonalised in place
                Phi = np.empty((model.n_dofs, 6 + shapes.shape[1] + F.shape[1]))
                Phi[:, :6] = R
                Phi[:, 6:6 + shapes.shape[1]] = shapes
                if options.frequency_response is None:
                    relief.solve_into(sp.hstack([F, cases.loads], format="csc"),
                                      [Phi[:, 6 + shapes.shape[1]:], cases.responses],
                                      chunk=_block_width(F.shape[1] + cases.width, options.rhs_block))
                    dofs = model.all_interface_dofs
                    own = Phi[dofs, 6 + shapes.shape[1] + np.arange(dofs.size)]
                    own_deflections = dict(zip(dofs.tolist(), own.tolist()))
                else:
                    shift = (0.5 * (2 * np.pi * fe_modes.frequencies_hz[0]) ** 2
                             if options.frequency_response == "auto" else float(options.frequency_response))
                    Phi[:, 6 + shapes.shape[1]:] = frequency_response_modes(relief, F, shift)
                    cases.solve(relief, options.rhs_block)
                del F, shapes
            if options.check_modes is None or options.check_modes <= fe_modes.shapes.shape[1]:
                # every solve is done (the check compares with these modes): the factor, the larger
                # part of the memory held, goes before the orthogonalisation's products, which held
                # the peak beside it (12.8 GiB at 1.1 M DOF)
                relief.close()
            with step(f"orthogonalising {Phi.shape[1]} vectors (reduced eigenproblem)", progress):
                basis = orthogonalise(Phi, model.stiffness, model.mass, "modal-residual-flexibility", expected_rigid=6,
                                      retained_hz=fe_modes.frequencies_hz[keep], overwrite=True)
            del Phi
            f_valid = float(basis.retained_hz[-1]) * (1 + 1e-9)
        else:
            n_fixed = options.n_modes or 20
            fmax_fixed = None if options.fmax_hz is None else CB_FMAX_FACTOR * options.fmax_hz
            extra = None if extra_loads is None else np.empty(extra_loads.shape)
            with step(f"static solves ({0 if extra is None else extra.shape[1]} tread-harmonic loads{cases.label})",
                      progress):
                relief.solve_into(cases.loads if extra is None else sp.hstack([extra_loads, cases.loads], format="csc"),
                                  [cases.responses] if extra is None else [extra, cases.responses],
                                  chunk=_block_width((0 if extra is None else extra.shape[1]) + cases.width,
                                                     options.rhs_block))
            with step(f"Craig-Bampton ({n_interface} interface DOFs, "
                      f"{'modes to ' + format(fmax_fixed, 'g') + ' Hz' if fmax_fixed else str(n_fixed) + ' modes'})", progress):
                basis = craig_bampton(model.K, model.M, model.all_interface_dofs, n_fixed, solver,
                                      progress=progress, extra_vectors=extra, fmax_hz=fmax_fixed)
            f_valid = options.fmax_hz or float(basis.retained_hz[-1]) / CB_FMAX_FACTOR
        check = None
        points = _LabelPoints.of(mesh, nodal_mass, model)
        labels = points.labels(basis.vectors, basis.frequencies_hz, basis.n_rigid)
        if options.check_modes != 0:
            # the full model's modes the body claims to represent: all below f_valid (or a given count)
            # (irm: the retained free modes are those, so no second eigen solve)
            if fe_modes is None and reference_modes is not None:
                if reference_modes.shapes.shape[0] != model.n_dofs:
                    raise ValueError("reference_modes belong to another coupled model")
                fe_modes = reference_modes
            have = fe_modes is not None and (fe_modes.frequencies_hz[-1] >= f_valid / (1 + 1e-6)
                                             if options.check_modes is None
                                             else fe_modes.shapes.shape[1] >= options.check_modes)
            if not have:
                with step("full free-free modes for the check", progress):
                    if options.check_modes is None:
                        fe_modes = _free_modes_to(model.stiffness, model.mass, R, None, f_valid, solver, progress,
                                                  options.eigen_method, relief,
                                                  below if f_valid == options.fmax_hz else None)
                    else:
                        fe_modes = free_modes(model.stiffness, model.mass, options.check_modes, solver=solver, rigid_modes=R,
                                              progress=progress, method=options.eigen_method, flexibility=relief)
            n_check = (int(np.sum(fe_modes.frequencies_hz <= f_valid)) if options.check_modes is None
                       else options.check_modes)
            with step(f"frequency check of {n_check} full-model modes (MAC pairing, labels)", progress):
                fe_labels = points.labels(fe_modes.shapes[:, :n_check], fe_modes.frequencies_hz[:n_check])
                check = frequency_check(fe_modes.frequencies_hz[:n_check], fe_modes.shapes[:, :n_check], basis,
                                        model.mass, options.threshold_pct, fe_labels)
        with step("static checks", progress):
            static = _static_checks(basis, static_loads, cases, own_deflections)
        u_centrifugal = cases.centrifugal_displacement
        flexibility = None
        if cases.three_body is not None:
            with step("three-body wheelset parameters", progress):
                flexibility = wheelset_flexibility(None, model.T, mesh.nodes, *cases.ring_readers,
                                                   responses=cases.responses[:, cases.three_body])
    finally:
        relief.close()
    # the steps below solve nothing: the factor (half of the peak memory) is already freed
    stress_nodes, stress_blocks = _stress_nodes(mesh, options.stress_groups)
    rot, centrifugal_stress = None, None
    S = np.zeros((0, 6, basis.n_vectors))
    if stress_nodes.size:
        with step(f"stress modes at {stress_nodes.size} nodes", progress):
            # the centrifugal displacement's stresses in the same pass: the elements' geometry is
            # the larger part of a pass and is the same for both
            extra = None if u_centrifugal is None else u_centrifugal[:, None]
            S = _stress_modes(mesh, materials, model.T, basis.vectors, stress_nodes, stress_blocks, extra)
            if extra is not None:
                S, centrifugal_stress = np.ascontiguousarray(S[:, :, :-1]), S[:, :, -1].copy()
    with step("mass invariants", progress):
        # the elastic vectors at the nodes, T V (3N, m), once for the invariants and K_sigma's
        # projection, with the nodes in q's order: the products of the node-pair matrices M_s and
        # K_sigma's with these (N, 3m) blocks then read nearby rows (1.4-1.6 s against 2.5-2.8 s
        # for M_s at 1.1 M DOF, 126 vectors, in the mesh's scattered order); the invariants are
        # sums over the nodes, the same in any order
        node_order = model.node_order(mesh.n_nodes)
        dof_order = (3 * node_order[:, None] + np.arange(3)).ravel()
        T_ordered = model.T[dof_order]
        node_shapes = block_product(T_ordered) @ basis.vectors[:, basis.n_rigid:]
        invariants = mass_invariants(permute_symmetric(scalar_mass, node_order), mesh.nodes[node_order], T_ordered,
                                     basis.vectors[:, basis.n_rigid:], node_shapes=node_shapes)
        del T_ordered
    if options.rotating:
        with step("spin terms (gyroscopic, softening, centrifugal, stiffening)", progress):
            rot = rotating_terms(mesh, materials, scalar_mass, model.T, basis.vectors[:, basis.n_rigid:],
                                 None, progress, displacement=u_centrifugal, shape_shape=invariants.shape_shape,
                                 pattern=pattern, node_shapes=node_shapes, node_order=node_order)
    del node_shapes, node_order, dof_order
    with step("display surface", progress):
        tri = boundary_triangles(mesh)
        surface_nodes, local = np.unique(tri, return_inverse=True)
        surface_shapes = (_rows(model.T, surface_nodes) @ basis.vectors).astype(np.float32)
    full_field = None
    if options.full_field:
        with step(f"full field: every vector and its stress modes at {mesh.n_nodes} nodes", progress):
            shapes = np.asarray(model.T @ basis.vectors)
            every = np.arange(mesh.n_nodes)
            stress = stress_modes(mesh, materials, shapes, every).astype(np.float32)
            full_field = FullField(shapes=shapes, stress_modes=stress, cells=np.asarray(mesh.cells),
                                   scalar_mass=sp.csr_matrix(scalar_mass), stiffness=sp.csr_matrix(assembled_stiffness))
    V = basis.vectors
    # V^T M V, measured: its elastic block is the trace of the mass invariants' P (the same
    # products of T V with M_s, already formed), so only the rigid columns need M (a projection
    # of every vector cost 2.1 s at 958 k DOF, 132 vectors)
    rigid_columns = tall_gram(V, block_product(model.mass) @ V[:, :basis.n_rigid])
    gram = np.empty((V.shape[1], V.shape[1]))
    gram[:, :basis.n_rigid] = rigid_columns
    gram[:basis.n_rigid, :] = rigid_columns.T
    gram[basis.n_rigid:, basis.n_rigid:] = np.einsum("ijpp->ij", invariants.shape_shape)
    parameters = {**asdict(options), "solver": relief.name, "support_dofs": relief.support.tolist(),
                  "support_dofs_in": "coupled" if model.T_inverse is None else "full",
                  "orthogonality_residual": float(np.abs(gram - np.eye(V.shape[1])).max()),
                  "rigid_mass_residual": float(abs(gram[0, 0] - 1.0))}
    omega = np.sqrt(np.abs(basis.eigenvalues[basis.n_rigid:]))
    if options.rayleigh is not None:
        alpha, beta = options.rayleigh
        damping = alpha / (2 * omega) + beta * omega / 2
    else:
        damping = np.full(omega.size, float(options.damping_ratio))
    return ReducedBody(
        source=mesh.source, method=basis.method, n_dofs=mesh.n_dofs, mass=props.mass,
        centre_of_mass=props.centre_of_mass, inertia=props.inertia_about(props.centre_of_mass),
        eigenvalues=basis.eigenvalues, n_rigid=basis.n_rigid, labels=tuple(labels), damping_ratios=damping,
        dropped=basis.dropped, dependence_tolerance=basis.dependence_tolerance, interfaces=tuple(interfaces),
        interface_shapes={itf.name: basis.vectors[model.interface_dofs[itf.name]] for itf in interfaces},
        rings=tuple(rings), ring_shapes={r.name: _rows(model.T, r.nodes) @ basis.vectors for r in rings},
        stress_nodes=stress_nodes, stress_coordinates=mesh.nodes[stress_nodes], stress_modes=S,
        centrifugal_stress=centrifugal_stress, rotating=rot, check=check, static=tuple(static),
        flexibility=flexibility, load_labels=tuple(load_labels),
        node_ids=np.arange(mesh.n_nodes) if mesh.node_ids is None else np.asarray(mesh.node_ids),
        surface_triangles=local.reshape(-1, 3), surface_nodes=surface_nodes, surface_shapes=surface_shapes,
        parameters=parameters, invariants=invariants, full_field=full_field,
        reference_modes=fe_modes if options.check_modes != 0 else None,
    )


def _stress_modes(mesh, materials, T, vectors, nodes, blocks, extra=None) -> np.ndarray:
    """Stress modes of coupled-DOF vectors (and of ``extra`` ones after them, without a copy of
    ``vectors``): only the rows of T the elements around the nodes use."""
    wanted = np.zeros(mesh.n_nodes, dtype=bool)
    wanted[nodes] = True
    near_nodes = np.unique(mesh.cells[wanted[mesh.cells].any(axis=1)])
    rows = _rows(T, near_nodes)
    local = rows @ vectors if extra is None else np.column_stack([rows @ vectors, rows @ extra])
    return stress_modes(mesh, materials, local, nodes, blocks, vector_nodes=near_nodes)


@dataclass(frozen=True, eq=False)
class _LabelPoints:
    """What mode labelling needs, gathered once: the corner nodes (enough to see the kinematics),
    their blocks and lumped masses, and the rows of T that give the shapes there."""

    coordinates: np.ndarray
    blocks: np.ndarray
    block_names: tuple[str, ...]
    mass: np.ndarray
    T: sp.csr_matrix

    @classmethod
    def of(cls, mesh: Mesh, nodal_mass: np.ndarray, model: CoupledModel) -> "_LabelPoints":
        """From the mesh, its HRZ lumped mass per node (N,) and the coupled model."""
        corners = np.unique(mesh.cells[:, :4])
        return cls(mesh.nodes[corners], node_blocks(mesh)[corners], mesh.block_names, nodal_mass[corners],
                   _rows(model.T, corners))

    def labels(self, vectors: np.ndarray, frequencies_hz: np.ndarray, n_rigid: int = 0) -> list[str]:
        return mode_labels(self.coordinates, self.blocks, self.block_names, self.T @ vectors, frequencies_hz,
                           self.mass, n_rigid)


@dataclass(frozen=True, eq=False)
class _StaticLoads:
    """The static checks' load cases (coupled DOFs): every RBE2/RBE3 master DOF under its own
    unit load (``master_dofs``, the first columns), then a radial load between two ring nodes
    per ring; each is read by the displacement work-conjugate to it (the load itself)."""

    loads: np.ndarray
    names: list[str]
    master_dofs: np.ndarray


def _static_loads(model: CoupledModel, Tt: sp.csr_matrix, mesh: Mesh, rings: list[TreadRing]) -> _StaticLoads:
    """``Tt``: the coupling's transpose T^T in CSR (full-model loads to coupled DOFs)."""
    nq = model.n_dofs
    names, dofs = [], []
    for itf in model.interfaces:
        if itf.kind != "nodes":
            names += [f"{itf.name} {c}" for c in ("ux", "uy", "uz", "rx", "ry", "rz")]
            dofs.append(model.interface_dofs[itf.name])
    dofs = np.concatenate(dofs) if dofs else np.zeros(0, dtype=np.int64)
    F = unit_loads(nq, dofs)
    for r in rings:
        between = 0.5 * (r.theta[0] + r.theta[1])
        f = Tt @ point_load(r, mesh.n_nodes, between, "radial")
        F = np.hstack([F, f[:, None]])
        names.append(f"{r.name} radial between nodes")
    return _StaticLoads(F, names, dofs)


@dataclass(frozen=True, eq=False)
class _SolvedCases:
    """Load cases that steps after the basis need the full model's static response to, solved in
    the basis's block solves (a block of 2 to 8 columns costs as much as one of 8: 1.6-1.7 s at
    958 k DOF, where the three steps' own solves took 2.1, 0.6 and 1.7 s): the static checks'
    loads whose responses the basis does not hold already, the centrifugal load of a unit spin,
    and the three-body parameters' ring moments. ``responses`` (nq, width) is filled by the
    solve (:meth:`solve`, or the caller's ``InertiaRelief.solve_into`` beside its own loads)."""

    loads: sp.csc_matrix
    responses: np.ndarray
    static_solved: np.ndarray  # which static loads are solved here (the first columns of ``loads``)
    centrifugal: int | None
    three_body: slice | None
    ring_readers: tuple[Interface, ...]

    @classmethod
    def of(cls, model: CoupledModel, mesh: Mesh, scalar_mass: sp.spmatrix, rings: list[TreadRing],
           static: _StaticLoads, static_known: bool, rotating: bool) -> "_SolvedCases":
        """``static_known``: the basis's own solves give the masters' unit-load responses (irm)."""
        parts = []
        solved = np.arange(static.loads.shape[1])
        if static_known:
            solved = solved[static.master_dofs.size:]
        parts.append(sp.csc_matrix(static.loads[:, solved]))
        width = solved.size
        centrifugal = None
        if rotating:
            parts.append(sp.csc_matrix(centrifugal_load_q(mesh, scalar_mass, model.T)[:, None]))
            centrifugal, width = width, width + 1
        three_body, readers = None, ()
        if len(rings) == 2:
            readers = tuple(distributing_interface(r.name, r.nodes, mesh.nodes, r.arc) for r in rings)
            parts.append(three_body_loads(model.T, mesh.nodes, *readers))
            three_body, width = slice(width, width + 6), width + 6
        loads = sp.hstack(parts, format="csc")
        return cls(loads, np.empty(loads.shape), solved, centrifugal, three_body, readers)

    @property
    def width(self) -> int:
        return int(self.loads.shape[1])

    @property
    def label(self) -> str:
        """For a step's name: ', and N for the checks'."""
        return f", and {self.width} for the checks" if self.width else ""

    def solve(self, relief: InertiaRelief, rhs_block: int) -> None:
        """Solve them on their own (where the basis's loads are solved otherwise)."""
        relief.solve_into(self.loads, [self.responses], chunk=_block_width(self.width, rhs_block))

    @property
    def centrifugal_displacement(self) -> np.ndarray | None:
        """The quasi-static elastic displacement per unit Omega^2, (nq,), m s^2, if solved for."""
        return None if self.centrifugal is None else self.responses[:, self.centrifugal].copy()


def _block_width(k: int, rhs_block: int) -> int:
    """Columns per block solve for k loads: as few solves as BLOCK_SOLVE_COLUMNS columns each allow,
    split evenly (75 loads: 38 and 37, each padded to 40 by the solver, instead of 32, 32 and 11),
    and at most ``rhs_block``."""
    n = max(1, -(-k // BLOCK_SOLVE_COLUMNS))
    return max(1, min(rhs_block, -(-k // n)))


def _static_checks(basis, static: _StaticLoads, cases: _SolvedCases,
                   own_deflections: dict[int, float] | None = None) -> list[StaticPair]:
    """Every master DOF under its own unit load, and a radial load between two ring nodes per ring,
    full against reduced: the full model's deflections from ``own_deflections`` (DOF: deflection
    under its own unit load, from the attachment modes' solves) and from the solved ``cases``."""
    F = static.loads
    if F.shape[1] == 0:
        return []
    own = own_deflections or {}
    known = np.array([own.get(int(d), np.nan) for d in static.master_dofs] + [np.nan] * (F.shape[1] - static.master_dofs.size))
    U = cases.responses[:, :cases.static_solved.size]
    known[cases.static_solved] = np.einsum("ik,ik->k", F[:, cases.static_solved], U)
    return static_check(basis, None, F, F, static.names, known)
