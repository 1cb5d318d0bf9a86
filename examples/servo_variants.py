"""TSM and super-twisting on the winged cone through its servos and through slow ones.

The paper's TSM law and its super-twisting variant on the winged cone flown by its
surfaces, through the public source's servos and through slow ones (60 °/s, ω_n = 50 rad/s,
ζ = 0.7), with LQR-AW for reference.

Flies the winged cone's §5 case (30 s at the base flight condition, docs/winged_cone.md)
with each controller on each set of servos and prints one Markdown table: RMS tracking
error after 5 s, the fraction of the run some surface moves at its rate limit, the RMS
surface rate after 5 s, and the chattering index of the produced moments
(:func:`nsvctl.analysis.compare.run_metrics`).  Run::

    python examples/servo_variants.py --tsm tune-wc-tsm/best_gains.json \\
        --st tune-wc-st/best_gains.json --tsm tune-wc-tsm-servo60/best_gains.json \\
        --st tune-wc-st-servo60/best_gains.json \
        --lqr-aw tune-wc-lqr-aw-servo60/best_gains.json

(the gains files of ``nsvctl tune examples/tune_wc_{tsm,st}.toml`` and
``examples/tune_wc_{tsm,st,lqr_aw}_servo60.toml``); without files it flies the `tuned` gains
and the hand-set LQR-AW only.
"""

import argparse
import sys

from nsvctl.analysis.compare import compare
from nsvctl.files.gains_file import load_gains
from nsvctl.vehicles.protocol import vehicle_model
from nsvctl.studies.scenario import winged_cone_scenario

#: The servo sets, as fields of the scenario: the public source's and the slow ones.
SERVOS = {
    "source (573 °/s, ω_n 183)": {},
    "60 °/s, ω_n 50, ζ 0.7": dict(servo_wn=50.0, servo_zeta=0.7, servo_rate_degps=60.0),
}


def _cell(row, keys, scale=1.0, digits=3):
    return " / ".join(f"{scale * row[k]:.{digits}g}" for k in keys)


def gains_of(path, law, parser):
    """A TSM gains file, refused when it records another law than ``law``."""
    gains = load_gains(path)
    if getattr(gains, "law", law) not in (law, None):
        parser.error(f"{path}: its gains were tuned for law {gains.law!r}, not {law!r}")
    return gains


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--tsm", action="append", default=[], help="a gains file of the TSM law (repeatable)"
    )
    parser.add_argument(
        "--st",
        action="append",
        default=[],
        help="a gains file of the super-twisting law (repeatable)",
    )
    parser.add_argument(
        "--lqr-aw", action="append", default=[], help="a gains file of LQR-AW weights (repeatable)"
    )
    parser.add_argument("--T", type=float, default=30.0, help="horizon (s)")
    args = parser.parse_args(argv)
    scenarios = {name: winged_cone_scenario(T=args.T, **servos) for name, servos in SERVOS.items()}
    runs = [
        (
            "tsm",
            ["tsm"]
            + [gains_of(f, "tsm", parser) for f in args.tsm]
            + ["lqr_aw"]
            + [load_gains(f) for f in args.lqr_aw],
        ),
        ("super_twisting", ["tsm"] + [gains_of(f, "super_twisting", parser) for f in args.st]),
    ]
    runs_count = len(scenarios) * sum(len(controllers) for _, controllers in runs)
    print(
        f"{runs_count} runs of {args.T:g} s on the winged cone (after the compile of its "
        "loops, on a fresh install); the table comes at the end",
        file=sys.stderr,
    )
    print(
        "| servos | law | gains | RMS error α / β / μ (°) | at rate limit "
        "| surface rate RMS (°/s) | chattering l / m / n (MN·m/s) |"
    )
    print("|---|---|---|---|---|---|---|")
    rows = []
    for law, controllers in runs:
        options = vehicle_model("winged-cone").options.replace(law=law)
        for row in compare(scenarios, controllers, options, progress=sys.stderr.isatty()).rows:
            rows.append((list(SERVOS).index(row["scenario"]), law, row))
    for _, law, row in sorted(rows, key=lambda r: r[0]):
        name = row["controller"]
        lqr = not name.startswith("tsm")
        label = "LQR-AW" if lqr else "TSM (21)" if law == "tsm" else "super-twisting"
        gains = {"lqr_aw": "hand-set", "tsm": "`tuned`"}.get(name, name.removeprefix("tsm_"))
        if not row["finite"]:
            print(
                f"| {row['scenario']} | {label} | {gains} | diverged at "
                f"{row['t_diverged']:.1f} s | | | |"
            )
            continue
        print(
            f"| {row['scenario']} | {label} | {gains} "
            f"| {_cell(row, ['alpha_rms_deg', 'beta_rms_deg', 'mu_rms_deg'])} "
            f"| {100 * row['rate_limit_fraction']:.0f} % "
            f"| {row['surface_rate_rms_degps']:.0f} "
            f"| {_cell(row, ['l_ctrl_chatter_Nmps', 'm_ctrl_chatter_Nmps', 'n_ctrl_chatter_Nmps'], 1e-6)} |"
        )


if __name__ == "__main__":
    main()
