"""Free-free and constrained eigen solves, K phi = omega^2 M phi, by shift-invert Lanczos.

The default method is block shift-invert Lanczos (:mod:`fe.solvers.block_lanczos`), which solves
blocks of right-hand sides; ARPACK (one solve at a time) stays available as ``method='arpack'``.
The shift sits below zero (default -(2 pi * 1 Hz)^2), so K - sigma M is positive definite even for
a free body and the Cholesky-type factorisation applies; rigid-body modes then come out as the
lowest eigenvalues, near zero, and are reported separately. A free body must show exactly six of
them: more means a mechanism or parts that are not connected, fewer a body that is held somewhere.
Modes are mass-normalised (phi^T M phi = 1) with a fixed sign (the largest component positive).

Precision: a free body whose rigid modes are given is solved in mixed precision by default
(PARDISO): the Lanczos search runs on a single-precision factor, about half the time and memory
of a double one, with its basis, M's product and the solves in single precision too (the
operator's own error, a few per cent, is far above single rounding; at 1.1 M DOF this took the
search's orthogonalisation from 65 to 35 s and its peak from 10.8 to 9.1 GiB), and
:func:`fe.solvers.refinement.rayleigh_ritz_refinement` then makes the pairs exact with the true
K and M (Davidson steps until no eigenvalue moves by more than 1e-4; the frequencies then agree
with a double-precision solve to about 1e-9, within 1e-8 at worst, while the vectors keep a
relative residual ||K phi - omega^2 M phi|| / ||K phi|| of 5e-6 to 2e-5 against 1.6e-8 for the
double solve, measured on the test cylinder (up to 1.1e-3 for the worst of 60 modes at 1.1 M
DOF): enough for a reduction basis, which is orthogonalised again, not for residual-sensitive
uses, which should ask for 'double'). The single factor needs a better-conditioned matrix, so
its shift is at least MIXED_SHIFT_SCALE * mean(diag K / diag M) below zero (about 30 Hz for a
steel wheelset at 1 M DOF). The refined pairs' relative residuals are then checked against
MIXED_RESIDUAL_LIMIT (from the products of the last refinement step, so without a further pass
over K and M: that pass took 3.2 s at 1.1 M DOF), so that a search on a poor single-precision
factor cannot pass for a converged one; pairs that fail are solved again in double precision.
``precision='double'`` gives the plain double-precision solve.

A free body can also be solved on an operator shared with static solves instead of a factor of
K - sigma M: ``flexibility``, the inertia-relief flexibility G of the body held on a statically
determinate support (one factor of K_support; G M phi = phi / omega^2 for the elastic modes, 0
for the rigid ones), which the reduction uses so that each of its static loads is one exact solve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wheelflex.errors import SolverError
from wheelflex.threads import reproducible_dense_algebra

from ..progress import counter
from .constraints import Constraints
from .dense import over_chunks
from .block_lanczos import block_lanczos, m_orthonormalise
from .linear import default_solver, factorize
from .ordering import inverse_order, locality_order, permute_symmetric
from .products import block_product
from .refinement import rayleigh_ritz_refinement
from .sparse_kernels import linear_combination
from .static import reduce_system

#: default shift: -(2 pi * 1 Hz)^2, rad^2/s^2
DEFAULT_SHIFT = -((2.0 * np.pi * 1.0) ** 2)
#: an eigenvalue below this fraction of mean(diag K / diag M) counts as a rigid-body mode
RIGID_TOLERANCE = 1e-9
#: mixed precision: |shift| >= this times mean(diag K / diag M), which keeps the single-precision
#: factor's relative residual near 0.03 (measured: 0.033 at 1.1 M DOF, cond ~ 1/this)
MIXED_SHIFT_SCALE = 1e-8
#: mixed precision: Lanczos residual tolerance on the approximate operator (refinement does the
#: rest). The first projection's eigenvalue error is set by the single-precision operator, not by
#: this (at 1.1 M DOF, 60 modes: 2.74e-5 after a search to 1e-4 and to 1e-3, which saves one
#: block of 16 solves), but the refined vectors are not: on the test cylinder, 20 modes, their
#: relative residual was 4.5e-6 after a search to 1e-4 and 3.7e-5 after one to 1e-3
MIXED_LANCZOS_TOL = 1e-4
#: mixed precision: largest relative eigenvalue change in the last refinement step. (It was 1e-5:
#: with the Lanczos blocks of 16 that PARDISO's padding makes free, that took a second step, and
#: 150.8 s in all at 1.1 M DOF; at 1e-4 they took 120.3 and 107.8 s against 124.8 and 129.6 s for
#: blocks of 12, alternated in one session, the search's 240 solves in 15 blocks against 216 in
#: 18.) The first step moves the eigenvalues by the error of the first projection, and what it
#: leaves is about 1e-4 of that (the preconditioner's relative residual, a few 1e-2, squared).
#: Measured at 1.1 M DOF: a first change of 2.7e-5 (Lanczos blocks of 16) left 1.7e-9, which a
#: second step (22 s more) showed; 9.4e-6 (blocks of 12) left 7e-10; on the test cylinder 4.5e-7
#: left 5e-12. So a change of up to 1e-4 leaves the frequencies within about 1e-8 of the exact
#: ones
MIXED_REFINEMENT_TOL = 1e-4
#: mixed precision: the refined pairs must have relative residuals ||K x - lambda M x|| / ||K x||
#: below this, else the single-precision search is not trusted (the solve falls back to double
#: precision, or fails where 'mixed' was asked for). Refinement stops on eigenvalue changes,
#: which a poor single-precision factor that did not fail can make small before the pairs are
#: right (seen once: frequencies 1e-4 too high). Measured on sound solves: 5e-6 to 6e-5 on the
#: test cylinder, 8.6e-4 at 1.1 M DOF (the worst of 60 modes); modes mixed with another at 1e-3
#: of its amplitude give 3e-2 on the cylinder
MIXED_RESIDUAL_LIMIT = 1e-2
#: double precision: the block Lanczos residual tolerance (relative), for full accuracy: the
#: eigenvalues are then exact to rounding and the vectors' relative residuals about this
DOUBLE_LANCZOS_TOL = 1e-10


@dataclass(frozen=True, eq=False)
class Modes:
    """Result of an eigen solve.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (m,)
        Elastic natural frequencies, Hz, ascending (rigid-body modes excluded).
    shapes : ndarray, shape (n, m)
        Mass-normalised elastic mode shapes.
    rigid_shapes : ndarray, shape (n, r)
        Mass-normalised rigid-body (zero-frequency) modes found by the solve.
    rigid_eigenvalues : ndarray, shape (r,)
        Their eigenvalues (rad^2/s^2), for the record: ideally 0.
    solver : str
        Direct solver that factorised K - sigma M.
    shift : float
        The shift sigma, rad^2/s^2.
    n_solves : int
        Number of right-hand sides solved.
    timings : dict
        Wall seconds per phase: 'factorisation', 'iteration' (and, for the block method,
        'solves' and 'orthogonalisation' within it), and 'ordering' where the DOFs were
        renumbered for the solve (:mod:`fe.solvers.ordering`).
    """

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    rigid_shapes: np.ndarray
    rigid_eigenvalues: np.ndarray
    solver: str
    shift: float
    n_solves: int
    timings: dict = field(default_factory=dict)

    @property
    def n_rigid(self) -> int:
        return int(self.rigid_shapes.shape[1])

    @property
    def eigenvalues(self) -> np.ndarray:
        """omega^2 of the elastic modes, rad^2/s^2."""
        return (2.0 * np.pi * self.frequencies_hz) ** 2


def fix_signs(shapes: np.ndarray, overwrite: bool = False) -> np.ndarray:
    """Flip each column so that its largest-magnitude entry is positive (a documented, stable rule:
    the first such entry where several tie).

    ``overwrite``: flip the columns of ``shapes`` in place and return it."""
    m = shapes.shape[1]

    def largest(a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        # by row chunks, shared among threads: |shapes| whole was a copy of the block (0.5 GB
        # and 0.6 s with the argmax at 1.1 M DOF, 60 modes)
        chunk = np.abs(shapes[a:b])
        rows = np.argmax(chunk, axis=0)
        return rows + a, chunk[rows, np.arange(m)]

    parts = over_chunks(shapes.shape[0], largest)
    rows = np.array([p[0] for p in parts])
    values = np.array([p[1] for p in parts])
    idx = rows[np.argmax(values, axis=0), np.arange(m)]  # (argmax: the first chunk where chunks tie)
    signs = np.sign(shapes[idx, np.arange(m)])
    signs[signs == 0] = 1.0
    if not overwrite:
        return shapes * signs
    if np.any(signs < 0):
        def flip(a: int, b: int) -> None:
            shapes[a:b] *= signs

        over_chunks(shapes.shape[0], flip)  # (a pass over the block on both threads)
    return shapes


def _shift_invert(
    K: sp.spmatrix, M: sp.spmatrix, k: int, sigma: float, solver: str | None, progress: bool,
    method: str = "block", deflate: np.ndarray | None = None, timings: dict | None = None, factor=None,
    max_subspace: int | None = None, tol: float = DOUBLE_LANCZOS_TOL,
) -> tuple[np.ndarray, np.ndarray, str, int]:
    """The k eigenpairs nearest above ``sigma`` by shift-invert: 'block' Lanczos (to ``tol``) or
    'arpack'.

    ``factor`` is a factorisation of K - sigma M made by the caller (who keeps and frees it)."""
    n = K.shape[0]
    if k >= n:
        raise SolverError(f"{k} modes requested but the model has only {n} free DOFs")
    if method not in ("block", "arpack"):
        raise ValueError(f"unknown eigen method {method!r} (block, arpack)")
    timings = {} if timings is None else timings
    t0 = time.perf_counter()
    owned = factor is None
    if owned:
        A = linear_combination(K, M, -sigma)
        factor = factorize(A, spd=True, solver=solver)
        del A
    t1 = time.perf_counter()
    timings["factorisation"] = t1 - t0
    bar = counter("eigen solves", "solve", progress)
    try:
        if method == "block":
            vals, vecs, count = block_lanczos(
                factor.solve, M, k, sigma, on_block=bar.update, deflate=deflate, timings=timings,
                max_dim=max_subspace, tol=tol,
            )
        else:
            vals, vecs, count = _arpack(K, M, k, sigma, factor, bar)
        timings["iteration"] = time.perf_counter() - t1
    finally:
        bar.close()
        if owned and hasattr(factor, "free"):
            factor.free()
    order = np.argsort(vals)
    if np.any(np.diff(order) != 1):  # (block Lanczos returns them in order: no copy of the vectors)
        vals, vecs = vals[order], vecs[:, order]
    return vals, vecs, factor.name, count


def _mixed_shift_invert(
    K: sp.spmatrix, M: sp.spmatrix, k: int, sigma: float, progress: bool, deflate: np.ndarray, timings: dict,
    zero_level: float, required: bool, max_subspace: int | None = None, scale: float | None = None,
) -> tuple[np.ndarray, np.ndarray, str, int, float] | None:
    """The k lowest eigenpairs outside ``deflate``: single-precision Lanczos, exact refinement.

    Returns eigenvalues, vectors, solver name, solves and the shift used; or None where the
    single-precision factorisation breaks down (a pivot lost to rounding in a badly conditioned
    matrix, as with stiff multipoint couplings) and ``required`` is False: then the caller
    solves in double precision."""
    n = K.shape[0]
    guard = min(max(4, k // 6), n - k - deflate.shape[1] - 1)
    scale = stiffness_scale(K, M) if scale is None else scale
    sigma = min(sigma, -MIXED_SHIFT_SCALE * scale)
    t0 = time.perf_counter()
    try:
        A = linear_combination(K, M, -sigma)
        factor = factorize(A, spd=True, solver="pardiso", precision="single")
        del A
    except SolverError:
        if required:
            raise
        return None
    t1 = time.perf_counter()
    timings["factorisation"] = t1 - t0
    bar = counter("eigen solves", "solve", progress)
    try:
        # the search in single precision like its operator: half the basis memory and traffic
        _, vecs, count = block_lanczos(factor.solve, M, k + guard, sigma, tol=MIXED_LANCZOS_TOL,
                                       on_block=bar.update, deflate=deflate, timings=timings,
                                       max_dim=max_subspace, dtype=np.float32)
        vals, vecs, more, residuals = rayleigh_ritz_refinement(
            K, M, vecs, factor.solve, k, deflate, MIXED_REFINEMENT_TOL, zero_level=zero_level,
            on_block=bar.update, timings=timings,
        )
        timings["iteration"] = time.perf_counter() - t1
    finally:
        bar.close()
        factor.free()
    worst = float(np.max(residuals, initial=0.0))
    timings["largest_relative_residual"] = worst
    if not worst <= MIXED_RESIDUAL_LIMIT:
        if required:
            raise SolverError(f"the mixed-precision modes have a relative residual of {worst:.1e} (limit "
                              f"{MIXED_RESIDUAL_LIMIT:.0e}): solve in double precision")
        return None
    return vals, vecs, "pardiso (single-precision search, exact refinement)", count + more, sigma


def _arpack(K, M, k, sigma, factor, bar) -> tuple[np.ndarray, np.ndarray, int]:
    n = K.shape[0]
    count = [0]

    def apply(x: np.ndarray) -> np.ndarray:
        count[0] += 1
        bar.update(1)
        return factor.solve(x)

    op = spla.LinearOperator((n, n), matvec=apply, dtype=float)
    v0 = np.sin(np.arange(1, n + 1, dtype=float))  # deterministic start: same modes on every run
    try:
        vals, vecs = spla.eigsh(K, k=k, M=M, sigma=sigma, which="LM", OPinv=op, v0=v0, tol=0)
    except spla.ArpackNoConvergence as err:
        raise SolverError(f"eigen solve did not converge: {len(err.eigenvalues)} of {k} modes found") from None
    return vals, vecs, count[0]


def stiffness_scale(K: sp.spmatrix, M: sp.spmatrix) -> float:
    """The model's own omega^2 scale, mean(diag K / diag M), rad^2/s^2."""
    return float(np.mean(K.diagonal() / M.diagonal()))


