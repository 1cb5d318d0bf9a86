"""Studies of the attitude loop: the §5 scenario, its runs, metrics and figures.

The §5 scenario (:mod:`~nsvctl.studies.scenario`), running it to metrics, figures and files
(:mod:`~nsvctl.studies.study`), many scenarios in one compiled batch
(:mod:`~nsvctl.studies.scenario_batch`), the paper's §5 study in one call
(:mod:`~nsvctl.studies.paper`, its command :mod:`~nsvctl.studies.paper_cli`), the metrics of
a run, defined once (:mod:`~nsvctl.studies.metrics`), the paper-style figures
(:mod:`~nsvctl.studies.figures`), a figure of any TSM loop
(:mod:`~nsvctl.studies.loop_figure`) and the plotting helpers every figure shares
(:mod:`~nsvctl.studies.plotting`).
"""
