"""Tuning a controller's gains or weights against a Monte Carlo objective.

A :class:`TuningDefinition` is a campaign (:class:`nsvctl.analysis.campaign.Campaign`:
the controller and its starting gains, the scenario, the uncertainty set in
``[vary]``, the cases and their seed) plus a ``[tune]`` table: which gains or
weights to tune and over which ranges, the objective (a statistic over the
cases of campaign metrics), constraints on other metrics, the budget (trials
× cases), the held-out check.  :func:`tune` runs it with Optuna's TPE
sampler, evaluating each trial's cases on the campaign executors
(:func:`nsvctl.analysis.executors.task_executor`), and writes the output
folder (:data:`OUTPUT_FILES`).

Decisions (``docs/tuning.md``):

* **Common random numbers**: every trial flies the same training cases
  (case ``i`` of the campaign, :func:`nsvctl.analysis.campaign.case_parameters`),
  so trials differ only by their gains.
* **Generations**: generation ``g`` asks ``generation`` trials of TPE seeded
  with ``SeedSequence(seed, spawn_key=(g,))`` on the trials of the earlier
  generations only, their cases run in parallel, and the results are stored in
  trial order.  What the sampler sees therefore depends neither on the executor
  or the number of workers nor on when a run was stopped.
* **Resumable, exactly**: the study lives in an Optuna journal file in the
  folder, which holds only finished trials, one line each with a checksum that
  chains it to the previous one.  A continued run never evaluates a stored trial
  again; it asks its generation again (the same trials, checked equal to the
  stored ones) and evaluates those not yet stored, so a run killed at any
  moment and resumed gives the trials of an uninterrupted one.  A last line cut
  by a crash is removed with a notice; any other damage is refused.
* **Never worse than the start**: trial 0 is the starting point (the
  campaign's ``gains``, or the baseline's weights), and the best trial is the
  best over all trials, the start included.
"""

from dataclasses import dataclass, field, fields, replace
import logging
import math
import os

import numpy as np
from filelock import FileLock

from nsvctl.extras import require
from nsvctl.files.gains_file import write_gains
from nsvctl.files.jsonio import JSONError, parse_json, read_json, to_json, write_json
from nsvctl.studies.metrics import TRACKING_KEYS
from nsvctl.blocks.params import GAIN_PARTS, CascadeGains, CascadeOptions, LoopGains, cascade_gains
from nsvctl.engine.progress import progress_bar
from nsvctl.validate import (
    check_choice,
    check_finite,
    check_input_file,
    check_integer,
    check_keys,
    check_odd_exponent,
    check_positive,
    check_type,
)

from .campaign import Campaign, _parse, evaluate_batch, mean_interval, quantile_interval
from .journal import complete_lines, definition_changes, fingerprint, folder_lock, repair_journal
from .lqr import BASELINES, TRACKING_AXES, WEIGHT_AXES, BrysonWeights, LQRBaseline, axis_values

__all__ = [
    "ParameterRange",
    "Objective",
    "TuningDefinition",
    "TuningResult",
    "load_tuning",
    "tune",
    "controller_of",
    "start_parameters",
    "evaluate_controller",
    "trial_score",
    "heldout_table",
    "parameter_table",
    "bound_hits",
    "bound_notes",
    "best_so_far",
    "budget_index",
    "BOUND_TOLERANCE",
    "row_parameters",
    "tune_seeds",
    "seed_folders",
    "training_case_seed",
    "seed_summary",
    "seed_table",
    "controller_label",
    "OUTPUT_FILES",
    "TUNABLE_CONTROLLERS",
    "STATISTICS",
    "CASE_METRICS",
    "tunable_parameters",
]

_log = logging.getLogger(__name__)

TUNABLE_CONTROLLERS = ("tsm", "lqr", "lqr_aw")
"""Controllers a tuning can tune (the campaign's ``controller``)."""
STATISTICS = ("mean", "quantile", "max")
"""How the per-case values are reduced to a trial's value."""
OUTPUT_FILES = (
    "definition.json",
    "study.journal",
    "history.csv",
    "best_gains.json",
    "convergence.png",
    "pareto.png",
    "heldout.json",
    "heldout.md",
    "summary.json",
)
"""The files :func:`tune` writes in its folder."""
CASE_METRICS = tuple(k for k in TRACKING_KEYS if k != "finite")
"""Case metrics a tuning can use (objective, constraints): the tracking and effort metrics
every controller has (:data:`nsvctl.studies.metrics.TRACKING_KEYS`)."""
_EFFORT = ("l_ctrl_rms_Nm", "m_ctrl_rms_Nm", "n_ctrl_rms_Nm")
_CHATTER = ("l_ctrl_chatter_Nmps", "m_ctrl_chatter_Nmps", "n_ctrl_chatter_Nmps")


def tunable_parameters(controller):
    """Names of the parameters a controller can tune.

    TSM: ``{loop}.{part}.{gain}`` (``slow.observer.K``, ``fast.law.B``, ...: one
    value for every channel) and ``{loop}.{part}.exponent`` (the odd ratio
    p/q); LQR: the :class:`~nsvctl.analysis.lqr.BrysonWeights` fields, and
    ``tracking_time`` for ``lqr_aw``, each for every axis (``rate_deg``) or for one
    (``rate_deg.q``; axes :data:`~nsvctl.analysis.lqr.WEIGHT_AXES`, and l, m, n for
    ``tracking_time``).

    Parameters
    ----------
    controller : str
        ``"tsm"``, ``"lqr"`` or ``"lqr_aw"``.

    Returns
    -------
    list of str
    """
    if controller == "tsm":
        return [
            f"{loop}.{part}.{name}"
            for loop in ("slow", "fast")
            for part, cls in GAIN_PARTS.items()
            for name in [f.name for f in fields(cls) if f.name not in ("p", "q")] + ["exponent"]
        ]
    sizes = dict(
        WEIGHT_AXES, **({"tracking_time": TRACKING_AXES} if controller == "lqr_aw" else {})
    )
    return [n for name, axes in sizes.items() for n in [name] + [f"{name}.{a}" for a in axes]]


def _ratio(name, text):
    """``"p/q"`` as (p, q), both odd, p < q."""
    check_type(name, text, str, 'a ratio "p/q" of odd integers')
    parts = text.split("/")
    try:
        p, q = (int(v) for v in parts)
    except ValueError:
        raise ValueError(f"{name}={text!r}: must be a ratio \"p/q\" of odd integers") from None
    if len(parts) != 2:
        raise ValueError(f"{name}={text!r}: must be a ratio \"p/q\" of odd integers")
    try:
        check_odd_exponent(name, p, q)
    except ValueError as exc:
        raise ValueError(f"{name}={text!r}: {' '.join(str(exc).split())}") from None
    return p, q


BOUND_TOLERANCE = 0.1
"""A best value within this fraction of its range's width (on the range's scale) of a bound is
reported as sitting at that bound (:func:`bound_hits`)."""