def rigid_threshold(K: sp.spmatrix, M: sp.spmatrix, rigid_tolerance: float, scale: float | None = None) -> float:
    """omega^2 below which a mode counts as rigid: a fraction of the model's own scale diag K / diag M
    (``scale``, :func:`stiffness_scale`, where the caller has it)."""
    return rigid_tolerance * (stiffness_scale(K, M) if scale is None else scale)


#: modes asked for beyond a Sturm count, so that the highest one found lies above the range
STURM_GUARD = 2


def eigenvalues_below(K: sp.spmatrix, M: sp.spmatrix, limit: float, solver: str | None = None,
                      fill_order: np.ndarray | None = None) -> int | None:
    """How many eigenvalues of K x = lambda M x lie below ``limit`` (rad^2/s^2): the Sturm count.

    By Sylvester's law of inertia they are the negative pivots of an LDL^T factor of K - limit M
    (one indefinite PARDISO factorisation, freed here). It tells an eigen solve how many modes a
    frequency range holds before it starts, and checks afterwards that none was missed. Returns
    None where no sure count can be had: without PARDISO, or when a pivot had to be perturbed
    (``limit`` within rounding of an eigenvalue). ``fill_order``: a fill-reducing order of K's node
    blocks for the factor (:func:`fe.solvers.linear.factorize`)."""
    if (solver or default_solver()) != "pardiso":
        return None
    try:
        factor = factorize(linear_combination(K, M, -limit), spd=False, solver="pardiso",
                           fill_order=fill_order)
    except SolverError:
        return None  # exactly singular: limit is an eigenvalue
    try:
        positive, negative, perturbed = factor.inertia
    finally:
        factor.free()
    return negative if perturbed == 0 and positive + negative == K.shape[0] else None


