"""``wheelflex stress``: axle stresses of a run by modal stress recovery, rainflow and damage."""

from __future__ import annotations

import argparse
import json

from .errors import InputError


def add_stress_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "stress",
        help="axle stress histories of a run (modal stress recovery), rainflow counting and Miner damage",
        description="Recover the axle stresses of a run from the body's stress modes and the run's modal "
        "coordinates (plus the quasi-static centrifugal part the basis misses) at the mid-span, the wheel seats "
        "and the journal fillets; count the axial-stress cycles of each section's critical node (rainflow) "
        "and sum their damage on a Basquin S-N curve (Palmgren-Miner).",
    )
    p.add_argument("body", help="the flexible-body file the run used")
    p.add_argument("result", help="results file of wheelflex simulate")
    p.add_argument("-o", "--output", required=True, metavar="STRESS.h5", help="stress histories (HDF5)")
    p.add_argument("--reference", metavar="RESULT.h5",
                   help="a run without the defect (quasi-static): gives the stress increment ratio (seed 002 Fig. 15)")
    p.add_argument("--fatigue-limit", type=float, metavar="MPA",
                   help="S-N fatigue limit, stress amplitude (default: the scenario's [fatigue], else 240 MPa, the "
                   "EN 13103/13104 value quoted by seed 002)")
    p.add_argument("--knee", type=float, metavar="N", help="cycles at the fatigue limit (default: the scenario's, else 1e7)")
    p.add_argument("--slope", type=float, metavar="K", help="S-N slope above the limit (default: the scenario's, else 10)")
    p.add_argument("--haibach", action="store_true", help="damage below the limit with slope 2k-1 (default: the scenario's, else none)")
    p.add_argument("--partial", action="store_true",
                   help="recover the stresses of a run that was stopped midway (RESULT.h5.partial) over the time it "
                   "computed; the summary says the run is incomplete and how far it went")
    p.add_argument("--json", metavar="OUT", help="write the per-section summary as JSON")
    p.add_argument("--plot", metavar="PNG", help="draw the axial-stress histories and the rainflow ranges")
    p.set_defaults(run=run_stress)


def read_run(result: str, partial: bool = False) -> dict:
    """What the stress recovery needs from a results file: time, q, spin, speed and the modes, and
    whether the run reached its end (``complete``; ``stopped``: what stopped it, or None).

    A run that was stopped midway is refused unless ``partial``: its samples are then those it
    computed before it stopped (every chunk a run writes is whole, so they are consistent)."""
    import h5py

    try:
        with h5py.File(result, "r") as f:
            if f.attrs.get("format") != "wheelflex-result":
                raise InputError("not a wheelflex results file", result, "format")
            complete = bool(f.attrs.get("complete", False))
            stopped = str(f.attrs.get("stopped", "")) or None
            if not complete and not partial:
                why = f" (stopped by {stopped})" if stopped else ""
                raise InputError(f"the run did not reach its end{why}; run it again, or give --partial for the "
                                 "stresses of the part it computed", result, "complete")
            scenario = json.loads(f.attrs["scenario"])
            if "q" not in f:
                raise InputError("a rigid run has no elastic coordinates to recover stresses from", result, "q")
            if f["time"].shape[0] < 2:
                raise InputError("the run holds fewer than two samples: no stress history to recover", result, "time")
            return {"time": f["time"][:], "q": f["q"][:], "spin": f["omega"][:, 1], "scenario": scenario,
                    "complete": complete, "stopped": stopped}
    except OSError as exc:
        raise InputError(f"cannot read the results ({exc})", result) from None


def run_stress(args: argparse.Namespace) -> int:
    if not args.output.endswith(".h5"):
        raise InputError("the stress file is HDF5: give a name ending in .h5", "-o", args.output)
    for name, value in (("--fatigue-limit", args.fatigue_limit), ("--knee", args.knee), ("--slope", args.slope)):
        if value is not None and not value > 0:
            raise InputError(f"must be positive, got {value}", name)
    # the scenario's S-N curve (stored with the run), with any option given here instead
    overrides = {"fatigue_limit": None if args.fatigue_limit is None else args.fatigue_limit * 1e6,
                 "knee_cycles": args.knee, "slope": args.slope, "below_limit": "haibach" if args.haibach else None}
    summary = stress_of_run(args.body, args.result, args.output, args.reference,
                            {k: v for k, v in overrides.items() if v is not None}, args.plot, partial=args.partial)
    print_stress(summary)
    if args.json:
        from .io import write_json

        write_json(args.json, summary)
    return 0


