"""``wheelflex campbell`` (Campbell diagram of a body spinning about its axle) and
``wheelflex simulate`` (a wheelset running over a track, results streamed to HDF5)."""

from __future__ import annotations

import argparse
import sys

from .errors import InputError


def parse_speeds(text: str) -> "np.ndarray":  # noqa: F821
    """``A:B:N`` → N speeds from A to B (rad/s), or a comma-separated list of ascending speeds."""
    from .ranges import parse_grid

    return parse_grid(text, "--speeds", "speeds", "rad/s", ascending=True)


class StepProgress:
    """The progress callback (k, n) of ``simulate``: a tqdm bar of time steps on stderr, updated
    every 100 steps (n may change as variable steps go)."""

    def __init__(self, desc: str, show: bool, total: int | None = None) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="step", disable=not show, desc=desc, file=sys.stderr)

    def __call__(self, k: int, n: int) -> None:
        if self.bar.total != n:
            self.bar.total = n
        if k % 100 == 0 or k == n:
            self.bar.update(k - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def add_mbs_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "campbell",
        help="Campbell diagram of a flexible body spinning about its axle (y)",
        description="Eigenfrequencies of the elastic modes at constant spin over a speed range, modes tracked "
        "by MAC, forward/backward whirl identified, in the co-rotating (body) or fixed (inertial) frame.",
    )
    p.add_argument("body", help="flexible-body file (wheelflex reduce -o BODY.h5)")
    p.add_argument("--speeds", required=True, metavar="A:B:N", help="spin speeds in rad/s: N from A to B, or a list")
    p.add_argument("--frame", choices=("body", "inertial"), default="inertial",
                   help="frame the frequencies are seen in (default inertial)")
    p.add_argument("--modes", metavar="SEL", help="elastic vectors to use: 0-9,12 or fmax=HZ (default all)")
    p.add_argument("--no-stiffening", action="store_true", help="leave out the centrifugal geometric stiffness")
    p.add_argument("--json", metavar="OUT", help="write the diagram as JSON")
    p.add_argument("--plot", metavar="PNG", help="draw the diagram")
    p.add_argument("--fmax", type=float, metavar="HZ", help="upper frequency of the plot")
    p.set_defaults(run=_run_campbell)

    p = sub.add_parser(
        "simulate",
        help="run a flexible wheelset over a track (scenario TOML) and write the time histories",
        description="Static equilibrium on the rails at the scenario's speed, then generalized-alpha time "
        "integration of the floating-frame wheelset with Hertz contacts, wheel defects and the track model. "
        "Results are written to RESULT.partial as the run goes and renamed to RESULT when it ends.",
    )
    p.add_argument("body", help="flexible-body file of a wheelset (wheelflex reduce -o BODY.h5)")
    p.add_argument("scenario", help="scenario file (TOML; see mbs/scenario.py and README)")
    p.add_argument("-o", "--output", required=True, metavar="RESULT.h5", help="results file")
    p.add_argument("--json", metavar="OUT", help="write the run's summary (static and peak contact forces) as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--progress", action="store_true", help="show progress even when stderr is not a terminal")
    p.set_defaults(run=_run_simulate)

    p = sub.add_parser(
        "frf",
        help="frequency-response functions of the contact forces to a vertical rail displacement",
        description="Linearise the wheelset of a scenario about its steady rolling state and give the contact "
        "forces and wheel-over-rail motions per unit vertical rail displacement (seed 004 Figs. 4 and 6).",
    )
    p.add_argument("body", help="flexible-body file of a wheelset")
    p.add_argument("scenario", help="scenario file (its speed, load, suspension, contact and track are used)")
    p.add_argument("--freqs", default="1:2000:400", metavar="A:B:N", help="frequencies in Hz: N from A to B (default 1:2000:400)")
    p.add_argument("--rails", choices=("both", "left", "right"), default="both", help="which rails move (in phase)")
    p.add_argument("--json", metavar="OUT", help="write the FRFs as JSON (magnitude and phase)")
    p.add_argument("--plot", metavar="PNG", help="draw the contact-force FRFs")
    p.set_defaults(run=_run_frf)