def check_sturm_count(frequencies_hz: np.ndarray, fmax_hz: float, count: int | None, what: str) -> None:
    """Raise :class:`SolverError` if an eigen solve found other than ``count`` (a Sturm count,
    :func:`eigenvalues_below`; None: nothing to check) of ``what`` at or below ``fmax_hz``."""
    found = int(np.sum(np.asarray(frequencies_hz) <= fmax_hz))
    if count is not None and found != count:
        raise SolverError(f"the {what} solve found {found} modes below {fmax_hz:g} Hz where the Sturm count "
                          f"has {count}: a mode was missed")


def _columns(parts: list[np.ndarray], index: np.ndarray) -> np.ndarray:
    """Columns ``index`` of the blocks ``parts`` side by side: a whole block itself where they
    are exactly its columns in order (the usual case: no copy), else a gathered copy."""
    start = 0
    for part in parts:
        if np.array_equal(index, np.arange(start, start + part.shape[1])):
            return part
        start += part.shape[1]
    return np.hstack(parts)[:, index]


def _mass_normalise(vecs: np.ndarray, M: sp.spmatrix) -> np.ndarray:
    """The columns of a fresh array ``vecs`` scaled in place to unit M-norm."""
    norms = np.sqrt(np.einsum("ij,ij->j", vecs, block_product(M) @ vecs))
    vecs /= norms
    return vecs


