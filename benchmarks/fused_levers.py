"""Benchmark: the fused §5 cascade's generated module without its two cross-block repeats.

    python benchmarks/fused_levers.py [--pairs 5]

Removes, in a hand-edited copy of the generated loop module (a scratch measurement, not a
design: the edits are text substitutions of the generated source), what
``benchmarks/hand_levers.py`` found the block functions repeat across blocks:

* ``monitor reads dx``: the disturbance monitor's D from the plant's ẋ, computed after the
  plant's update, instead of a second evaluation of the true plant in its output;
* ``both``: that, and one ``attitude_trig`` of the attitude passed to the slow observer's
  model stage (F_s, G_s) and to the plant's update.

Each variant runs in processes of its own (the copy is written beside the generated module
under another name); each process times the one-case batch (metrics only, 30 s at
dt = 1e-3 s, best of 3) and the hand loop, and the metrics must equal the module's as
generated to the bit.  Medians of interleaved processes, CPU time; the load is printed.
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time

HEAD = """
from nsvctl.vehicles.nsv import (residuals_of_model, attitude_trig, slow_drift, slow_gain,
    plant_derivative, constants_from_vector, PLANT_WORK_ROWS, Vehicle)
from nsvctl.engine.compiled import matrix_view
_C = Vehicle().design_model().constants()

@njit(error_model='numpy', inline='always')
def b15_from_dx(u, work, dx, y):
    residuals_of_model(dx, u[0:6], u[6:9], work[0:3], matrix_view(work[3:12], 3, 3),
                       work[12:15], matrix_view(work[15:24], 3, 3), y, work[30:33])

@njit(error_model='numpy', inline='always')
def b2_model_trig(a, work, trig):
    slow_drift(a, _C, work[0:3], trig)
    slow_gain(a, matrix_view(work[3:12], 3, 3), trig)

@njit(error_model='numpy', inline='always')
def b0_update_trig(t, x, u, p, work, dx, trig):
    plant_derivative(x, u[0:3], u[3:6], u[6:9], constants_from_vector(p), dx,
                     matrix_view(work, PLANT_WORK_ROWS, 3), trig)
"""
VARIANTS = ("as generated", "monitor reads dx", "both")


def edit(source, variant):
    """The generated module's ``source`` with ``variant``'s edits (see the module)."""
    if variant == "as generated":
        return source
    lines = source.replace("CHUNK = 2048\n", "CHUNK = 2048\n" + HEAD, 1).split("\n")

    def only(call):
        found = [i for i, line in enumerate(lines) if line.strip().startswith(call)]
        if len(found) != 1:
            raise AssertionError(f"{call} is not in the generated module once: {found}")
        return found[0]

    i15, i0 = only("b15_output("), only("b0_update(")
    args = re.findall(r"vector_view\([^)]*\)", lines[i15])
    monitor = f"    b15_from_dx({args[1]}, {args[3]}, vector_view(dx, 0, 6), {args[4]})"
    if variant == "both":
        i2 = only("b2_model(")
        a, work = re.findall(r"vector_view\([^)]*\)", lines[i2])
        lines[i2] = f"    trig = attitude_trig({a})\n    b2_model_trig({a}, {work}, trig)"
        lines[i0] = lines[i0].replace("b0_update(", "b0_update_trig(").rstrip()[:-1] + ", trig)"
    lines[i0] += "\n" + monitor
    lines[i15] = ""
    return "\n".join(lines)


def sample(variant):
    """One process's sample: prints the fused and hand loop's us/step and the metrics."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from nsvctl.engine import codegen

    original = codegen.load_module

    def load_module(name, source, functions=None, key=None):
        if name.startswith("loop_") and variant != "as generated":
            tag = "_" + variant.replace(" ", "_")
            return original(name + tag, edit(source, variant), functions, key)
        return original(name, source, functions, key)

    codegen.load_module = load_module
    from hand_cascade import run_hand_cascade
    from tiers import metrics_on_tier
    from nsvctl.studies.scenario import Scenario
    from nsvctl.studies.scenario_batch import scenario_batch

    scenario = Scenario(T=30.0)
    one = scenario_batch([scenario])
    metrics = {k: float(v[0]) for k, v in metrics_on_tier(one, "fused").metrics.items()}
    run_hand_cascade(scenario, record=False, metrics=True)
    best = {"fused": float("inf"), "hand": float("inf")}
    for _ in range(3):
        for who, f in (
            ("fused", lambda: metrics_on_tier(one, "fused")),
            ("hand", lambda: run_hand_cascade(scenario, record=False, metrics=True)),
        ):
            start = time.process_time()
            f()
            best[who] = min(best[who], time.process_time() - start)
    steps = scenario.timepts.size - 1
    print(json.dumps({k: v / steps * 1e6 for k, v in best.items()} | {"metrics": metrics}))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=5)
    parser.add_argument("--sample", choices=VARIANTS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.sample:
        return sample(args.sample)
    found = {v: [] for v in VARIANTS}
    print(f"load before: {os.getloadavg()[0]:.2f}", flush=True)
    for _ in range(args.pairs):
        for v in VARIANTS:
            out = subprocess.run(
                [sys.executable, __file__, "--sample", v],
                capture_output=True,
                text=True,
                check=True,
            )
            found[v].append(json.loads(out.stdout.strip().splitlines()[-1]))
    reference = found["as generated"][0]["metrics"]
    for v, rows in found.items():
        if any(row["metrics"] != reference for row in rows):
            raise AssertionError(f"{v}: the metrics differ from the module's as generated")
        fused = statistics.median(row["fused"] for row in rows)
        ratio = statistics.median(row["fused"] / row["hand"] for row in rows)
        hand = statistics.median(row["hand"] for row in rows)
        print(f"{v:18s} fused {fused:6.3f} us/step, hand loop {hand:6.3f}, ratio {ratio:.3f}")
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