def stress_of_run(body_path: str, result: str, output: str, reference: str | None = None,
                  curve_overrides: dict | None = None, plot: str | None = None, partial: bool = False) -> dict:
    """Recover a run's axle stresses, count and sum their damage, write STRESS.h5 (and a plot);
    returns the per-section summary (the JSON of ``wheelflex stress``). The S–N curve is the
    run's scenario's, with the fields of ``curve_overrides`` (``SNCurve`` names) replaced.
    ``partial``: a run stopped midway is taken over the time it computed (:func:`read_run`);
    the reference run must be complete either way."""
    import dataclasses

    from mbs.body import load_body
    from mbs.stress import SNCurve, axle_stress

    run = read_run(result, partial)
    fatigue = run["scenario"].get("fatigue")
    curve = dataclasses.replace(SNCurve(*fatigue) if fatigue else SNCurve(), **(curve_overrides or {}))
    body = load_body(body_path, modes=run["scenario"].get("modes"))
    if body.n_modes != run["q"].shape[1]:
        raise InputError(f"the run has {run['q'].shape[1]} elastic coordinates, the body {body.n_modes}: "
                         "not the body of this run", body_path, "modes")
    sections = axle_stress(body, run["q"], run["spin"], curve=curve)
    quasi_static = None
    if reference:
        ref = read_run(reference)
        if ref["q"].shape[1] != body.n_modes:
            raise InputError("the reference run used other elastic vectors", reference, "q")
        quasi_static = axle_stress(body, ref["q"], ref["spin"], tuple(s.section for s in sections), curve)
    duration = float(run["time"][-1] - run["time"][0])
    distance_km = run["scenario"]["speed"] * duration / 1e3
    summary = {"body": body_path, "result": result, "reference": reference, "duration_s": duration,
               "distance_km": distance_km, "complete": run["complete"], "stopped": run["stopped"],
               "sn_curve": {"fatigue_limit_mpa": curve.fatigue_limit / 1e6, "knee_cycles": curve.knee_cycles,
                            "slope": curve.slope, "below_limit": curve.below_limit},
               "sections": section_rows(body, sections, distance_km, quasi_static)}
    _write_stress(output, run["time"], body, sections, summary)
    if plot:
        from mbs.plots import plot_axle_stress

        from .io import atomic_path

        with atomic_path(plot) as tmp:
            plot_axle_stress(run["time"], sections, tmp)
    return summary


def section_rows(body, sections, distance_km: float, quasi_static=None) -> list[dict]:
    """One summary row per axle section (axial stress of its critical node in MPa, von Mises,
    cycles, damage per run and per km, and with ``quasi_static`` sections the increment ratio)."""
    import numpy as np

    from mbs.stress import stress_increment_ratio

    rows = []
    for i, s in enumerate(sections):
        axial = s.axial_critical
        row = {"name": s.section.name, "y_m": s.section.y, "nodes": int(s.section.nodes.size),
               "critical_node": int(body.stress.nodes[s.section.nodes[s.critical]]),
               "axial_max_mpa": float(axial.max() / 1e6), "axial_min_mpa": float(axial.min() / 1e6),
               "axial_range_mpa": float(np.ptp(axial) / 1e6), "von_mises_max_mpa": float(s.von_mises.max() / 1e6),
               "cycles": float(s.cycles[:, 2].sum()) if s.cycles.size else 0.0, "damage": s.damage,
               "damage_per_km": s.damage / distance_km if distance_km > 0 else None}
        if quasi_static is not None:
            row["stress_increment_ratio"] = stress_increment_ratio(s.axial, quasi_static[i].axial)
        rows.append(row)
    return rows


def print_stress(summary: dict) -> None:
    with_ratio = summary.get("reference") is not None
    print(f"stress    {len(summary['sections'])} sections over {summary['duration_s']:.4g} s "
          f"({summary['distance_km'] * 1e3:.1f} m)")
    if not summary.get("complete", True):
        stopped = f" (stopped by {summary['stopped']})" if summary.get("stopped") else ""
        print(f"          an incomplete run{stopped}: the stresses and damage of the part it computed only")
    print(f"{'section':<22}{'max MPa':>10}{'min MPa':>10}{'range':>9}{'vM max':>9}{'cycles':>8}{'damage':>11}"
          + ("  increment" if with_ratio else ""))
    for row in summary["sections"]:
        line = (f"{row['name']:<22}{row['axial_max_mpa']:>10.2f}{row['axial_min_mpa']:>10.2f}{row['axial_range_mpa']:>9.2f}"
                f"{row['von_mises_max_mpa']:>9.2f}{row['cycles']:>8.1f}{row['damage']:>11.3g}")
        if with_ratio:
            line += f"  {100 * row['stress_increment_ratio']:+8.1f} %"
        print(line)


def _write_stress(path: str, time, body, sections, summary: dict) -> None:
    """STRESS.h5: /time (T,) s; per section /sections/NAME: nodes (k,) file ids, coordinates (k, 3) m,
    axial (T, k) Pa (σ_yy), von_mises (T, k) Pa, cycles (c, 3) of the critical node (range Pa, mean Pa,
    count); attributes y, critical (index into nodes), damage. Root attribute summary (JSON).
    Written to a temporary file and renamed when complete."""
    import h5py

    from .io import atomic_path

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=True) as f:
            f.attrs["format"] = "wheelflex-stress"
            f.attrs["version"] = "1.0.0"
            f.attrs["summary"] = json.dumps(summary)
            f["time"] = time
            group = f.create_group("sections", track_order=True)
            for s in sections:
                g = group.create_group(s.section.name, track_order=True)
                g.attrs["y"] = s.section.y
                g.attrs["critical"] = s.critical
                g.attrs["damage"] = s.damage
                g["nodes"] = body.stress.nodes[s.section.nodes]
                g["coordinates"] = body.stress.coordinates[s.section.nodes]
                g.create_dataset("axial", data=s.axial, compression="gzip")
                g.create_dataset("von_mises", data=s.von_mises, compression="gzip")
                g["cycles"] = s.cycles