@reproducible_dense_algebra()
def free_modes(
    K: sp.spmatrix,
    M: sp.spmatrix,
    n_modes: int,
    shift: float = DEFAULT_SHIFT,
    solver: str | None = None,
    rigid_tolerance: float = RIGID_TOLERANCE,
    expected_rigid: int = 6,
    progress: bool = False,
    method: str = "block",
    rigid_modes: np.ndarray | None = None,
    factor=None,
    precision: str = "auto",
    max_subspace: int | None = None,
    flexibility=None,
    lanczos_tol: float = DOUBLE_LANCZOS_TOL,
) -> Modes:
    """The lowest ``n_modes`` elastic modes of an unsupported body, and its rigid-body modes.

    Parameters
    ----------
    K, M : sparse matrices, shape (n, n)
        Stiffness (N/m) and mass (kg).
    n_modes
        Number of elastic modes wanted.
    shift
        sigma < 0, rad^2/s^2.
    expected_rigid
        Rigid-body modes a free body must show (6); a different count is a :class:`SolverError`.
    method
        'block' (block shift-invert Lanczos with block solves, the default) or 'arpack'.
    rigid_modes : ndarray (n, 6), optional
        The exact rigid-body modes (:func:`fe.mass_properties.rigid_body_modes`). With them the
        block solver deflates these and searches only the elastic spectrum, which converges
        faster and to full accuracy; they must have zero strain energy, and any further
        zero-energy mode found is still reported as a mechanism.
    factor
        A factorisation of K - shift M to use (and leave alive) instead of making one, so that a
        caller can share it with other solves (:class:`reduction.inertia_relief.InertiaRelief`).
    precision
        'mixed' (single-precision search, exact refinement; PARDISO, block method, rigid modes
        given, no ``factor`` or ``flexibility``), 'double', or 'auto': mixed where it applies, else double.
    max_subspace
        Largest Lanczos subspace, vectors (block method; default max(8 k, 200) for k wanted
        pairs): it bounds the memory (n x max_subspace doubles); too small a space is a
        :class:`SolverError` naming the pairs that converged.
    flexibility
        Instead of a factor of K - shift M: an object whose ``solve(F)`` (F of shape (n, b))
        returns the elastic static response G F = (I - R R^T M) K_support^-1 (I - M R R^T) F
        of the free body held on a statically determinate support (and whose ``name`` is that
        of its solver), shared with the caller's static solves
        (:class:`reduction.inertia_relief.InertiaRelief`). The search then runs at shift 0 on
        G M, whose rigid modes are exactly 0 rather than 1 / |shift|; ``rigid_modes`` are needed
        and are the rigid modes of the result, and ``shift`` is not used.
    lanczos_tol
        The relative Lanczos residual at which a double-precision block search stops (the mixed
        search has its own, MIXED_LANCZOS_TOL). The eigenvalues' error is about its square, the
        vectors' relative residual about itself: a reduction basis needs about 1e-6, which takes
        a sixth fewer solves than the default.

    Raises
    ------
    SolverError
        Not exactly ``expected_rigid`` near-zero modes (mechanism or disconnected parts), or no
        convergence.
    """
    if factor is None and flexibility is None:
        # the solve works in a banded DOF order where the caller's is scattered (products of
        # tall blocks then read nearby rows: a fifth off the whole solve at 1.1 M DOF), and its
        # modes come back in the caller's order
        t0 = time.perf_counter()
        order = locality_order(K)
        if order is not None:
            K_ordered = permute_symmetric(K, order)
            M_ordered = permute_symmetric(M, order)
            seconds = time.perf_counter() - t0
            modes = _free_modes(K_ordered, M_ordered, n_modes, shift, solver, rigid_tolerance, expected_rigid,
                                progress, method, None if rigid_modes is None else np.asarray(rigid_modes)[order],
                                None, precision, max_subspace, None, lanczos_tol)
            del K_ordered, M_ordered
            t0 = time.perf_counter()
            position = inverse_order(order)
            shapes, rigid_shapes = modes.shapes[position], modes.rigid_shapes[position]
            modes.timings["ordering"] = seconds + time.perf_counter() - t0
            return replace(modes, shapes=shapes, rigid_shapes=rigid_shapes)
    return _free_modes(K, M, n_modes, shift, solver, rigid_tolerance, expected_rigid, progress, method,
                       rigid_modes, factor, precision, max_subspace, flexibility, lanczos_tol)


