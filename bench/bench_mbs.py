"""Real-time factor of the flexible wheelset run (target: at least 1, one simulated second per wall
second) at h = 10 µs on one core, and the per-step cost against Exudyn's FFRF reduced-order body
built from the same file (Exudyn integrates the free spinning body only: it has no wheel-rail
contact, so our free spinning body is timed too for a like-for-like ratio).

The body: the `standard` preset reduced with 60 free-free modes, RBE3 journals and tread harmonics
to n = 4 (cached in bench/cache/). The scenario: 300 km/h, 140 kN axle load, a 50 mm flat on the
right wheel, the co-running track; run by the full floating frame and by the model linearised
about steady rolling (``run.model = "linear"``, timed over one whole simulated second, the
target's own measure, as `wheelflex simulate` runs it: with the samples, the running safety and
the results file written as it goes; after a short run that compiles it, three times through the
script, the median reported; the integration alone, without samples or file, is reported
beside). Each contender runs in its own process with one BLAS thread.
Writes bench/results/mbs.json.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from common import CACHE, ROOT, run_child, write_results

STEPS = 2000
#: the linear model (run.model = "linear") runs one simulated second, as the target is put (runs of
#: 0.2 s took 7.9-11.7 µs a step, one after the other on 2026-12-24)
LINEAR_STEPS = 100_000
#: ... in three processes, at the start, the middle and the end of the script, so that one spell
#: of this shared machine's slowdowns does not make the figure; the median run is the result
LINEAR_RUNS = 3
STEP = 1e-5

SCENARIO = """
[run]
duration = {duration}
step = {step}
output_every = 10
[vehicle]
speed_kmh = 300
axle_load_kn = 140
[track]
model = "co-running"
[[defect]]
wheel = "tread_ring_right"
type = "flat"
length = 0.05
centre_deg = 175
"""

OURS = """
import json, time, os
import numpy as np
from mbs.body import load_body
from mbs.scenario import read_scenario
from mbs.simulate import simulate
body = load_body({body!r})
sc = read_scenario({scenario!r})
marks = {{}}
def progress(k, n):
    if k == 1:
        marks["start"] = time.perf_counter()
    if k == n:
        marks["end"] = time.perf_counter()
summary = simulate(body, sc, None, progress)
wall = marks["end"] - marks["start"]
steps = summary["steps"] - 1
print(json.dumps({{"modes": body.n_modes, "steps": steps, "wall_s": wall, "step_us": 1e6 * wall / steps,
                  "newton_per_step": summary["newton_iterations"] / summary["steps"],
                  "real_time_factor": steps * sc.step / wall, "peak_force_kn": max(summary["peak_force_n"]) / 1e3}}))
"""

OURS_LINEAR = """
import dataclasses, json, os, tempfile, time
from mbs import linear_rolling
from mbs.body import load_body
from mbs.scenario import read_scenario
from mbs.simulate import build_model, check_step, simulate, steady_rolling
body = load_body({body!r})
sc = dataclasses.replace(read_scenario({scenario!r}), model="linear")
t0 = time.perf_counter()
wm = build_model(body, sc)
check_step(wm, sc)
wm, state = steady_rolling(wm, sc.speed)
lin = linear_rolling.linearise(wm, state, sc)
setup = time.perf_counter() - t0
x, v = linear_rolling.coordinates(lin, state)
linear_rolling.run(lin, x, v, dataclasses.replace(sc, duration=10 * sc.step))  # compile (cached after)
# as `wheelflex simulate` runs it: the samples, running safety and results file written as it goes
with tempfile.TemporaryDirectory() as folder:
    summary = simulate(body, sc, os.path.join(folder, "result.h5"))
wall = summary["run_wall_s"]
# the integration alone, no samples or file
t0 = time.perf_counter()
alone = linear_rolling.run(lin, x, v, sc)
wall_alone = time.perf_counter() - t0
steps = summary["steps"]
print(json.dumps({{"modes": body.n_modes, "steps": steps, "wall_s": wall, "step_us": 1e6 * wall / steps,
                  "newton_per_step": summary["newton_iterations"] / steps, "setup_s": setup,
                  "real_time_factor": steps * sc.step / wall, "peak_force_kn": max(summary["peak_force_n"]) / 1e3,
                  "integration_alone_step_us": 1e6 * wall_alone / steps,
                  "integration_alone_real_time_factor": steps * sc.step / wall_alone}}))
"""

OURS_FREE = """
import json, time
import numpy as np
from mbs.body import load_body
from mbs.floating_frame import FloatingFrame, State
from mbs.integrator import GeneralizedAlpha, integrate
from mbs.model import BodyModel
body = load_body({body!r})
m = body.n_modes
s0 = State(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(m), np.array([83.33, 0, 0]), np.array([0, 181.2, 0]),
           1e-3 * np.ones(m))