@dataclass(frozen=True)
class ParameterRange:
    """The range of one tuned parameter.

    Either a real interval ``[low, high]`` (``log``: sampled on a log scale,
    then ``0 < low < high``), or ``ratios``: a choice among odd ratios p/q
    (``"5/9"``, both odd, p < q) for a TSM exponent.
    """

    low: float = None
    high: float = None
    log: bool = False
    ratios: tuple = None

    def check(self, name):
        """Check the range; errors name ``tune.parameters.{name}``."""
        where = f"tune.parameters.{name}"
        exponent = name.endswith(".exponent")
        if exponent:
            if self.ratios is None or self.low is not None or self.high is not None:
                raise ValueError(f"{where}: an exponent takes ratios = [\"p/q\", ...] (odd p < q)")
            check_type(f"{where}.ratios", self.ratios, (list, tuple), "a list of \"p/q\"")
            if not self.ratios:
                raise ValueError(f"{where}.ratios=[]: must hold at least one ratio")
            for r in self.ratios:
                _ratio(f"{where}.ratios", r)
            if len(set(self.ratios)) != len(self.ratios):
                raise ValueError(f"{where}.ratios={list(self.ratios)!r}: repeats a ratio")
            object.__setattr__(self, "ratios", tuple(self.ratios))
            return self
        if self.ratios is not None:
            raise ValueError(f"{where}: ratios are for exponents; a gain takes low, high, log")
        if self.low is None or self.high is None:
            raise ValueError(f"{where}: needs low and high")
        check_finite(f"{where}.low", self.low)
        check_finite(f"{where}.high", self.high)
        check_type(f"{where}.log", self.log, bool, "true or false")
        if not 0 < self.low < self.high:
            rule = "0 < low < high" + (
                " (log scale)" if self.log else " (gains and weights are positive)"
            )
            raise ValueError(f"{where}: low={self.low!r}, high={self.high!r}: need {rule}")
        return self

    def contains(self, value):
        """Whether a (starting) value is inside the range."""
        return value in self.ratios if self.ratios is not None else self.low <= value <= self.high

    def at_bound(self, value, tolerance=None):
        """``"low"`` or ``"high"`` when ``value`` is within ``tolerance`` (a fraction of
        the range's width, on its log or linear scale; default :data:`BOUND_TOLERANCE`)
        of that bound, else ``None`` (always for exponents: their ratios have no order)."""
        if self.ratios is not None:
            return None
        tolerance = BOUND_TOLERANCE if tolerance is None else tolerance
        scale = math.log if self.log else float
        low, high, v = scale(self.low), scale(self.high), scale(value)
        if v - low <= tolerance * (high - low):
            return "low"
        if high - v <= tolerance * (high - low):
            return "high"
        return None

    def widened(self, bound):
        """This range with its ``bound`` ("low" or "high") moved out: a decade on a log
        scale, the range's width on a linear one (a low bound kept > 0: divided by 10
        where the width would reach 0)."""
        if bound == "high":
            return replace(
                self, high=self.high * 10 if self.log else self.high + (self.high - self.low)
            )
        low = (
            self.low / 10
            if self.log or self.low - (self.high - self.low) <= 0
            else self.low - (self.high - self.low)
        )
        return replace(self, low=low)

    def suggest(self, trial, name):
        """The Optuna suggestion of this parameter in ``trial``."""
        if self.ratios is not None:
            return trial.suggest_categorical(name, list(self.ratios))
        return trial.suggest_float(name, self.low, self.high, log=self.log)

    def to_dict(self):
        """As a definition-file entry."""
        if self.ratios is not None:
            return {"ratios": list(self.ratios)}
        return {"low": self.low, "high": self.high, "log": self.log}


@dataclass(frozen=True)
class Objective:
    """A trial's value: a statistic over the cases of one number per case.

    Parameters
    ----------
    metrics : tuple of str
        Campaign metrics (:data:`CASE_METRICS`) summed per case, e.g. the RMS
        tracking errors of α, β, μ after ``t_skip`` (the default).
    statistic : {"mean", "quantile", "max"}
        Over the cases.
    quantile : float
        In (0, 1), for ``"quantile"`` (numpy's linear interpolation).
    failure_value : float
        The per-case value of a case that diverged or raised (> 0).
    """

    metrics: tuple = ("alpha_rms_deg", "beta_rms_deg", "mu_rms_deg")
    statistic: str = "quantile"
    quantile: float = 0.95
    failure_value: float = 10.0

    def __post_init__(self):
        metrics = self.metrics if isinstance(self.metrics, (list, tuple)) else [self.metrics]
        if not metrics:
            raise ValueError("tune.objective.metrics=[]: name at least one metric")
        for m in metrics:
            check_choice("tune.objective.metrics", m, CASE_METRICS)
        object.__setattr__(self, "metrics", tuple(metrics))
        check_choice("tune.objective.statistic", self.statistic, STATISTICS)
        check_finite("tune.objective.quantile", self.quantile)
        if not 0 < self.quantile < 1:
            raise ValueError(f"tune.objective.quantile={self.quantile!r}: must be in (0, 1)")
        check_positive("tune.objective.failure_value", self.failure_value)

    def case_values(self, rows, metrics=None):
        """Per case, the sum of ``metrics`` (default the objective's); a case that
        did not finish counts ``failure_value``."""
        keys = self.metrics if metrics is None else metrics
        out = []
        for row in rows:
            values = [row.get(k) for k in keys]
            ok = row.get("finite") and all(v is not None and math.isfinite(v) for v in values)
            out.append(float(sum(values)) if ok else self.failure_value)
        return np.array(out)

    def reduce(self, values):
        """The statistic of per-case values."""
        if self.statistic == "mean":
            return float(np.mean(values))
        if self.statistic == "max":
            return float(np.max(values))
        return float(np.quantile(values, self.quantile))

    def value(self, rows):
        """The objective of a trial's rows."""
        return self.reduce(self.case_values(rows))

    def interval(self, values, level=0.95):
        """Confidence interval of the statistic over the cases that ``values`` (per-case
        values) were drawn from: Student's t for the mean, the order-statistic interval
        for a quantile (:func:`~nsvctl.analysis.campaign.mean_interval`,
        :func:`~nsvctl.analysis.campaign.quantile_interval`), none (nan) for the max."""
        if self.statistic == "mean":
            return mean_interval(values, level)
        if self.statistic == "quantile":
            return quantile_interval(values, self.quantile, level)
        return (math.nan, math.nan)


def _objective(values):
    check_type("tune.objective", values, dict, "a table")
    check_keys("tune.objective", values, [f.name for f in fields(Objective)])
    return Objective(**values)


