"""``nsvctl tune FILE``: tune a controller's gains or weights (:mod:`nsvctl.analysis.tune`)."""

from dataclasses import replace
import os
import sys

from nsvctl.cli import RESULT_FAILED, option_type
from nsvctl.cli_options import add_progress_option, show_progress
from nsvctl.extras import require
from nsvctl.validate import check_integer

from .choices import EXECUTORS

__all__ = ["add_cli", "tune_main"]


def add_cli(subparsers):
    p = subparsers.add_parser(
        "tune",
        help="tune gains or weights against a Monte Carlo objective (Optuna TPE; resumable)",
        description="Tune the TSM gains or the LQR weights of a tuning "
        "file (a campaign file with a [tune] table); rerun on the same "
        "--out to continue it (raise tune.trials to extend it); with "
        "tune.seeds, once per sampler seed.",
    )
    p.add_argument("file", help="tuning definition (.toml or .yaml)")
    p.add_argument("--out", default=None, help="output folder (default: tune-<name>)")
    p.add_argument("--executor", default="processes", choices=EXECUTORS)
    p.add_argument(
        "--workers",
        type=option_type(check_integer, int, minimum=1),
        default=None,
        help="processes/workers (default: cores)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of an existing Dask scheduler, e.g. tcp://host:8786",
    )
    p.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        metavar="SEED",
        help="sampler seeds, one tuning per seed (instead of the file's tune.seeds)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip convergence.png, pareto.png")
    add_progress_option(p)
    p.set_defaults(func=tune_main)


def tune_main(args):
    from nsvctl.files.outputs import output_folder
    from .tune import heldout_table, load_tuning, seed_summary, seed_table, tune, tune_seeds

    optuna = require("optuna", "nsvctl tune")
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # one line per trial otherwise
    definition = load_tuning(args.file)
    if args.seeds is not None:  # checked as the file's tune.seeds would be
        definition = replace(definition, seeds=tuple(args.seeds))
    out = args.out or f"tune-{definition.campaign.name}"
    options = dict(
        executor=args.executor,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=show_progress(args),
        figures=not args.no_figures,
    )
    # A rerun on the same folder continues the tuning (tune's own rule).
    with output_folder(
        out, f"nsvctl tune {definition.campaign.name!r}", existing="keep", adopt="definition.json"
    ):
        if definition.seeds is not None:
            results = tune_seeds(definition, out, **options)
        else:
            results = [tune(definition, out, **options)]
    for seed, result in zip(definition.seeds or [None], results):
        if seed is not None:
            print(f"seed {seed}: ", end="")
        _print_result(result)
    if definition.seeds is not None:
        print(seed_table([seed_summary(results)]))
        print(f"\nwrote {os.path.abspath(out)} (seed-<seed>/ per seed, seeds.json, seeds.md)")
    else:
        print(heldout_table(results[0]))
        print(f"\nwrote {os.path.abspath(out)} (best gains: best_gains.json)")
    cases = definition.campaign.cases
    trials = [trial for result in results for trial in result.history]
    if all(trial["failed"] == cases for trial in trials):
        print(
            f"nsvctl tune: no case of any of the {len(trials)} trials finished: exit code "
            f"{RESULT_FAILED}",
            file=sys.stderr,
        )
        return RESULT_FAILED
    return 0


def _print_result(result):
    from .tune import bound_notes

    best = result.best
    print(
        f"{len(result.history)} trials ({len(result.evaluated)} run now); best: trial "
        f"{best['trial']}, objective {best['value']:.5g} (start {result.history[0]['value']:.5g})"
    )
    for name, value in result.best_parameters.items():
        print(f"  {name} = {value}")
    for line in bound_notes(result.at_bounds):
        print(f"note: {line}")
