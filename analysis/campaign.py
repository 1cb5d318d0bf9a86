"""Robustness campaigns: definition, per-case sampling and the pure case runner.

A :class:`Campaign` says which parameters vary and how, how many cases, the
master seed and the pass/fail criteria; it loads from TOML (or YAML).  Case
``i`` draws its parameters from ``numpy.random.SeedSequence(seed).spawn(n)[i]``
(built directly as ``SeedSequence(seed, spawn_key=(i,))``), so any case
reproduces alone, in any process, from its index: :func:`case_parameters`
gives its parameters and :func:`run_case` its metrics.  Executing many cases
lives in :mod:`nsvctl.analysis.executors`, the summary in :mod:`nsvctl.analysis.campaign_report`.
"""

from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, is_dataclass
import math
import numbers

import numpy as np

from nsvctl.files.gains_file import gains_document, is_gains_file, resolve_gains
from nsvctl.files.jsonio import json_ready
from nsvctl.blocks.params import CascadeGains, CascadeOptions, GAIN_SETS
from nsvctl.studies.scenario import Scenario, tracking_metrics
from nsvctl.vehicles.protocol import vehicle_model, vehicle_names
from nsvctl.engine.simulate import SimulationDiverged
from nsvctl.vehicles.effectors import check_actuation
from nsvctl.validate import (
    InvalidValue,
    check_choice,
    check_file_name,
    check_finite,
    check_keys,
    check_input_file,
    check_integer,
    check_nonnegative,
    check_positive,
    check_type,
)

from .choices import CONTROLLERS  # re-exported
from .lqr import LQRBaseline, baseline_of, design_baseline, simulate_lqr

__all__ = [
    "Distribution",
    "Criteria",
    "Campaign",
    "load_campaign",
    "case_seed",
    "case_parameters",
    "configure_case",
    "run_case",
    "run_cases",
    "evaluate_case",
    "evaluate_batch",
    "wilson_interval",
    "mean_interval",
    "quantile_interval",
    "PARAMETERS",
    "CONTROLLERS",
    "DISTRIBUTIONS",
    "OPTIONAL_KEYS",
    "NORMAL_REACH_STD",
]

"""Controllers a campaign can fly. ``"tsm"`` runs on the compiled batch engine
(:func:`nsvctl.engine.batch.simulate_batch`, metrics accumulated in the loop); the LQR
baselines of :mod:`nsvctl.analysis.lqr` on the block path."""


DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "choice": ("values",),
    "fixed": ("value",),
}
"""The distributions and the keys each requires in a campaign file (besides ``dist``)."""
OPTIONAL_KEYS = {"normal": ("low", "high")}
"""Keys a distribution may take besides those: a normal truncated to [low, high]."""
NORMAL_REACH_STD = 6.0
"""An untruncated normal is checked at load at mean ± this many std (a draw beyond: about 2 in
10⁹)."""


