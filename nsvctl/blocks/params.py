"""Parameters as data: validated, frozen dataclasses for gains, limits and options.

A wrong value fails here, at construction, with a `ValueError` that names the
parameter, the value and the rule.  Gains may be given as a scalar (the same
value on every channel) or as one value per channel.
"""

from dataclasses import dataclass, field, fields, asdict
import warnings

import numpy as np

from ..validate import (
    check_finite,
    check_positive,
    check_nonnegative,
    check_choice,
    check_keys,
    check_odd_exponent,
    check_type,
)

__all__ = [
    "ObserverGains",
    "AuxiliaryGains",
    "LawGains",
    "LoopGains",
    "CascadeGains",
    "SaturationLimits",
    "CascadeOptions",
    "GAIN_SETS",
    "GAIN_PARTS",
    "OPTIONAL_GAINS",
    "cascade_gains",
    "DELTA_READINGS",
    "LAWS",
    "ACTUATIONS",
]

DELTA_READINGS = ("saturation", "measured")
"""The readings of Δ in the auxiliary system (16) (:class:`CascadeOptions`): sat(v) − v, or the
literal ω − v_ω of the slow loop (docs/reading.md)."""
LAWS = ("tsm", "super_twisting")
"""The sliding-mode laws a loop can use (:class:`CascadeOptions`): the paper's TSM law (21) and
its super-twisting variant (:func:`nsvctl.blocks.paper.super_twisting_law`)."""
ACTUATIONS = ("moments", "surfaces")
"""How commanded moments reach the vehicle (:class:`CascadeOptions`)."""


def _as_gain(name, value):
    """A positive gain, scalar or per channel, stored as a tuple of floats."""
    values = np.atleast_1d(np.asarray(value, dtype=object))
    if values.ndim != 1 or values.size == 0:
        raise ValueError(f"{name}={value!r}: must be a scalar or a 1-D sequence")
    for v in values:
        check_positive(name, v)
    return tuple(float(v) for v in values)


class _Gains:
    """Mixin: expand gains to n channels and check the channel count."""

    def vector(self, name, n):
        """Gain ``name`` as a float array of length ``n``."""
        value = getattr(self, name)
        if len(value) == 1:
            return np.full(n, value[0])
        if len(value) != n:
            raise ValueError(
                f"{type(self).__name__}.{name}={value!r}: has {len(value)} "
                f"channels, the loop has n={n}"
            )
        return np.array(value, dtype=float)


@dataclass(frozen=True)
class ObserverGains(_Gains):
    """TSMDO gains of (10)-(11): K, Λ (``Lambda``), Γ (``Gamma``), diagonal (scalar or per
    channel), exponent p/q.

    Theorem 1 needs Λ_i > |D_i| (Assumption 2).

    Parameters
    ----------
    K : float or sequence of float
        Gain K of the linear term -K σ of (10)-(11), σ = z - x (> 0): one
        value for every channel or one per channel.
    Lambda : float or sequence of float
        Gain Λ of the switching term -Λ sign(σ) (> 0).
    Gamma : float or sequence of float
        Gain Γ of the terminal term -Γ σ^(p0/q0) (> 0).
    p, q : int
        Odd positive integers with p < q: the exponent p0/q0.
    """

    K: tuple = 20.0
    Lambda: tuple = 0.5
    Gamma: tuple = 0.5
    p: int = 5
    q: int = 9

    def __post_init__(self):
        for name in ("K", "Lambda", "Gamma"):
            object.__setattr__(self, name, _as_gain(f"ObserverGains.{name}", getattr(self, name)))
        check_odd_exponent("ObserverGains", self.p, self.q)


@dataclass(frozen=True)
class AuxiliaryGains(_Gains):
    """Auxiliary-system gains of (16): M, W, θ (``theta``), diagonal (scalar or per channel),
    exponent p1/q1.

    Parameters
    ----------
    M : float or sequence of float
        Gain M of the linear term M ξ of (16) (> 0): one value for every
        channel or one per channel.
    W : float or sequence of float
        Gain W of the terminal term W ξ^(p1/q1) (> 0).
    theta : float or sequence of float
        Gain θ of the switching term θ ‖g_i(x)‖ sign(ξ) (> 0).
    p, q : int
        Odd positive integers with p < q: the exponent p1/q1.
    """

    M: tuple = 150.0
    W: tuple = 0.5
    theta: tuple = 0.5
    p: int = 5
    q: int = 9

    def __post_init__(self):
        for name in ("M", "W", "theta"):
            object.__setattr__(self, name, _as_gain(f"AuxiliaryGains.{name}", getattr(self, name)))
        check_odd_exponent("AuxiliaryGains", self.p, self.q)


