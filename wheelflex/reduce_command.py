"""``wheelflex reduce`` (a mesh or wheelset to a reduced, checked flexible-body file),
``wheelflex check`` (its frequency table, exit 1 if it fails) and ``wheelflex info`` (a summary)."""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from .errors import InputError


def add_reduce_commands(sub: argparse._SubParsersAction) -> None:
    from .mesh_command import add_source_arguments

    p = sub.add_parser(
        "reduce",
        help="reduce a mesh or wheelset to a checked flexible body (Craig-Bampton or modal + residual flexibility)",
        description="Reduce a free body: interfaces (wheelsets: RBE3 journals and tread-ring nodes by default), "
        "a basis, the frequency check against the full FE model, static checks, stress modes, spin terms and, "
        "for wheelsets, the three-body static-flexibility parameters.",
    )
    p.add_argument("mesh", nargs="?", help="volume mesh (.msh, .vtu, .inp, ...); or use --preset/--spec/--cad")
    add_source_arguments(p, spec_positional=False)
    p.add_argument("--method", choices=("cb", "irm"), default="irm",
                   help="cb: Craig-Bampton; irm: free-free modes + inertia-relief attachment modes (default)")
    p.add_argument("--modes", type=int, default=None, help="normal modes to keep (default 30)")
    p.add_argument("--fmax", type=float, help="keep every mode below this frequency, Hz (cb: fixed-interface modes to 4x)")
    p.add_argument("--interface", action="append", default=[], metavar="NAME:GROUP:rbe2|rbe3|nodes",
                   help="an interface on a mesh group (repeatable); added to the wheelset defaults")
    p.add_argument("--no-default-interfaces", action="store_true",
                   help="do not add the wheelset interfaces (journal_left/right RBE3, tread_ring_left/right nodes)")
    p.add_argument("--tread-harmonics", type=int, metavar="N",
                   help="load the tread rings with cos/sin n theta patterns, n = 0..N, instead of node-set interfaces")
    p.add_argument("--frequency-response", nargs="?", const="auto", metavar="HZ",
                   help="irm: frequency-response attachment modes at this frequency (default: at omega_1 / sqrt 2)")
    p.add_argument("--stress-groups", nargs="+", metavar="G", help="node groups or volume blocks for stress modes (default: the axle surface)")
    p.add_argument("--material", action="append", default=[], metavar="[BLOCK=]E,NU,RHO",
                   help="material of all blocks or one block (SI); default the wheelset's, else steel")
    damping = p.add_mutually_exclusive_group()
    damping.add_argument("--damping", type=float, default=0.0, metavar="ZETA", help="modal damping ratio of every mode")
    damping.add_argument("--rayleigh", metavar="ALPHA,BETA", help="Rayleigh damping C = alpha M + beta K")
    p.add_argument("--check-modes", type=int, help="full free-free modes to check against (default: all in the valid range; 0: none)")
    p.add_argument("--threshold", type=float, default=5.0, metavar="PCT", help="largest frequency error allowed, %% (default 5)")
    p.add_argument("--full-field", action="store_true",
                   help="also store every vector and its stress modes at every FE node (large; for stress maps, Exudyn --full)")
    p.add_argument("--no-rotating", action="store_true", help="skip the spin terms (saves one assembly)")
    p.add_argument("--solver", choices=("pardiso", "superlu"), help="sparse direct solver (default: fastest available)")
    p.add_argument("-o", "--output", required=True, metavar="BODY.h5", help="flexible-body file to write (HDF5)")
    p.add_argument("--json", metavar="CHECK.json", help="write the frequency check as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    p.add_argument("--progress", action="store_true", help="show progress even when stderr is not a terminal")
    p.set_defaults(run=run_reduce)

    c = sub.add_parser("check", help="print a reduced body's frequency check; exit 1 if it fails",
                       description="The frequency table of a reduced body (full FE against reduced, paired by MAC).")
    c.add_argument("body", help="flexible-body file (.h5 from wheelflex reduce)")
    c.add_argument("--threshold", type=float, help="largest frequency error allowed, %% (default: the one it was reduced with)")
    c.add_argument("--json", metavar="OUT", help="write the check as JSON")
    c.set_defaults(run=run_check)

    i = sub.add_parser("info", help="summary of a flexible-body file",
                       description="Nodes, modes with labels and frequencies, interfaces, mass and check result.")
    i.add_argument("body", help="flexible-body file (.h5)")
    i.set_defaults(run=run_info)

    e = sub.add_parser("export", help="export a flexible-body file to another tool's format",
                       description="Export a flexible-body file: vtu (ParaView: display surface with every mode shape), "
                       "exudyn (ObjectFFRFreducedOrderInterface HDF5 file), sid (SID_FEM text for SIMPACK and other MBS codes), "
                       "mbdyn (modal .fem for MBDyn's modal joint).")
    e.add_argument("body", help="flexible-body file (.h5)")
    e.add_argument("--to", required=True, choices=("vtu", "exudyn", "sid", "mbdyn"), help="target format")
    e.add_argument("--full", action="store_true",
                   help="exudyn: also write the whole FE model for FEMinterface().LoadFromFile as OUT_fem.hdf5 "
                   "(body reduced with --full-field)")
    e.add_argument("--rotation", default="euler-parameters", choices=("euler-parameters", "rotation-vector", "rxyz"),
                   help="exudyn: rigid-body node type of the floating frame (default Exudyn's Euler parameters)")
    e.add_argument("-o", "--output", required=True, help="file to write")
    e.set_defaults(run=run_export)


def _rayleigh(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        alpha, beta = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"expected ALPHA,BETA, got {text!r}", "--rayleigh") from None
    if alpha < 0 or beta < 0:
        raise InputError("alpha and beta must not be negative", "--rayleigh", text)
    return alpha, beta


def _shift(text: str | None) -> float | str | None:
    """--frequency-response HZ as omega^2 (rad^2/s^2), or 'auto'."""
    if text is None or text == "auto":
        return text
    try:
        hz = float(text)
    except ValueError:
        raise InputError(f"expected a frequency in Hz, got {text!r}", "--frequency-response") from None
    if not hz > 0:
        raise InputError(f"must be positive, got {hz}", "--frequency-response")
    return (2 * 3.141592653589793 * hz) ** 2


def run_reduce(args: argparse.Namespace) -> int:
    from fe.assembly import assemble
    from fe.progress import step
    from reduction.pipeline import ReductionOptions, reduce_model

    from .cli import _materials, source_mesh

    show = (args.progress or sys.stderr.isatty()) and not args.quiet
    if not args.output.endswith(".h5"):
        raise InputError("the flexible-body file is HDF5: give a name ending in .h5", "-o", args.output)
    if args.modes is not None and args.modes < 1:
        raise InputError(f"must be at least 1, got {args.modes}", "--modes")
    if args.check_modes is not None and args.check_modes < 0:
        raise InputError(f"must not be negative, got {args.check_modes}", "--check-modes")
    if not 0 <= args.damping < 1:
        raise InputError(f"must be in [0, 1), got {args.damping}", "--damping")
    if not args.threshold > 0:
        raise InputError(f"must be positive, got {args.threshold}", "--threshold")
    options = ReductionOptions(
        method=args.method, n_modes=args.modes if args.modes or args.fmax else 30, fmax_hz=args.fmax,
        interfaces=tuple(args.interface), default_interfaces=not args.no_default_interfaces,
        tread_harmonics=args.tread_harmonics, stress_groups=tuple(args.stress_groups) if args.stress_groups else None,
        check_modes=args.check_modes, threshold_pct=args.threshold, damping_ratio=args.damping,
        rayleigh=_rayleigh(args.rayleigh), rotating=not args.no_rotating, solver=args.solver,
        frequency_response=_shift(args.frequency_response), full_field=args.full_field,
    )
    mesh, known = source_mesh(args, show, "wheelflex reduce")
    if mesh is None:
        raise InputError("give a mesh file or a wheelset (--preset, --spec, --cad)", "wheelflex reduce", "mesh")
    materials = _materials(args.material, mesh.block_names, known)
    with step(f"assembling {mesh.n_dofs} DOFs", show):
        handed = [assemble(mesh, materials, progress=show)]
    from .cli import about_model

    with about_model(mesh.source):
        # handed over in a list: the reduction drops the assembled stiffness once it has coupled it
        body = reduce_model(handed, materials, options, progress=show)
    from formats.body_file import write_body

    write_body(body, args.output, mesh.nodes, input_files=_hashes(args))
    if args.json and body.check is not None:
        from .io import write_json

        write_json(args.json, body.check.to_json())
    print(f"body      {args.output} from {mesh.source}")
    print(f"model     {mesh.n_dofs} DOFs, mass {body.mass:.6g} kg; basis {body.method}, "
          f"{body.eigenvalues.size} vectors ({body.n_rigid} rigid), {body.dropped} dependent dropped")
    for itf in body.interfaces:
        print(f"interface {itf.name}: {itf.kind} on {itf.group or 'nodes'} ({itf.nodes.size} nodes, {itf.n_dofs} DOFs)")
    if body.load_labels:
        print(f"tread     {len(body.load_labels)} harmonic load patterns")
    print()
    if body.check is not None:
        print(body.check.table())
    if body.static:
        worst = max(body.static, key=lambda s: abs(s.error_pct))
        print(f"static    {len(body.static)} deflections, largest error {worst.error_pct:+.3f} % ({worst.name})")
        if body.load_labels and "between nodes" in worst.name:
            print("          (tread harmonics carry the global response to a contact force, not the local "
                  "deflection under a point load; hold the ring nodes, the default, for that)")
    if body.flexibility is not None:
        print(body.flexibility.summary())
    if body.stress_nodes.size:
        print(f"stress    modes at {body.stress_nodes.size} nodes")
    return 0


def _hashes(args: argparse.Namespace) -> dict[str, str]:
    """SHA-256 of every input file (provenance)."""
    import hashlib

    out = {}
    for path in (args.mesh, args.spec, args.cad, args.map):
        if path and os.path.isfile(path):
            with open(path, "rb") as fh:
                out[os.path.abspath(path)] = hashlib.sha256(fh.read()).hexdigest()
    return out


def _check_of(body, threshold: float | None = None):
    from reduction.check import FrequencyCheck, ModePair

    c = body.check
    pairs = tuple(ModePair(float(a), float(b), float(e), float(m), lab or None)
                  for a, b, e, m, lab in zip(c["fe_hz"], c["reduced_hz"], c["error_pct"], c["mac"], c["label"]))
    return FrequencyCheck(pairs, c["threshold_pct"] if threshold is None else threshold)


def run_check(args: argparse.Namespace) -> int:
    from formats.body_file import read_body

    body = read_body(args.body)
    if body.check is None:
        raise InputError("the body was reduced without a frequency check (--check-modes 0)", args.body, "check")
    if args.threshold is not None and not args.threshold > 0:
        raise InputError(f"must be positive, got {args.threshold}", "--threshold")
    check = _check_of(body, args.threshold)
    print(f"body      {args.body}: {body.method}, {body.n_vectors} vectors, from {body.source}")
    print(check.table())
    if args.json:
        from .io import write_json

        write_json(args.json, check.to_json())
    return 0 if check.passed else 1


def run_info(args: argparse.Namespace) -> int:
    from formats.body_file import read_body

    b = read_body(args.body)
    stored = {int(n) for itf in b.interfaces for n in itf.nodes} | {int(n) for r in b.rings for n in r.nodes}
    stored |= {int(n) for n in b.stress_nodes}
    print(f"body        {args.body} (format {b.version}, {b.provenance.get('tool', '')})")
    print(f"source      {b.source}; {b.n_dofs} FE DOFs, basis {b.method}")
    print(f"mass        {b.mass:.6g} kg, centre of mass {np.array2string(b.centre_of_mass, precision=4)} m")
    print(f"inertia     diag {np.array2string(np.diag(b.inertia), precision=5)} kg m^2 about the centre of mass")
    print(f"nodes       {len(stored)} stored (interfaces, rings, stress), {b.surface_nodes.size} on the display surface")
    for itf in b.interfaces:
        print(f"interface   {itf.name}: {itf.kind} on {itf.group or 'nodes'}, {itf.nodes.size} nodes, "
              f"master at {np.array2string(itf.point, precision=4)} m")
    for r in b.rings:
        print(f"ring        {r.name}: {r.nodes.size} nodes, radius {r.radius:.4f} m at y = {r.y:.4f} m")
    print(f"vectors     {b.n_vectors} ({b.n_rigid} rigid); stress modes at {b.stress_nodes.size} nodes")
    if b.invariants is not None:
        print("invariants  Ct, Cr, S, J1, Gr, Ge, Oe and the second-order term (SID set, see the format document)")
    if b.full_field is not None:
        print(f"full field  every vector and stress mode at all {b.full_field['nodes'].size} nodes, "
              f"{b.full_field['cells'].shape[0]} elements")
    if b.check is not None:
        c = b.check
        print(f"check       {len(c['fe_hz'])} modes, largest error {c['max_error_pct']:.3f} % "
              f"(threshold {c['threshold_pct']:g} %): {'pass' if c['pass'] else 'FAIL'}")
    print()
    print(f"{'mode':>4}  {'frequency Hz':>13}  label")
    for k, (f, lab) in enumerate(zip(b.frequencies_hz, b.labels[b.n_rigid:]), start=1):
        if k > 40:
            print(f"... {b.frequencies_hz.size - 40} more up to {b.frequencies_hz[-1]:.1f} Hz")
            break
        print(f"{k:>4}  {f:>13.3f}  {lab}")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from formats.body_file import read_body
    from formats.paraview import export_vtu

    if args.to == "exudyn":
        from formats.exudyn import export_exudyn

        body = read_body(args.body)
        full_path = args.output[: -len(".hdf5")] + "_fem.hdf5"
        if args.full and (body.full_field is None or "stiffness" not in body.full_field):
            raise InputError("the whole FE model is not in this body file: reduce with --full-field", args.body, "--full")
        counts = export_exudyn(body, args.output, args.rotation)
        print(f"wrote {args.output}: {counts['nodes']} nodes, {counts['modes']} elastic modes, "
              f"{counts['triangles']} triangles (Exudyn ObjectFFRFreducedOrderInterface)")
        if args.full:
            from formats.exudyn import export_exudyn_fem

            full = export_exudyn_fem(body, full_path)
            print(f"wrote {full_path}: {full['nodes']} nodes, {full['elements']} elements, M and K "
                  "(Exudyn FEMinterface)")
        return 0
    if args.to == "sid":
        from formats.sid import export_sid

        sid = export_sid(read_body(args.body), args.output)
        print(f"wrote {args.output}: SID_FEM, {sid.n_modes} elastic modes, {len(sid.nodes)} frames")
        return 0
    if args.to == "mbdyn":
        from formats.mbdyn import export_mbdyn

        counts = export_mbdyn(read_body(args.body), args.output)
        print(f"wrote {args.output}: MBDyn modal .fem, {counts['nodes']} nodes, {counts['modes']} modes; lumped "
              f"masses carry the mass and centre exactly, the inertia to {100 * counts['lumped_inertia_error']:.2g} % "
              "(group 12 holds the exact inertia)")
        return 0
    if not args.output.endswith(".vtu"):
        raise InputError("a ParaView export is a .vtu file", "-o", args.output)
    body = read_body(args.body)
    names = export_vtu(body, args.output)
    print(f"wrote {args.output}: {body.surface_nodes.size} surface nodes, {len(names)} mode shapes as point data")
    return 0