def _run_campbell(args: argparse.Namespace) -> int:
    from mbs.body import load_body
    from mbs.campbell import campbell, plot_campbell

    from .io import atomic_path, write_json

    speeds = parse_speeds(args.speeds)
    body = load_body(args.body, args.modes)
    if body.n_modes == 0:
        raise InputError("no elastic vectors selected", args.body, "--modes")
    diagram = campbell(body, speeds, stiffening=not args.no_stiffening)
    f = diagram.frequencies(args.frame)
    print(f"body      {args.body}: {body.n_modes} elastic vectors, {body.mass:.6g} kg")
    print(f"speeds    {speeds[0]:g} .. {speeds[-1]:g} rad/s ({speeds.size}), frequencies in the {args.frame} frame")
    print()
    print(f"{'curve':>5}  {'label':<32} {'n':>2} {'whirl':<9} {'at ' + format(speeds[0], 'g'):>12} {'at ' + format(speeds[-1], 'g'):>12}  Hz")
    for k in range(f.shape[1]):
        n = diagram.nodal_diameters[k]
        print(f"{k:>5}  {diagram.labels[k]:<32} {n if n >= 0 else '?':>2} {diagram.whirl_in(args.frame, k, -1):<9} "
              f"{f[0, k]:>12.3f} {f[-1, k]:>12.3f}")
    if args.json:
        write_json(args.json, diagram.to_json(args.frame))
    if args.plot:
        with atomic_path(args.plot) as tmp:
            plot_campbell(diagram, tmp, args.frame, fmax_hz=args.fmax)
    sys.stdout.flush()
    return 0


def _run_simulate(args: argparse.Namespace) -> int:
    import os

    from mbs.body import load_body
    from mbs.scenario import read_scenario
    from mbs.simulate import simulate

    from .io import write_json

    scenario = read_scenario(args.scenario)
    body = load_body(args.body, scenario.modes)
    if os.path.abspath(args.output) in (os.path.abspath(args.body), os.path.abspath(args.scenario)):
        raise InputError("would overwrite an input file", args.output, "-o")
    show = (args.progress or sys.stderr.isatty()) and not args.quiet
    progress = StepProgress("time integration", show, scenario.n_steps)
    try:
        summary = simulate(body, scenario, args.output, progress)
    except KeyboardInterrupt as exc:
        from .errors import PENDING_SIGNALS

        PENDING_SIGNALS.clear()  # handled here
        progress.close()
        kept = (f"; the samples computed so far are in {args.output}.partial (marked incomplete)"
                if os.path.exists(args.output + ".partial") else "")
        print(f"wheelflex: stopped ({exc.args[0] if exc.args else 'SIGINT'}){kept}", file=sys.stderr)
        return 128 + getattr(exc, "signum", 2)
    progress.close()
    print(f"body      {args.body}: {body.n_modes} elastic vectors, {body.mass:.6g} kg")
    print(f"scenario  {args.scenario}: {scenario.speed * 3.6:g} km/h, {scenario.duration:g} s at h = {scenario.step:g} s, "
          f"track {scenario.track}, {len(scenario.defects)} defect(s), {scenario.model} model")
    print(f"steps     {summary['steps']}, {summary['newton_iterations'] / max(summary['steps'], 1):.2f} Newton iterations per step, "
          f"{summary['run_wall_s']:.3g} s wall for {summary['final_time_s']:g} s simulated "
          f"(real-time factor {summary['final_time_s'] / max(summary['run_wall_s'], 1e-300):.3g})")
    for name, s0, peak in zip(summary["wheels"], summary["static_force_n"], summary["peak_force_n"]):
        print(f"contact   {name}: static {s0 / 1e3:.2f} kN, peak {peak / 1e3:.2f} kN")
    if "steady_curving" in summary:
        steady = summary["steady_curving"]
        print(f"curve     R = {scenario.curve_radius:g} m, attack angle {steady['attack_angle_rad'] * 1e3:.3f} mrad at the start")
        for name, shift, flange, used in zip(summary["wheels"], steady["lateral_offset_m"], steady["flange_force_n"],
                                             steady["adhesion_used"]):
            print(f"          {name}: shift {shift * 1e3:+.2f} mm, flange {flange / 1e3:.2f} kN, adhesion used {used:.2f}")
    _print_safety(summary)
    print(f"results   {args.output}")
    if args.json:
        write_json(args.json, summary)
    return 0