def _free_modes(K, M, n_modes, shift, solver, rigid_tolerance, expected_rigid, progress, method, rigid_modes,
                factor, precision, max_subspace, flexibility, lanczos_tol) -> Modes:
    """:func:`free_modes` in the DOF order given."""
    if flexibility is not None:
        if rigid_modes is None or factor is not None:
            raise ValueError("a flexibility operator needs the rigid modes, and no factor beside it")
        shift = 0.0
    elif shift >= 0:
        raise ValueError("the shift of a free-free solve must be negative")
    if precision not in ("auto", "mixed", "double"):
        raise ValueError(f"unknown precision {precision!r} (auto, mixed, double)")
    mixed_applies = (factor is None and flexibility is None and rigid_modes is not None and method == "block"
                     and (solver or default_solver()) == "pardiso")
    if precision == "mixed" and not mixed_applies:
        raise ValueError("mixed precision needs PARDISO, the block method, rigid_modes and no given factor "
                         "or flexibility")
    mixed = precision == "mixed" or (precision == "auto" and mixed_applies)
    timings: dict = {}
    scale = stiffness_scale(K, M)
    threshold = rigid_threshold(K, M, rigid_tolerance, scale)
    if rigid_modes is not None and (method == "block" or flexibility is not None):
        # (with a flexibility, ARPACK too searches the elastic modes only: G M R = 0)
        X = np.asarray(rigid_modes, dtype=float)
        X, _, _ = m_orthonormalise(X, M @ X, np.linalg.norm(X))
        energy = np.einsum("ij,ij->j", X, K @ X)
        if np.abs(energy).max() > threshold:
            raise SolverError(
                "the rigid-body modes have strain energy: the body is held somewhere "
                f"(largest omega^2 {np.abs(energy).max():.3g} rad^2/s^2)"
            )
        result = None
        if mixed:
            if n_modes >= K.shape[0] - X.shape[1] - 1:
                raise SolverError(f"{n_modes} modes requested but the model has only {K.shape[0]} free DOFs")
            result = _mixed_shift_invert(K, M, n_modes, shift, progress, X, timings, threshold,
                                         required=precision == "mixed", max_subspace=max_subspace, scale=scale)
        if result is not None:
            vals, vecs, name, count, shift = result
        else:
            vals, vecs, name, count = _shift_invert(
                K, M, n_modes, shift, solver, progress, method, deflate=X, timings=timings,
                factor=factor if flexibility is None else flexibility, max_subspace=max_subspace,
                tol=lanczos_tol,
            )
        vals = np.concatenate([energy, vals])
        parts = [X, vecs]  # the deflated rigid modes, then the solver's (not stacked: half a GB at 1.1 M DOF)
        k = n_modes + X.shape[1]
    else:
        k = n_modes + expected_rigid
        vals, vecs, name, count = _shift_invert(K, M, k, shift, solver, progress, method, timings=timings,
                                                factor=factor, max_subspace=max_subspace, tol=lanczos_tol)
        parts = [vecs]
    rigid = np.abs(vals) < threshold
    n_rigid = int(rigid.sum())
    if n_rigid != expected_rigid:
        hint = (
            "a mechanism or parts that are not connected"
            if n_rigid > expected_rigid
            else "the body is held somewhere or the tolerance is too tight"
        )
        found = ", ".join(f"{_hz(v):.3g}" for v in np.sort(np.abs(vals))[: expected_rigid + 3])
        at_least = "at least " if n_rigid == k else ""
        raise SolverError(
            f"free-free solve found {at_least}{n_rigid} rigid-body modes instead of {expected_rigid} "
            f"({hint}); lowest frequencies {found} Hz"
        )
    # one copy of the elastic columns, in frequency order, normalised and signed in place
    # (at 1.1 M DOF, 60 modes, each further copy of the block costs half a gigabyte and a second)
    elastic = np.flatnonzero(~rigid)[np.argsort(vals[~rigid])]
    shapes = _columns(parts, elastic)
    if method != "block":
        # the block solver's vectors are Ritz vectors of an M-orthonormal basis, so M-orthonormal to
        # rounding already (a further normalisation cost 1.3 s at 1.1 M DOF, 60 modes); ARPACK's
        # are normalised here
        shapes = _mass_normalise(shapes, M)
    return Modes(
        frequencies_hz=_hz(vals[elastic]),
        shapes=fix_signs(shapes, overwrite=True),
        rigid_shapes=_mass_normalise(_columns(parts, np.flatnonzero(rigid)), M),
        rigid_eigenvalues=vals[rigid],
        solver=name,
        shift=shift,
        n_solves=count,
        timings=timings,
    )


