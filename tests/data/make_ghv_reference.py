"""Write ghv_open_high_speed.csv: the winged-cone Mach >= 4 coefficients computed
from the public MATLAB source itself, independently of nsvctl's kernels.

Usage::

    python tests/data/make_ghv_reference.py PATH/TO/Aerodynamic_coefficients.m

where the file is a local copy of ``GHV_model/Aerodynamic_coefficients.m`` of
the GitHub repository blueWALL-E/GHV_open (commit given by ``--commit``).  The
script cuts out the function ``high_speed``, translates each assignment from
MATLAB to Python mechanically (``...`` continuations joined, ``%`` comments
dropped, ``.^`` and ``^`` -> ``**``, ``.*`` -> ``*``, ``./`` -> ``/``),
evaluates the assignments in order with plain Python floats at the points
below, and writes the inputs, the six totals (C_L and C_D with the usual
signs: the source returns -C_D and -C_L), the totals at zero deflections
(``*_clean``) and every intermediate variable of ``high_speed`` (``src_*``).
The .m file itself is not part of nsvctl (its licence is unstated).
"""

import argparse
import csv
import random
import re
from pathlib import Path

OUT = Path(__file__).with_name("ghv_open_high_speed.csv")
REPOSITORY = "blueWALL-E/GHV_open"
SOURCE_PATH = "GHV_model/Aerodynamic_coefficients.m"
#: Reference geometry and speed turning the rates p, q, r (rad/s) into p̂, q̂, r̂
#: (the source computes p b/(2 v) etc. inside high_speed): GHV_open's
#: GHV_Configuration.m b_ref, c_ref (m).
B_REF, C_REF = 18.29, 24.38
INPUTS = ["mach", "alpha_deg", "beta", "d_re", "d_le", "d_r", "p", "q", "r", "v"]
TOTALS = ["C_L", "C_D", "C_Y", "C_l", "C_m", "C_n"]


def high_speed_statements(text):
    """The assignments of ``high_speed`` as (name, Python expression) pairs."""
    body = re.search(r"^function C = high_speed\(.*?\n(.*?)^end\b", text, re.S | re.M).group(1)
    body = "\n".join(re.sub(r"%.*", "", line) for line in body.splitlines())
    body = re.sub(r"\.\.\.[^\n]*\n", " ", body)
    statements = []
    for statement in body.split(";"):
        statement = " ".join(statement.split())
        if not statement:
            continue
        name, expr = (s.strip() for s in statement.split("=", 1))
        if expr.startswith("zeros("):
            continue
        expr = expr.replace(".^", "**").replace("^", "**").replace(".*", "*").replace("./", "/")
        statements.append((name, compile(expr, name, "eval")))
    return statements


def evaluate(statements, mach, alpha_deg, beta, d_re, d_le, d_r, p, q, r, v):
    """All variables of ``high_speed`` at one point, C_L and C_D as positive coefficients."""
    env = dict(
        LE=d_le,
        RE=d_re,
        RUD=d_r,
        M=mach,
        ALPHA=alpha_deg,
        BETA=beta,
        p=p,
        q=q,
        r=r,
        v=v,
        b=B_REF,
        c=C_REF,
    )
    for name, code in statements:
        env[name] = eval(code, {"__builtins__": {}}, env)
    minus_cd, cy, minus_cl, cl, cm, cn = env["C"]
    env.update(C_L=-minus_cl, C_D=-minus_cd, C_Y=cy, C_l=cl, C_m=cm, C_n=cn)
    return env


def points():
    """The evaluation points: the documented check points, the envelope's
    corners, and seeded random points over Mach 4-24, α 0-12 deg, β ±0.1 rad,
    deflections ±20 deg, rates ±1 rad/s at 1500-7000 m/s."""
    rows = [(8.286, a, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2500.0) for a in (2.0, 5.0, 10.0)]
    for mach in (4.0, 24.0):
        for alpha in (0.0, 12.0):
            rows.append((mach, alpha, 0.05, 20.0, -20.0, 20.0, 0.2, -0.1, 0.3, 3000.0))
    rng = random.Random(20261215)
    for _ in range(40):
        rows.append(
            (
                rng.uniform(4, 24),
                rng.uniform(0, 12),
                rng.uniform(-0.1, 0.1),
                rng.uniform(-20, 20),
                rng.uniform(-20, 20),
                rng.uniform(-20, 20),
                rng.uniform(-1, 1),
                rng.uniform(-1, 1),
                rng.uniform(-1, 1),
                rng.uniform(1500, 7000),
            )
        )
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path, help="local copy of " + SOURCE_PATH)
    parser.add_argument(
        "--commit",
        default="38309eb2a51709f287d1268b6166069333614ab3",
        help="the GHV_open commit the copy is from",
    )
    args = parser.parse_args()
    statements = high_speed_statements(args.source.read_text(encoding="utf-8"))
    components = [name for name, _ in statements if name != "C"]
    header = (
        INPUTS
        + ["p_hat", "q_hat", "r_hat"]
        + TOTALS
        + [t + "_clean" for t in TOTALS]
        + ["src_" + name for name in components]
    )
    with OUT.open("w", newline="") as f:
        f.write(
            f"# Winged-cone Mach >= 4 aerodynamic coefficients computed from {REPOSITORY}\n"
            f"# {SOURCE_PATH} (function high_speed) at commit {args.commit},\n"
            "# by tests/data/make_ghv_reference.py (mechanical MATLAB-to-Python translation\n"
            "# of high_speed, evaluated with Python floats).  Units: alpha, deflections in\n"
            "# deg; beta in rad; p, q, r in rad/s; v in m/s; p_hat = p b/(2v), q_hat = q c/(2v),\n"
            f"# r_hat = r b/(2v) with b = {B_REF} m, c = {C_REF} m.  C_L, C_D positive (the\n"
            "# source returns -C_D, -C_L); *_clean: the totals at zero deflections; src_*: the\n"
            "# variables of high_speed.\n"
        )
        writer = csv.writer(f)
        writer.writerow(header)
        for point in points():
            full = evaluate(statements, *point)
            clean = evaluate(statements, *point[:3], 0.0, 0.0, 0.0, *point[6:])
            mach, alpha, beta, d_re, d_le, d_r, p, q, r, v = point
            hats = [p * B_REF / (2 * v), q * C_REF / (2 * v), r * B_REF / (2 * v)]
            row = (
                list(point)
                + hats
                + [full[t] for t in TOTALS]
                + [clean[t] for t in TOTALS]
                + [full[name] for name in components]
            )
            writer.writerow([repr(float(x)) for x in row])
    print(f"wrote {OUT} ({len(points())} points, {len(components)} components)")


if __name__ == "__main__":
    main()