@dataclass(frozen=True, kw_only=True)
class TuningDefinition:
    """A tuning as data: a campaign and what to tune in it.

    Checked whole at construction (so at load time for a file), with the
    campaign's rules for everything the campaign holds.

    Parameters
    ----------
    campaign : Campaign
        Controller (``tsm``, ``lqr``, ``lqr_aw``), starting gains
        (``gains``: a gain set or a gains file; the LQR baselines start from
        their weights in :data:`nsvctl.analysis.lqr.BASELINES` unless
        ``gains`` is an LQR gains file), scenario, uncertainty set
        (``vary``, which may not vary ``gains`` or ``controller``), training
        cases (``cases``) and their ``seed`` (also the sampler's seed).
    parameters : dict
        ``{name: ParameterRange}``, names from :func:`tunable_parameters`;
        the starting value of each must be inside its range.
    trials : int
        Trials in the budget (>= 1), the start included.
    generation : int
        Trials asked, evaluated (in parallel) and told together (>= 1).
    startup_trials : int
        Trials drawn at random before TPE models the history (>= 0).
    objective : Objective
    constraints : dict
        ``{metric: limit}``: the objective's statistic of that campaign metric
        over the cases must be <= limit (> 0), e.g. ``m_ctrl_sat_fraction =
        0.2`` or ``l_ctrl_chatter_Nmps = 5e6``.
    constraint_margin : float
        In (0, 1] (default 1): in training every constraint's limit is
        multiplied by it (0.9: a trial is feasible only 10 % inside each
        limit), so that a design that just meets a limit on the training
        cases does not miss it on others; the held-out check uses the limits
        themselves.
    heldout_cases, heldout_seed : int
        Cases (>= 1) and seed (!= ``seed``) of the held-out evaluation of the
        start and the best trial.
    widen_ranges : int
        The most times (>= 0, default 0: never) a range is widened when the
        best so far sits at one of its bounds (:func:`bound_hits`) after the
        budget: its bound moves a decade out (a log range) or by the range's
        width (linear; a low bound that would reach 0 is divided by 10), and
        ``widen_trials`` more trials run on the widened ranges.
    widen_trials : int, optional
        Trials of each widening round (>= 1; default ``trials``).
    sampler_seed : int, optional
        Seed of the TPE sampler (>= 0; default ``seed``): another value is
        another tuning of the same problem (the same training cases).
    seeds : sequence of int, optional
        Several sampler seeds (distinct, >= 0): :func:`tune_seeds` runs the
        tuning once per seed and reports the spread (:func:`seed_summary`).
    resample_cases : bool
        With ``seeds``: each seed also draws its own training cases (the
        campaign's seed replaced by :func:`training_case_seed` of it and the
        sampler seed), so that the spread over the seeds holds the
        case-sampling variance of the training too; the held-out cases stay
        the same for every seed.  Default False: every seed trains on the same
        cases.
    """

    campaign: Campaign
    parameters: dict
    trials: int
    generation: int = 4
    startup_trials: int = 8
    objective: Objective = field(default_factory=Objective)
    constraints: dict = field(default_factory=dict)
    constraint_margin: float = 1.0
    heldout_cases: int = 32
    heldout_seed: int = None
    widen_ranges: int = 0
    widen_trials: int = None
    sampler_seed: int = None
    seeds: tuple = None
    resample_cases: bool = False

    def __post_init__(self):
        c = self.campaign
        if not isinstance(c, Campaign):
            raise ValueError(f"campaign={c!r}: must be a Campaign")
        check_choice("controller", c.controller, TUNABLE_CONTROLLERS)
        for key in ("gains", "controller"):
            if key in c.vary:
                raise ValueError(f"vary.{key}: a tuning flies one controller; it cannot vary {key}")
        check_integer("tune.trials", self.trials, 1)
        check_integer("tune.generation", self.generation, 1)
        check_integer("tune.startup_trials", self.startup_trials, 0)
        check_integer("tune.heldout_cases", self.heldout_cases, 1)
        check_integer("tune.widen_ranges", self.widen_ranges, 0)
        if self.widen_trials is not None:
            check_integer("tune.widen_trials", self.widen_trials, 1)
        if self.sampler_seed is not None:
            check_integer("tune.sampler_seed", self.sampler_seed, 0)
        if self.seeds is not None:
            check_type("tune.seeds", self.seeds, (list, tuple), "a list of integers")
            if not self.seeds or len(set(self.seeds)) != len(self.seeds):
                raise ValueError(
                    f"tune.seeds={list(self.seeds)!r}: must list distinct "
                    "sampler seeds, at least one"
                )
            for seed in self.seeds:
                check_integer("tune.seeds", seed, 0)
            if self.sampler_seed is not None:
                raise ValueError(
                    "tune.seeds: give either seeds or sampler_seed (one run's seed), not both"
                )
            object.__setattr__(self, "seeds", tuple(self.seeds))
        check_type("tune.resample_cases", self.resample_cases, bool, "true or false")
        if self.resample_cases and self.seeds is None:
            raise ValueError(
                "tune.resample_cases=true: needs tune.seeds (each seed draws "
                "its own training cases)"
            )
        heldout_seed = c.seed + 1 if self.heldout_seed is None else self.heldout_seed
        check_integer("tune.heldout_seed", heldout_seed, 0)
        if heldout_seed == c.seed:
            raise ValueError(
                f"tune.heldout_seed={heldout_seed!r}: must differ from seed "
                "(held-out cases are other cases than the training ones)"
            )
        object.__setattr__(self, "heldout_seed", heldout_seed)
        if not isinstance(self.objective, Objective):
            object.__setattr__(self, "objective", _objective(self.objective))
        check_type("tune.constraints", self.constraints, dict, "a table of metric = limit")
        for key, limit in self.constraints.items():
            check_choice("tune.constraints", key, CASE_METRICS)
            check_positive(f"tune.constraints.{key}", limit)
        margin = check_positive("tune.constraint_margin", self.constraint_margin)
        if margin > 1.0:
            raise ValueError(
                f"tune.constraint_margin={self.constraint_margin!r}: must be in (0, 1] "
                "(the training limit is each constraint's limit times the margin)"
            )
        if margin != 1.0 and not self.constraints:
            raise ValueError(
                f"tune.constraint_margin={self.constraint_margin!r}: needs tune.constraints "
                "(the margin scales their limits in training)"
            )
        object.__setattr__(self, "constraint_margin", margin)
        check_type(
            "tune.parameters",
            self.parameters,
            dict,
            "a table of parameter = { low, high, log } or { ratios }",
        )
        if not self.parameters:
            raise ValueError(
                "tune.parameters: name at least one parameter to tune; known: "
                f"{tunable_parameters(c.controller)}"
            )
        known = tunable_parameters(c.controller)
        ranges = {}
        for name, spec in self.parameters.items():
            if name not in known:
                raise ValueError(
                    f"tune.parameters.{name}: unknown for controller "
                    f"{c.controller!r}; known: {known}"
                )
            if not isinstance(spec, ParameterRange):
                check_type(
                    f"tune.parameters.{name}",
                    spec,
                    dict,
                    "a table { low, high, log } or { ratios }",
                )
                check_keys(
                    f"tune.parameters.{name}", spec, [f.name for f in fields(ParameterRange)]
                )
                spec = ParameterRange(**spec)
            ranges[name] = spec.check(name)
        if c.controller != "tsm":
            for name in ranges:
                axes = sorted(n for n in ranges if n.startswith(f"{name}."))
                if axes:
                    raise ValueError(
                        f"tune.parameters.{name}: tunes every axis, and {axes} "
                        "tune some again; tune either the one value or per axis"
                    )
        object.__setattr__(self, "parameters", dict(sorted(ranges.items())))
        start = start_parameters(self)
        for name, r in self.parameters.items():
            if not r.contains(start[name]):
                raise ValueError(
                    f"tune.parameters.{name}: the starting value {start[name]!r} "
                    f"(from gains = {c.gains!r}) is outside the range "
                    f"{r.to_dict()}; widen the range or start elsewhere"
                )

    @property
    def heldout_campaign(self):
        """The campaign of the held-out cases: the same, with ``heldout_cases`` and
        ``heldout_seed``."""
        data = {f.name: getattr(self.campaign, f.name) for f in fields(Campaign) if f.init}
        return Campaign(**{**data, "cases": self.heldout_cases, "seed": self.heldout_seed})

    def to_dict(self):
        """The definition as plain data (its campaign's :meth:`Campaign.to_dict` and
        ``tune``)."""
        return {
            **self.campaign.to_dict(),
            "tune": {
                "parameters": {k: r.to_dict() for k, r in self.parameters.items()},
                "trials": self.trials,
                "generation": self.generation,
                "startup_trials": self.startup_trials,
                "objective": {
                    **{f.name: getattr(self.objective, f.name) for f in fields(Objective)},
                    "metrics": list(self.objective.metrics),
                },
                "constraints": dict(sorted(self.constraints.items())),
                # only when set, so that a definition without it keeps its fingerprint
                **(
                    {"constraint_margin": self.constraint_margin}
                    if self.constraint_margin != 1.0
                    else {}
                ),
                "heldout_cases": self.heldout_cases,
                "heldout_seed": self.heldout_seed,
                # only when set, so that a definition without them keeps its fingerprint
                **(
                    {"widen_ranges": self.widen_ranges, "widen_trials": self.widen_trials}
                    if self.widen_ranges
                    else {}
                ),
                **({"sampler_seed": self.sampler_seed} if self.sampler_seed is not None else {}),
                **({"seeds": list(self.seeds)} if self.seeds is not None else {}),
                **({"resample_cases": True} if self.resample_cases else {}),
            },
        }

    def for_seed(self, seed):
        """This tuning with the sampler seeded by ``seed`` (one run of :func:`tune_seeds`);
        with ``resample_cases``, on the training cases of :func:`training_case_seed` too."""
        one = replace(self, seeds=None, sampler_seed=seed, resample_cases=False)
        if not self.resample_cases:
            return one
        case_seed = training_case_seed(self.campaign.seed, seed, self.heldout_seed)
        return replace(one, campaign=replace(self.campaign, seed=case_seed))

    @classmethod
    def from_dict(cls, data):
        """From the parsed content of a tuning file: a campaign file with a ``[tune]`` table."""
        check_type("tuning file", data, dict, "a table of keys")
        data = dict(data)
        if "tune" not in data:
            raise ValueError("tuning file: missing the [tune] table (parameters, trials, ...)")
        spec = data.pop("tune")
        check_type("tune", spec, dict, "a table")
        names = [f.name for f in fields(cls) if f.name != "campaign"]
        check_keys("tune", spec, names)
        missing = [k for k in ("parameters", "trials") if k not in spec]
        if missing:
            raise ValueError(f"tune: missing required keys {missing}")
        return cls(campaign=Campaign.from_dict(data), **spec)