def _print_safety(summary: dict) -> None:
    """The running safety line: Y/Q per wheel and ΣY, as 2 m means against Nadal's and
    Prud'homme's limits (mbs.safety), or their raw peaks when the run is shorter than 2 m."""
    safety = summary.get("running_safety")
    if not safety:
        return
    from mbs.safety import shown_figures

    judged, ratios, shift = shown_figures(safety)
    wheels = ", ".join(f"{name} {'lifted' if r is None else f'{r:.2f}'}" for name, r in zip(summary["wheels"], ratios))
    lifts = sum(safety["wheel_lift_samples"])
    longest = max(safety["longest_lift_m"]) * 1e3
    verdict = ("within both limits" if safety["safe"] else "OVER A LIMIT" if judged
               else "not judged: the run is shorter than 2 m")
    print(f"safety    Y/Q{' (2 m)' if judged else ''} {wheels} (Nadal {safety['nadal_limit']:.2f}); "
          f"ΣY{' (2 m)' if judged else ''} {shift / 1e3:.2f} kN (Prud'homme {safety['prudhomme_limit_n'] / 1e3:.1f} kN)"
          f"{f'; wheels off the rail in {lifts} samples, longest {longest:.0f} mm' if lifts else ''}: {verdict}")


def _run_frf(args: argparse.Namespace) -> int:
    import numpy as np

    from mbs.body import load_body
    from mbs.frf import contact_frf
    from mbs.scenario import read_scenario
    from mbs.simulate import build_model, steady_rolling

    from .io import atomic_path, write_json

    from .ranges import parse_grid

    freqs = parse_grid(args.freqs, "--freqs", "frequencies", "Hz", lowest_allowed=False, lists=False, at_least=2)
    scenario = read_scenario(args.scenario)
    if scenario.curve_radius != float("inf"):
        # steady curving is a motion (its frame turns), not a state to linearise about as it stands
        raise InputError("the FRF linearises about steady rolling on straight track; leave out [curve]",
                         scenario.source, "curve")
    if scenario.track == "beam":
        # under a moving wheel the beam's deflection travels: no steady state to linearise about
        raise InputError("the FRF linearises about steady rolling on the rigid or co-running track, not a rail beam",
                         scenario.source, "track.model")
    body = load_body(args.body, scenario.modes)
    wm, state = steady_rolling(build_model(body, scenario), scenario.speed)
    names = list(wm.wheel_names)
    if args.rails == "both":
        excited = tuple(range(len(names)))
    else:
        wanted = [i for i, name in enumerate(names) if name.endswith(args.rails)]
        if not wanted:
            raise InputError(f"no {args.rails} wheel among {', '.join(names)}", args.body, "rings")
        excited = tuple(wanted)
    frf = contact_frf(wm, state, freqs, excited)
    peak = np.argmax(np.abs(frf.contact_force).max(axis=1))
    print(f"body      {args.body}: {body.n_modes} elastic vectors; {scenario.speed * 3.6:g} km/h, track {scenario.track}")
    print(f"rails     {', '.join(names[i] for i in excited)} moving, {freqs[0]:g}..{freqs[-1]:g} Hz ({freqs.size})")
    print(f"peak      {np.abs(frf.contact_force[peak]).max() / 1e6:.4g} MN/m at {freqs[peak]:.1f} Hz")
    if args.json:
        write_json(args.json, {
            "frequencies_hz": freqs.tolist(), "wheels": names, "excited": [names[i] for i in excited],
            "contact_force_n_per_m": {name: {"magnitude": np.abs(frf.contact_force[:, i]).tolist(),
                                             "phase_rad": np.angle(frf.contact_force[:, i]).tolist()}
                                      for i, name in enumerate(names)},
            "wheel_minus_rail_m_per_m": {name: {"magnitude": np.abs(frf.wheel_minus_rail[:, i]).tolist(),
                                                "phase_rad": np.angle(frf.wheel_minus_rail[:, i]).tolist()}
                                         for i, name in enumerate(names)},
        })
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 5), dpi=120)
        for i, name in enumerate(names):
            ax.semilogy(freqs, np.abs(frf.contact_force[:, i]) / 1e6, label=name)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("contact force per rail displacement (MN/m)")
        ax.set_title(f"contact FRF, {scenario.speed * 3.6:g} km/h, {scenario.track} track")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
        fig.tight_layout()
        with atomic_path(args.plot) as tmp:
            fig.savefig(tmp, format="png")
        plt.close(fig)
    return 0