@dataclass(frozen=True)
class Distribution:
    """How one parameter varies: ``uniform(low, high)``, ``normal(mean, std)`` (truncated
    to ``[low, high]`` if both are given), ``choice(values)`` or ``fixed(value)``."""

    kind: str
    low: float = None
    high: float = None
    mean: float = None
    std: float = None
    values: tuple = None
    value: object = None

    def __post_init__(self):
        check_choice("kind", self.kind, DISTRIBUTIONS)
        for name in DISTRIBUTIONS[self.kind]:
            if getattr(self, name) is None:
                raise ValueError(f"{name}: required by a {self.kind} distribution")
        if self.kind == "uniform":
            check_finite("low", self.low)
            check_finite("high", self.high)
            if not self.low <= self.high:
                raise ValueError(f"low={self.low!r}, high={self.high!r}: need low <= high")
        if self.kind == "normal":
            check_finite("mean", self.mean)
            check_positive("std", self.std)
            if (self.low is None) != (self.high is None):
                raise ValueError(
                    f"low={self.low!r}, high={self.high!r}: a truncated normal needs both"
                )
            if self.low is not None and not (
                check_finite("low", self.low) < check_finite("high", self.high)
            ):
                raise ValueError(f"low={self.low!r}, high={self.high!r}: need low < high")
        if self.kind == "choice":
            check_type("values", self.values, (list, tuple), "a list")
            object.__setattr__(self, "values", tuple(self.values))
            if not self.values:
                raise ValueError("values=(): must hold at least one value")

    @classmethod
    def from_spec(cls, name, spec):
        """From a file entry: a number/string (fixed) or a table ``{dist = "uniform", ...}``.

        Errors name the entry, e.g. ``vary.eps_F.low='a': must be a real number``.
        """
        if not isinstance(spec, dict):
            return cls("fixed", value=spec)
        spec = dict(spec)
        kind = spec.pop("dist", "choice" if "values" in spec else None)
        if kind is None:
            raise ValueError(f"vary.{name}={spec!r}: needs dist = {' | '.join(DISTRIBUTIONS)}")
        check_choice(f"vary.{name}.dist", kind, DISTRIBUTIONS)
        check_keys(f"vary.{name}", spec, DISTRIBUTIONS[kind] + OPTIONAL_KEYS.get(kind, ()))
        try:
            return cls(kind, **spec)
        except ValueError as exc:
            raise ValueError(f"vary.{name}.{exc}") from None

    @property
    def truncated(self):
        """Whether this is a normal truncated to ``[low, high]``."""
        return self.kind == "normal" and self.low is not None

    def support(self):
        """The values checked at load time: both ends (uniform, truncated normal),
        every value (choice), the value (fixed); a normal at mean ± 6 std
        (:data:`NORMAL_REACH_STD`) and its mean."""
        if self.kind == "normal" and not self.truncated:
            reach = NORMAL_REACH_STD * self.std
            return (self.mean - reach, self.mean, self.mean + reach)
        return {
            "uniform": (self.low, self.high),
            "normal": (self.low, self.high),
            "choice": self.values,
            "fixed": (self.value,),
        }[self.kind]

    def describe(self):
        """The distribution as written, e.g. ``normal(mean=8.0, std=30.0)``."""
        keys = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items() if k != "dist")
        return f"{self.kind}({keys})"

    def to_dict(self):
        """The distribution as a campaign-file entry (``dist`` and its keys)."""
        keys = DISTRIBUTIONS[self.kind] + (OPTIONAL_KEYS[self.kind] if self.truncated else ())
        return {"dist": self.kind, **{k: getattr(self, k) for k in keys}}

    def draw(self, rng):
        """One sample from ``rng`` (a numpy Generator)."""
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.truncated:  # inverse CDF: one uniform draw, always inside [low, high]
            from scipy.special import ndtr, ndtri

            ends = ndtr((np.array([self.low, self.high]) - self.mean) / self.std)
            value = self.mean + self.std * float(ndtri(rng.uniform(ends[0], ends[1])))
            return min(max(value, self.low), self.high)
        if self.kind == "normal":
            return float(rng.normal(self.mean, self.std))
        if self.kind == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        return self.value


def _scenario_field(name):
    def apply(case, value):
        case["scenario"][name] = check_finite(name, value)

    return apply


def _initial_state(name, index):
    def apply(case, value):
        x0 = list(case["scenario"].get("initial_state_deg", Scenario().initial_state_deg))
        x0[index] = check_finite(name, value)
        case["scenario"]["initial_state_deg"] = tuple(x0)

    return apply


def _sources(name, transform, signals=("slow_disturbance", "fast_disturbance")):
    """Apply ``transform(Sinusoids, value)`` to the scenario's source ``signals``: their
    numbers change, their shape (channels, terms) does not, so one compiled loop flies every
    case (the sources' sinusoids are block parameters, :func:`nsvctl.studies.scenario.scenario_sources`)."""

    def apply(case, value):
        base = Scenario(**case["scenario"])
        for signal in signals:
            case["scenario"][signal] = transform(getattr(base, signal), check_finite(name, value))

    return apply


def _scaled_frequency(sig, k):
    return type(sig)(sig.offset, sig.amplitude, np.array(sig.frequency) * k, sig.phase)


def _shifted_phase(sig, phase):
    return type(sig)(sig.offset, sig.amplitude, sig.frequency, np.array(sig.phase) + phase)


def _scaled_amplitude(sig, k):
    return type(sig)(sig.offset, np.array(sig.amplitude) * k, sig.frequency, sig.phase)


def _scaled(sig, k):
    return type(sig)(
        np.array(sig.offset) * k, np.array(sig.amplitude) * k, sig.frequency, sig.phase
    )


def _offset(channel):
    def transform(sig, value):
        offset = list(sig.offset)
        offset[channel] = value
        return type(sig)(offset, sig.amplitude, sig.frequency, sig.phase)

    return transform


