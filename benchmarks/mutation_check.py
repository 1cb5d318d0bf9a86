"""Mutation check: do the tests notice a wrong equation?

Applies each of a list of small wrong changes to nsvctl's source (a text substitution:
a flipped sign, a dropped term, a metric over the wrong points, a relaxed rule), one
at a time, in a temporary copy of the tree, runs a selection of the tests of
``tests/test_independent.py`` against it and prints which tests fail.  A mutation that no
test notices is "NOT CAUGHT"; the script then exits 1.  The working tree is never changed.

Each run gets empty compile caches (``NUMBA_CACHE_DIR``, ``NSVCTL_CACHE_DIR``), so the
mutated code is what is compiled and run; the selections are kept to the tests of the
mutated topic to keep the whole check at a few minutes of compiling.

Usage::

    python benchmarks/mutation_check.py                 # every mutation
    python benchmarks/mutation_check.py -k kernel       # those whose name contains "kernel"
    python benchmarks/mutation_check.py --list          # the mutations, without running
    python benchmarks/mutation_check.py --markdown      # the result table in Markdown
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = "tests/test_independent.py"


@dataclass(frozen=True)
class Mutation:
    """A wrong change: replace ``old`` (which must occur once in ``path``, however the
    formatter lays it out: :func:`layout_pattern`) by ``new``, then run the tests of
    ``TESTS`` that ``select`` (a pytest ``-k`` expression) picks."""

    name: str
    path: str
    old: str
    new: str
    select: str


def layout_pattern(old):
    """A regular expression that finds the code ``old`` in any layout ``ruff format`` gives it.

    Inside ``old`` (its leading and trailing whitespace, indentation, stay as written) a run
    of whitespace matches any run, none included (``x ** 2`` is also ``x**2``), an opening
    bracket may be followed by whitespace (a line break) and a closing one preceded by
    whitespace and a trailing comma, so that a substitution written for one layout finds
    its code after the formatter wraps or joins the lines.
    """
    body = old.strip()
    lead, trail = old[: len(old) - len(old.lstrip())], old[len(old.rstrip()) :]
    parts = []
    for piece in re.split(r"(\s+)", body):
        if piece.isspace():
            parts.append(r"\s*")
            continue
        for char in piece:
            if char in ")]}":
                parts.append(r",?\s*" + re.escape(char))
            elif char in "([{":
                parts.append(re.escape(char) + r"\s*")
            else:
                parts.append(re.escape(char))
    return re.compile(re.escape(lead) + "".join(parts) + re.escape(trail))


KERNELS = "nsvctl/blocks/kernels.py"
NSV = "nsvctl/vehicles/nsv.py"
METRICS = "nsvctl/studies/metrics.py"
TEMPLATE = "nsvctl/engine/loop_template.py"

MUTATIONS = [
    # the plant (1)-(2)
    Mutation(
        "plant: sign of G_s[0,0]",
        NSV,
        "G[0, 0], G[0, 1], G[0, 2] = -tb * ca,",
        "G[0, 0], G[0, 1], G[0, 2] = tb * ca,",
        "plant",
    ),
    Mutation(
        "plant: F_s μ̇ gravity term sign",
        NSV,
        "- (g / V) * cg * cm * tb",
        "+ (g / V) * cg * cm * tb",
        "plant",
    ),
    Mutation(
        "plant: F_s μ̇ tanγ sinμ -> tanγ cosμ",
        NSV,
        "L * (tg * sm + tb)",
        "L * (tg * cm + tb)",
        "plant",
    ),
    Mutation(
        "plant: F_f gyroscopic term of q̇ sign",
        NSV,
        "((Izz - Ixx) * p * r + ma)",
        "((Ixx - Izz) * p * r + ma)",
        "plant",
    ),
    # the kernels, one (at least) each
    Mutation(
        "kernel affine_derivative: -D",
        KERNELS,
        "return F + Gu + D",
        "return F + Gu - D",
        "kernel_first_order or plant_slow",
    ),
    Mutation(
        "kernel model_residual: +Gu",
        KERNELS,
        "return dx - F - Gu",
        "return dx - F + Gu",
        "kernel_first_order",
    ),
    Mutation(
        "kernel odd_power: sign dropped",
        KERNELS,
        "return np.sign(x) * np.abs(x) ** (p / q)",
        "return np.abs(x) ** (p / q)",
        "kernel_odd",
    ),
    Mutation(
        "kernel switch: x*phi",
        KERNELS,
        "np.maximum(x / phi, -1.0)",
        "np.maximum(x * phi, -1.0)",
        "kernel_switch",
    ),
    Mutation(
        "kernel saturate: symmetric (lower = -upper)",
        KERNELS,
        "return np.minimum(np.maximum(v, lower), upper)",
        "return np.minimum(np.maximum(v, -upper), upper)",
        "kernel_saturate",
    ),
    Mutation(
        "kernel observer_injection: -F sign(σ) for -|F| sign(σ)",
        KERNELS,
        "- np.abs(F) * s",
        "- F * s",
        "kernel_observer",
    ),
    Mutation(
        "kernel observer_state_derivative: -Gu",
        KERNELS,
        "return injection + Gu",
        "return injection - Gu",
        "kernel_observer",
    ),
    Mutation(
        "kernel observer_estimate: D̂ 1 % off",
        KERNELS,
        "return injection - F",
        "return 1.01 * (injection - F)",
        "kernel_observer",
    ),
    Mutation(
        "kernel auxiliary_damping: ‖g_i‖ dropped",
        KERNELS,
        "theta * gnorm * switch(xi, phi)",
        "theta * switch(xi, phi)",
        "kernel_auxiliary",
    ),
    Mutation(
        "kernel auxiliary_derivative: -G Δu",
        KERNELS,
        "return -damping + G_delta_u",
        "return -damping - G_delta_u",
        "kernel_auxiliary",
    ),
    Mutation(
        "kernel sliding_variable: +ξ",
        KERNELS,
        "return z - yd - xi",
        "return z - yd + xi",
        "kernel_sliding",
    ),
    Mutation(
        "kernel equivalent_law_sum: +ẏ_d",
        KERNELS,
        "return F - dyd + dhat + damping + b * s",
        "return F + dyd + dhat + damping + b * s",
        "kernel_tsm",
    ),
    Mutation(
        "kernel tsm_law_sum: s^(q/p)",
        KERNELS,
        "+ l * odd_power(s, p, q)",
        "+ l * odd_power(s, q, p)",
        "kernel_tsm",
    ),
    Mutation(
        "kernel tsm_control: v = +G⁻¹(...)",
        KERNELS,
        "v[i] = -v[i]",
        "v[i] = v[i]",
        "kernel_tsm or kernel_matvec",
    ),
    Mutation(
        "kernel super_twisting_law_sum: +w",
        KERNELS,
        "* switch(s, phi) - w)",
        "* switch(s, phi) + w)",
        "kernel_super",
    ),
    Mutation(
        "kernel super_twisting_integral_derivative: +k2",
        KERNELS,
        "return -k2 * switch(s, phi)",
        "return k2 * switch(s, phi)",
        "kernel_super",
    ),
    Mutation(
        "kernel first_order_filter_derivative: (y - u)/τ",
        KERNELS,
        "return (u - y) / tau",
        "return (y - u) / tau",
        "kernel_first_order",
    ),
    Mutation(
        "kernel matvec (_dot): last column dropped",
        KERNELS,
        "for j in range(a.size):",
        "for j in range(a.size - 1):",
        "kernel_matvec",
    ),
    Mutation(
        "kernel row_norms: no square root",
        KERNELS,
        "out[i] = np.sqrt(_dot(G[i], G[i]))",
        "out[i] = _dot(G[i], G[i])",
        "kernel_auxiliary",
    ),
    Mutation(
        "kernel linear_solve: no pivoting",
        KERNELS,
        "if abs(work[i, k]) > abs(work[pivot, k]):",
        "if False and abs(work[i, k]) > abs(work[pivot, k]):",
        "kernel_matvec",
    ),
    Mutation(
        "kernel sinusoid_value: -φ",
        KERNELS,
        "np.sin(frequency[i, j] * t + phase[i, j])",
        "np.sin(frequency[i, j] * t - phase[i, j])",
        "kernel_sinusoids",
    ),
    Mutation(
        "kernel sinusoid_rate: w dropped",
        KERNELS,
        "dy += amplitude[i, j] * frequency[i, j] * np.cos(",
        "dy += amplitude[i, j] * np.cos(",
        "kernel_sinusoids",
    ),
    # the closed loop: the saturation block (3)/(7)
    Mutation(
        "loop: saturation block symmetric",
        "nsvctl/blocks/functions.py",
        "y[i] = saturate(u[i], p[i], p[n + i])",
        "y[i] = saturate(u[i], p[i], -p[i])",
        "closed_loop",
    ),
    # the metrics
    Mutation(
        "metrics: observer RMS over every point, not t >= t_skip",
        METRICS,
        "        if observer:\n            for i in range(6):",
        "    if observer:\n            for i in range(6):",
        "metric",
    ),
    Mutation(
        "metrics: chatter over every step",
        METRICS,
        "if acc[_N_ALL] > 1.0 and t >= t_skip:",
        "if acc[_N_ALL] > 1.0:",
        "metric",
    ),
    Mutation(
        "metrics: saturation count with symmetric limits",
        METRICS,
        "v_M < settings[4 + i]",
        "v_M < -settings[1 + i]",
        "metric",
    ),
    Mutation(
        "metrics: tracking max of e, not |e|",
        METRICS,
        "acc[_ERRMAX + i] = max(acc[_ERRMAX + i], abs(e))",
        "acc[_ERRMAX + i] = max(acc[_ERRMAX + i], e)",
        "metric",
    ),
    Mutation(
        "winged-cone metric: surface rate RMS over every point",
        METRICS,
        "np.mean(rates[:, late] ** 2)",
        "np.mean(rates ** 2)",
        "metric_surface",
    ),
    Mutation(
        "winged-cone metric: surface RMS over t >= t_skip",
        METRICS,
        "np.mean(positions ** 2)",
        "np.mean(positions[:, late] ** 2)",
        "metric_surface",
    ),
    Mutation(
        "winged-cone metric: envelope bound α = 0° outside",
        METRICS,
        "(alpha < ALPHA_RANGE_DEG[0])",
        "(alpha <= ALPHA_RANGE_DEG[0])",
        "metric_envelope",
    ),
    # the rules and the files
    Mutation(
        "validate: p = q accepted", "nsvctl/validate.py", "if p >= q:", "if p > q:", "exponent"
    ),
    Mutation(
        "parquet: hash no longer covers the units",
        "nsvctl/files/columnar.py",
        "yield f\"{name}\\0{sorted(fmeta.items())}\\0\".encode()",
        "yield f\"{name}\\0{fmeta.get('group')}\\0\".encode()",
        "parquet",
    ),
    # the integrators
    Mutation(
        "compiled RK4: stages at t_k",
        TEMPLATE,
        "x_in, y, t = x_new, scratch, T[j] + c[stage] * dt",
        "x_in, y, t = x_new, scratch, T[j]",
        "integrator_rk4 and not blocks",
    ),
    Mutation(
        "compiled RK4: every stage at dt/2",
        TEMPLATE,
        "z = z + dt * A[stage, m] * K[m, i]",
        "z = z + dt / 2 * K[m, i]",
        "integrator_rk4 and fused",
    ),
    Mutation(
        "compiled Euler: step scaled by (1 + dt)",
        TEMPLATE,
        "x_new[i] = x[i] + scale * z",
        "x_new[i] = x[i] + scale * z * (1 + dt)",
        "integrator_euler and linked",
    ),
    Mutation(
        "python-control path and OdeSolver: stages at t_k",
        "nsvctl/engine/methods.py",
        "k.append(f(t + c[i] * dt if i else t, x_i))",
        "k.append(f(t, x_i))",
        "(integrator_rk4 and blocks) or ode_solver",
    ),
]


def copy_tree(destination):
    """The files git tracks (and the new ones not ignored), copied with their times."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    for name in listed:
        source = ROOT / name
        if source.is_file():
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def run_tests(tree, select, work, tag):
    """(failed test names, number run, seconds) of ``TESTS -k select`` in ``tree``, with
    empty compile caches."""
    report = work / f"{tag}.xml"
    caches = work / f"cache_{tag}"
    env = {
        **os.environ,
        "PYTHONPATH": str(tree),
        "NUMBA_CACHE_DIR": str(caches / "numba"),
        "NSVCTL_CACHE_DIR": str(caches / "nsvctl"),
    }
    start = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-o",
            "addopts=",
            TESTS,
            "-k",
            select,
            f"--junitxml={report}",
        ],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    seconds = time.perf_counter() - start
    shutil.rmtree(caches, ignore_errors=True)
    if not report.exists():
        return None, 0, seconds
    cases = ET.parse(report).getroot().iter("testcase")
    failed, count = [], 0
    for case in cases:
        count += 1
        if case.find("failure") is not None or case.find("error") is not None:
            failed.append(case.get("name"))
    return failed, count, seconds