def load_tuning(path):
    """Read a :class:`TuningDefinition` from a ``.toml`` or ``.yaml``/``.yml`` file.

    Parameters
    ----------
    path : str or os.PathLike
        The tuning file.

    Returns
    -------
    TuningDefinition

    Raises
    ------
    ValueError
        As :func:`nsvctl.analysis.campaign.load_campaign`: one line that starts
        with the path.
    """
    path = check_input_file("tuning file", path)
    data = _parse(path)
    if not data:
        raise ValueError(f"{path}: the tuning file is empty")
    try:
        return TuningDefinition.from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {' '.join(str(exc).split())}") from None


# ------------------------------------------------------------------ parameters <-> controllers


def _start_controller(definition):
    c = definition.campaign
    if c.controller == "tsm":
        return cascade_gains(c.resolved_gains)
    if isinstance(c.resolved_gains, LQRBaseline):
        return c.resolved_gains
    return BASELINES[c.controller]


def _scalar(name, values):
    if len(set(values)) != 1:
        raise ValueError(
            f"tune.parameters.{name}: the start has one value per channel "
            f"{list(values)}; tuning sets one value for every channel"
        )
    return values[0]


def start_parameters(definition):
    """The values of the tuned parameters at the starting point (trial 0).

    Parameters
    ----------
    definition : TuningDefinition

    Returns
    -------
    dict of str to float or str
        Parameter name to value (an exponent as ``"p/q"``).
    """
    start = _start_controller(definition)
    out = {}
    for name in definition.parameters:
        if isinstance(start, CascadeGains):
            loop, part, gain = name.split(".")
            obj = getattr(getattr(start, loop), part)
            out[name] = (
                f"{obj.p}/{obj.q}" if gain == "exponent" else _scalar(name, getattr(obj, gain))
            )
        else:
            size, _, axis = name.partition(".")
            values = _lqr_sizes(start)[size]
            out[name] = values[_lqr_axes(size).index(axis)] if axis else _scalar(name, values)
    return out


def _lqr_axes(size):
    return TRACKING_AXES if size == "tracking_time" else WEIGHT_AXES[size]


def _lqr_sizes(baseline):
    """``{size: (3 values)}`` of an LQR baseline's weights and anti-windup time."""
    sizes = {k: axis_values(getattr(baseline.weights, k)) for k in WEIGHT_AXES}
    if baseline.tracking_time is not None:
        sizes["tracking_time"] = axis_values(baseline.tracking_time)
    return sizes


def controller_of(definition, parameters, name="tuned"):
    """The controller of a trial: the start with ``parameters`` replaced.

    Parameters
    ----------
    definition : TuningDefinition
    parameters : dict of str to float or str
        Values of tuned parameters (an exponent as ``"p/q"``).
    name : str
        The name of the gain set made.

    Returns
    -------
    CascadeGains or LQRBaseline
    """
    start = _start_controller(definition)
    if isinstance(start, CascadeGains):
        loops = {}
        for loop in ("slow", "fast"):
            parts = {}
            for part, cls in GAIN_PARTS.items():
                values = {
                    f.name: getattr(getattr(getattr(start, loop), part), f.name)
                    for f in fields(cls)
                }
                for key, value in parameters.items():
                    lp, pt, gain = key.split(".")
                    if (lp, pt) != (loop, part):
                        continue
                    if gain == "exponent":
                        values["p"], values["q"] = _ratio(key, value)
                    else:
                        values[gain] = float(value)
                parts[part] = cls(**values)
            loops[loop] = LoopGains(**parts)
        return CascadeGains(loops["slow"], loops["fast"], name=name, law=definition.campaign.law)
    sizes = {k: list(v) for k, v in _lqr_sizes(start).items()}
    for key, value in parameters.items():
        size, _, axis = key.partition(".")
        if axis:
            sizes[size][_lqr_axes(size).index(axis)] = float(value)
        else:
            sizes[size] = [float(value)] * 3
    # one number where the three axes agree: the form of an untuned or scalar-tuned start
    sizes = {k: v[0] if len(set(v)) == 1 else tuple(v) for k, v in sizes.items()}
    tracking_time = sizes.pop("tracking_time", None)
    return LQRBaseline(name.replace(".", "_"), BrysonWeights(**sizes), tracking_time)


# ------------------------------------------------------------------ evaluation


def _batches(campaign):
    size = campaign.batch_size
    return [list(range(k, min(k + size, campaign.cases))) for k in range(0, campaign.cases, size)]


def evaluate_controller(run, campaign, controllers):
    """Rows of every case of ``campaign`` for each controller, on an executor.

    Parameters
    ----------
    run : callable
        ``run(function, tasks)`` of :func:`nsvctl.analysis.executors.task_executor`.
    campaign : Campaign
    controllers : sequence of (CascadeGains or LQRBaseline)

    Returns
    -------
    list of list of dict
        Per controller, its rows sorted by case index, as a campaign records
        them (:func:`nsvctl.analysis.campaign.evaluate_batch`).
    """
    tasks, owner = [], []
    for k, controller in enumerate(controllers):
        for batch in _batches(campaign):
            tasks.append((campaign, batch, controller))
            owner.append(k)
    rows = [[] for _ in controllers]
    for position, result in run(evaluate_batch, tasks):
        rows[owner[position]].extend(result)
    return [sorted(r, key=lambda row: row["index"]) for r in rows]


def trial_score(definition, rows, heldout=False):
    """What a trial's rows score: the objective, the constraints and the summaries.

    Parameters
    ----------
    definition : TuningDefinition
    rows : list of dict
        The result rows of the trial's cases.
    heldout : bool
        False (training): each constraint's limit is multiplied by the
        definition's ``constraint_margin``; True (the held-out check): the
        limits themselves.

    Returns
    -------
    dict
        ``value`` (the objective), ``constraints`` (``{metric: statistic /
        limit - 1}``, <= 0 when met, the limit with the margin in training),
        ``feasible``, ``violation`` (sum of the positive constraint values),
        ``tracking`` (the objective's statistic), ``effort`` (the statistic of
        the summed RMS moments, N·m), ``chatter`` (of the summed chattering
        indices, N·m/s), ``failed`` (cases that did not finish).
    """
    objective = definition.objective
    margin = 1.0 if heldout else definition.constraint_margin
    constraints = {}
    for key, limit in definition.constraints.items():
        values = objective.case_values(rows, (key,))
        constraints[key] = (
            objective.reduce(values) / (limit * margin) - 1.0
            if all(r.get("finite") for r in rows)
            else objective.failure_value
        )
    value = objective.value(rows)
    finished = [r for r in rows if r.get("finite")]

    def summary(keys):
        return objective.reduce(objective.case_values(finished, keys)) if finished else math.nan

    return {
        "value": value,
        "constraints": constraints,
        "feasible": all(v <= 0 for v in constraints.values()),
        "violation": float(sum(max(0.0, v) for v in constraints.values())),
        "tracking": value,
        "effort": summary(_EFFORT),
        "chatter": summary(_CHATTER),
        "failed": len(rows) - len(finished),
    }


def _metric_means(rows):
    """Mean over the finished cases of each campaign metric, with the counts."""
    finished = [r for r in rows if r.get("finite")]
    out = {
        "cases": len(rows),
        "failed": len(rows) - len(finished),
        "passed": sum(bool(r.get("passed")) for r in rows),
    }
    for key in CASE_METRICS:
        values = [r[key] for r in finished if r.get(key) is not None]
        out[f"mean_{key}"] = float(np.mean(values)) if values else math.nan
    return out


# ------------------------------------------------------------------ study and results