@dataclass(frozen=True)
class LawGains(_Gains):
    """Law gains: B, L and the exponent p2/q2 of the TSM law (21); k₁, k₂ of its
    super-twisting variant (``CascadeOptions(law="super_twisting")``); diagonal (scalar or
    per channel).

    Parameters
    ----------
    B : float or sequence of float
        Gain B of the linear term B s of (21), s = z - y_d - ξ (> 0): one
        value for every channel or one per channel.  Both laws.
    L : float or sequence of float
        Gain L of the terminal term L s^(p2/q2) (> 0).  TSM law.
    p, q : int
        Odd positive integers with p < q: the exponent p2/q2.  TSM law.
    k1 : float or sequence of float
        Gain k₁ of the super-twisting term k₁ |s|^(1/2) sign(s) (> 0).
    k2 : float or sequence of float
        Gain k₂ of the integral state ẇ = -k₂ sign(s) (> 0).

    Notes
    -----
    The defaults k₁ = 0.15, k₂ = 0.011 are Levant's choice λ = 1.5 √C, α = 1.1 C
    ("Higher-order sliding modes, differentiation and output-feedback control", Int. J.
    Control 76(9-10), 2003; its finite-time convergence is proved by Seeber and Horn,
    "Stability proof for a well-established super-twisting parameter setting", Automatica
    84, 2017; it violates Levant's 1993 sufficient condition) for a perturbation of the
    sliding dynamics whose rate is bounded by an assumed C = 0.01 (units of s̈): with C = 1
    (k₁ = 1.5, k₂ = 1.1) in the attitude loop and the `tuned` gains otherwise, the winged
    cone flown by its surfaces loses its bank angle on the §5 case (μ error over 170° RMS).
    The perturbation is ρ = D̂_raw - D̂; on the §5 case (φ = 0.01, τ_d = 0.02 s, the
    `tuned` gains) max |ρ̇| is 0.025-0.029 (slow loop) and 0.05-0.20 (fast loop) after 5 s,
    and up to 0.6-1.0 and 2-113 before, so C = 0.01 is exceeded and the finite-time
    guarantee does not hold for the defaults (``docs/reading.md``, item 8).
    """

    B: tuple = 2.0
    L: tuple = 0.5
    p: int = 5
    q: int = 9
    k1: tuple = 0.15
    k2: tuple = 0.011

    def __post_init__(self):
        for name in ("B", "L", "k1", "k2"):
            object.__setattr__(self, name, _as_gain(f"LawGains.{name}", getattr(self, name)))
        check_odd_exponent("LawGains", self.p, self.q)


@dataclass(frozen=True)
class LoopGains:
    """All gains of one TSM loop of §3 (observer, auxiliary system, law).

    Parameters
    ----------
    observer : ObserverGains
        Gains of the disturbance observer (10)-(11).
    auxiliary : AuxiliaryGains
        Gains of the auxiliary system (16).
    law : LawGains
        Gains of the TSM law (21).
    """

    observer: ObserverGains = field(default_factory=ObserverGains)
    auxiliary: AuxiliaryGains = field(default_factory=AuxiliaryGains)
    law: LawGains = field(default_factory=LawGains)

    def __post_init__(self):
        for f, cls in (
            ("observer", ObserverGains),
            ("auxiliary", AuxiliaryGains),
            ("law", LawGains),
        ):
            if not isinstance(getattr(self, f), cls):
                raise ValueError(
                    f"LoopGains.{f}={getattr(self, f)!r}: must be an instance of {cls.__name__}"
                )

    @classmethod
    def from_values(cls, K, Lambda, Gamma, M, W, theta, B, L, p=5, q=9):
        """Build from the paper's symbols (one exponent p/q for all three parts)."""
        return cls(
            ObserverGains(K, Lambda, Gamma, p, q),
            AuxiliaryGains(M, W, theta, p, q),
            LawGains(B, L, p, q),
        )