model = BodyModel(FloatingFrame(body))
integrate(model, s0, 10 * {step}, {step}, GeneralizedAlpha(rho_inf=0.9, rtol=1e-8))  # compile
t0 = time.perf_counter()
integrate(model, s0, {steps} * {step}, {step}, GeneralizedAlpha(rho_inf=0.9, rtol=1e-8))
wall = time.perf_counter() - t0
print(json.dumps({{"modes": m, "steps": {steps}, "wall_s": wall, "step_us": 1e6 * wall / {steps},
                  "real_time_factor": {steps} * {step} / wall}}))
"""

EXUDYN = """
import json, time
import numpy as np
import exudyn as exu
from exudyn.FEM import ObjectFFRFreducedOrderInterface
cms = ObjectFFRFreducedOrderInterface()
cms.LoadFromFile({export!r})
SC = exu.SystemContainer()
mbs = SC.AddSystem()
cms.AddObjectFFRFreducedOrder(mbs, initialVelocity=[83.33, 0, 0], initialAngularVelocity=[0, 181.2, 0])
mbs.Assemble()
s = exu.SimulationSettings()
s.timeIntegration.numberOfSteps = {steps}
s.timeIntegration.endTime = {steps} * {step}
s.timeIntegration.generalizedAlpha.spectralRadius = 0.9
s.timeIntegration.verboseMode = 0
s.solutionSettings.writeSolutionToFile = False
s.displayComputationTime = False
s.linearSolverType = exu.LinearSolverType.EigenDense
t0 = time.perf_counter()
mbs.SolveDynamic(s)
wall = time.perf_counter() - t0
print(json.dumps({{"coordinates": len(mbs.systemData.GetODE2Coordinates()), "steps": {steps}, "wall_s": wall,
                  "step_us": 1e6 * wall / {steps}, "real_time_factor": {steps} * {step} / wall}}))
"""


def body_file() -> Path:
    path = CACHE / "mbs_standard_60.h5"
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        subprocess.run([str(ROOT / ".venv" / "bin" / "wheelflex"), "reduce", "--preset", "standard", "--size", "0.12",
                        "--modes", "60", "--tread-harmonics", "4", "--check-modes", "0", "-o", str(path)], check=True)
    return path


def main() -> None:
    import os

    os.environ.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    body = body_file()
    scenario = CACHE / "mbs_flat_300.toml"
    scenario.write_text(SCENARIO.format(duration=STEPS * STEP, step=STEP))
    export = CACHE / "mbs_standard_60_exudyn.hdf5"
    if not export.exists():
        subprocess.run([str(ROOT / ".venv" / "bin" / "wheelflex"), "export", str(body), "--to", "exudyn", "-o", str(export)],
                       check=True)
    linear_scenario = CACHE / "mbs_flat_300_linear.toml"
    linear_scenario.write_text(SCENARIO.format(duration=LINEAR_STEPS * STEP, step=STEP))
    linear_runs = []

    def linear_run():
        linear_runs.append(run_child(OURS_LINEAR.format(body=str(body), scenario=str(linear_scenario))))

    linear_run()
    results = {"wheelflex_flat_300_kmh": run_child(OURS.format(body=str(body), scenario=str(scenario)))}
    for _ in range(LINEAR_RUNS - 2):
        linear_run()
    results["wheelflex_free_spin"] = run_child(OURS_FREE.format(body=str(body), steps=STEPS, step=STEP))
    results["exudyn_free_spin"] = run_child(EXUDYN.format(export=str(export), steps=STEPS, step=STEP))
    if LINEAR_RUNS > 1:
        linear_run()
    timed = [r for r in linear_runs if "step_us" in r]
    linear = dict(sorted(timed, key=lambda r: r["step_us"])[len(timed) // 2]) if timed else linear_runs[0]
    linear["real_time_factors"] = [r.get("real_time_factor") for r in linear_runs]
    linear["step_us_runs"] = [r.get("step_us") for r in linear_runs]
    results["wheelflex_linear_flat_300_kmh"] = linear
    ours, exu_ = results["wheelflex_free_spin"], results["exudyn_free_spin"]
    if "step_us" in ours and "step_us" in exu_:
        results["free_spin_step_ratio_exudyn_over_wheelflex"] = exu_["step_us"] / ours["step_us"]
    full, linear = results["wheelflex_flat_300_kmh"], results["wheelflex_linear_flat_300_kmh"]
    if "step_us" in full and "step_us" in linear:
        results["flat_step_ratio_full_over_linear"] = full["step_us"] / linear["step_us"]
    results["target"] = "real-time factor >= 1 at h = 10 us, one core"
    path = write_results("mbs", {"step_s": STEP, "steps": STEPS, "results": results})
    print(json.dumps(results, indent=2))
    print(f"written {path}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