@dataclass
class TuningResult:
    """What :func:`tune` returns (and :meth:`load` reads back from its folder).

    Attributes
    ----------
    definition : dict
        The definition (:meth:`TuningDefinition.to_dict`).
    history : list of dict
        One row per finished trial, in trial order: ``trial``, ``generation``,
        ``start`` (trial 0), the parameters (``param_<name>``), the
        :func:`trial_score` entries and ``best_value`` (best so far).
    best : dict
        The best trial's row (feasible first, then lowest value; the start
        included).
    heldout : dict
        ``{"start": ..., "best": ...}``: on the held-out cases, the objective
        (``value``), the constraints and the mean of each campaign metric.
    evaluated : list of int
        Trials evaluated by this call (not those resumed from the folder).
    folder : str
    ranges : dict
        The ranges of the last trials, as in a definition file (``None``: the
        definition's).
    widened : list of dict
        Each widening (``tune.widen_ranges``): ``after_trial``, ``parameter``,
        ``bound``, the best ``value`` there and the new ``range``.
    """

    definition: dict
    history: list
    best: dict
    heldout: dict
    evaluated: list = field(default_factory=list)
    folder: str = None
    ranges: dict = None
    widened: list = field(default_factory=list)

    @property
    def best_parameters(self):
        """``{name: value}`` of the best trial."""
        return row_parameters(self.best)

    @property
    def final_ranges(self):
        """The ranges of the last trials: the definition's, or as widened."""
        return self.ranges or self.definition["tune"]["parameters"]

    @property
    def at_bounds(self):
        """:func:`bound_hits` of the best parameters in the final ranges."""
        return bound_hits(self.final_ranges, self.best_parameters)

    def save(self, folder):
        """Write ``summary.json`` (definition, history, best, held-out, the best
        parameters at a range bound) into ``folder``."""
        return write_json(
            os.path.join(folder, "summary.json"),
            {
                "definition": self.definition,
                "history": self.history,
                "best": self.best,
                "heldout": self.heldout,
                "ranges": self.final_ranges,
                "widened": self.widened,
                "at_bounds": self.at_bounds,
            },
        )

    @classmethod
    def load(cls, folder):
        """Read a result saved by :meth:`save` (``folder/summary.json``)."""
        path = check_input_file("tuning summary", os.path.join(folder, "summary.json"))
        data = read_json(path)
        return cls(
            data["definition"],
            data["history"],
            data["best"],
            data["heldout"],
            folder=folder,
            ranges=data.get("ranges"),
            widened=data.get("widened", []),
        )


def training_case_seed(campaign_seed, sampler_seed, heldout_seed):
    """The seed of the training cases of one sampler seed's tuning when the cases are
    resampled per seed (``tune.resample_cases``): drawn from
    ``SeedSequence(campaign_seed, spawn_key=(sampler_seed,))``, never ``heldout_seed``.

    Parameters
    ----------
    campaign_seed : int
        The seed of the campaign's cases.
    sampler_seed : int
        The seed of the tuning's sampler.
    heldout_seed : int
        The seed of the held-out cases, never returned.

    Returns
    -------
    int
    """
    state = np.random.SeedSequence(campaign_seed, spawn_key=(sampler_seed,)).generate_state(2)
    value = int(state[0])
    return value if value != heldout_seed else int(state[1])


def _seed_of(seed, generation):
    return int(np.random.SeedSequence(seed, spawn_key=(generation,)).generate_state(1)[0])


def _sampler(definition, generation):
    """TPE with the constant liar (a generation's pending trials count as bad, so its
    trials spread out); the constraints reach it through ``Trial.set_constraint``."""
    import optuna

    seed = definition.campaign.seed if definition.sampler_seed is None else definition.sampler_seed
    return optuna.samplers.TPESampler(
        seed=_seed_of(seed, generation),
        n_startup_trials=definition.startup_trials,
        constant_liar=True,
    )


_DIGEST = "nsvctl_digest"
"""The system attribute of a stored trial that holds its checksum (:func:`_trial_digest`)."""


class _FileLock:
    """The study journal's lock (the ``acquire``/``release`` that Optuna's
    ``JournalFileBackend`` calls around each write): an OS lock (``filelock``:
    ``flock`` on POSIX, ``msvcrt.locking`` on Windows) on ``study.lock`` beside it,
    which the operating system releases when its holder dies.  (Optuna's own journal
    locks are files that a killed run leaves behind, and the next run waits 30 s for
    them.)"""

    def __init__(self, path):
        self._lock = FileLock(os.path.join(os.path.dirname(path), "study.lock"))

    def acquire(self):
        self._lock.acquire()
        return True

    def release(self):
        self._lock.release()