@dataclass(frozen=True)
class CascadeGains:
    """Gains of the NSV cascade of §4: slow (attitude) loop and fast (rate) loop.

    Parameters
    ----------
    slow : LoopGains
        The attitude loop (28)-(33): α, β, μ.
    fast : LoopGains
        The rate loop (34)-(39): p, q, r.
    name : str
        Label of the set (``"tuned"``, ``"paper"``, a gains file's name).
    law : {None, "tsm", "super_twisting"}
        The sliding-mode law (:data:`LAWS`) the gains were made for, or None: any
        (the loop flies ``CascadeOptions.law``).  A gains file records it
        (:mod:`nsvctl.files.gains_file`); a cascade refuses options of another law
        (:meth:`check_law`), and the commands that read a file fly its law.
    """

    slow: LoopGains
    fast: LoopGains
    name: str = "custom"
    law: str = None

    def __post_init__(self):
        for f in ("slow", "fast"):
            if not isinstance(getattr(self, f), LoopGains):
                raise ValueError(f"CascadeGains.{f}={getattr(self, f)!r}: must be a LoopGains")
        if self.law is not None:
            check_choice("CascadeGains.law", self.law, LAWS)

    def check_law(self, options):
        """Refuse ``options`` (a :class:`CascadeOptions`) of another law than the gains';
        returns ``self``."""
        if self.law is not None and options.law != self.law:
            raise ValueError(
                f"CascadeOptions.law={options.law!r}: the gains {self.name!r} "
                f"were made for law {self.law!r} (fly them with "
                f"options.replace(law={self.law!r}))"
            )
        return self

    def check_channels(self, n):
        """Refuse a per-channel gain of neither 1 nor ``n`` values; returns ``self``.

        Parameters
        ----------
        n : int
            Channels of each loop (3 in the NSV cascade).

        Raises
        ------
        ValueError
            Naming the gain as in :meth:`to_dict` (the rule is that of
            ``vector``), e.g. ``slow.observer.K: ObserverGains.K=(1.0, 2.0): has 2
            channels, the loop has n=3``.
        """
        for loop in ("slow", "fast"):
            for part in GAIN_PARTS:
                gains = getattr(getattr(self, loop), part)
                for f in fields(gains):
                    if isinstance(getattr(gains, f.name), tuple):
                        try:
                            gains.vector(f.name, n)
                        except ValueError as exc:
                            raise ValueError(
                                f"{loop}.{part}.{f.name}: {exc} (give 1 value "
                                f"for every channel or {n})"
                            ) from None
        return self

    def to_dict(self):
        """The gains as plain data: ``{"slow": {"observer": {"K": [...], ..., "p": 5, "q": 9},
        "auxiliary": {...}, "law": {...}}, "fast": {...}}`` (lists per channel)."""
        return {
            loop: {
                part: {
                    k: (list(v) if isinstance(v, tuple) else v)
                    for k, v in asdict(getattr(getattr(self, loop), part)).items()
                }
                for part in GAIN_PARTS
            }
            for loop in ("slow", "fast")
        }

    @classmethod
    def from_dict(cls, data, name="custom"):
        """The inverse of :meth:`to_dict`; every part and key must be given, but the
        super-twisting gains (:data:`OPTIONAL_GAINS`: files written before that law
        have none; their defaults are taken).

        Errors name the entry, e.g. ``slow.law.B=-1.0: must be > 0``.
        """
        check_type("gains", data, dict, "a table with slow and fast")
        check_keys("gains", data, ("slow", "fast"))
        loops = {}
        for loop in ("slow", "fast"):
            check_type(
                f"gains.{loop}", data.get(loop), dict, "a table with observer, auxiliary and law"
            )
            check_keys(f"gains.{loop}", data[loop], GAIN_PARTS)
            parts = {}
            for part, part_cls in GAIN_PARTS.items():
                values = data[loop].get(part)
                where = f"gains.{loop}.{part}"
                check_type(where, values, dict, "a table of gain = value")
                known = [f.name for f in fields(part_cls)]
                check_keys(where, values, known)
                missing = [
                    k for k in known if k not in values and k not in OPTIONAL_GAINS.get(part, ())
                ]
                if missing:
                    raise ValueError(f"{where}: missing keys {missing}")
                for key, value in values.items():
                    if key in ("p", "q"):
                        check_type(f"{where}.{key}", value, int, "an odd integer")
                    else:
                        for v in value if isinstance(value, list) else [value]:
                            check_finite(f"{where}.{key}", v)
                try:
                    parts[part] = part_cls(**values)
                except ValueError as exc:
                    raise ValueError(f"gains.{loop}.{exc}") from None
            loops[loop] = LoopGains(**parts)
        return cls(loops["slow"], loops["fast"], name=name)


GAIN_PARTS = {"observer": ObserverGains, "auxiliary": AuxiliaryGains, "law": LawGains}
"""The three parts of a loop's gains (:class:`LoopGains` fields) and their classes."""
OPTIONAL_GAINS = {"law": ("k1", "k2")}
"""Gains a gains file may leave out (their defaults taken), by part: the super-twisting law's."""