def check_imports_the_copy(tree):
    """Refuse to go on if the copy's tests would import nsvctl from elsewhere."""
    found = subprocess.run(
        [sys.executable, "-c", "import nsvctl; print(nsvctl.__file__)"],
        cwd=tree,
        env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    if not Path(found).resolve().is_relative_to(tree.resolve()):
        sys.exit(f"the copy imports nsvctl from {found}, not from {tree}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-k", default="", help="only the mutations whose name contains this")
    parser.add_argument("--list", action="store_true", help="list the mutations and stop")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument(
        "--no-baseline",
        action="store_true",
        help="skip the run of every selection on the unchanged source",
    )
    args = parser.parse_args(argv)
    chosen = [m for m in MUTATIONS if args.k in m.name]
    for m in chosen:  # every substitution applies exactly once
        count = len(layout_pattern(m.old).findall((ROOT / m.path).read_text()))
        if count != 1:
            sys.exit(f"mutation {m.name!r}: {m.old!r} occurs {count} times in {m.path}")
    if args.list:
        for m in chosen:
            print(f"{m.name}  [{m.path}]  -k {m.select!r}")
        return 0
    rows, missed = [], []
    with tempfile.TemporaryDirectory(prefix="nsvctl_mutation_") as tmp:
        work, tree = Path(tmp), Path(tmp) / "tree"
        copy_tree(tree)
        check_imports_the_copy(tree)
        if not args.no_baseline:
            selection = " or ".join(f"({s})" for s in dict.fromkeys(m.select for m in chosen))
            failed, count, seconds = run_tests(tree, selection, work, "baseline")
            print(
                f"baseline: {count} tests, {len(failed or [])} failed ({seconds:.0f} s)", flush=True
            )
            if failed is None or failed:
                sys.exit(f"the unchanged source fails: {failed}")
        for number, m in enumerate(chosen):
            path = tree / m.path
            original = path.read_text()
            path.write_text(layout_pattern(m.old).sub(lambda _: m.new, original, count=1))
            try:
                failed, count, seconds = run_tests(tree, m.select, work, f"m{number}")
            finally:
                path.write_text(original)
            caught = bool(failed)
            if not caught:
                missed.append(m.name)
            rows.append((m, failed, count, seconds))
            status = (
                f"caught by {len(failed)}/{count}"
                if caught
                else ("NOT CAUGHT" if failed is not None else "NOT CAUGHT (pytest did not run)")
            )
            print(f"{m.name}: {status} ({seconds:.0f} s): {', '.join(failed or [])}", flush=True)
    if args.markdown:
        print(
            "\n| mutation | file | failing / run | failing tests (parameters left out) |\n"
            "|---|---|---|---|"
        )
        for m, failed, count, _ in rows:
            names = (
                ", ".join(f"`{n}`" for n in dict.fromkeys(f.split("[")[0] for f in failed))
                if failed
                else "**none**"
            )
            name = m.name.replace("|", "\\|")
            print(f"| {name} | `{m.path}` | {len(failed or [])} / {count} | {names} |")
    total = sum(r[3] for r in rows)
    print(f"\n{len(rows) - len(missed)}/{len(rows)} mutations caught ({total / 60:.1f} min)")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
