"""Robustness campaigns: definition, per-case sampling and the pure case runner.

A :class:`Campaign` says which parameters vary and how, how many cases, the
master seed and the pass/fail criteria; it loads from TOML (or YAML).  Case
``i`` draws its parameters from ``numpy.random.SeedSequence(seed).spawn(n)[i]``
(built directly as ``SeedSequence(seed, spawn_key=(i,))``), so any case
reproduces alone, in any process, from its index: :func:`case_parameters`
gives its parameters and :func:`run_case` its metrics.  Executing many cases
lives in :mod:`nsvctl.analysis.executors`, the summary in :mod:`nsvctl.analysis.campaign_report`.
"""

from dataclasses import dataclass, field, fields
import math

import numpy as np

from nsvctl.params import CascadeOptions, GAIN_SETS
from nsvctl.scenario import Scenario, tracking_metrics
from nsvctl.simulate import SimulationDiverged
from nsvctl.validate import check_finite, check_positive

from .lqr import BASELINES, simulate_lqr

__all__ = ["Distribution", "Criteria", "Campaign", "load_campaign", "case_seed",
           "case_parameters", "configure_case", "run_case", "run_cases", "evaluate_case",
           "evaluate_batch",
           "wilson_interval", "PARAMETERS", "CONTROLLERS"]

#: Controllers a campaign can fly.  ``"tsm"`` runs on the compiled batch engine
#: (:func:`nsvctl.engine.simulate_batch`, metrics accumulated in the loop); the
#: LQR baselines of :mod:`nsvctl.analysis.lqr` on the block path.
CONTROLLERS = ("tsm",) + tuple(BASELINES)


@dataclass(frozen=True)
class Distribution:
    """How one parameter varies: ``uniform(low, high)``, ``normal(mean, std)``,
    ``choice(values)`` or ``fixed(value)``."""
    kind: str
    low: float = None
    high: float = None
    mean: float = None
    std: float = None
    values: tuple = None
    value: object = None

    def __post_init__(self):
        need = {"uniform": ("low", "high"), "normal": ("mean", "std"), "choice": ("values",),
                "fixed": ("value",)}
        if self.kind not in need:
            raise ValueError(f"Distribution.kind={self.kind!r}: must be one of {sorted(need)}")
        for name in need[self.kind]:
            if getattr(self, name) is None:
                raise ValueError(f"Distribution({self.kind}): needs {name!r}")
        if self.kind == "uniform":
            check_finite("low", self.low)
            check_finite("high", self.high)
            if not self.low <= self.high:
                raise ValueError(f"uniform low={self.low!r}, high={self.high!r}: need low <= high")
        if self.kind == "normal":
            check_finite("mean", self.mean)
            check_positive("std", self.std)
        if self.kind == "choice":
            object.__setattr__(self, "values", tuple(self.values))
            if not self.values:
                raise ValueError("choice values=(): must hold at least one value")

    @classmethod
    def from_spec(cls, name, spec):
        """From a file entry: a number/string (fixed) or a table ``{dist = "uniform", ...}``."""
        if not isinstance(spec, dict):
            return cls("fixed", value=spec)
        spec = dict(spec)
        kind = spec.pop("dist", "choice" if "values" in spec else None)
        if kind is None:
            raise ValueError(f"vary.{name}={spec!r}: needs dist = uniform | normal | choice | fixed")
        try:
            return cls(kind, **spec)
        except TypeError as exc:
            raise ValueError(f"vary.{name}: {exc}") from None

    def draw(self, rng):
        """One sample from ``rng`` (a numpy Generator)."""
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.kind == "normal":
            return float(rng.normal(self.mean, self.std))
        if self.kind == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        return self.value


def _scenario_field(name):
    def apply(case, value):
        case["scenario"][name] = float(value)
    return apply


def _initial_state(index):
    def apply(case, value):
        x0 = list(case["scenario"].get("initial_state_deg", Scenario().initial_state_deg))
        x0[index] = float(value)
        case["scenario"]["initial_state_deg"] = tuple(x0)
    return apply


def _disturbance(transform):
    def apply(case, value):
        base = Scenario(**case["scenario"])
        for name in ("slow_disturbance", "fast_disturbance"):
            case["scenario"][name] = transform(getattr(base, name), float(value))
    return apply