GAIN_SETS = {
    "paper": CascadeGains(
        slow=LoopGains.from_values(K=200, Lambda=50, Gamma=0.5, M=150, W=0.5, theta=50, B=2, L=0.5),
        fast=LoopGains.from_values(K=200, Lambda=2, Gamma=0.5, M=150, W=0.5, theta=50, B=10, L=0.5),
        name="paper",
    ),
    "tuned": CascadeGains(
        slow=LoopGains.from_values(
            K=20, Lambda=0.5, Gamma=0.5, M=150, W=0.5, theta=0.5, B=2, L=0.5
        ),
        fast=LoopGains.from_values(K=200, Lambda=2, Gamma=0.5, M=150, W=0.5, theta=50, B=10, L=0.5),
        name="tuned",
    ),
}
"""The two named gain sets (all exponents 5/9; docs/reading.md). ``paper``: the
legible §5 slow-loop values (K_s 200, Λ_s 50, Γ_s 0.5, M_s 150, W_s 0.5, θ_s 50); B_s, L_s
and the whole fast loop are lost in the print and taken from ``tuned``. ``tuned`` (default):
the set nsvctl was tuned with."""


def cascade_gains(name="tuned"):
    """A named gain set (``"tuned"`` or ``"paper"``), see :data:`GAIN_SETS`.

    Parameters
    ----------
    name : str or CascadeGains
        ``"tuned"`` (default) or ``"paper"``; a :class:`CascadeGains` is returned as it is.

    Returns
    -------
    CascadeGains
    """
    if isinstance(name, CascadeGains):
        return name
    if name not in GAIN_SETS:
        raise ValueError(f"gains={name!r}: must be one of {sorted(GAIN_SETS)} or a CascadeGains")
    return GAIN_SETS[name]


@dataclass(frozen=True)
class SaturationLimits:
    """Nonsymmetric limits of (3)/(7): lower_i < 0 < upper_i, scalar or per channel.

    Parameters
    ----------
    upper : float or sequence of float
        Upper limits (> 0), one value for every channel or one per channel.
    lower : float or sequence of float
        Lower limits (< 0), in the same form.
    """

    upper: tuple
    lower: tuple

    def __post_init__(self):
        up = np.atleast_1d(np.asarray(self.upper, dtype=object))
        lo = np.atleast_1d(np.asarray(self.lower, dtype=object))
        for nm, arr in (("upper", up), ("lower", lo)):
            if arr.ndim != 1 or arr.size == 0:
                raise ValueError(
                    f"SaturationLimits.{nm}={getattr(self, nm)!r}: must be a scalar "
                    "or a 1-D sequence"
                )
            for v in arr:
                check_finite(f"SaturationLimits.{nm}", v)
        for v in up:
            if float(v) <= 0:
                raise ValueError(
                    f"SaturationLimits.upper={self.upper!r}: every upper limit must be > 0"
                )
        for v in lo:
            if float(v) >= 0:
                raise ValueError(
                    f"SaturationLimits.lower={self.lower!r}: every lower limit must be < 0"
                )
        if up.size != lo.size and 1 not in (up.size, lo.size):
            raise ValueError(f"SaturationLimits: upper has {up.size} channels, lower {lo.size}")
        object.__setattr__(self, "upper", tuple(float(v) for v in up))
        object.__setattr__(self, "lower", tuple(float(v) for v in lo))

    def arrays(self, n):
        """(upper, lower) as float arrays of length n."""
        out = []
        for nm in ("upper", "lower"):
            v = getattr(self, nm)
            if len(v) not in (1, n):
                raise ValueError(
                    f"SaturationLimits.{nm}={v!r}: has {len(v)} channels, the loop has n={n}"
                )
            out.append(np.broadcast_to(np.array(v, dtype=float), (n,)).copy())
        return tuple(out)


