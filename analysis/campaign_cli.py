"""``nsvctl campaign FILE`` and ``nsvctl replay FILE INDEX``."""

import os

from nsvctl.cli import option_type
from nsvctl.cli_options import (
    add_overwrite_option,
    add_progress_option,
    existing_outputs,
    result_code,
    show_progress,
)
from nsvctl.extras import require
from nsvctl.validate import check_integer

from .choices import EXECUTORS

__all__ = ["add_cli", "campaign_main", "replay_main"]


def add_cli(subparsers):
    p = subparsers.add_parser("campaign", help="run a Monte Carlo robustness campaign")
    p.add_argument("file", help="campaign definition (.toml or .yaml)")
    p.add_argument("--out", default=None, help="output folder (default: campaign-<name>)")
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
    p.add_argument("--resume", action="store_true", help="run only the cases not yet recorded")
    add_progress_option(p)
    p.set_defaults(func=campaign_main)
    r = subparsers.add_parser("replay", help="re-run one case of a campaign from its index")
    r.add_argument("file", help="campaign definition (.toml or .yaml)")
    r.add_argument("index", type=option_type(check_integer, int, minimum=0))
    r.add_argument("--out", default=None, help="write the case's figures and files here")
    add_overwrite_option(r)
    r.set_defaults(func=replay_main)


def campaign_main(args):
    from nsvctl.files.jsonio import write_json
    from nsvctl.files.outputs import naming_path, output_folder
    from .campaign import load_campaign
    from .campaign_report import summarize, format_summary, campaign_figures
    from .executors import run_campaign
    from .journal import definition_path, output_path

    campaign = load_campaign(args.file)
    out = args.out or f"campaign-{campaign.name}"
    # Earlier outputs of this campaign: the journal's rules (--resume) decide.
    with output_folder(
        out,
        f"nsvctl campaign {campaign.name!r}",
        existing="keep",
        adopt=os.path.basename(definition_path(campaign, out)),
    ):
        rows = run_campaign(
            campaign,
            out,
            executor=args.executor,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            progress=show_progress(args),
        )
        summary = summarize(campaign, rows)
        text = format_summary(summary)
        summary_md = output_path(campaign, out, "_summary.md")
        with naming_path(summary_md), open(summary_md, "w") as fh:
            fh.write(text + "\n")
        write_json(output_path(campaign, out, "_summary.json"), summary)
        campaign_figures(rows, out, campaign.name, max_error_deg=campaign.criteria.max_error_deg)
    print(text)
    print(f"\nwrote {os.path.abspath(out)}")
    return result_code(
        "campaign",
        sum(row.get("status") == "completed" for row in rows),
        len(rows),
        "case",
        "diverged or raised",
    )


def replay_main(args):
    from nsvctl.files.outputs import output_folder
    from .campaign import load_campaign, case_parameters, run_case, configure_case

    campaign = load_campaign(args.file)
    parameters, seed = case_parameters(campaign, args.index)
    print(f"case {args.index} (seed {seed}): {parameters}")
    if args.out:
        from nsvctl.studies.study import run_scenario

        scenario, options, gains, controller = configure_case(campaign, parameters)
        if controller != "tsm":
            raise ValueError(
                f"replay --out: figures are made for the TSM cascade, this case "
                f"flies {controller!r}"
            )
        owner = f"nsvctl replay of case {args.index} of campaign {campaign.name!r}"
        require("pyarrow.parquet", "replay --out (its timeseries.parquet)")  # before the run
        with output_folder(args.out, owner, existing=existing_outputs(args)):
            result = run_scenario(scenario, gains, options, t_skip=campaign.t_skip)
            result.save(args.out)
        print(f"wrote {os.path.abspath(args.out)}")
    metrics = run_case(campaign, parameters, seed)
    for key, value in metrics.items():
        print(f"{key:28s} {value}")
    return 0
