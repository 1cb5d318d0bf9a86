"""The §5 simulation scenario: data, sources, true disturbance and metrics.

:class:`Scenario` holds the flight case of the paper's §5 as validated data
(initial state, commands, disturbances (40)-(41), uncertainty, horizon, step).
:func:`scenario_loop` closes a loop with the scenario's source blocks and the
monitor of the true compound disturbance D that the observers estimate;
:func:`scenario_inputs` makes the same signals as an input array.
:func:`cascade_metrics` and :func:`tracking_metrics` compute the metrics of
:mod:`nsvctl.studies.metrics`.  Running it lives in :mod:`nsvctl.studies.study`.
"""

from dataclasses import dataclass, fields

import numpy as np
from numba import njit

import control

from ..blocks.params import CascadeOptions
from ..vehicles.nsv import (
    compound_disturbance,
    DISTURBANCE_NAMES,
    STATE_NAMES,
    MOMENT_NAMES,
    DISTURBANCE_WORK,
    SLOW_DISTURBANCE_NAMES,
    FAST_DISTURBANCE_NAMES,
)
from ..engine.compiled import COMPILE
from ..blocks.kernels import sinusoid_value, sinusoid_rate
from ..blocks.library import sinusoid_source
from ..vehicles.cascade import COMMAND_NAMES, COMMAND_RATE_NAMES, CASCADE_INPUTS, plant_block
from .metrics import response_metrics
from ..engine.signals import signals
from ..engine.simulate import METHODS, DEFAULT_METHOD, time_grid, hold_unconnected
from ..validate import InvalidValue, check_choice, check_finite, check_nonnegative, check_positive
from ..vehicles.protocol import vehicle_model, vehicle_names
from ..vehicles.winged_cone import WingedConeModel
from .choices import VEHICLE_MODELS, DEFAULT_T, DEFAULT_DT  # re-exported: the CLI reads them there


__all__ = [
    "Sinusoids",
    "Scenario",
    "scenario_inputs",
    "scenario_sources",
    "scenario_blocks",
    "scenario_loop",
    "COMMON_OUTPUTS",
    "true_disturbance",
    "disturbance_signals",
    "cascade_metrics",
    "tracking_metrics",
    "PAPER_COMMAND",
    "PAPER_SLOW_DISTURBANCE",
    "PAPER_FAST_DISTURBANCE",
    "WINGED_CONE_COMMAND",
    "winged_cone_scenario",
    "VEHICLE_MODELS",
]