@dataclass(frozen=True)
class CascadeOptions:
    """Switching, filter, saturation and Δ-reading options of the NSV cascade.

    Parameters
    ----------
    phi : float
        Boundary-layer width of every sign() (0 = exact sign).  Default 0.01.
    tau_d : float
        Time constant (s) of the low-pass filter on D̂ (Remark 2); 0 = off.
    tau_c : float
        Time constant (s) of the command filter that makes ω_d from sat(v_ω)
        (``docs/decisions.md``); must be > 0.
    delta : {"saturation", "measured"}
        Reading of Δω in (31) (``docs/decisions.md``): ``sat(v_ω) - v_ω`` or ``ω - v_ω``.
        The fast loop's ΔM_c = sat(v_M) - v_M in both readings (M_c is the
        saturated command itself).
    rate_limit_deg : float or sequence
        Symmetric body-rate limit (deg/s) on each axis (the paper prints none).
    moment_upper, moment_lower : float or sequence
        Moment saturation (N·m), +1.4e6 / -1.5e6 in §5.
    actuation : {"moments", "surfaces"}
        How the commanded moments v_M reach the vehicle: ``"moments"`` through
        the moment saturation (7) (the paper); ``"surfaces"`` (winged-cone
        vehicle only) through the control allocation, the elevon and rudder
        servos and the surfaces' effectiveness (:mod:`nsvctl.vehicles.effectors`), the
        fast loop's Δ being M_produced - v_M.
    allocation_weights : sequence of 3 float
        Weights (> 0) of the roll, pitch, yaw moment errors (each relative to
        its command limit) the allocation trades when a command is not
        feasible.
    law : {"tsm", "super_twisting"}
        The sliding-mode law of both loops: the paper's TSM law (21)
        (:func:`nsvctl.blocks.paper.tsm_law`) or its super-twisting variant, continuous
        in s (:func:`nsvctl.blocks.paper.super_twisting_law`; gains ``B``, ``k1``, ``k2`` of
        :class:`LawGains`).
    """

    phi: float = 0.01
    tau_d: float = 0.02
    tau_c: float = 0.02
    delta: str = "saturation"
    rate_limit_deg: tuple = 20.0
    moment_upper: tuple = 1.4e6
    moment_lower: tuple = -1.5e6
    actuation: str = "moments"
    allocation_weights: tuple = (1.0, 1.0, 1.0)
    law: str = "tsm"

    def __post_init__(self):
        check_nonnegative("CascadeOptions.phi", self.phi)
        check_nonnegative("CascadeOptions.tau_d", self.tau_d)
        check_positive("CascadeOptions.tau_c", self.tau_c)
        check_choice("CascadeOptions.delta", self.delta, DELTA_READINGS)
        check_choice("CascadeOptions.actuation", self.actuation, ACTUATIONS)
        check_choice("CascadeOptions.law", self.law, LAWS)
        weights = _as_gain("CascadeOptions.allocation_weights", self.allocation_weights)
        if len(weights) != 3:
            raise ValueError(
                f"CascadeOptions.allocation_weights={self.allocation_weights!r}: "
                "must hold 3 weights (roll, pitch, yaw)"
            )
        object.__setattr__(self, "allocation_weights", weights)
        rl = _as_gain("CascadeOptions.rate_limit_deg", self.rate_limit_deg)
        object.__setattr__(self, "rate_limit_deg", rl)
        moments = SaturationLimits(self.moment_upper, self.moment_lower)
        object.__setattr__(self, "moment_upper", moments.upper)
        object.__setattr__(self, "moment_lower", moments.lower)

    @property
    def rate_limits(self):
        """Body-rate :class:`SaturationLimits` in rad/s."""
        r = np.radians(self.rate_limit_deg)
        return SaturationLimits(tuple(r), tuple(-r))

    @property
    def moment_limits(self):
        """Control-moment :class:`SaturationLimits` in N·m."""
        return SaturationLimits(self.moment_upper, self.moment_lower)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return CascadeOptions(
            **{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes}
        )

    def flying(self, gains):
        """These options with the law of ``gains`` when the gains record one
        (:attr:`CascadeGains.law`, e.g. read from a gains file); otherwise ``self``."""
        law = getattr(gains, "law", None)
        return self if law is None or law == self.law else self.replace(law=law)


def __getattr__(name):
    """``VEHICLE_OPTIONS``, deprecated: each vehicle model's options are its
    :attr:`~nsvctl.vehicles.protocol.VehicleModel.options`
    (``vehicle_model("winged-cone").options``); warn, and give them by model name."""
    if name != "VEHICLE_OPTIONS":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        "nsvctl.blocks.params.VEHICLE_OPTIONS is deprecated and will be removed in 0.5.0: "
        "use nsvctl.vehicles.protocol.vehicle_model(name).options",
        DeprecationWarning,
        stacklevel=2,
    )
    from ..vehicles.protocol import vehicle_model, vehicle_names

    return {model: vehicle_model(model).options for model in vehicle_names()}


def to_dict(obj):
    """A dataclass (nested) as plain dicts, for saving alongside results."""
    return asdict(obj)
