"""Benchmark: where the fused tier's §5 cascade step spends the time the hand loop does not.

    python benchmarks/bench_cascade_parts.py [--pairs 7]

The fused loop module nsvctl generates for ``simulate_cascade(Scenario(T=30))`` is run as
generated and in variants with parts of its right-hand side removed; every variant gives
the states of the generated loop to the bit (checked), so each difference is the time of
the part removed:

* **no monitor**: the true-disturbance monitor's output (it feeds no block: the true D
  is only recorded) is not evaluated; it runs the true plant (1)-(2) again and the
  controller's model, on top of the plant block's own evaluation;
* **models once**: the model stages of the auxiliary systems and the laws are replaced
  by copies of the F(x), G(x) the observers' stages wrote (the fused loop evaluates
  F_s, G_s, F_f, G_f in the observer, auxiliary-system and law stages: G three times,
  F twice per loop, and F_s, G_s each with its own trigonometry);
* **both**.

Each recording nothing (``nsvctl.integrate.run`` with ``signals=()``) and recording every
signal, against the hand loop of ``benchmarks/hand_cascade.py``; then the fixed Python
cost of one ``simulate_cascade`` call and the cost of copying a 30 s run's records from
the integrator's chunks into the response (``nsvctl.integrate.flush_records``).  CPU
time, interleaved samples (best of 3 each), medians.  Each variant compiles for about
40 s first.
"""

import argparse
import importlib.util
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

from nsvctl import codegen, integrate
from nsvctl.integrate import CHUNK, Recording, flush_records
from nsvctl.scenario import Scenario
from nsvctl.study import cascade_initial_state, scenario_system, simulate_cascade

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from hand_cascade import run_hand_cascade  # noqa: E402


def _line_of(lines, start):
    return next(i for i, line in enumerate(lines) if line.strip().startswith(start))


def _copy(flat, dst, src, offset, size):
    """Text copying ``size`` model floats from block ``src``'s work (at ``offset``) into
    the front of block ``dst``'s work."""
    d0, s0 = int(flat.work[dst]), int(flat.work[src]) + offset
    return f"    for _i in range({size}):\n        W[{d0} + _i] = W[{s0} + _i]"


def variant_edits(loop):
    """{variant: {line index of the generated right-hand side: replacement text}}."""
    names = [leaf.name for leaf in loop.flat.leaves]
    b = {name: names.index(name) for name in names}
    lines = pathlib.Path(loop.module.__file__).read_text().split("\n")
    monitor = {_line_of(lines, f"b{b['disturbance']}_output("): "    pass"}
    models = {}
    for tag in ("_s", "_f"):             # observer stage: F (3) | G (9) at its work's front
        observer = b[f"tsm_observer{tag}"]
        models[_line_of(lines, f"b{b[f'auxiliary_system{tag}']}_model(")] = _copy(
            loop.flat, b[f"auxiliary_system{tag}"], observer, 3, 9)
        models[_line_of(lines, f"b{b[f'tsm_law{tag}']}_model(")] = _copy(
            loop.flat, b[f"tsm_law{tag}"], observer, 0, 12)
    return lines, {"no monitor": monitor, "models once": models,
                   "both": {**monitor, **models}}


def compiled_variant(loop, lines, edits, name, folder):
    """The :class:`~nsvctl.codegen.CompiledLoop` of the generated module with ``edits``."""
    text = "\n".join(edits.get(i, line) for i, line in enumerate(lines))
    stem = "cascade_" + name.replace(" ", "_")
    path = pathlib.Path(folder) / f"{stem}.py"
    path.write_text(text.replace("cache=True", "cache=False"))
    spec = importlib.util.spec_from_file_location(stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[stem] = module
    spec.loader.exec_module(module)
    edited = codegen.CompiledLoop(loop.system, loop.flat, loop.order, "fused", module,
                                  loop.program, f"{loop.key} {name}")
    start = time.process_time()
    integrate.warm_up(edited, "single")
    print(f"{name}: compiled in {time.process_time() - start:.0f} s", flush=True)
    return edited


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=7)
    args = parser.parse_args()
    scenario = Scenario(T=30.0)
    system = scenario_system(scenario)
    loop = codegen.compile_system(system, tier="fused")
    loop.ensure_compiled("single")
    t, P = scenario.timepts, loop.param_vector()
    x0, U = cascade_initial_state(system, scenario.initial_state), np.zeros((0, t.size))
    lines, edits = variant_edits(loop)
    with tempfile.TemporaryDirectory() as folder:
        loops = {"as generated": loop}
        loops.update({name: compiled_variant(loop, lines, e, name, folder)
                      for name, e in edits.items()})
    reference = integrate.run(loop, t, U, x0, "euler", P, Recording()).states
    for name, variant in loops.items():
        states = integrate.run(variant, t, U, x0, "euler", P, Recording()).states
        if not np.array_equal(states, reference):
            raise AssertionError(f"fused, {name}: its states differ from the generated loop's")
    cases = {}
    for name, variant in loops.items():
        for what, signals in (("nothing recorded", ()), ("recording", None)):
            cases[f"fused {name}, {what}"] = (
                lambda v=variant, s=signals: integrate.run(v, t, U, x0, "euler", P,
                                                           Recording(1, s)))
    cases["hand loop, nothing recorded"] = lambda: run_hand_cascade(scenario, record=False)
    cases["hand loop, recording"] = lambda: run_hand_cascade(scenario)
    for f in cases.values():
        f()
    samples = {name: [] for name in cases}
    for _ in range(args.pairs):
        for name, f in cases.items():
            best = float("inf")
            for _ in range(3):
                start = time.process_time()
                f()
                best = min(best, time.process_time() - start)
            samples[name].append(best / (t.size - 1) * 1e6)
    med = {name: statistics.median(v) for name, v in samples.items()}
    print("== §5 cascade per Euler step, 30 s at dt = 1e-3 s, CPU us/step, medians of "
          f"{args.pairs} interleaved samples; every variant gives the generated loop's states ==")
    for what in ("nothing recorded", "recording"):
        full = med[f"fused as generated, {what}"]
        for name in loops:
            value = med[f"fused {name}, {what}"]
            print(f"fused {name:13s} {what:16s} {value:6.3f} us/step "
                  f"(as generated - this: {full - value:+.3f})")
        print(f"hand loop           {what:16s} {med[f'hand loop, {what}']:6.3f} us/step")
    tiny = Scenario(T=2e-3)
    records = (np.random.default_rng(0).random((CHUNK, 72 + 27)), np.empty((72 + 27, t.size)))

    def flush():
        for k0 in range(0, t.size, CHUNK):
            flush_records(*records, k0, min(k0 + CHUNK, t.size), 1)

    for name, f in (("simulate_cascade of 3 points (its fixed Python cost)",
                     lambda: simulate_cascade(tiny, engine="fused")),
                    ("flush_records of a 30 s run's records (99 signals)", flush)):
        f()
        spent = []
        for _ in range(args.pairs):
            start = time.process_time()
            f()
            spent.append(time.process_time() - start)
        print(f"{name}: {statistics.median(spent) * 1e3:.2f} ms = "
              f"{statistics.median(spent) / (t.size - 1) * 1e6:.3f} us per step of a 30 s run")


if __name__ == "__main__":
    main()
