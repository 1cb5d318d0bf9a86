"""Benchmark: a loop of python-control linear systems, compiled, against python-control.

The loop closed through python-control linear systems, compiled by
:func:`nsvctl.linear_block`, against python-control's own evaluation of the same loop.

The loop: a step reference, python-control's summing junction for the error, a PI
controller 4 + 4/s and a second-order plant 1 / (s² + 1.4 s + 1) as transfer functions,
and nsvctl's rate- and position-limited first-order actuator between them (a nonlinear
compiled block).  Run from the repository::

    python benchmarks/bench_linear.py [--pairs 5] [--skip-cold]

What it prints, measured in this one run, CPU time (``time.process_time``):

1. compilation: a subprocess on empty caches (new ``NUMBA_CACHE_DIR`` and
   ``NSVCTL_CACHE_DIR``) builds and runs the loop compiled; a second subprocess
   on the same caches does it again;
2. per RK4 step, medians of interleaved samples: ``nsvctl.simulate`` compiled,
   ``nsvctl.simulate(engine="blocks")`` (python-control's evaluation of the
   converted blocks) and ``control.input_output_response`` with
   ``nsvctl.FixedStepRK4`` on the original python-control systems, and the largest
   difference between the compiled run and the other two.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

LOOP = r"""
import control, numpy as np, nsvctl

def loop(convert):
    pi = control.tf([4.0, 4.0], [1.0, 0.0], inputs="e", outputs="u_cmd", name="pi")
    plant = control.tf([1.0], [1.0, 1.4, 1.0], inputs="u", outputs="y", name="plant")
    error = control.summing_junction(["r", "-y"], "e", name="error")
    actuator = nsvctl.first_order_actuator(1, 0.05, (-2.0, 2.0), 20.0, inputs=["u_cmd"],
                                           outputs=["u"])
    return control.interconnect([convert(error), convert(pi), actuator, convert(plant)],
                                inputs="r", outputs=["y", "u"], name="pi_loop")
"""

COLD = (
    LOOP
    + r"""
import time
start = time.process_time()
resp = nsvctl.simulate(loop(nsvctl.linear_block), nsvctl.time_grid(10.0, 1e-3), 1.0, 0.0,
                       method="rk4", engine="compiled")
print(time.process_time() - start)
"""
)


def cold_compile():
    with tempfile.TemporaryDirectory() as cache:
        env = {
            **os.environ,
            "NUMBA_CACHE_DIR": os.path.join(cache, "numba"),
            "NSVCTL_CACHE_DIR": os.path.join(cache, "nsvctl"),
        }
        return [
            float(
                subprocess.run(
                    [sys.executable, "-c", COLD],
                    env=env,
                    check=True,
                    capture_output=True,
                    text=True,
                ).stdout.split()[-1]
            )
            for _ in range(2)
        ]


def per_step(pairs):
    import control
    import nsvctl

    namespace = {}
    exec(LOOP, namespace)
    compiled_loop = namespace["loop"](nsvctl.linear_block)
    original = namespace["loop"](lambda system: system)
    long, short = nsvctl.time_grid(20.0, 1e-3), nsvctl.time_grid(2.0, 1e-3)
    runs = {
        "compiled": (
            long,
            lambda t: nsvctl.simulate(compiled_loop, t, 1.0, 0.0, method="rk4", engine="compiled"),
        ),
        "blocks": (
            short,
            lambda t: nsvctl.simulate(compiled_loop, t, 1.0, 0.0, method="rk4", engine="blocks"),
        ),
        "input_output_response": (
            short,
            lambda t: control.input_output_response(
                original,
                t,
                np.ones(t.size),
                0.0,
                solve_ivp_method=nsvctl.FixedStepRK4,
                solve_ivp_kwargs={"first_step": 1e-3},
            ),
        ),
    }
    results = {name: run(t) for name, (t, run) in runs.items()}  # compile, first touch
    samples = {name: [] for name in runs}
    for _ in range(pairs):
        for name, (t, run) in runs.items():
            start = time.process_time()
            run(t)
            samples[name].append((time.process_time() - start) / (t.size - 1) * 1e6)
    n = short.size
    reference = results["compiled"].outputs[:, :n]
    differences = {
        name: float(np.max(np.abs(np.atleast_2d(results[name].outputs)[:, :n] - reference)))
        for name in ("blocks", "input_output_response")
    }
    return {name: statistics.median(s) for name, s in samples.items()}, differences


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=5, help="samples per path (default 5)")
    parser.add_argument("--skip-cold", action="store_true", help="skip the cold compile")
    args = parser.parse_args()
    import control
    import numba

    print(
        f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; numpy "
        f"{np.__version__}, control {control.__version__}, numba {numba.__version__}"
    )
    if not args.skip_cold:
        cold, warm = cold_compile()
        print(
            f"== compilation (subprocesses, CPU s, first 10 s run included) ==\n"
            f"cold (empty caches) {cold:6.1f} s, second process {warm:6.2f} s"
        )
    medians, differences = per_step(args.pairs)
    print("== per RK4 step, dt = 1e-3 s, CPU us/step, medians of interleaved samples ==")
    for name, us in medians.items():
        print(f"{name:22s} {us:10.2f} us/step  ({us / medians['compiled']:8.0f}x compiled)")
    for name, d in differences.items():
        print(f"largest |compiled - {name}| over the outputs: {d:.1e}")
    print(f"load at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
