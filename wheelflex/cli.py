"""The ``wheelflex`` command.

Every subcommand turns an :class:`~wheelflex.errors.InputError` or
:class:`~wheelflex.errors.SolverError` into one line on stderr and exit status 2, and writes its
outputs atomically, so a failed run leaves no partial or overwritten file.
"""

from __future__ import annotations

import argparse
import signal
import sys
from contextlib import contextmanager
from typing import Iterator, Sequence

from . import __version__
from .errors import PENDING_SIGNALS, InputError, SolverError, raise_if_interrupted, signal_received
from .threads import reproducible_dense_algebra


def _add_modes(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "modes",
        help="natural frequencies of a volume mesh (free-free unless --fix is given)",
        description="Natural frequencies of a solid: a mesh file, a wheelset (--preset, --spec, "
        "--cad) meshed on the fly with its materials, or, with none of these, the built-in "
        "reference cylinder (L = 2 m, D = 0.2 m, steel).",
    )
    p.add_argument("mesh", nargs="?", help="volume mesh (.msh, .vtu, .vtk, .inp, ...)")
    p.add_argument("--preset", help="a shipped wheelset: standard, locomotive, freight")
    p.add_argument("--spec", help="a wheelset spec file (TOML)")
    p.add_argument("--cad", metavar="FILE", help="a CAD wheelset (STEP, IGES, BREP, STL, OBJ), with --map")
    p.add_argument("--map", metavar="MAP.toml", help="names and materials of the CAD's parts and faces")
    p.add_argument("-n", "--n-modes", type=int, default=12, help="elastic modes to compute (default 12)")
    p.add_argument("--order", type=int, choices=(1, 2), help="element order; 2 elevates a linear mesh")
    p.add_argument(
        "--material", action="append", default=[], metavar="[BLOCK=]E,NU,RHO",
        help="material in SI units for all blocks or one named block (repeatable); default steel 210e9,0.3,7850",
    )
    p.add_argument(
        "--fix", action="append", default=[], metavar="GROUP[:xyz]",
        help="hold the nodes of a group (all components, or the ones listed); repeatable",
    )
    p.add_argument("--size", type=float, help="element size when meshing here, m (cylinder 0.04, wheelsets: the spec's)")
    p.add_argument("--solver", choices=("pardiso", "superlu"), help="sparse direct solver (default: fastest available)")
    p.add_argument("--max-subspace", type=int, metavar="N",
                   help="largest Lanczos subspace, vectors (bounds memory: DOFs x N doubles; default max(8 n, 200))")
    p.add_argument("--json", metavar="OUT", help="write frequencies and mass as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display (default when stderr is not a terminal)")
    p.add_argument("--progress", action="store_true", help="show progress even when stderr is not a terminal")
    p.set_defaults(run=_run_modes)


def _materials(specs: list[str], block_names: tuple[str, ...], known: dict | None = None):
    """Block -> material: a block's --material, else a global --material, else the wheelset's own
    material for that block, else steel."""
    from fe.materials import STEEL, parse_material

    overall = None
    named = {}
    for spec in specs:
        if "=" in spec:
            block, text = spec.split("=", 1)
            if block not in block_names:
                raise InputError(f"no volume block {block!r} (blocks: {', '.join(block_names)})", "--material", block)
            named[block] = parse_material(text, f"--material {block}")
        else:
            overall = parse_material(spec)
    known = known or {}
    return {b: named.get(b) or overall or known.get(b) or STEEL for b in block_names}


def _constraints(mesh, specs: list[str]):
    from fe.solvers.constraints import Constraints, dofs_of
    import numpy as np

    if not specs:
        return None
    dofs = []
    for spec in specs:
        group, _, comps = spec.partition(":")
        comps = comps or "xyz"
        if not comps or set(comps) - set("xyz") or len(set(comps)) != len(comps):
            raise InputError(f"components must be letters from xyz, got {comps!r}", "--fix", spec)
        nodes = mesh.group_nodes(group)
        dofs.append(dofs_of(nodes, comps))
    return Constraints(mesh.n_dofs).fix(np.unique(np.concatenate(dofs)))


def source_mesh(args: argparse.Namespace, show: bool, command: str):
    """(mesh, the wheelset's own materials or None) from a mesh file or a wheelset (--preset,
    --spec, --cad); (None, None) when neither is given."""
    from fe.mesh import read_mesh
    from fe.progress import step

    wheelset = args.preset or args.spec or args.cad
    if wheelset and args.mesh:
        raise InputError("give a mesh file or a wheelset (--preset, --spec, --cad), not both", command, args.mesh)
    if wheelset:
        from .mesh_command import wheelset_mesh

        mesh, materials, *_ = wheelset_mesh(args, show)
        return mesh, materials
    if args.mesh:
        with step(f"reading {args.mesh}", show):
            return read_mesh(args.mesh), None
    return None, None


@contextmanager
def about_model(source: str) -> Iterator[None]:
    """Name the model's file in a solver failure (a solver sees matrices, not files)."""
    try:
        yield
    except SolverError as err:
        raise SolverError(f"{source}: {err}") from None