@dataclass(frozen=True)
class Sinusoids:
    """Per-channel signal y_i(t) = offset_i + Σ_j amplitude_ij sin(frequency_ij t + phase_ij).

    Parameters
    ----------
    offset : sequence of float
        One constant per channel.
    amplitude, frequency, phase : sequence of sequences of float
        (channels, terms); frequency in rad/s, phase in rad.
    """

    offset: tuple
    amplitude: tuple
    frequency: tuple
    phase: tuple = None

    def __post_init__(self):
        off = np.asarray(self.offset, dtype=float)
        if off.ndim != 1:
            raise ValueError(f"Sinusoids.offset={self.offset!r}: must be 1-D (one per channel)")
        arrays = {}
        for name in ("amplitude", "frequency", "phase"):
            raw = getattr(self, name)
            arr = (
                np.zeros_like(np.asarray(self.amplitude, dtype=float))
                if raw is None
                else np.asarray(raw, dtype=float)
            )
            if arr.ndim != 2 or arr.shape[0] != off.size:
                raise ValueError(f"Sinusoids.{name}={raw!r}: must be (channels={off.size}, terms)")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"Sinusoids.{name}={raw!r}: must be finite")
            arrays[name] = arr
        if not np.all(np.isfinite(off)):
            raise ValueError(f"Sinusoids.offset={self.offset!r}: must be finite")
        if len({a.shape for a in arrays.values()}) != 1:
            raise ValueError("Sinusoids: amplitude, frequency and phase must have the same shape")
        object.__setattr__(self, "offset", tuple(off.tolist()))
        for name, arr in arrays.items():
            object.__setattr__(self, name, tuple(map(tuple, arr.tolist())))

    def arrays(self, scale=1.0):
        """(offset, amplitude, frequency, phase) as float arrays, offset and amplitude scaled."""
        return (
            scale * np.array(self.offset),
            scale * np.array(self.amplitude),
            np.array(self.frequency),
            np.array(self.phase),
        )

    def evaluate(self, t, scale=1.0):
        """Value and rate at the times ``t`` (array): two arrays (channels, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return _sinusoid_series(t, *self.arrays(scale))


@njit(**COMPILE)
def _sinusoid_series(t, offset, amplitude, frequency, phase):
    value, rate = np.empty((t.size, offset.size)), np.empty((t.size, offset.size))
    for k in range(t.size):
        sinusoid_value(t[k], offset, amplitude, frequency, phase, value[k])
        sinusoid_rate(t[k], offset, amplitude, frequency, phase, rate[k])
    return value.T, rate.T


PAPER_COMMAND = Sinusoids(
    offset=(0.0, 2.0, 5.0),
    amplitude=((2.0, -10.0), (0.0, 0.0), (0.0, 0.0)),
    frequency=((0.5, 0.2), (0.0, 0.0), (0.0, 0.0)),
    phase=((0.0, np.pi / 2), (0.0, 0.0), (0.0, 0.0)),
)
"""§5 commands (deg): α_d = 2 sin 0.5t - 10 cos 0.2t, β_d = 2, μ_d = 5."""
PAPER_SLOW_DISTURBANCE = Sinusoids(
    offset=(0.25, 0.4, 0.15), amplitude=((1.0,), (2.0,), (1.5,)), frequency=((0.5,), (0.2,), (0.5,))
)
"""Eq. (40), read in deg/s (``docs/model.md``)."""
PAPER_FAST_DISTURBANCE = Sinusoids(
    offset=(1.5e4, 4e4, 4e4),
    amplitude=((1.5e5,), (2e5,), (2e5,)),
    frequency=((2.0,), (2.0,), (2.0,)),
)
"""Eq. (41), N·m."""


WINGED_CONE_COMMAND = Sinusoids(*vehicle_model("winged-cone").command)
"""The §5 α command moved into the winged-cone fits' validity: α_d = 5° + 0.3 (2 sin 0.5t - 10
cos 0.2t)°, spanning 1.4°-8.6° and starting at 2° (= α0, as in §5); β_d = 2°, μ_d = 5°. (At
the §5 amplitudes, α_d up to 10.8° would need about 18° of the elevons' ±20° for pitch
alone.)"""


VEHICLE_FIELDS = (
    "mach",
    "altitude_km",
    "translational",
    "eps_S",
    "design_mach",
    "design_altitude_km",
    "cg_aft",
    "servo_wn",
    "servo_zeta",
    "servo_rate_degps",
)
"""The fields of a :class:`Scenario` that only some vehicle models read
(:attr:`~nsvctl.vehicles.protocol.VehicleModel.scenario_fields`); for the others they keep
their defaults."""


@dataclass(frozen=True)
class Scenario:
    """The §5 flight case as data (defaults: the paper's case).

    Parameters
    ----------
    initial_state_deg : sequence of 6 float
        α0, β0, μ0 (deg) and p0, q0, r0 (deg/s); |β0| < 90°.
    eps_F, eps_M, inertia_scale : float
        Uncertainty of the simulated vehicle (``docs/model.md``); the paper's
        case is ε_F = ε_M = +0.10.
    command : Sinusoids, optional
        α_d, β_d, μ_d in degrees; default :data:`PAPER_COMMAND`, or on the
        winged cone :data:`WINGED_CONE_COMMAND` (the §5 command moved into the
        fits' validity).
    slow_disturbance : Sinusoids
        d_s of (40) in deg/s.
    fast_disturbance : Sinusoids
        d_f of (41) in N·m.
    disturbance_scale : float
        Factor (>= 0) on both disturbances (0 = none).
    T, dt : float
        Horizon (s, ``docs/reading.md`` item 7: 30 s) and fixed step (s).
    method : {"euler", "heun", "rk4"}
        Integrator (default :data:`nsvctl.engine.simulate.DEFAULT_METHOD`, Euler: with
        sign() switching a higher order buys no accuracy, and the tuned gains
        were chosen with it).
    vehicle_model : str
        The simulated vehicle, a registered vehicle model
        (:func:`~nsvctl.vehicles.protocol.vehicle_names`): ``"paper"``, the paper's light
        model (:class:`nsvctl.Vehicle`), ``"winged-cone"``, the winged cone over its envelope
        (:class:`nsvctl.WingedCone`), or one a user registered
        (:func:`~nsvctl.vehicles.protocol.register_vehicle`).
    mach, altitude_km : float, optional
        Flight condition of the winged cone (default Mach 8.29 at 30 km:
        2500 m/s); the paper's model is pinned at 2500 m/s, 30 km.
    translational : bool
        Winged cone only: integrate V, h, γ (q̄ and Mach drift).
    eps_S : float
        Winged cone only: uncertainty of the surfaces' effectiveness.
    design_mach, design_altitude_km : float, optional
        Winged cone only: the flight condition the controllers are designed at
        (default the flight condition itself).
    cg_aft : float
        Winged cone only: distance (m) of the c.g. behind the aerodynamic
        moment reference point (:attr:`nsvctl.WingedCone.cg_aft`; 0: none,
        :data:`~nsvctl.vehicles.winged_cone.SOURCE_CG_AFT` = 4.4668 m: the public
        simulations' statically unstable airframe).
    servo_wn, servo_zeta, servo_rate_degps : float, optional
        Winged cone only: natural frequency (rad/s), damping ratio and rate limit
        (deg/s, elevons and rudder) of the surface servos (default those of
        :class:`nsvctl.SurfaceActuators`: the public source's).

    Notes
    -----
    On the winged cone the initial α and the whole α command must lie in the
    fits' validity, 0-12° (:func:`winged_cone_scenario` moves the §5 command
    there).
    """

    initial_state_deg: tuple = (2.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    eps_F: float = 0.1
    eps_M: float = 0.1
    inertia_scale: float = 1.0
    command: Sinusoids = None
    slow_disturbance: Sinusoids = PAPER_SLOW_DISTURBANCE
    fast_disturbance: Sinusoids = PAPER_FAST_DISTURBANCE
    disturbance_scale: float = 1.0
    T: float = DEFAULT_T
    dt: float = DEFAULT_DT
    method: str = DEFAULT_METHOD
    vehicle_model: str = "paper"
    mach: float = None
    altitude_km: float = None
    translational: bool = False
    eps_S: float = 0.0
    design_mach: float = None
    design_altitude_km: float = None
    cg_aft: float = 0.0
    servo_wn: float = None
    servo_zeta: float = None
    servo_rate_degps: float = None

    def __post_init__(self):
        x0 = tuple(float(v) for v in np.asarray(self.initial_state_deg, dtype=float).ravel())
        if len(x0) != 6:
            raise ValueError(
                f"Scenario.initial_state_deg={self.initial_state_deg!r}: "
                "must hold 6 values (α, β, μ in deg; p, q, r in deg/s)"
            )
        for v in x0:
            check_finite("Scenario.initial_state_deg", v)
        if abs(x0[1]) >= 90.0:
            raise ValueError(
                f"Scenario.initial_state_deg: β0={x0[1]!r}°: |β0| must be < 90° "
                "(G_s is singular at |β| = 90°)"
            )
        object.__setattr__(self, "initial_state_deg", x0)
        check_choice("Scenario.vehicle_model", self.vehicle_model, vehicle_names())
        model = self.model
        if self.command is None:
            object.__setattr__(
                self,
                "command",
                PAPER_COMMAND if model.command is None else Sinusoids(*model.command),
            )
        for name in ("command", "slow_disturbance", "fast_disturbance"):
            value = getattr(self, name)
            if not isinstance(value, Sinusoids) or len(value.offset) != 3:
                raise ValueError(f"Scenario.{name}={value!r}: must be a 3-channel Sinusoids")
        defaults = {f.name: f.default for f in fields(self)}
        for name in VEHICLE_FIELDS:
            if name not in model.scenario_fields and getattr(self, name) != defaults[name]:
                readers = [n for n in vehicle_names() if name in vehicle_model(n).scenario_fields]
                raise ValueError(
                    f"Scenario.{name}={getattr(self, name)!r}: only for "
                    f"vehicle_model={' or '.join(map(repr, readers))} (the "
                    f"{self.vehicle_model!r} model does not read it)"
                )
        model.check_scenario(self)
        self._check_vehicle()
        check_nonnegative("Scenario.disturbance_scale", self.disturbance_scale)
        check_positive("Scenario.T", self.T)
        check_positive("Scenario.dt", self.dt)
        if self.dt > self.T:
            raise ValueError(f"Scenario.dt={self.dt!r}: must be <= T={self.T!r}")
        if self.method not in METHODS:
            raise ValueError(f"Scenario.method={self.method!r}: must be one of {METHODS}")

    def _check_vehicle(self):
        """Build the vehicle (it validates its numbers); its refusals are named by the
        Scenario field that set the value (``Scenario.design_altitude_km=100.0: ...``, by the
        model's :attr:`~nsvctl.vehicles.protocol.VehicleModel.field_names`)."""
        try:
            self.vehicle
        except InvalidValue as exc:
            field, scale = self.model.field_names.get(exc.name, (None, 1.0))
            if field is None:
                raise
            value = exc.value / scale if isinstance(exc.value, float) else exc.value
            raise InvalidValue(f"Scenario.{field}", value, exc.rule) from None

    @property
    def model(self):
        """The vehicle model (:class:`~nsvctl.vehicles.protocol.VehicleModel`) named by
        :attr:`vehicle_model`."""
        return vehicle_model(self.vehicle_model)

    @property
    def vehicle(self):
        """The simulated ("true") vehicle (a :class:`nsvctl.Vehicle`, a
        :class:`nsvctl.WingedCone`, ...): :meth:`VehicleModel.vehicle
        <nsvctl.vehicles.protocol.VehicleModel.vehicle>` of this scenario."""
        return self.model.vehicle(self)

    @property
    def actuators(self):
        """The winged cone's :class:`~nsvctl.SurfaceActuators`: the defaults with the
        ``servo_*`` fields given (:meth:`~nsvctl.vehicles.winged_cone.WingedConeModel.actuators`)."""
        return WingedConeModel.actuators(self)

    @property
    def timepts(self):
        """The fixed-step time grid 0, dt, ..., T."""
        return time_grid(self.T, self.dt)

    @property
    def initial_state(self):
        """Plant initial state in SI (rad, rad/s; then V, h, γ in m/s, m, rad when the
        winged cone's translational states are integrated)."""
        return self.vehicle.initial_state(np.radians(self.initial_state_deg))

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return Scenario(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})


def winged_cone_scenario(**changes):
    """The §5 case flown by the winged cone: ``Scenario(vehicle_model="winged-cone")``
    (command :data:`WINGED_CONE_COMMAND`; the paper's initial state, uncertainty and
    disturbances), with ``changes`` as in :meth:`Scenario.replace`.

    Parameters
    ----------
    **changes
        Fields of :class:`Scenario` to change (``dt``, ``T``, ``vehicle``, ...).

    Returns
    -------
    Scenario
    """
    return Scenario(**{"vehicle_model": "winged-cone", **changes})


def scenario_inputs(scenario, timepts=None):
    """Input array of :func:`nsvctl.nsv_cascade` (12, len(t)) in SI units.

    Rows: α_d, β_d, μ_d (rad); their rates (rad/s); d_s (rad/s); d_f (N·m).
    For running a loop with external inputs; :func:`scenario_loop` makes the
    same signals with source blocks inside the loop.

    Parameters
    ----------
    scenario : Scenario
    timepts : array_like, optional
        Times (s); default: the scenario's grid.

    Returns
    -------
    ndarray (12, len(timepts))
    """
    t = scenario.timepts if timepts is None else np.asarray(timepts, dtype=float)
    cmd, dcmd = scenario.command.evaluate(t)
    d_s, _ = scenario.slow_disturbance.evaluate(t, scenario.disturbance_scale)
    d_f, _ = scenario.fast_disturbance.evaluate(t, scenario.disturbance_scale)
    return np.vstack([np.radians(cmd), np.radians(dcmd), np.radians(d_s), d_f])


COMMON_OUTPUTS = (
    STATE_NAMES
    + MOMENT_NAMES
    + tuple(f"v_M[{i}]" for i in range(3))
    + tuple(CASCADE_INPUTS)
    + DISTURBANCE_NAMES
)
"""The outputs every controller's scenario loop has (:func:`scenario_loop` of the TSM cascade
or of an LQR baseline), in one order: the plant state, the applied and the commanded
moments, the commands and their rates, the disturbances and the true D. Recording these
(``signals=COMMON_OUTPUTS``) gives responses that python-control's overlay tools
(``combine_time_responses``) take together."""


def scenario_sources(scenario):
    """The compiled source blocks of a scenario's commands and disturbances (SI).

    ``commands`` (α_d, β_d, μ_d in rad and their rates), ``slow_disturbance``
    (d_s of (40) in rad/s) and ``fast_disturbance`` (d_f of (41) in N·m): the
    signals of :func:`scenario_inputs`, their sinusoids as parameters
    (``"commands.amplitude"``, ...; ``scale`` carries the unit and the
    disturbance scale).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    list of CompiledSystem
        The blocks ``commands``, ``slow_disturbance`` and ``fast_disturbance``.
    """
    rad = np.radians(1.0)
    off, amp, freq, phase = scenario.command.arrays()
    blocks = [
        sinusoid_source(
            off,
            amp,
            freq,
            phase,
            scale=rad,
            outputs=list(COMMAND_NAMES),
            rates=list(COMMAND_RATE_NAMES),
            name="commands",
        )
    ]
    for name, signal, names, unit in (
        ("slow_disturbance", scenario.slow_disturbance, SLOW_DISTURBANCE_NAMES, rad),
        ("fast_disturbance", scenario.fast_disturbance, FAST_DISTURBANCE_NAMES, 1.0),
    ):
        off, amp, freq, phase = signal.arrays()
        blocks.append(
            sinusoid_source(
                off,
                amp,
                freq,
                phase,
                scale=unit * scenario.disturbance_scale,
                outputs=list(names),
                name=name,
            )
        )
    return blocks


def scenario_blocks(scenario, surfaces=False):
    """:func:`scenario_sources` and the monitor of the true compound disturbance of the
    scenario's vehicle (its :meth:`~nsvctl.vehicles.protocol.FlownVehicle.disturbance_monitor`;
    ``surfaces``: the loop flies the vehicle's surfaces): what :func:`scenario_loop` adds to
    a loop.

    Parameters
    ----------
    scenario : Scenario
    surfaces : bool
        Whether the loop flies the vehicle's surfaces (the monitor then takes the
        moments of the surfaces).

    Returns
    -------
    list of CompiledSystem
        The sources, then the monitor.
    """
    monitor = scenario.vehicle.disturbance_monitor("surfaces" if surfaces else "moments")
    return scenario_sources(scenario) + [monitor]


def scenario_loop(loop, scenario, name=None, flat=True):
    """A loop with the 12 inputs of :func:`nsvctl.nsv_cascade`, closed by a scenario.

    The commands and disturbances come from :func:`scenario_sources`; the true
    compound disturbance D (what the observers estimate) from a
    :func:`~nsvctl.vehicles.nsv.disturbance_monitor`.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        :func:`nsvctl.nsv_cascade`, an LQR loop, or any loop with those inputs
        and the plant's signals among its outputs.
    scenario : Scenario
    name : str, optional
        Default ``"<loop name>_scenario"``.
    flat : bool
        Join the scenario's blocks with the blocks of ``loop`` in one
        interconnection (right for loops wired by signal name, as nsvctl's
        are; python-control evaluates a flat loop several times faster), or
        (False) nest ``loop`` as it is.

    Returns
    -------
    control.InterconnectedSystem
        No inputs; outputs those of ``loop``, then the commands and their
        rates, d_s, d_f and ``D_s[i]``, ``D_f[i]``.  States: ``loop``'s
        (with ``flat=False`` prefixed by its name); the sources are static.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r}: must be an nsvctl Scenario")
    inputs = list(CASCADE_INPUTS)
    if list(loop.input_labels) != inputs:
        raise ValueError(
            f"loop {loop.name!r}: inputs {list(loop.input_labels)}; a scenario drives {inputs}"
        )
    outputs = list(loop.output_labels) + inputs + list(DISTURBANCE_NAMES)
    syslist = (
        list(loop.syslist) if flat and isinstance(loop, control.InterconnectedSystem) else [loop]
    )
    plant = plant_block(loop) or loop  # the block named nsv_plant, if there is one
    vehicle = scenario.vehicle
    expected = list(vehicle.plant().output_labels)
    if list(plant.output_labels) != expected:
        raise ValueError(
            f"loop {loop.name!r} flies a plant with outputs "
            f"{list(plant.output_labels)}, the scenario's "
            f"{scenario.vehicle_model!r} vehicle has {expected}: build the loop "
            "with scenario.vehicle"
        )
    monitor = vehicle.disturbance_monitor(vehicle.actuation_of(plant))
    return hold_unconnected(
        control.interconnect(
            syslist + scenario_sources(scenario) + [monitor],
            inplist=[],
            outlist=outputs,
            outputs=outputs,
            name=name or f"{loop.name}_scenario",
            check_unused=False,
        )
    )


def true_disturbance(response, vehicle):
    """The compound disturbances D_s, D_f of (1)-(2) along a cascade response.

    D = ẋ(true vehicle) - F(x; nominal) - G(x; nominal) u, i.e. what the
    observers (28)-(30) and (34)-(36) estimate (the kernel of
    :func:`~nsvctl.vehicles.nsv.disturbance_monitor`).  Runs of a
    :func:`scenario_loop` carry D already (``D_s[i]``, ``D_f[i]``).

    Parameters
    ----------
    response : control.TimeResponseData
        A cascade run with the states, the moments and the disturbances d_s, d_f.
    vehicle : Vehicle or WingedCone
        The simulated ("true") vehicle of the run.

    Returns
    -------
    D_s, D_f : ndarray
        Arrays (3, len(t)).
    """
    x = signals(response, *("alpha", "beta", "mu", "p", "q", "r"))
    moments = signals(response, *("l_ctrl", "m_ctrl", "n_ctrl"))
    d_s = signals(response, *SLOW_DISTURBANCE_NAMES)
    d_f = signals(response, *FAST_DISTURBANCE_NAMES)
    rows = [np.ascontiguousarray(a.T) for a in (x, moments, d_s, d_f)]
    D = _compound_disturbance_series(*rows, vehicle.constants(), vehicle.nominal.constants())
    return D[:3], D[3:]


@njit(**COMPILE)
def _compound_disturbance_series(x, moments, d_s, d_f, true_c, nom_c):
    D, work = np.empty((x.shape[0], 6)), np.empty(DISTURBANCE_WORK)
    for k in range(x.shape[0]):
        compound_disturbance(x[k], moments[k], d_s[k], d_f[k], true_c, nom_c, D[k], work)
    return D.T


def tracking_metrics(response, moment_limits, t_skip=5.0):
    """Tracking and control-effort metrics of any attitude response.

    Works on every response whose signals include ``alpha, beta, mu``, the
    commands ``alpha_d, beta_d, mu_d``, the applied moments ``l_ctrl, m_ctrl,
    n_ctrl`` and the unsaturated commands ``v_M[0..2]`` (TSM cascade or a
    baseline controller).  Definitions: :mod:`nsvctl.studies.metrics`.

    Parameters
    ----------
    response : control.TimeResponseData
    moment_limits : SaturationLimits
        Moment saturation levels (N·m).
    t_skip : float
        Tracking metrics use t >= t_skip (s).

    Returns
    -------
    dict
        :data:`nsvctl.studies.metrics.TRACKING_KEYS`.
    """
    return response_metrics(response, moment_limits, t_skip, observer=False)


def disturbance_signals(response, vehicle):
    """The true D_s, D_f (6, len(t)) of a cascade run: the response's own ``D_s[i]``,
    ``D_f[i]`` (a :func:`scenario_loop` run computes them as it runs), else
    :func:`true_disturbance` of its signals.

    Parameters
    ----------
    response : control.TimeResponseData
        A cascade run.
    vehicle : Vehicle or WingedCone
        The simulated vehicle (used when the response does not carry D).

    Returns
    -------
    ndarray (6, len(t))
        D_s then D_f.
    """
    try:
        return signals(response, *DISTURBANCE_NAMES)
    except ValueError:
        return np.vstack(true_disturbance(response, vehicle))


def cascade_metrics(response, scenario, options=None, t_skip=5.0):
    """All metrics of the paper study (:data:`nsvctl.studies.metrics.KEYS`): tracking, effort and
    the observers' estimation error against the true D (:func:`disturbance_signals`).

    Parameters
    ----------
    response : control.TimeResponseData
        A run of the scenario's cascade.
    scenario : Scenario
    options : CascadeOptions, optional
        Its moment limits are those of the saturation fractions (default: the defaults).
    t_skip : float
        Time (s) before which the tracking errors are not counted.

    Returns
    -------
    dict of str to float
        :data:`nsvctl.studies.metrics.KEYS` to values (``finite`` a bool).
    """
    options = CascadeOptions() if options is None else options
    extra = dict(zip(DISTURBANCE_NAMES, disturbance_signals(response, scenario.vehicle)))
    return response_metrics(response, options.moment_limits, t_skip, observer=True, extra=extra)