def _scaled_frequency(sig, k):
    return type(sig)(sig.offset, sig.amplitude, np.array(sig.frequency) * k, sig.phase)


def _shifted_phase(sig, phase):
    return type(sig)(sig.offset, sig.amplitude, sig.frequency, np.array(sig.phase) + phase)


def _moment_limit_scale(case, value):
    base = CascadeOptions(**case["options"])
    case["options"]["moment_upper"] = tuple(float(v) * float(value) for v in base.moment_upper)
    case["options"]["moment_lower"] = tuple(float(v) * float(value) for v in base.moment_lower)


def _option(name):
    def apply(case, value):
        case["options"][name] = value
    return apply


def _top(name):
    def apply(case, value):
        case[name] = value
    return apply


#: Parameters a campaign can vary: name -> (what it does, how it is applied to a case).
PARAMETERS = {
    "eps_F": ("aerodynamic force-slope uncertainty ε_F", _scenario_field("eps_F")),
    "eps_M": ("damping-moment uncertainty ε_M", _scenario_field("eps_M")),
    "inertia_scale": ("factor on I_xx, I_yy, I_zz of the true vehicle",
                      _scenario_field("inertia_scale")),
    "disturbance_scale": ("factor on the amplitudes of (40)-(41)",
                          _scenario_field("disturbance_scale")),
    "disturbance_frequency_scale": ("factor on the frequencies of (40)-(41)",
                                    _disturbance(_scaled_frequency)),
    "disturbance_phase": ("phase (rad) added to every term of (40)-(41)",
                          _disturbance(_shifted_phase)),
    "alpha0_deg": ("initial angle of attack (deg)", _initial_state(0)),
    "beta0_deg": ("initial sideslip (deg)", _initial_state(1)),
    "mu0_deg": ("initial bank angle (deg)", _initial_state(2)),
    "moment_limit_scale": ("factor on both moment saturation levels", _moment_limit_scale),
    "rate_limit_deg": ("body-rate limit (deg/s)", _option("rate_limit_deg")),
    "phi": ("boundary layer of sign()", _option("phi")),
    "gains": ("gain set name", _top("gains")),
    "controller": ("controller (tsm or a baseline)", _top("controller")),
}


@dataclass(frozen=True)
class Criteria:
    """Pass/fail rules of one case.

    Parameters
    ----------
    max_error_deg : float or None
        Largest tracking error of α, β, μ after ``t_skip`` (deg).
    require_finite : bool
        The run must not diverge.
    moments_within_limits : bool
        The applied moments must stay inside the saturation levels.
    """
    max_error_deg: float = 0.1
    require_finite: bool = True
    moments_within_limits: bool = True

    def __post_init__(self):
        if self.max_error_deg is not None:
            check_positive("criteria.max_error_deg", self.max_error_deg)

    def check(self, metrics, options):
        """(passed, reason) for a metrics dict."""
        if not metrics.get("finite", False):
            return (not self.require_finite), "diverged"
        if self.max_error_deg is not None:
            worst = max(metrics[f"{a}_max_deg"] for a in ("alpha", "beta", "mu"))
            if not worst <= self.max_error_deg:
                return False, f"tracking error {worst:.3g}° > {self.max_error_deg}°"
        if self.moments_within_limits:
            up, lo = options.moment_limits.arrays(3)
            for i, a in enumerate(("l_ctrl", "m_ctrl", "n_ctrl")):
                if metrics[f"{a}_peak_pos_Nm"] > up[i] or metrics[f"{a}_peak_neg_Nm"] < lo[i]:
                    return False, f"{a} beyond its saturation"
        return True, ""


