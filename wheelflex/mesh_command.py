"""``wheelflex mesh``: a wheelset spec, a preset or a CAD file to a named quadratic tet mesh."""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from .errors import InputError


def add_source_arguments(p: argparse.ArgumentParser, spec_positional: bool) -> None:
    """Where the wheelset comes from: a spec file, a preset, or CAD with a selector map."""
    if spec_positional:
        p.add_argument("spec", nargs="?", help="wheelset spec file (TOML)")
    else:
        p.add_argument("--spec", help="wheelset spec file (TOML) to mesh and solve")
    p.add_argument("--preset", help="a shipped wheelset: standard, locomotive, freight")
    p.add_argument("--cad", metavar="FILE", help="CAD to mesh: STEP, IGES, BREP, STL or OBJ (with --map)")
    p.add_argument("--map", metavar="MAP.toml", help="names of the CAD's volumes and faces (selectors), materials")
    p.add_argument("--size", type=float, help="largest element size, m (default: the spec's)")
    p.add_argument("--order", type=int, choices=(1, 2), help="element order (default: the spec's, 2)")


def wheelset_mesh(args: argparse.Namespace, show: bool, msh_file: str | None = None, step_file: str | None = None):
    """(mesh, materials, quality, exact properties, description, spec) from the source options;
    exact properties and spec are None for CAD."""
    from meshes.spec import load_preset, load_spec, with_mesh

    spec_path = getattr(args, "spec", None)
    chosen = [o for o, v in (("SPEC", spec_path), ("--preset", args.preset), ("--cad", args.cad)) if v]
    if len(chosen) != 1:
        raise InputError("give exactly one of a spec file, --preset or --cad", "wheelflex mesh",
                         ", ".join(chosen) or "source")
    if args.size is not None and not args.size > 0:
        raise InputError(f"must be positive, got {args.size}", "--size")
    if args.cad:
        from meshes.cad import mesh_cad

        if not args.map:
            raise InputError("a CAD file needs --map MAP.toml naming its parts and faces", "--cad", args.cad)
        result = mesh_cad(args.cad, args.map, size=args.size, order=args.order, progress=show, msh_file=msh_file)
        return result.mesh, result.materials, result.quality, None, f"CAD {args.cad}", None
    from meshes.wheelset import build_wheelset

    spec = load_preset(args.preset) if args.preset else load_spec(spec_path)
    spec = with_mesh(spec, size=args.size, order=args.order)
    built = build_wheelset(spec, progress=show, msh_file=msh_file, step_file=step_file)
    return built.mesh, built.materials, built.quality, built.exact, spec.description or spec.name, spec


