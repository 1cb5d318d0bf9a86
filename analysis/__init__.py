"""The analyses of nsvctl, installed as the subpackage ``nsvctl.analysis``.

Lemma 1 and the constants of the paper's proofs (:mod:`~nsvctl.analysis.lemma1`) checked
against simulation (:mod:`~nsvctl.analysis.bounds`); trim (:mod:`~nsvctl.analysis.trim`),
linearization (:mod:`~nsvctl.analysis.linear`) and the LQR baselines
(:mod:`~nsvctl.analysis.lqr`); TSM against the baselines (:mod:`~nsvctl.analysis.compare`)
and over the winged cone's envelope (:mod:`~nsvctl.analysis.envelope`); robustness
campaigns (:mod:`~nsvctl.analysis.campaign`, their executors, journal and report:
:mod:`~nsvctl.analysis.executors`, :mod:`~nsvctl.analysis.journal`,
:mod:`~nsvctl.analysis.campaign_report`); tuning (:mod:`~nsvctl.analysis.tune`, its
figures :mod:`~nsvctl.analysis.tune_report`); paired statistics of two controllers
(:mod:`~nsvctl.analysis.paired`); the ``*_cli`` modules of their commands and the choices
they show (:mod:`~nsvctl.analysis.choices`).
"""
