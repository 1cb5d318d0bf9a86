"""``nsvctl bounds``: the command line of the Lemma-1 check of the §5 scenario.

It runs :mod:`nsvctl.analysis.bounds`; exit code 1 on a violation.
"""

import os

from nsvctl.cli import RESULT_FAILED, add_time_options, option_type
from nsvctl.cli_options import add_figure_options, add_overwrite_option, existing_outputs
from nsvctl.blocks.params import DELTA_READINGS, GAIN_SETS, CascadeOptions
from nsvctl.engine.choices import ENGINES
from nsvctl.validate import check_finite, check_nonnegative

from .choices import SIGMA0_DEG

__all__ = ["add_cli"]


def _t0_option(text):
    """``--t0``: ``auto`` or a finite time (s)."""
    return text if text == "auto" else option_type(check_finite)(text)


def _cli(args):
    from nsvctl.files.outputs import output_folder
    from nsvctl.studies.scenario import Scenario

    options = CascadeOptions(phi=args.phi, tau_d=args.tau_d, delta=args.delta)
    scenario = Scenario(T=args.T, dt=args.dt)
    if args.t0 != "auto" and not 0.0 <= args.t0 <= args.T:
        raise ValueError(f"--t0={args.t0!r}: must lie in the run [0, T={args.T!r}] s")
    with output_folder(args.out, "nsvctl bounds", existing=existing_outputs(args)):
        return _check_and_write(args, scenario, options)


def _check_and_write(args, scenario, options):
    from nsvctl.files.tables import write_table
    from nsvctl.studies.plotting import save_figure
    from .bounds import check_cascade, simulate_observer_transient

    response = simulate_observer_transient(
        scenario, args.gains, options, args.sigma0, engine=args.engine
    )
    t0 = None if args.t0 == "auto" else args.t0
    report = check_cascade(response, args.gains, options, scenario.vehicle, t0=t0)
    print(
        f"Lemma-1 bounds, §5 scenario: gains {args.gains}, Δ reading {args.delta}, "
        f"phi = {args.phi:g}, tau_d = {args.tau_d:g} s, T = {args.T:g} s, dt = {args.dt:g} s, "
        f"σ(0) = {tuple(args.sigma0)} (deg, deg/s)"
    )
    print(report.to_markdown() if args.markdown else report.to_text())
    stem = os.path.join(args.out, "bounds")
    write_table(report.rows, stem)
    with open(f"{stem}.md", "w") as fh:
        fh.write(report.to_markdown() + "\n")
    if not args.no_figures:
        save_figure(report.plot(), stem, args.formats)
    print(f"wrote {os.path.abspath(args.out)}")
    return RESULT_FAILED if report.violations else 0


def add_cli(subparsers):
    """Add ``nsvctl bounds``: the Lemma-1 check of the §5 scenario (exit code 1 on a violation)."""
    p = subparsers.add_parser(
        "bounds",
        help="check the finite-time bounds of Lemma 1 on the §5 scenario",
        description="Simulate the §5 cascade with both observers started off their surface "
        "and check, per block and channel, V(t) against the Lemma-1 bound (nsvctl.analysis.bounds).",
    )
    p.add_argument(
        "--out",
        default="nsvctl-bounds",
        help="output folder: bounds.csv, .json, .md and the figure (default: %(default)s)",
    )
    p.add_argument(
        "--gains",
        default="tuned",
        choices=sorted(GAIN_SETS),
        help="gain set (default: %(default)s)",
    )
    p.add_argument(
        "--delta",
        default="saturation",
        choices=DELTA_READINGS,
        help="Δω reading of (31); (23) is exact only with 'measured' (default: %(default)s)",
    )
    p.add_argument(
        "--phi",
        type=option_type(check_nonnegative),
        default=0.0,
        help="boundary layer of sign() (default: %(default)s, exact sign)",
    )
    p.add_argument(
        "--tau-d",
        type=option_type(check_nonnegative),
        default=0.0,
        help="D̂ filter time constant; (23) needs 0 (default: %(default)s s)",
    )
    add_time_options(p, 2.0, 1e-3)
    p.add_argument(
        "--sigma0",
        type=option_type(check_finite),
        nargs=6,
        default=SIGMA0_DEG,
        metavar="X",
        help="observer offsets σ_s(0) (deg) and σ_f(0) (deg/s) (default: %(default)s)",
    )
    p.add_argument(
        "--t0",
        type=_t0_option,
        default="auto",
        help="start of the check (s), or 'auto': per row, after its condition "
        "last fails (default: %(default)s)",
    )
    p.add_argument(
        "--engine",
        default="auto",
        choices=ENGINES,
        help="'compiled' or 'auto' (one compiled right-hand side; default: %(default)s) or 'blocks' (python-control)",
    )
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    add_figure_options(p)
    add_overwrite_option(p)
    p.set_defaults(func=_cli)
    return p