def _moment_limit_scale(case, value):
    base = CascadeOptions(**case["options"])
    scale = check_positive("moment_limit_scale", value)
    case["options"]["moment_upper"] = tuple(v * scale for v in base.moment_upper)
    case["options"]["moment_lower"] = tuple(v * scale for v in base.moment_lower)


def _option(name):
    def apply(case, value):
        case["options"][name] = value

    return apply


def _top(name, choices):
    def apply(case, value):
        case[name] = check_choice(name, value, choices)

    return apply


PARAMETERS = {
    "eps_F": ("aerodynamic force-slope uncertainty ε_F", _scenario_field("eps_F")),
    "eps_M": ("damping-moment uncertainty ε_M", _scenario_field("eps_M")),
    "eps_S": ("winged cone: surface-effectiveness uncertainty ε_S", _scenario_field("eps_S")),
    "mach": ("winged cone: Mach number of the flight condition", _scenario_field("mach")),
    "altitude_km": (
        "winged cone: altitude (km) of the flight condition",
        _scenario_field("altitude_km"),
    ),
    "inertia_scale": (
        "factor on I_xx, I_yy, I_zz of the true vehicle",
        _scenario_field("inertia_scale"),
    ),
    "disturbance_scale": (
        "factor on the amplitudes of (40)-(41)",
        _scenario_field("disturbance_scale"),
    ),
    "disturbance_frequency_scale": (
        "factor on the frequencies of (40)-(41)",
        _sources("disturbance_frequency_scale", _scaled_frequency),
    ),
    "disturbance_phase": (
        "phase (rad) added to every term of (40)-(41)",
        _sources("disturbance_phase", _shifted_phase),
    ),
    "slow_disturbance_scale": (
        "factor on d_s of (40) alone (offsets and amplitudes)",
        _sources("slow_disturbance_scale", _scaled, ("slow_disturbance",)),
    ),
    "fast_disturbance_scale": (
        "factor on d_f of (41) alone (offsets and amplitudes)",
        _sources("fast_disturbance_scale", _scaled, ("fast_disturbance",)),
    ),
    "slow_disturbance_phase": (
        "phase (rad) added to every term of d_s (40)",
        _sources("slow_disturbance_phase", _shifted_phase, ("slow_disturbance",)),
    ),
    "fast_disturbance_phase": (
        "phase (rad) added to every term of d_f (41)",
        _sources("fast_disturbance_phase", _shifted_phase, ("fast_disturbance",)),
    ),
    "command_amplitude_scale": (
        "factor on the amplitudes of the α, β, μ commands' sinusoids",
        _sources("command_amplitude_scale", _scaled_amplitude, ("command",)),
    ),
    "command_frequency_scale": (
        "factor on the frequencies of the commands",
        _sources("command_frequency_scale", _scaled_frequency, ("command",)),
    ),
    "command_phase": (
        "phase (rad) added to every term of the commands",
        _sources("command_phase", _shifted_phase, ("command",)),
    ),
    "alpha_d_offset_deg": (
        "constant part of the α command (deg)",
        _sources("alpha_d_offset_deg", _offset(0), ("command",)),
    ),
    "beta_d_deg": (
        "constant part of the β command (deg)",
        _sources("beta_d_deg", _offset(1), ("command",)),
    ),
    "mu_d_deg": (
        "constant part of the μ command (deg)",
        _sources("mu_d_deg", _offset(2), ("command",)),
    ),
    "alpha0_deg": ("initial angle of attack (deg)", _initial_state("alpha0_deg", 0)),
    "beta0_deg": ("initial sideslip (deg)", _initial_state("beta0_deg", 1)),
    "mu0_deg": ("initial bank angle (deg)", _initial_state("mu0_deg", 2)),
    "p0_degps": ("initial roll rate (deg/s)", _initial_state("p0_degps", 3)),
    "q0_degps": ("initial pitch rate (deg/s)", _initial_state("q0_degps", 4)),
    "r0_degps": ("initial yaw rate (deg/s)", _initial_state("r0_degps", 5)),
    "cg_aft": (
        "winged cone: c.g. behind the aerodynamic moment reference point (m)",
        _scenario_field("cg_aft"),
    ),
    "moment_limit_scale": ("factor on both moment saturation levels", _moment_limit_scale),
    "rate_limit_deg": ("body-rate limit (deg/s)", _option("rate_limit_deg")),
    "phi": ("boundary layer of sign()", _option("phi")),
    "gains": ("gain set name", _top("gains", sorted(GAIN_SETS))),
    "controller": ("controller (tsm or a baseline)", _top("controller", CONTROLLERS)),
}
"""Parameters a campaign can vary: name -> (what it does, how it is applied to a case)."""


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
        for name in ("require_finite", "moments_within_limits"):
            check_type(f"criteria.{name}", getattr(self, name), bool, "true or false")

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