def constrained_modes(
    K: sp.spmatrix,
    M: sp.spmatrix,
    n_modes: int,
    constraints: Constraints,
    shift: float = DEFAULT_SHIFT,
    solver: str | None = None,
    rigid_tolerance: float = RIGID_TOLERANCE,
    progress: bool = False,
    method: str = "block",
    factor=None,
) -> Modes:
    """The lowest ``n_modes`` elastic modes of a constrained body (u = T v; offsets are ignored).

    Rigid-body modes the constraints leave free (a bar held only sideways keeps its axial
    translation) are found, reported in ``rigid_shapes`` and not counted in ``n_modes``.

    ``factor``: a factorisation of K_r - shift M_r on the constrained DOFs, made (and freed) by the
    caller, who can then share it between several solves (a held body may use shift = 0).
    """
    Kr, T, _ = reduce_system(K, constraints)
    Mr = reduce_system(M, constraints)[0]
    if factor is not None and getattr(factor, "n", Kr.shape[0]) != Kr.shape[0]:
        raise ValueError(f"the factor has {factor.n} rows, the constrained system {Kr.shape[0]}")
    # enough vectors to step past any remaining rigid modes (at most six)
    k = min(n_modes + 6, Kr.shape[0] - 1)
    timings: dict = {}
    vals, vecs, name, count = _shift_invert(Kr, Mr, k, shift, solver, progress, method, timings=timings,
                                            factor=factor)
    rigid = np.abs(vals) < rigid_threshold(Kr, Mr, rigid_tolerance)
    elastic = np.flatnonzero(~rigid)[:n_modes]
    if elastic.size < n_modes:
        raise SolverError(f"only {elastic.size} elastic modes could be found, {n_modes} requested")
    shapes = _mass_normalise(T @ vecs[:, elastic], M)
    return Modes(
        frequencies_hz=_hz(vals[elastic]),
        shapes=fix_signs(shapes, overwrite=True),
        rigid_shapes=_mass_normalise(T @ vecs[:, rigid], M),
        rigid_eigenvalues=vals[rigid],
        solver=name,
        shift=shift,
        n_solves=count,
        timings=timings,
    )


def _hz(omega2: np.ndarray) -> np.ndarray:
    return np.sqrt(np.abs(omega2)) / (2.0 * np.pi)
