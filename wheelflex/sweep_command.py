"""``wheelflex sweep``: a scenario over a grid of speeds and flat lengths, on Dask."""

from __future__ import annotations

from pathlib import Path

from .errors import InputError


def parse_values(text: str, option: str, scale: float = 1.0, allow_zero: bool = False, what: str = "values",
                 unit: str = "") -> list[float]:
    """A comma-separated list of numbers (``100,200,300``) or ``A:B:N``, times ``scale``."""
    from .ranges import parse_grid

    values = parse_grid(text, option, what, unit, lowest_allowed=allow_zero)
    return [float(v) * scale for v in values]


def add_sweep_command(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a scenario over a grid of speeds and wheel-flat lengths on Dask (local cluster or a scheduler)",
        description="Each case is one 'wheelflex simulate' run writing its own results file; finished cases "
        "are kept, so a stopped sweep resumes where it was. Writes summary.csv, weibull.json and peak_force.png.",
    )
    p.add_argument("body", help="flexible-body file of a wheelset")
    p.add_argument("scenario", help="base scenario (TOML); its speed and flat length are replaced per case")
    p.add_argument("--speeds", required=True, metavar="KMH", help="speeds in km/h: 100,200,300 or A:B:N")
    p.add_argument("--flat-lengths", required=True, metavar="MM", help="flat lengths in mm (0: no flat): 30,50 or A:B:N")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask.distributed scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, default=2, help="local cluster worker processes (default 2)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the cases and the summary")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_sweep_command)


def run_sweep_command(args) -> int:
    if args.workers < 1:
        raise InputError(f"must be at least 1, got {args.workers}", "--workers")
    speeds = parse_values(args.speeds, "--speeds", what="speeds", unit="km/h")
    flats = parse_values(args.flat_lengths, "--flat-lengths", scale=1e-3, allow_zero=True, what="flat lengths", unit="mm")
    from mbs.sweep import run_sweep

    result = run_sweep(args.body, args.scenario, speeds, flats, args.output, args.scheduler, args.workers,
                       progress=not args.quiet)
    print(f"sweep     {len(result['rows'])} cases ({result['computed']} computed, {result['reused']} already done) "
          f"in {Path(args.output) / 'cases'}")
    print(f"{'speed km/h':>10}  {'flat mm':>8}  {'peak kN':>9}")
    for r in result["rows"]:
        print(f"{r['speed_kmh']:>10g}  {r['flat_mm']:>8g}  {r['peak_force_kn']:>9.1f}")
    return 0