@dataclass(frozen=True)
class Campaign:
    """A robustness campaign as data.

    Parameters
    ----------
    name : str
        Used for the output file names.
    cases : int
        Number of cases (>= 1).
    seed : int
        Master seed (>= 0).
    vary : dict
        ``{parameter: Distribution}``, parameters from :data:`PARAMETERS`.
    scenario, options : dict
        Base overrides of :class:`nsvctl.scenario.Scenario` and
        :class:`nsvctl.CascadeOptions` fields (numbers, strings).
    gains, controller : str
        Base gain set and controller (``"tsm"``, or a baseline registered in
        :data:`CONTROLLERS`).
    criteria : Criteria
    batch_size : int
        Cases per executor task (scheduling overhead stays small).
    t_skip : float
        Metrics "after the transient" use t >= t_skip.
    """
    name: str = "campaign"
    cases: int = 100
    seed: int = 0
    vary: dict = field(default_factory=dict)
    scenario: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    gains: str = "tuned"
    controller: str = "tsm"
    criteria: Criteria = field(default_factory=Criteria)
    batch_size: int = 20
    t_skip: float = 5.0

    def __post_init__(self):
        for name in ("cases", "batch_size"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"Campaign.{name}={v!r}: must be an integer >= 1")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"Campaign.seed={self.seed!r}: must be an integer >= 0")
        vary = {}
        for key, dist in self.vary.items():
            if key not in PARAMETERS:
                raise ValueError(f"vary.{key}: unknown parameter; known: {sorted(PARAMETERS)}")
            vary[key] = dist if isinstance(dist, Distribution) else Distribution.from_spec(key, dist)
        object.__setattr__(self, "vary", vary)
        if self.gains not in GAIN_SETS:
            raise ValueError(f"Campaign.gains={self.gains!r}: must be one of {sorted(GAIN_SETS)}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"Campaign.controller={self.controller!r}: must be one of "
                             f"{sorted(CONTROLLERS)}")
        known = {f.name for f in fields(Scenario)}
        for key in self.scenario:
            if key not in known:
                raise ValueError(f"scenario.{key}: not a Scenario field; known: {sorted(known)}")
        Scenario(**self.scenario)
        known = {f.name for f in fields(CascadeOptions)}
        for key in self.options:
            if key not in known:
                raise ValueError(f"options.{key}: not a CascadeOptions field; known: {sorted(known)}")
        CascadeOptions(**self.options)
        if not isinstance(self.criteria, Criteria):
            object.__setattr__(self, "criteria", Criteria(**dict(self.criteria)))
        check_finite("Campaign.t_skip", self.t_skip)

    @classmethod
    def from_dict(cls, data):
        """From the parsed content of a campaign file."""
        data = dict(data)
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"campaign file: unknown keys {sorted(unknown)}")
        if "criteria" in data:
            data["criteria"] = Criteria(**data["criteria"])
        return cls(**data)


def load_campaign(path):
    """Read a :class:`Campaign` from a ``.toml`` or ``.yaml``/``.yml`` file."""
    path = str(path)
    if path.endswith(".toml"):
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    elif path.endswith((".yaml", ".yml")):
        import yaml
        with open(path) as fh:
            data = yaml.safe_load(fh)
    else:
        raise ValueError(f"path={path!r}: a campaign file must end in .toml, .yaml or .yml")
    return Campaign.from_dict(data)


def case_seed(campaign, index):
    """The case's seed: the first word of ``SeedSequence(seed, spawn_key=(index,))``."""
    if not 0 <= index < campaign.cases:
        raise ValueError(f"index={index!r}: must be in [0, {campaign.cases})")
    return int(np.random.SeedSequence(campaign.seed, spawn_key=(index,)).generate_state(1)[0])


def case_parameters(campaign, index):
    """(parameters, seed) of case ``index``: the sampled values of the varied parameters.

    The draws use ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(index,)))``
    in the sorted order of the parameter names.
    """
    seed = case_seed(campaign, index)
    rng = np.random.default_rng(np.random.SeedSequence(campaign.seed, spawn_key=(index,)))
    return {name: campaign.vary[name].draw(rng) for name in sorted(campaign.vary)}, seed


def configure_case(campaign, parameters):
    """(Scenario, CascadeOptions, gains, controller) of a case with these parameters."""
    case = {"scenario": dict(campaign.scenario), "options": dict(campaign.options),
            "gains": campaign.gains, "controller": campaign.controller}
    for name in sorted(parameters):
        PARAMETERS[name][1](case, parameters[name])
    return (Scenario(**case["scenario"]), CascadeOptions(**case["options"]), case["gains"],
            case["controller"])