def _check_override(section, key, value, default):
    """A ``[scenario]``/``[options]`` value of the type of the field's default.

    Numbers must be numbers (``T = "1.0"`` is refused), strings strings, and a
    per-channel field a number or a list of numbers; the domain is checked by
    the dataclass itself.
    """
    name = f"{section}.{key}"
    if isinstance(default, bool):
        check_type(name, value, bool, "a boolean (true or false)")
    elif isinstance(default, str):
        check_type(name, value, str, "a string")
    elif isinstance(default, numbers.Real):
        check_finite(name, value)
    elif isinstance(default, tuple):
        for v in value if isinstance(value, (list, tuple)) else [value]:
            check_finite(name, v)


def _checked_section(section, values, cls, base=None):
    """A ``[scenario]``/``[options]`` table: known fields of ``cls``, of the right types,
    valid over ``base`` (a dict of fields the table overrides)."""
    check_type(section, values, dict, "a table of field = value")
    base = base or {}
    defaults = {f.name: getattr(cls(**base), f.name) for f in fields(cls)}
    check_keys(section, values, defaults)
    for key, value in values.items():
        _check_override(section, key, value, defaults[key])
    with _campaign_keys():
        cls(**{**base, **values})
    return dict(values)


_SECTIONS = {"Scenario.": "scenario.", "CascadeOptions.": "options."}
"""The classes whose fields a campaign file sets, by the section that sets them."""


@contextmanager
def _campaign_keys():
    """Name a refused field by its campaign key (``scenario.design_mach=30.0: ...``
    rather than ``Scenario.design_mach``)."""
    try:
        yield
    except InvalidValue as exc:
        for prefix, section in _SECTIONS.items():
            if exc.name.startswith(prefix):
                raise InvalidValue(section + exc.name[len(prefix) :], exc.value, exc.rule) from None
        raise
    except ValueError as exc:
        message = str(exc)
        for prefix, section in _SECTIONS.items():
            if message.startswith(prefix):
                raise ValueError(section + message[len(prefix) :]) from None
        raise


def _vehicle_base(vehicle):
    """The scenario and options fields a campaign's ``vehicle`` starts from: the vehicle
    model and its options (:attr:`nsvctl.vehicles.protocol.VehicleModel.options`)."""
    preset = vehicle_model(vehicle).options
    return (
        {"vehicle_model": vehicle},
        {f.name: getattr(preset, f.name) for f in fields(CascadeOptions)},
    )