def _storage(folder):
    """The Optuna journal storage of the tuning in ``folder`` (``study.journal``)."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    path = os.path.join(folder, "study.journal")
    return optuna.storages.JournalStorage(JournalFileBackend(path, _FileLock(path)))


def _trial_digest(previous, number, trial):
    """Checksum of a stored trial: SHA-256 of the previous trial's checksum and of this
    trial's number, parameters, distributions, value and attributes, so a changed, lost or
    reordered trial breaks the chain from there on."""
    from optuna.distributions import distribution_to_json

    return fingerprint(
        {
            "previous": previous,
            "number": number,
            "params": trial.params,
            "distributions": {k: distribution_to_json(d) for k, d in trial.distributions.items()},
            "value": trial.value,
            "user_attrs": trial.user_attrs,
            "system_attrs": {k: v for k, v in trial.system_attrs.items() if k != _DIGEST},
        }
    )


def _damaged(path, what):
    return ValueError(
        f"{path}: {what}; the study is damaged or was changed and is not "
        "loaded; move the file away (the tuning then runs every trial again) or "
        "restore it"
    )


def _open_study(definition, folder):
    """The tuning's study in ``folder``, created if new, checked whole if not.

    A journal lock file left by a killed run (older nsvctl versions used Optuna's
    lock files) is removed and a last line cut by a crash is truncated away, each with
    a notice; any other damage is refused (:func:`_stored_trials` checks every trial).
    Called holding the folder's lock, so no other tuning uses the study.
    """
    import optuna

    path = os.path.join(folder, "study.journal")
    stale = path + ".lock"
    if os.path.exists(stale):
        os.remove(stale)
        _log.warning(
            f"removed {stale}, a journal lock left by a run that was killed (this "
            "run holds the folder's lock, so no other run uses the study)"
        )
    if os.path.exists(path):
        cut = repair_journal(path)
        if cut:
            _log.warning(
                f"{path}: removed its last line, cut by a crash ({cut} bytes); the "
                "trial it held runs again"
            )
        for number, line in complete_lines(path):  # optuna skips a bad last line silently
            try:
                parse_json(line, f"{path}:{number}")
            except JSONError as exc:
                raise _damaged(exc.where, exc.problem) from None
    name = definition.campaign.name
    new = not os.path.exists(path) or os.path.getsize(path) == 0
    try:
        storage = _storage(folder)
        if new:
            return optuna.create_study(study_name=name, storage=storage, direction="minimize")
        return optuna.load_study(study_name=name, storage=storage)
    except (ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
        raise _damaged(
            path,
            f"not a readable Optuna journal of study {name!r} "
            f"({type(exc).__name__}: {' '.join(str(exc).split())})",
        ) from None


def _stored_trials(study, path):
    """The study's trials in number order, each checked against its checksum.

    Raises
    ------
    ValueError
        A trial that is not complete, out of order, or whose checksum does not match.
    """
    import optuna

    trials = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    if trials and not any(_DIGEST in t.system_attrs for t in trials):
        raise ValueError(
            f"{path}: its trials carry no checksums (written by an earlier "
            "nsvctl, or damaged), so they cannot be checked; continue it with the "
            "nsvctl that wrote it, or move it away to run the tuning again"
        )
    previous = ""
    for n, trial in enumerate(trials):
        if trial.number != n or trial.state != optuna.trial.TrialState.COMPLETE:
            raise _damaged(
                path,
                f"trial {trial.number} is {trial.state.name.lower()} at "
                f"position {n} (nsvctl stores complete trials 0, 1, ... only)",
            )
        digest = trial.system_attrs.get(_DIGEST)
        if digest != _trial_digest(previous, n, trial):
            raise _damaged(path, f"trial {n} does not match its checksum")
        previous = digest
    return trials


def _plan(definition, earlier, generation, size, start_values, ranges):
    """The trials (``FrozenTrial``, running) generation ``generation`` asks: TPE seeded for the generation, on a
    study in memory that holds the trials of the earlier generations (``earlier``, as
    stored), asked ``size`` times (the start first in generation 0) on ``ranges``
    (``{name: ParameterRange}``: the definition's, or as widened).

    It depends on nothing else, so a resumed run asks what an uninterrupted one asked.
    """
    import optuna

    storage = optuna.storages.InMemoryStorage()
    storage.create_new_study([optuna.study.StudyDirection.MINIMIZE], definition.campaign.name)
    study = optuna.Study(
        study_name=definition.campaign.name,
        storage=storage,
        sampler=_sampler(definition, generation),
    )
    study.add_trials(earlier)
    if generation == 0:
        study.enqueue_trial(start_values, user_attrs={"start": True})
    asked = [study.ask() for _ in range(size)]
    for trial in asked:
        for name, r in ranges.items():
            r.suggest(trial, name)
    return study.get_trials()[-size:]


def _record(study, trial, number, previous, score, generation):
    """Store a planned trial with its score as one complete trial (one journal line, with
    its checksum) as trial ``number``."""
    import optuna

    user_attrs = {**trial.user_attrs, "generation": generation, **score}
    frozen = optuna.trial.create_trial(
        params=trial.params,
        distributions=trial.distributions,
        value=score["value"],
        user_attrs=user_attrs,
        system_attrs=trial.system_attrs,
        constraints=score["constraints"],
    )
    frozen.system_attrs[_DIGEST] = _trial_digest(previous, number, frozen)
    study.add_trial(frozen)


def _check_folder(definition, folder):
    """Refuse a folder holding another tuning's files or files of nobody's; write the
    definition if new.  Called holding the folder's lock."""
    stored_path = os.path.join(folder, "definition.json")
    current = _fingerprinted(definition)
    if os.path.exists(stored_path):
        try:
            stored = read_json(stored_path)
            stored_print, stored_definition = stored["fingerprint"], stored["definition"]
        except (JSONError, KeyError, TypeError) as exc:
            problem = f" ({exc.problem})" if isinstance(exc, JSONError) else ""
            raise ValueError(
                f"{stored_path}: not a tuning definition file{problem}; choose another --out"
            ) from None
        if stored_print != fingerprint(current):
            changes = definition_changes(stored_definition, current) or ["the fingerprint"]
            raise ValueError(
                f"{stored_path}: this folder holds another tuning ("
                f"{'; '.join(changes)}); only tune.trials may change to continue "
                "it; choose another --out"
            )
        return
    present = [f for f in OUTPUT_FILES if os.path.exists(os.path.join(folder, f))]
    if present:
        raise ValueError(
            f"{folder}: holds {present} but no definition.json, so they are not "
            "this tuning's; nothing was changed; choose another --out"
        )
    with open(stored_path, "w") as fh:
        fh.write(
            to_json(
                {"fingerprint": fingerprint(current), "definition": current},
                indent=2,
                sort_keys=True,
            )
            + "\n"
        )


def _fingerprinted(definition):
    """The definition without the budget of trials (raising it continues a tuning)."""
    data = definition.to_dict()
    data["tune"] = {k: v for k, v in data["tune"].items() if k != "trials"}
    return data


def _history_row(trial, generation):
    score = trial.user_attrs
    row = {
        "trial": trial.number,
        "generation": generation,
        "start": bool(score.get("start", False)),
        **{f"param_{k}": v for k, v in sorted(trial.params.items())},
        "value": trial.value,
    }
    for key in ("feasible", "violation", "tracking", "effort", "chatter", "failed"):
        row[key] = score[key]
    for key, v in score["constraints"].items():
        row[f"constraint_{key}"] = v
    return row


def row_parameters(row):
    """``{name: value}`` of a history row's ``param_<name>`` entries.

    Parameters
    ----------
    row : dict
        A history row.

    Returns
    -------
    dict
    """
    return {k[len("param_") :]: v for k, v in row.items() if k.startswith("param_")}


def _rank(row):
    return (
        0 if row["feasible"] else 1,
        row["violation"] if not row["feasible"] else 0.0,
        row["value"],
    )


def budget_index(trials, share):
    """The index of the last trial within the first ``share`` of a budget of ``trials``.

    Parameters
    ----------
    trials : int
        Trials of the tuning (>= 1).
    share : float
        In (0, 1].

    Returns
    -------
    int
        ``ceil(trials * share) - 1``, at least 0.
    """
    return max(0, int(math.ceil(trials * share)) - 1)


def best_so_far(history, tail=0.25):
    """How a tuning's best trial moved over its budget: has it stopped improving?

    The best is the tuner's (feasible first, then the least constraint violation,
    then the lowest objective), so that a tuning whose every trial misses a
    constraint (its ``best_value`` is NaN in every row) has a curve too.

    Parameters
    ----------
    history : list of dict
        :attr:`TuningResult.history`, in trial order.
    tail : float
        The last share of the budget (in (0, 1)) over which the fall is measured.

    Returns
    -------
    dict
        ``trials``; ``values`` (the best's objective after each trial);
        ``feasible`` (whether that best meets the constraints);
        ``last_improvement`` (the trial number of the final best);
        ``tail_fall`` (the relative fall of the best's objective over the last
        ``tail`` of the trials: 0 when it did not move, 0.1 when it fell by 10 %,
        measured between two bests of the same feasibility; nan when they differ
        in feasibility, when the tail holds no trial but the last (a budget too
        small for ``tail``) or when the best before it is 0).
    """
    check_finite("tail", tail)
    if not 0 < tail < 1:
        raise ValueError(f"tail={tail!r}: must be in (0, 1)")
    if not history:
        raise ValueError("history=[]: a tuning has at least its start")
    best, values, feasible = None, [], []
    for row in history:
        if best is None or _rank(row) < _rank(best):
            best = row
        values.append(float(best["value"]))
        feasible.append(bool(best["feasible"]))
    before = budget_index(len(history), 1 - tail)
    measurable = before < len(history) - 1 and values[before] != 0.0
    fall = (
        1.0 - values[-1] / values[before]
        if measurable and feasible[before] == feasible[-1]
        else math.nan
    )
    return {
        "trials": len(history),
        "values": values,
        "feasible": feasible,
        "last_improvement": int(best["trial"]),
        "tail_fall": fall,
    }


def bound_hits(ranges, parameters, tolerance=None):
    """The parameters whose value sits at a bound of its range.

    Parameters
    ----------
    ranges : dict
        ``{name: ParameterRange}`` (a definition's ``parameters``), or the
        plain form of a definition file (``{name: {"low", "high", "log"}}``).
    parameters : dict
        ``{name: value}``, e.g. :attr:`TuningResult.best_parameters`.
    tolerance : float, optional
        :meth:`ParameterRange.at_bound`'s.

    Returns
    -------
    list of dict
        ``{"parameter", "value", "bound" ("low" or "high"), "low", "high", "log"}``,
        in name order.
    """
    hits = []
    for name, r in sorted(ranges.items()):
        r = r if isinstance(r, ParameterRange) else ParameterRange(**r)
        side = r.at_bound(parameters[name], tolerance) if name in parameters else None
        if side:
            hits.append(
                {
                    "parameter": name,
                    "value": parameters[name],
                    "bound": side,
                    "low": r.low,
                    "high": r.high,
                    "log": r.log,
                }
            )
    return hits


def bound_notes(hits):
    """One line per :func:`bound_hits` entry, for a report.

    Parameters
    ----------
    hits : list of dict
        From :func:`bound_hits`.

    Returns
    -------
    list of str
    """
    return [
        f"best {h['parameter']} = {h['value']:.4g} sits at the {h['bound']} bound of its "
        f"range [{h['low']:.4g}, {h['high']:.4g}]: the range, not the tuning, may decide it"
        for h in hits
    ]


def _check_summary(folder, stored):
    """Notice a study that holds fewer trials than the folder's ``summary.json`` (a
    journal cut at a line's end); its missing trials run again."""
    path = os.path.join(folder, "summary.json")
    try:
        recorded = len(read_json(path)["history"])
    except (OSError, ValueError, KeyError, TypeError):
        return
    if recorded > stored:
        _log.warning(
            f"{os.path.join(folder, 'study.journal')}: holds {stored} trials where "
            f"{path} lists {recorded} (the journal was cut); trials {stored} to "
            f"{recorded - 1} run again"
        )


def _finished_trials(study):
    import optuna

    return [
        t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE
    ]


def tune(
    definition,
    folder,
    *,
    executor="processes",
    workers=None,
    scheduler=None,
    progress=True,
    figures=True,
):
    """Run (or continue) a tuning and write its folder.

    Parameters
    ----------
    definition : TuningDefinition
    folder : str
        Output folder (:data:`OUTPUT_FILES`).  A folder of the same tuning is
        continued (only ``trials`` may have changed): finished trials are
        kept, not evaluated again.  A folder with another tuning's files, or
        with such files and no definition, is refused.
    executor : {"processes", "serial", "dask"}
        Where the cases run (:func:`nsvctl.analysis.executors.task_executor`);
        the trials and results do not depend on it.
    workers : int, optional
        Processes or local Dask workers (default: all cores).
    scheduler : str, optional
        Address of an existing Dask scheduler.
    progress : bool
        Progress bar over the trials.
    figures : bool
        Write ``convergence.png`` and ``pareto.png``.

    Returns
    -------
    TuningResult

    Raises
    ------
    MissingExtra
        optuna (the "tune" extra) is not installed.
    """
    require("optuna", "tuning")
    from .executors import task_executor

    if not isinstance(definition, TuningDefinition):
        raise ValueError(
            f"definition={definition!r}: must be a TuningDefinition (load_tuning reads a file)"
        )
    if definition.seeds is not None:
        raise ValueError(
            f"tune.seeds={list(definition.seeds)!r}: a tuning over several seeds "
            "runs with tune_seeds"
        )
    folder = os.fspath(folder)
    campaign, k = definition.campaign, definition.generation
    start_values = start_parameters(definition)
    evaluated = []
    with task_executor(executor, workers, scheduler) as run, folder_lock(folder):
        _check_folder(definition, folder)
        study = _open_study(definition, folder)
        path = os.path.join(folder, "study.journal")
        stored = _stored_trials(study, path)
        _check_summary(folder, len(stored))
        budget = definition.trials + definition.widen_ranges * (
            definition.widen_trials or definition.trials
        )
        bar = progress_bar(max(0, budget - len(stored)), progress, f"tune {campaign.name}", "trial")
        ranges, widened, end, generation, first = (
            dict(definition.parameters),
            [],
            definition.trials,
            0,
            0,
        )
        while True:
            while first < end:  # the generations of this round
                size = min(k, end - first)
                if len(stored) < first + size:
                    stored = _run_generation(
                        definition,
                        study,
                        path,
                        run,
                        stored,
                        generation,
                        first,
                        size,
                        start_values,
                        ranges,
                        evaluated,
                        bar,
                    )
                first, generation = first + size, generation + 1
            hits = (
                bound_hits(ranges, _best_parameters(stored[:end]))
                if len(widened) < definition.widen_ranges
                else []
            )
            if not hits:
                break
            for h in hits:  # widen, then a round more
                name = h["parameter"]
                ranges[name] = ranges[name].widened(h["bound"])
                widened.append(
                    {
                        "after_trial": end - 1,
                        "parameter": name,
                        "bound": h["bound"],
                        "value": h["value"],
                        "range": [ranges[name].low, ranges[name].high],
                    }
                )
                _log.warning(
                    f"{name}: best {h['value']:.4g} at its {h['bound']} bound after "
                    f"trial {end - 1}: range widened to [{ranges[name].low:.4g}, "
                    f"{ranges[name].high:.4g}]"
                )
            end += definition.widen_trials or definition.trials
        bar.close()
        history = _history(study)
        best = min(history, key=_rank)
        result = _finish(definition, folder, run, history, best, figures, ranges, widened)
    result.evaluated = evaluated
    return result


def _run_generation(
    definition,
    study,
    path,
    run,
    stored,
    generation,
    first,
    size,
    start_values,
    ranges,
    evaluated,
    bar,
):
    """Plan a generation, check it against its trials already stored, evaluate and store
    the others in trial order; returns the stored trials."""
    planned = _plan(definition, stored[:first], generation, size, start_values, ranges)
    for trial, done in zip(planned, stored[first:]):
        if trial.params != done.params:
            raise _damaged(
                path,
                f"trial {done.number} has parameters {done.params}, where "
                f"this definition asks {trial.params}",
            )
    pending = planned[len(stored) - first :]
    numbers = range(len(stored), len(stored) + len(pending))
    controllers = [
        controller_of(definition, t.params, f"trial{n}") for t, n in zip(pending, numbers)
    ]
    rows = evaluate_controller(run, definition.campaign, controllers)
    for trial, number, trial_rows in zip(pending, numbers, rows):  # in trial order
        previous = stored[-1].system_attrs.get(_DIGEST, "") if stored else ""
        _record(study, trial, number, previous, trial_score(definition, trial_rows), generation)
        stored = _stored_trials(study, path)
        evaluated.append(number)
        bar.update(1)
    return stored


def _best_parameters(stored):
    """The parameters of the best of the stored trials (:func:`_rank`)."""
    return row_parameters(min((_history_row(t, None) for t in stored), key=_rank))


def seed_folders(folder):
    """The tunings of a :func:`tune_seeds` folder by seed, or ``folder`` itself.

    Parameters
    ----------
    folder : str
        A folder with ``seed-<n>`` tunings, or one tuning folder.

    Returns
    -------
    list of (int or None, str)
        ``(seed, its folder)`` in the order of the seeds; ``[(None, folder)]`` when
        ``folder`` holds no ``seed-<n>`` folder.

    Raises
    ------
    ValueError
        No ``summary.json`` in a seed's folder (a tuning not yet run or still running),
        or in ``folder`` when it holds no seed folders.
    """
    folder = os.fspath(folder)
    seeds = sorted(
        (int(name[len("seed-") :]), os.path.join(folder, name))
        for name in (os.listdir(folder) if os.path.isdir(folder) else [])
        if name.startswith("seed-") and name[len("seed-") :].isdigit()
    )
    found = seeds or [(None, folder)]
    for _, path in found:
        if not os.path.isfile(os.path.join(path, "summary.json")):
            raise ValueError(
                f"folder={path!r}: no summary.json (a tuning not run yet, or still running)"
            )
    return found


def tune_seeds(definition, folder, **options):
    """Run a tuning once per sampler seed of ``definition.seeds``.

    Each seed's tuning (:meth:`TuningDefinition.for_seed`) is a tuning of its own
    in ``folder/seed-<seed>`` (continued as :func:`tune` continues one); all fly
    the same held-out cases, and the same training cases unless the definition
    has ``resample_cases``.  ``folder/seeds.json`` and
    ``folder/seeds.md`` hold :func:`seed_summary` and :func:`seed_table`.

    Parameters
    ----------
    definition : TuningDefinition
        With ``seeds``.
    folder : str
    **options
        Of :func:`tune` (``executor``, ``workers``, ...).

    Returns
    -------
    list of TuningResult
        One per seed, in the order of ``seeds``.
    """
    if not isinstance(definition, TuningDefinition) or definition.seeds is None:
        raise ValueError(f"definition={definition!r}: must be a TuningDefinition with tune.seeds")
    folder = os.fspath(folder)
    results = [
        tune(definition.for_seed(seed), os.path.join(folder, f"seed-{seed}"), **options)
        for seed in definition.seeds
    ]
    summary = seed_summary(results)
    write_json(os.path.join(folder, "seeds.json"), summary)
    with open(os.path.join(folder, "seeds.md"), "w") as fh:
        fh.write(seed_table([summary]) + "\n")
    return results


def controller_label(definition):
    """A tuning's controller as its tables name it: ``definition["controller"]``, with
    the law when it is not the paper's (``tsm (super_twisting)``).

    Parameters
    ----------
    definition : dict
        A tuning's definition as stored (:attr:`TuningResult.definition`).

    Returns
    -------
    str
    """
    paper_law = CascadeOptions().law
    law = definition.get("options", {}).get("law", paper_law)
    controller = definition["controller"]
    return controller if controller != "tsm" or law == paper_law else f"{controller} ({law})"


def seed_summary(results, level=0.95):
    """The held-out objective of the best trial over the tunings of several seeds.

    Parameters
    ----------
    results : sequence of TuningResult
        One controller's tunings, one per sampler seed (:func:`tune_seeds`).
    level : float
        Of the confidence intervals.

    Returns
    -------
    dict
        ``controller``, ``seeds``, per seed ``heldout`` (the best trial's held-out
        objective), ``case_ci`` (its interval over the held-out cases,
        :meth:`Objective.interval`), ``feasible`` and ``at_bounds`` (parameters at a
        range bound); over the seeds ``mean``, ``std`` (ddof 1; 0 for one seed) and
        ``ci`` (Student's t interval of the mean, :func:`~nsvctl.analysis.campaign.mean_interval`).
    """
    results = list(results)
    values = np.array([r.heldout["best"]["value"] for r in results], dtype=float)
    objective = _objective(results[0].definition["tune"]["objective"])
    return {
        "controller": controller_label(results[0].definition),
        "seeds": [r.definition["tune"].get("sampler_seed", r.definition["seed"]) for r in results],
        "heldout": values.tolist(),
        "case_ci": [objective.interval(r.heldout["best"]["case_values"], level) for r in results],
        "feasible": [r.heldout["best"]["feasible"] for r in results],
        "at_bounds": [[h["parameter"] for h in r.at_bounds] for r in results],
        "mean": float(values.mean()),
        "std": float(values.std(ddof=1)) if values.size > 1 else 0.0,
        "ci": mean_interval(values, level),
        "level": level,
    }


def seed_table(summaries):
    """Controllers compared over tuning seeds, as a Markdown table (one row per
    :func:`seed_summary`; the last column relative to the lowest mean).

    Parameters
    ----------
    summaries : list of dict
        From :func:`seed_summary`, one per controller.

    Returns
    -------
    str
    """
    best = min(s["mean"] for s in summaries)

    def num(v):
        return "–" if v is None or not math.isfinite(v) else f"{v:.4g}"

    def interval(lo, hi):  # an end that does not exist (too few cases) is left out
        ends = [v is not None and math.isfinite(v) for v in (lo, hi)]
        return {
            (True, True): f"{num(lo)}–{num(hi)}",
            (True, False): f"≥ {num(lo)}",
            (False, True): f"≤ {num(hi)}",
            (False, False): "–",
        }[tuple(ends)]

    level = round(100 * summaries[0]["level"])
    lines = [
        f"Held-out objective of the best trial per tuning seed (in parentheses its "
        f"{level} % interval over the held-out cases; * = a constraint missed there); "
        f"mean, standard deviation and {level} % interval of the mean over the seeds.",
        "",
        "| controller | seeds | per seed | mean | std | interval over seeds | mean / best mean |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        per_seed = "; ".join(
            f"{seed}: {num(v)} ({interval(lo, hi)}){'' if ok else '*'}"
            for seed, v, (lo, hi), ok in zip(s["seeds"], s["heldout"], s["case_ci"], s["feasible"])
        )
        lines.append(
            f"| {s['controller']} | {len(s['seeds'])} | {per_seed} | {num(s['mean'])} "
            f"| {num(s['std'])} | {interval(*s['ci'])} | "
            f"{s['mean'] / best:.2f} |"
        )
    return "\n".join(lines)


def _history(study):
    history = []
    best = math.nan
    for trial in sorted(_finished_trials(study), key=lambda t: t.number):
        row = _history_row(trial, trial.user_attrs.get("generation"))
        if row["feasible"] and not row["value"] >= best:  # NaN: no feasible trial yet
            best = row["value"]
        row["best_value"] = best
        history.append(row)
    return history


def _finish(definition, folder, run, history, best, figures, ranges, widened):
    """Held-out evaluation of the start and the best, then every output file."""
    from .executors import write_csv

    start = next(r for r in history if r["start"])
    best_params, start_params = row_parameters(best), row_parameters(start)
    name = definition.campaign.name
    best_controller = controller_of(definition, best_params, f"{name}_best")
    heldout_campaign = definition.heldout_campaign
    rows = evaluate_controller(
        run, heldout_campaign, [controller_of(definition, start_params, "start"), best_controller]
    )
    heldout = {}
    for label, trial, r in (("start", start, rows[0]), ("best", best, rows[1])):
        score = trial_score(definition, r, heldout=True)
        values = definition.objective.case_values(r)
        heldout[label] = {
            "trial": trial["trial"],
            "training_value": trial["value"],
            "value": score["value"],
            "case_values": values.tolist(),
            "ci95": definition.objective.interval(values),
            "feasible": score["feasible"],
            "constraints": score["constraints"],
            "effort": score["effort"],
            "chatter": score["chatter"],
            **_metric_means(r),
        }
    heldout["cases"], heldout["seed"] = heldout_campaign.cases, heldout_campaign.seed
    result = TuningResult(
        definition.to_dict(),
        history,
        best,
        heldout,
        folder=folder,
        ranges={k: r.to_dict() for k, r in ranges.items()},
        widened=widened,
    )
    write_csv(history, os.path.join(folder, "history.csv"))
    write_gains(os.path.join(folder, "best_gains.json"), best_controller, f"{name}_best")
    write_json(os.path.join(folder, "heldout.json"), heldout)
    with open(os.path.join(folder, "heldout.md"), "w") as fh:
        fh.write(heldout_table(result) + "\n\n" + parameter_table(result) + "\n")
    result.save(folder)
    if figures:
        from .tune_report import convergence_figure, pareto_figure
        from nsvctl.studies.plotting import save_figure

        save_figure(convergence_figure(result), os.path.join(folder, "convergence"))
        save_figure(pareto_figure(result), os.path.join(folder, "pareto"))
    return result


def heldout_table(results):
    """The held-out evaluation of the start and the best trial, as a Markdown table.

    Parameters
    ----------
    results : TuningResult or sequence of TuningResult
        Several tunings (of one held-out set, e.g. TSM and the LQR
        baselines) give one table, a pair of rows per controller.

    Returns
    -------
    str
    """
    results = [results] if isinstance(results, TuningResult) else list(results)
    h0 = results[0].heldout
    lines = [
        f"Held-out: {h0['cases']} cases, seed {h0['seed']}.",
        "",
        "| controller | | trial | training objective | held-out objective | feasible | "
        "failed | mean RMS err α/β/μ (°) | mean RMS M l/m/n (kN·m) | "
        "mean chatter l/m/n (MN·m/s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for result in results:
        h = result.heldout
        for label in ("start", "best"):
            r = h[label]
            err = " / ".join(f"{r[f'mean_{a}_rms_deg']:.4f}" for a in ("alpha", "beta", "mu"))
            eff = " / ".join(
                f"{r[f'mean_{m}_rms_Nm'] / 1e3:.0f}" for m in ("l_ctrl", "m_ctrl", "n_ctrl")
            )
            cht = " / ".join(
                f"{r[f'mean_{m}_chatter_Nmps'] / 1e6:.3f}" for m in ("l_ctrl", "m_ctrl", "n_ctrl")
            )
            lines.append(
                f"| {controller_label(result.definition)} | {label} | {r['trial']} | "
                f"{r['training_value']:.4g} | {r['value']:.4g} | "
                f"{'yes' if r['feasible'] else 'no'} | {r['failed']} | {err} | {eff} "
                f"| {cht} |"
            )
    return "\n".join(lines)


def parameter_table(result):
    """The tuned parameters at the start and at the best trial, as a Markdown table.

    Parameters
    ----------
    result : TuningResult

    Returns
    -------
    str
    """
    start = next(r for r in result.history if r["start"])
    ranges = result.final_ranges
    at = {h["parameter"]: h["bound"] for h in result.at_bounds}
    lines = ["| parameter | range | start | best | best at a bound |", "|---|---|---|---|---|"]

    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    for key in sorted(k for k in result.best if k.startswith("param_")):
        name = key[len("param_") :]
        r = ranges[name]
        span = (
            ", ".join(r["ratios"])
            if "ratios" in r
            else f"[{r['low']:.4g}, {r['high']:.4g}]{' log' if r['log'] else ''}"
        )
        lines.append(
            f"| `{name}` | {span} | {cell(start[key])} | {cell(result.best[key])} | "
            f"{at.get(name, '')} |"
        )
    return "\n".join(lines)