def _tsm_metrics(campaign, configured):
    """Metrics of TSM cases sharing their switching and filter options, in one compiled batch."""
    from nsvctl.engine import CaseBatch, simulate_batch
    scenarios, options, gains = ([c[k] for c in configured] for k in range(3))
    result = simulate_batch(CaseBatch.from_scenarios(scenarios, gains, options),
                            metrics_only=True, t_skip=campaign.t_skip, threads=1)
    rows = []
    for j in range(len(configured)):
        row = {k: v[j].item() for k, v in result.metrics.items()}
        row["diverged_at"] = float(result.diverged_at[j])
        row["error"] = "" if result.completed[j] else \
            f"SimulationDiverged at t = {row['diverged_at']:.6g} s"
        rows.append(row)
    return rows


def _baseline_metrics(campaign, scenario, options, controller):
    try:
        response = simulate_lqr(scenario, controller, options)
        return {**tracking_metrics(response, options.moment_limits, campaign.t_skip),
                "diverged_at": float("nan"), "error": ""}
    except SimulationDiverged as exc:
        return {"finite": False, "diverged_at": exc.t,
                "error": f"SimulationDiverged at t = {exc.t:.6g} s"}


def run_cases(campaign, cases):
    """Metrics of several cases: a pure function of the campaign base and the parameters.

    Parameters
    ----------
    campaign : Campaign
        Base configuration and criteria.
    cases : sequence of (parameters, seed)
        The varied parameters' values (from :func:`case_parameters`) and the
        seed, recorded with the result (the simulation is deterministic).

    Returns
    -------
    list of dict
        Per case, the metrics of :func:`nsvctl.scenario.cascade_metrics` (TSM,
        computed in the compiled loop) or :func:`nsvctl.scenario.tracking_metrics`
        (baselines), plus ``passed``, ``reason``, ``seed``, ``diverged_at`` and
        ``error`` (a diverged run has ``finite = False``; a case that raised is
        recorded with its error, never lost).  A case's result does not depend
        on the other cases.
    """
    results = [None] * len(cases)
    configured, groups = {}, {}
    for j, (parameters, seed) in enumerate(cases):
        try:
            configured[j] = configure_case(campaign, parameters)
            scenario, options, gains, controller = configured[j]
            if controller == "tsm":
                key = (options.phi, options.tau_d, options.tau_c, options.delta)
                groups.setdefault(key, []).append(j)
            else:
                results[j] = _baseline_metrics(campaign, scenario, options, controller)
        except Exception as exc:  # an invalid sampled value is a failed case, not a crash
            results[j] = _raised(exc)
    for members in groups.values():
        try:
            metrics = _tsm_metrics(campaign, [configured[j] for j in members])
        except Exception as exc:
            metrics = [_raised(exc)] * len(members)
        for j, m in zip(members, metrics):
            results[j] = m
    rows = []
    for j, (parameters, seed) in enumerate(cases):
        metrics = results[j]
        if "reason" in metrics:
            passed, reason = False, metrics.pop("reason")
        else:
            passed, reason = campaign.criteria.check(metrics, configured[j][1])
        rows.append({**metrics, "seed": seed, "passed": bool(passed), "reason": reason})
    return rows


def _raised(exc):
    return {"finite": False, "error": f"{type(exc).__name__}: {exc}"[:300], "reason": "error"}


def run_case(campaign, parameters, seed=None):
    """Metrics of one case (see :func:`run_cases`)."""
    return run_cases(campaign, [(parameters, seed)])[0]


def evaluate_batch(campaign, indices):
    """Result rows of several cases (one executor task): index, parameters, metrics."""
    cases = [case_parameters(campaign, i) for i in indices]
    rows = run_cases(campaign, cases)
    return [{"index": i, **{f"param_{k}": v for k, v in params.items()}, **row}
            for i, (params, _), row in zip(indices, cases, rows)]


def evaluate_case(campaign, index):
    """The result row of case ``index`` alone (what the campaign records for it)."""
    return evaluate_batch(campaign, [index])[0]


def wilson_interval(passed, total, z=1.96):
    """Wilson score interval of a pass rate (default 95 %)."""
    if total == 0:
        return (math.nan, math.nan)
    p = passed / total
    denom = 1 + z * z / total
    centre = (p + z * z / (2 * total)) / denom
    half = z * math.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))