def _run_modes(args: argparse.Namespace) -> int:
    import numpy as np

    from fe.assembly import assemble
    from fe.mass_properties import mass_properties, rigid_body_modes
    from fe.mesh import Tet10, elevate_order
    from fe.progress import step
    from fe.solvers import constrained_modes, free_modes
    from fe.solvers.linear import default_solver

    show = (args.progress or sys.stderr.isatty()) and not args.quiet
    if args.n_modes < 1:
        raise InputError(f"must be at least 1, got {args.n_modes}", "-n")
    mesh, named_materials = source_mesh(args, show, "wheelflex modes")
    if mesh is None:
        from meshes.primitives import cylinder

        size = 0.04 if args.size is None else args.size
        if not size > 0:
            raise InputError(f"must be positive, got {size}", "--size")
        with step("meshing the built-in cylinder", show):
            mesh = cylinder(size=size, order=args.order or 2)
    elif args.mesh:
        if args.order == 2:
            mesh = elevate_order(mesh)
        elif args.order == 1 and mesh.element is Tet10:
            raise InputError("--order 1 asked for, but the mesh is quadratic (tetra10)", args.mesh, "cells")
    materials = _materials(args.material, mesh.block_names, named_materials)
    constraints = _constraints(mesh, args.fix)
    with step(f"assembling {mesh.n_dofs} DOFs ({mesh.n_elements} {mesh.element.__name__})", show):
        fem = assemble(mesh, materials, progress=show)
        props = mass_properties(mesh, materials)
    solver = args.solver or default_solver()
    if args.max_subspace is not None and args.max_subspace < args.n_modes:
        raise InputError(f"must be at least the {args.n_modes} modes asked for, got {args.max_subspace}", "--max-subspace")
    with step(f"eigen solve, {args.n_modes} modes ({solver})", show), about_model(mesh.source):
        if constraints is None:
            rigid = rigid_body_modes(mesh.nodes, props.centre_of_mass)
            modes = free_modes(fem.K, fem.M, args.n_modes, solver=solver, progress=show, rigid_modes=rigid,
                               max_subspace=args.max_subspace)
        else:
            modes = constrained_modes(fem.K, fem.M, args.n_modes, constraints, solver=solver, progress=show)

    print(f"mesh      {mesh.source}")
    print(f"model     {mesh.n_nodes} nodes, {mesh.n_elements} {mesh.element.__name__} elements, {mesh.n_dofs} DOFs")
    print(f"mass      {props.mass:.6g} kg, centre of mass {np.array2string(props.centre_of_mass, precision=4)} m")
    print(f"support   {'free-free' if constraints is None else ', '.join(args.fix)}; {modes.n_rigid} rigid-body modes")
    t = modes.timings
    print(f"solver    {modes.solver}, shift {modes.shift:.4g} rad^2/s^2, {modes.n_solves} solves, "
          f"factorisation {t.get('factorisation', 0):.1f} s, iteration {t.get('iteration', 0):.1f} s")
    print()
    print(f"{'mode':>4}  {'frequency Hz':>14}")
    for i, f in enumerate(modes.frequencies_hz, start=1):
        print(f"{i:>4}  {f:>14.4f}")
    if args.json:
        from .io import write_json

        write_json(args.json, {
            "frequencies_hz": [float(f) for f in modes.frequencies_hz],
            "n_rigid": modes.n_rigid,
            "mass_kg": props.mass,
            "n_dofs": mesh.n_dofs,
        })
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (argparse prints the usage first), exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wheelflex", description="Railway wheelset to validated flexible body.")
    parser.add_argument("--version", action="version", version=f"wheelflex {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_modes(sub)
    from .mesh_command import add_mesh_command

    add_mesh_command(sub)
    from .reduce_command import add_reduce_commands

    add_reduce_commands(sub)
    from .mbs_command import add_mbs_commands

    add_mbs_commands(sub)
    from .stress_command import add_stress_command

    add_stress_command(sub)
    from .report import add_report_command

    add_report_command(sub)
    from .demo import add_demo_command

    add_demo_command(sub)
    from .sweep_command import add_sweep_command

    add_sweep_command(sub)
    return parser


def _raise_interrupted(signum: int, frame) -> None:
    signal_received(signum)


@contextmanager
def _signals_as_exceptions() -> Iterator[None]:
    """SIGINT and SIGTERM become :class:`Interrupted` while a command runs, so that a stopped run
    unwinds like a failed one: temporary files are removed and earlier outputs stay as they were
    (by default SIGTERM would end the process on the spot and leave its temporary files)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
        raise_if_interrupted()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    PENDING_SIGNALS.clear()
    try:
        with _signals_as_exceptions(), reproducible_dense_algebra():
            return args.run(args)
    except (InputError, SolverError) as err:
        print(f"wheelflex: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head or less, which stopped reading
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception:
        if not PENDING_SIGNALS:
            raise
        # a library that turned the stop into its own error (gmsh: "wrong mesh element size")
        return _interrupted(PENDING_SIGNALS[-1])
    except KeyboardInterrupt as exc:  # Ctrl-C outside main()'s handler keeps the plain exception
        return _interrupted(getattr(exc, "signum", signal.SIGINT))


def _interrupted(signum: int) -> int:
    """The stop's one line on stderr; exit status 128 + the signal number."""
    print(f"wheelflex: interrupted ({signal.Signals(signum).name}); earlier outputs are untouched", file=sys.stderr)
    return 128 + signum

if __name__ == "__main__":
    sys.exit(main())