def add_mesh_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "mesh",
        help="mesh a wheelset from a spec file, a preset or CAD",
        description="Build and mesh a wheelset (named parts and interface faces, quality and mass checks).",
    )
    add_source_arguments(p, spec_positional=True)
    p.add_argument("-o", "--output", required=True, help="mesh file to write: .msh (gmsh 4.1), .vtu or .inp (CalculiX)")
    p.add_argument("--step", metavar="OUT.step", help="also write the joined geometry as STEP (parametric path)")
    p.add_argument("--json", metavar="SUMMARY", help="write the summary as JSON")
    p.add_argument("--max-mass-error", type=float, default=0.005,
                   help="largest accepted relative mass/inertia difference against the references (default 0.005)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    p.add_argument("--progress", action="store_true", help="show progress even when stderr is not a terminal")
    p.set_defaults(run=run_mesh)


def run_mesh(args: argparse.Namespace) -> int:
    from contextlib import ExitStack

    from meshes.checks import check_mass
    from meshes.io import check_output_path, write_mesh
    from wheelflex.io import atomic_path, write_json

    show = (args.progress or sys.stderr.isatty()) and not args.quiet
    suffix = check_output_path(args.output)
    if args.step and args.cad:
        raise InputError("--step writes the parametric geometry; the CAD is already there", "--step", args.step)
    with ExitStack() as outputs:  # every output is renamed into place only if all of them succeed
        tmp_out = outputs.enter_context(atomic_path(args.output))
        tmp_step = outputs.enter_context(atomic_path(args.step)) if args.step else None
        # gmsh picks the format from the suffix
        msh_file = tmp_out + ".msh" if suffix == ".msh" else None
        step_file = tmp_step + ".step" if tmp_step else None
        try:
            mesh, materials, quality, exact, what, spec = wheelset_mesh(args, show, msh_file=msh_file, step_file=step_file)
            check = check_mass(mesh, materials, exact)
            if check.worst() > args.max_mass_error:
                ref, name = max(((r, f) for r, d in check.deviations.items() for f in d),
                                key=lambda rf: check.deviations[rf[0]][rf[1]])
                raise InputError(
                    f"the mesh's {name} differs from the {ref} value by {check.deviations[ref][name]:.2%} "
                    f"(more than {args.max_mass_error:.2%}); refine the mesh",
                    args.spec or (f"--preset {args.preset}" if args.preset else args.cad), "mesh.size",
                )
            if msh_file:
                os.replace(msh_file, tmp_out)
            else:
                write_mesh(mesh, tmp_out, materials, suffix=suffix)
            if step_file:
                os.replace(step_file, tmp_step)
                from meshes.wheelset import selector_map

                tmp_map = outputs.enter_context(atomic_path(map_path_for(args.step)))
                with open(tmp_map, "w") as f:
                    f.write(selector_map(spec))
        finally:
            for leftover in (msh_file, step_file):
                if leftover and os.path.exists(leftover):
                    os.remove(leftover)
        summary = summarise(mesh, materials, quality, check, what, args.output)
        if args.json:
            write_json(outputs.enter_context(atomic_path(args.json)), summary)
    print_summary(summary)
    return 0


def map_path_for(step_path: str) -> str:
    """Where the selector map of an exported STEP goes: beside it, ``NAME.map.toml``."""
    root, _ = os.path.splitext(step_path)
    return root + ".map.toml"


def summarise(mesh, materials, quality, check, what: str, output: str) -> dict:
    groups = {name: int(len(nodes)) for name, nodes in mesh.node_groups.items()}
    return {
        "source": what,
        "output": output,
        "n_nodes": mesh.n_nodes,
        "n_elements": mesh.n_elements,
        "element": mesh.element.__name__,
        "n_dofs": mesh.n_dofs,
        "elements_by_part": quality.elements_by_part,
        "materials": {k: {"E": m.E, "nu": m.nu, "rho": m.rho} for k, m in materials.items()},
        "mass_kg": check.meshed.mass,
        "centre_of_mass_m": check.meshed.centre_of_mass.tolist(),
        "inertia_kgm2": check.meshed.inertia.tolist(),
        "groups": groups,
        "quality": quality.to_json(),
        "mass_check": check.to_json(),
    }


def print_summary(s: dict) -> None:
    print(f"wheelset  {s['source']}")
    print(f"mesh      {s['output']}: {s['n_nodes']} nodes, {s['n_elements']} {s['element']} elements, {s['n_dofs']} DOFs")
    for part, n in s["elements_by_part"].items():
        print(f"  {part:<14} {n:>9} elements")
    q = s["quality"]
    print(f"quality   min SICN {q['min_sicn']:.3f}, 1st percentile {q['percentiles']['p1']:.3f}, "
          f"median {q['percentiles']['p50']:.3f}; {q['straightened_elements']} elements left straight-sided")
    print(f"mass      {s['mass_kg']:.2f} kg, centre of mass {np.array2string(np.array(s['centre_of_mass_m']), precision=4)} m")
    inertia = np.array(s["inertia_kgm2"])
    print(f"inertia   Ixx {inertia[0, 0]:.2f}, Iyy {inertia[1, 1]:.2f}, Izz {inertia[2, 2]:.2f} kg m^2 (about the centre of mass)")
    for ref, dev in s["mass_check"]["relative_deviation"].items():
        print(f"  against {ref:<8} mass {dev['mass']:.2e}, inertia {dev['inertia']:.2e}, centre {dev['centre_of_mass']:.2e}")
    print("groups    " + ", ".join(f"{k} ({v})" for k, v in s["groups"].items()))