@dataclass(frozen=True, kw_only=True)
class Campaign:
    """A robustness campaign as data.

    Everything is checked at construction (so at load time for a file): types,
    unknown keys, ``t_skip < T``, and every varied parameter at the ends of its
    range (:meth:`Distribution.support`) on the base configuration, so a value
    that cannot work stops here rather than failing in every case.

    Parameters
    ----------
    name : str
        Used for the output file names: a bare file name (no path separator,
        no ``..``).
    cases : int
        Number of cases (>= 1); required.
    seed : int
        Master seed (>= 0); required.
    vary : dict
        ``{parameter: Distribution}``, parameters from :data:`PARAMETERS`.
    vehicle : str
        The vehicle model every case flies (:func:`nsvctl.vehicles.protocol.vehicle_names`),
        with its options (:attr:`~nsvctl.vehicles.protocol.VehicleModel.options`) as the
        base of ``options``.  On
        the winged cone the controllers are designed at the base scenario's
        flight condition (``scenario.design_mach``, ``design_altitude_km``
        default to it), so that one design flies cases that vary ``mach`` or
        ``altitude_km``.
    scenario, options : dict
        Base overrides of :class:`nsvctl.studies.scenario.Scenario` and
        :class:`nsvctl.CascadeOptions` fields (numbers, strings).
    gains : str
        Base gain set (a key of :data:`nsvctl.GAIN_SETS`) or a gains file
        (``.json``, written by ``nsvctl tune``; :mod:`nsvctl.files.gains_file`), read
        and checked here; its content is part of :meth:`to_dict` (so of the
        fingerprint).  A TSM file's law (:attr:`nsvctl.CascadeGains.law`) is flown:
        it sets ``options.law``, and options of another law are refused.  A file of LQR weights replaces the baseline of
        ``controller``, which must then be the file's (``lqr`` or ``lqr_aw``).
    controller : str
        Controller (``"tsm"``, or a baseline registered in :data:`CONTROLLERS`).
    criteria : Criteria
    batch_size : int
        Cases per executor task (scheduling overhead stays small).
    t_skip : float
        Metrics "after the transient" use t >= t_skip; must be < T.
    """

    name: str = "campaign"
    cases: int
    seed: int
    vary: dict = field(default_factory=dict)
    vehicle: str = "paper"
    scenario: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    gains: str = "tuned"
    controller: str = "tsm"
    criteria: Criteria = field(default_factory=Criteria)
    batch_size: int = 20
    t_skip: float = 5.0
    #: What ``gains`` resolves to: the name, or the file's CascadeGains / LQRBaseline.
    resolved_gains: object = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        check_file_name("Campaign.name", self.name)
        check_integer("Campaign.cases", self.cases, 1)
        check_integer("Campaign.batch_size", self.batch_size, 1)
        check_integer("Campaign.seed", self.seed, 0)
        check_choice("Campaign.controller", self.controller, CONTROLLERS)
        if is_gains_file(self.gains):
            resolved = resolve_gains(self.gains, self.controller)
        else:
            resolved = check_choice("Campaign.gains", self.gains, sorted(GAIN_SETS))
        object.__setattr__(self, "resolved_gains", resolved)
        law = getattr(resolved, "law", None)  # a TSM gains file's law is flown
        if law is not None and isinstance(self.options, dict):
            if self.options.get("law", law) != law:
                raise ValueError(
                    f"Campaign.options.law={self.options['law']!r}: the gains "
                    f"file {self.gains} was made for law {law!r}"
                )
            object.__setattr__(self, "options", {**self.options, "law": law})
        check_choice("Campaign.vehicle", self.vehicle, vehicle_names())
        if isinstance(self.scenario, dict) and "vehicle_model" in self.scenario:
            raise ValueError(
                "scenario.vehicle_model: set the campaign's vehicle instead "
                f"(vehicle = {self.scenario['vehicle_model']!r})"
            )
        scenario_base, options_base = _vehicle_base(self.vehicle)
        object.__setattr__(
            self, "scenario", _checked_section("scenario", self.scenario, Scenario, scenario_base)
        )
        object.__setattr__(
            self, "options", _checked_section("options", self.options, CascadeOptions, options_base)
        )
        if not isinstance(self.criteria, Criteria):
            object.__setattr__(self, "criteria", _criteria(self.criteria))
        T = Scenario(**scenario_base, **self.scenario).T
        if check_nonnegative("Campaign.t_skip", self.t_skip) >= T:
            raise ValueError(
                f"Campaign.t_skip={self.t_skip!r}: must be < scenario.T={T!r} "
                "(the metrics use t >= t_skip)"
            )
        configure_case(self, {})  # the base configuration flies (e.g. its actuation)
        check_type("vary", self.vary, dict, "a table of parameter = distribution")
        vary = {}
        for key, dist in self.vary.items():
            if key not in PARAMETERS:
                raise ValueError(f"vary.{key}: unknown parameter; known: {sorted(PARAMETERS)}")
            vary[key] = (
                dist if isinstance(dist, Distribution) else Distribution.from_spec(key, dist)
            )
            for value in vary[key].support():
                try:
                    configure_case(self, {key: value})
                except ValueError as exc:
                    where = (
                        f"at mean {'-' if value < vary[key].mean else '+'} "
                        f"{NORMAL_REACH_STD:g} std "
                        if vary[key].kind == "normal"
                        and not vary[key].truncated
                        and value != vary[key].mean
                        else ""
                    )
                    hint = (
                        "; give low and high to truncate it to values that run"
                        if vary[key].kind == "normal" and not vary[key].truncated
                        else ""
                    )
                    raise ValueError(
                        f"vary.{key} = {vary[key].describe()}: the value "
                        f"{value!r} {where}in its support cannot be run: {exc}"
                        f"{hint}"
                    ) from None
        object.__setattr__(self, "vary", vary)

    @classmethod
    def from_dict(cls, data):
        """From the parsed content of a campaign file (``cases`` and ``seed`` required)."""
        check_type("campaign file", data, dict, "a table of keys")
        check_keys("campaign file", data, [f.name for f in fields(cls) if f.init])
        missing = [k for k in ("cases", "seed") if k not in data]
        if missing:
            raise ValueError(f"campaign file: missing required keys {missing}")
        return cls(**data)

    @property
    def law(self):
        """The sliding-mode law the TSM cases fly (``options.law``, or the vehicle's)."""
        return self.options.get("law", vehicle_model(self.vehicle).options.law)

    def to_dict(self):
        """The definition as plain data (what a campaign file holds), e.g. for a fingerprint."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        if is_gains_file(self.gains):
            out["gains_file"] = gains_document(self.resolved_gains)
        out["vary"] = {k: d.to_dict() for k, d in sorted(self.vary.items())}
        out["criteria"] = asdict(self.criteria)
        for section in ("scenario", "options"):
            out[section] = {
                k: asdict(v) if is_dataclass(v) else v for k, v in sorted(out[section].items())
            }
        return out


def _criteria(values):
    check_type("criteria", values, dict, "a table of rule = value")
    check_keys("criteria", values, [f.name for f in fields(Criteria)])
    return Criteria(**values)


def _parse(path):
    """The content of a TOML or YAML file (errors name the file)."""
    if path.endswith(".toml"):
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib
        with open(path, "rb") as fh:
            try:
                return tomllib.load(fh)
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise ValueError(f"{path}: not valid TOML ({exc})") from None
    if path.endswith((".yaml", ".yml")):
        import yaml

        with open(path, "rb") as fh:
            try:
                return yaml.safe_load(fh)
            except yaml.YAMLError as exc:
                raise ValueError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from None
    raise ValueError(f"path={path!r}: a campaign file must end in .toml, .yaml or .yml")


def load_campaign(path):
    """Read a :class:`Campaign` from a ``.toml`` or ``.yaml``/``.yml`` file.

    Parameters
    ----------
    path : str or os.PathLike
        The campaign file.

    Returns
    -------
    Campaign

    Raises
    ------
    ValueError
        The file is missing, unreadable, malformed or empty, or its definition
        is refused (:class:`Campaign`): one line that starts with the path.
    """
    path = check_input_file("campaign file", path)
    data = _parse(path)
    if not data:
        raise ValueError(f"{path}: the campaign file is empty")
    try:
        return Campaign.from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def case_seed(campaign, index):
    """The case's seed: the first word of ``SeedSequence(seed, spawn_key=(index,))``.

    Parameters
    ----------
    campaign : Campaign
    index : int
        The case, in [0, ``campaign.cases``).

    Returns
    -------
    int
    """
    if not 0 <= index < campaign.cases:
        raise ValueError(f"index={index!r}: must be in [0, {campaign.cases})")
    return int(np.random.SeedSequence(campaign.seed, spawn_key=(index,)).generate_state(1)[0])


def case_parameters(campaign, index):
    """(parameters, seed) of case ``index``: the sampled values of the varied parameters.

    The draws use ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(index,)))``
    in the sorted order of the parameter names.

    Parameters
    ----------
    campaign, index
        As in :func:`case_seed`.

    Returns
    -------
    parameters : dict of str to float
        The varied parameters' values.
    seed : int
        :func:`case_seed` of the case.
    """
    seed = case_seed(campaign, index)
    rng = np.random.default_rng(np.random.SeedSequence(campaign.seed, spawn_key=(index,)))
    return {name: campaign.vary[name].draw(rng) for name in sorted(campaign.vary)}, seed


def configure_case(campaign, parameters, controller=None):
    """(Scenario, CascadeOptions, gains, controller) of a case with these parameters.

    ``controller`` (a :class:`nsvctl.CascadeGains` or an
    :class:`~nsvctl.analysis.lqr.LQRBaseline`) replaces the campaign's gains
    and controller, e.g. for one trial of a tuning (:mod:`nsvctl.analysis.tune`).
    The gains returned are a name or a ``CascadeGains``; the controller
    ``"tsm"``, a baseline name or an ``LQRBaseline``.

    Parameters
    ----------
    campaign : Campaign
    parameters : dict of str to float
        The varied parameters' values (:func:`case_parameters`).
    controller : CascadeGains or LQRBaseline, optional
        Fly this instead of the campaign's gains and controller.

    Returns
    -------
    scenario : Scenario
    options : CascadeOptions
    gains : str or CascadeGains
    controller : str or LQRBaseline
    """
    gains, flown = campaign.resolved_gains, campaign.controller
    if isinstance(gains, LQRBaseline):
        gains, flown = "tuned", gains  # an LQR file: the gains are not used
    if controller is not None:
        if isinstance(controller, CascadeGains):
            gains, flown = controller, "tsm"
        elif isinstance(controller, LQRBaseline):
            flown = controller
        else:
            raise ValueError(f"controller={controller!r}: must be a CascadeGains or an LQRBaseline")
    scenario_base, options_base = _vehicle_base(campaign.vehicle)
    scenario = {**scenario_base, **campaign.scenario}
    for name, value in (
        vehicle_model(campaign.vehicle).design_fields(Scenario(**scenario)).items()
    ):  # one design for every case
        scenario.setdefault(name, value)
    case = {
        "scenario": scenario,
        "options": {**options_base, **campaign.options},
        "gains": gains,
        "controller": flown,
    }
    for name in sorted(parameters):
        PARAMETERS[name][1](case, parameters[name])
    with _campaign_keys():
        scenario, options = Scenario(**case["scenario"]), CascadeOptions(**case["options"])
        check_actuation(options, scenario.vehicle)
    return scenario, options, case["gains"], case["controller"]


def _tsm_metrics(campaign, configured):
    """Metrics of TSM cases sharing their switching and filter options, in one compiled batch."""
    from nsvctl.engine.batch import simulate_batch
    from nsvctl.studies.scenario_batch import scenario_batch

    scenarios, options, gains = ([c[k] for c in configured] for k in range(3))
    batch = scenario_batch(scenarios, gains, options)
    result = simulate_batch(
        batch,
        metrics_only=True,
        t_skip=campaign.t_skip,
        threads=1,
        # the whole campaign runs this structure: the tier is chosen for all of it
        expected_work=campaign.cases * int(round(batch.T / batch.dt) + 1),
    )
    rows = []
    for j in range(len(configured)):
        row = {k: v[j].item() for k, v in result.metrics.items()}
        row["diverged_at"] = float(result.diverged_at[j])
        row["error"] = (
            "" if result.completed[j] else f"SimulationDiverged at t = {row['diverged_at']:.6g} s"
        )
        row["status"] = "completed" if result.completed[j] else "diverged"
        rows.append(row)
    return rows


def _baseline_metrics(campaign, scenario, options, controller, designs):
    """Metrics of one baseline case; ``designs`` holds the LQR designs already made
    (by baseline, options and, on the winged cone, design condition: cases that differ
    only by the vehicle flown share one)."""
    baseline = baseline_of(controller)
    vehicle = scenario.vehicle
    key = (baseline.weights, options, vehicle.design_point)
    if key not in designs:
        designs[key] = design_baseline(baseline, options, vehicle)
    try:
        response = simulate_lqr(scenario, baseline, options, design=designs[key])
        return {
            **tracking_metrics(response, options.moment_limits, campaign.t_skip),
            "diverged_at": float("nan"),
            "error": "",
            "status": "completed",
        }
    except SimulationDiverged as exc:
        return {
            "finite": False,
            "diverged_at": exc.t,
            "status": "diverged",
            "error": f"SimulationDiverged at t = {exc.t:.6g} s",
        }


def run_cases(campaign, cases, controller=None):
    """Metrics of several cases: a pure function of the campaign base and the parameters.

    Parameters
    ----------
    campaign : Campaign
        Base configuration and criteria.
    cases : sequence of (parameters, seed)
        The varied parameters' values (from :func:`case_parameters`) and the
        seed, recorded with the result (the simulation is deterministic).
    controller : CascadeGains or LQRBaseline, optional
        Fly this instead of the campaign's gains and controller
        (:func:`configure_case`).

    Returns
    -------
    list of dict
        Per case, the metrics of :func:`nsvctl.studies.scenario.cascade_metrics` (TSM,
        computed in the compiled loop) or :func:`nsvctl.studies.scenario.tracking_metrics`
        (baselines), plus ``passed``, ``reason``, ``seed``, ``diverged_at``,
        ``error`` and ``status``: ``"completed"``, ``"diverged"`` (``finite =
        False``) or ``"raised"`` (the case raised, recorded with its error,
        never lost).  A case's result does not depend on the other cases.
    """
    results = [None] * len(cases)
    configured, groups, designs = {}, {}, {}
    for j, (parameters, seed) in enumerate(cases):
        try:
            configured[j] = configure_case(campaign, parameters, controller)
            scenario, options, gains, flown = configured[j]
            if flown == "tsm":
                key = (options.phi, options.tau_d, options.tau_c, options.delta, options.actuation)
                groups.setdefault(key, []).append(j)
            else:
                results[j] = _baseline_metrics(campaign, scenario, options, flown, designs)
        except Exception as exc:  # an invalid sampled value is a failed case, not a crash
            results[j] = _raised(exc)
    for members in groups.values():
        try:
            metrics = _tsm_metrics(campaign, [configured[j] for j in members])
        except Exception as exc:
            metrics = [_raised(exc) for _ in members]  # one row of its own per case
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
    return {
        "finite": False,
        "error": f"{type(exc).__name__}: {exc}"[:300],
        "status": "raised",
        "reason": "error",
    }


def run_case(campaign, parameters, seed=None):
    """Metrics of one case (see :func:`run_cases`).

    Parameters
    ----------
    campaign : Campaign
    parameters : dict of str to float
        The varied parameters' values.
    seed : int, optional
        Recorded with the result.

    Returns
    -------
    dict
        As one item of :func:`run_cases`.
    """
    return run_cases(campaign, [(parameters, seed)])[0]


def evaluate_batch(campaign, indices, controller=None):
    """Result rows of several cases (one executor task): index, parameters, metrics.

    The rows are as the journal records them: plain JSON values, a non-finite
    number as ``None`` (:func:`nsvctl.files.jsonio.json_ready`).  ``controller``:
    see :func:`run_cases`.

    Parameters
    ----------
    campaign : Campaign
    indices : sequence of int
        The cases.
    controller : CascadeGains or LQRBaseline, optional
        Fly this instead of the campaign's gains and controller.

    Returns
    -------
    list of dict
        One row per case, in the order of ``indices``.
    """
    cases = [case_parameters(campaign, i) for i in indices]
    rows = run_cases(campaign, cases, controller)
    return [
        json_ready({"index": i, **{f"param_{k}": v for k, v in params.items()}, **row})
        for i, (params, _), row in zip(indices, cases, rows)
    ]


def evaluate_case(campaign, index):
    """The result row of case ``index`` alone (what the campaign records for it).

    Parameters
    ----------
    campaign : Campaign
    index : int

    Returns
    -------
    dict
        The row, as in :func:`evaluate_batch`.
    """
    return evaluate_batch(campaign, [index])[0]


def mean_interval(values, level=0.95):
    """Student-t confidence interval of the mean of ``values`` (``(nan, nan)`` for fewer
    than two values).

    Parameters
    ----------
    values : array_like
    level : float
        Confidence level in (0, 1).

    Returns
    -------
    tuple of float
        (low, high).
    """
    from scipy import stats

    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return (math.nan, math.nan)
    half = (
        stats.t.ppf(0.5 + level / 2, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size)
    )
    return (float(values.mean() - half), float(values.mean() + half))


def quantile_interval(values, q, level=0.95):
    """Distribution-free confidence interval of the ``q``-quantile of the distribution
    ``values`` were drawn from: the order statistics x_(j), x_(k) with j, k the binomial
    (n, q) quantiles of (1 - level) / 2 and (1 + level) / 2, or ``nan`` for a side that
    falls outside the sample (too few values for that level).

    Parameters
    ----------
    values : array_like
        The sample.
    q : float
        The quantile, in (0, 1).
    level : float
        Confidence level of the interval.

    Returns
    -------
    tuple of float
        (low, high).
    """
    from scipy import stats

    ordered = np.sort(np.asarray(values, dtype=float))
    n = ordered.size
    j = int(stats.binom.ppf((1 - level) / 2, n, q))  # x_(j), 1-based: P(B < j) <= a/2
    k = int(stats.binom.ppf((1 + level) / 2, n, q)) + 1
    return (
        float(ordered[j - 1]) if j >= 1 else math.nan,
        float(ordered[k - 1]) if k <= n else math.nan,
    )


def wilson_interval(passed, total, z=1.96):
    """Wilson score interval of a pass rate (default 95 %).

    Parameters
    ----------
    passed : int
        Cases that passed.
    total : int
        All cases (0: the interval is ``(nan, nan)``).
    z : float
        Standard normal quantile of the confidence level (1.96: 95 %).

    Returns
    -------
    tuple of float
        (low, high), within [0, 1].
    """
    if total == 0:
        return (math.nan, math.nan)
    p = passed / total
    denom = 1 + z * z / total
    centre = (p + z * z / (2 * total)) / denom
    half = z * math.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))
