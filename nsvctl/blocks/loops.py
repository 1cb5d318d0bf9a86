"""Closed loops: the generic MIMO TSM loop of §3 and the NSV attitude cascade of §4.

Both are built from the same blocks (:mod:`nsvctl.blocks.paper`) by
:func:`tsm_controller_blocks`, joined by signal name with `control.interconnect`.
"""

import numpy as np
import control

from . import paper
from .paper import signal_names, DEFAULT_PHI
from .params import (LoopGains, CascadeOptions, SaturationLimits, DELTA_READINGS, LAWS,
                     cascade_gains)
from ..vehicles.effectors import plant_side
from ..vehicles.nsv import (Vehicle, controller_model, STATE_NAMES, MOMENT_NAMES,
                    SLOW_DISTURBANCE_NAMES, FAST_DISTURBANCE_NAMES)
from ..vehicles.winged_cone import WingedCone, SURFACE_COMMAND_NAMES
from ..validate import check_choice, check_nonnegative
from ..engine.simulate import hold_unconnected
from ..engine.signals import initial_state

__all__ = ["tsm_controller_blocks", "tsm_loop", "nsv_cascade", "cascade_blocks", "initial_state",
           "CASCADE_INPUTS", "CASCADE_OUTPUTS", "vehicle_outputs", "plant_block",
           "plant_state_values",
           "COMMAND_NAMES", "COMMAND_RATE_NAMES", "ATTITUDE", "RATES"]

ATTITUDE = list(STATE_NAMES[:3])
"""The slow loop's states: the attitude angles alpha, beta, mu."""
RATES = list(STATE_NAMES[3:])
"""The fast loop's states: the angular rates p, q, r."""
COMMAND_NAMES = ["alpha_d", "beta_d", "mu_d"]
"""The attitude commands, inputs of a cascade."""
COMMAND_RATE_NAMES = ["dalpha_d", "dbeta_d", "dmu_d"]
"""The time derivatives of the attitude commands, inputs of a cascade."""


def tsm_controller_blocks(n, F, G, gains, limits, *, phi=DEFAULT_PHI, tau_d=0.0,
                          delta="saturation", delta_parameter=False, law="tsm", x="x", u="u",
                          v="v", yd="yd", dyd="dyd", tag=""):
    """The controller of one TSM loop: TSMDO (9)-(11), D̂ filter, auxiliary system (16), law (21)
    (or its super-twisting variant).

    Parameters
    ----------
    n : int
        Loop order.
    F, G : callable
        The controller's (nominal) model ``F(x)``, ``G(x)`` (or their in-place
        forms, see :mod:`nsvctl.blocks.paper`).
    gains : LoopGains
        Observer, auxiliary-system and law gains.
    limits : SaturationLimits
        Saturation levels on v (used by the ``"saturation"`` Δ reading).
    phi, tau_d, delta
        Boundary layer of every sign(), D̂ filter time constant (0 = off), and
        the Δ reading (``"saturation"``: sat(v) - v; ``"measured"``: u - v).
    delta_parameter : bool
        The reading as a parameter of the auxiliary system (one compiled loop
        for both; it then reads ``u`` too), see :func:`nsvctl.blocks.paper.auxiliary_system`.
    law : {"tsm", "super_twisting"}
        The law block: :func:`nsvctl.blocks.paper.tsm_law` (21), named ``tsm_law{tag}``, or
        :func:`nsvctl.blocks.paper.super_twisting_law`, named ``super_twisting_law{tag}``
        (state ``w{tag}``).
    x, u, v, yd, dyd : str or list of str
        Signals the controller reads (state x, applied input u, reference and
        its rate) and the command v it writes.
    tag : str
        Suffix of the internal signal and block names (``z{tag}``,
        ``Dhat{tag}``, ``Dhat_raw{tag}``, ``xi{tag}``, ``s{tag}``), so that two
        loops can live in one interconnection.

    Returns
    -------
    list of nsvctl.engine.system.CompiledSystem
    """
    if not isinstance(gains, LoopGains):
        raise ValueError(f"gains={gains!r}: must be a LoopGains")
    check_nonnegative("tau_d", tau_d)
    check_choice("law", law, LAWS)
    law_signals = dict(inputs={"x": x, "z": f"z{tag}", "Dhat": f"Dhat{tag}", "xi": f"xi{tag}",
                               "damping": f"damping{tag}", "yd": yd, "dyd": dyd},
                       outputs={"v": v, "s": f"s{tag}"})
    if law == "tsm":
        law_block = paper.tsm_law(n, F, G, gains.law, name=f"tsm_law{tag}", **law_signals)
    else:
        law_block = paper.super_twisting_law(n, F, G, gains.law, phi=phi, states=f"w{tag}",
                                             name=f"super_twisting_law{tag}", **law_signals)
    return [
        paper.tsm_observer(n, F, G, gains.observer, phi=phi, inputs={"x": x, "u": u},
                           outputs={"Dhat": f"Dhat_raw{tag}", "z": f"z{tag}"},
                           name=f"tsm_observer{tag}"),
        paper.first_order_filter(n, tau_d, inputs=f"Dhat_raw{tag}", outputs=f"Dhat{tag}",
                                 name=f"dhat_filter{tag}"),
        paper.auxiliary_system(n, G, gains.auxiliary, phi=phi, delta=delta, limits=limits,
                               delta_parameter=delta_parameter,
                               inputs={"x": x, "v": v, **({"u": u} if delta == "measured"
                                                          or delta_parameter else {})},
                               outputs={"xi": f"xi{tag}", "damping": f"damping{tag}"},
                               name=f"auxiliary_system{tag}"),
        law_block,
    ]


def _loop_signals(n, tag, x_name):
    names = signal_names(x_name, n)
    for base in ("z", "Dhat", "Dhat_raw", "xi", "s"):
        names += signal_names(f"{base}{tag}", n)
    return names


def tsm_loop(n, F, G, gains, limits, *, plant_F=None, plant_G=None, phi=DEFAULT_PHI, tau_d=0.0,
             delta="saturation", law="tsm", name="tsm_loop"):
    """The closed loop of §3 for ẋ = F(x) + G(x) u + D with input saturation (7).

    Plant (6) → TSMDO (9)-(11) → [D̂ filter] → TSM law (21) with the auxiliary
    system (16) → saturation (7) → plant.  With numba-compiled F and G it runs
    compiled (:func:`nsvctl.simulate`); with plain Python ones on the
    python-control path.

    Parameters
    ----------
    n : int
        Order.
    F, G : callable
        The known model, ``F(x) -> (n,)`` and ``G(x) -> (n, n)`` (G invertible),
        or their in-place forms ``F(x, out)``, ``G(x, out)``.
    gains : LoopGains
        Gains of observer, auxiliary system and law.
    limits : SaturationLimits
        Input saturation levels (lower < 0 < upper).
    plant_F, plant_G : callable, optional
        The true drift and gain of the simulated plant (default: F and G).
        D = plant_F - F + (plant_G - G) u + d is what the observer estimates.
    phi : float
        Boundary layer of every sign() (0 = exact sign).
    tau_d : float
        Time constant of the D̂ low-pass filter (0 = off, the default).
    delta : {"saturation", "measured"}
        Δu reading of the auxiliary system; in this loop the applied u is
        sat(v), so both readings give the same Δu.
    law : {"tsm", "super_twisting"}
        The law (21) or its super-twisting variant (:func:`tsm_controller_blocks`).
    name : str
        System name.

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``yd[i]``, ``dyd[i]`` (reference and its rate) and ``d[i]``
        (additive disturbance); outputs ``x, z, Dhat, Dhat_raw, xi, s, u, v``
        (each ``[0..n-1]``).  Start it with :func:`initial_state`.

    Examples
    --------
    >>> import numpy as np, nsvctl
    >>> F = lambda x: np.array([-x[0] + x[1] ** 2, -x[1]])
    >>> G = lambda x: np.eye(2)
    >>> loop = nsvctl.tsm_loop(2, F, G, nsvctl.LoopGains(),
    ...                        nsvctl.SaturationLimits(5.0, -5.0))
    >>> loop.ninputs, loop.nstates
    (6, 6)
    """
    if delta not in DELTA_READINGS:
        raise ValueError(f"delta={delta!r}: must be one of {DELTA_READINGS}")
    if not isinstance(limits, SaturationLimits):
        raise ValueError(f"limits={limits!r}: must be a SaturationLimits")
    plant = paper.affine_plant(n, F if plant_F is None else plant_F,
                               G if plant_G is None else plant_G, name="plant")
    syslist = [plant, paper.saturation(n, limits, inputs="v", outputs="u")]
    syslist += tsm_controller_blocks(n, F, G, gains, limits, phi=phi, tau_d=tau_d, delta=delta,
                                     law=law)
    inputs = signal_names("yd", n) + signal_names("dyd", n) + signal_names("d", n)
    outputs = _loop_signals(n, "", "x") + signal_names("u", n) + signal_names("v", n)
    return hold_unconnected(control.interconnect(
        syslist, inplist=inputs, outlist=outputs, inputs=inputs, outputs=outputs, name=name,
        check_unused=False))


def cascade_blocks(gains="tuned", options=None, vehicle=None):
    """The blocks of the §4 cascade (see :func:`nsv_cascade`), not yet connected.

    Their parameters carry the gains, options and vehicle; a batch of cases
    reads each case's parameter vector from them (:mod:`nsvctl.engine.batch`).

    Parameters
    ----------
    gains : str or CascadeGains
        ``"tuned"`` (default) or ``"paper"``.
    options : CascadeOptions, optional
    vehicle : Vehicle or WingedCone, optional
        The simulated vehicle (default: the §5 NSV).

    Returns
    -------
    list of control.InputOutputSystem
    """
    gains = cascade_gains(gains)
    options = CascadeOptions() if options is None else options
    if not isinstance(options, CascadeOptions):
        raise ValueError(f"options={options!r}: must be a CascadeOptions")
    gains.check_law(options)
    vehicle = Vehicle() if vehicle is None else vehicle
    if not isinstance(vehicle, (Vehicle, WingedCone)):
        raise ValueError(f"vehicle={vehicle!r}: must be a Vehicle or a WingedCone")
    F_s, G_s, F_f, G_f = controller_model(vehicle.design_model())
    common = dict(phi=options.phi, tau_d=options.tau_d, law=options.law)
    rate_limits, moment_limits = options.rate_limits, options.moment_limits
    syslist, fast_delta = plant_side(vehicle, options, command="v_M")
    syslist += tsm_controller_blocks(
        3, F_s, G_s, gains.slow, rate_limits, delta=options.delta, delta_parameter=True,
        x=ATTITUDE, u=RATES,
        v="v_omega", yd=COMMAND_NAMES, dyd=COMMAND_RATE_NAMES, tag="_s", **common)
    syslist += [
        paper.saturation(3, rate_limits, inputs="v_omega", outputs="omega_c",
                         name="rate_saturation"),
        paper.first_order_filter(3, options.tau_c, rate=True, inputs="omega_c",
                                 outputs={"y": "omega_d", "dy": "domega_d"},
                                 name="command_filter"),
    ]
    syslist += tsm_controller_blocks(
        3, F_f, G_f, gains.fast, moment_limits, delta=fast_delta, x=RATES,
        u=list(MOMENT_NAMES), v="v_M", yd="omega_d", dyd="domega_d", tag="_f", **common)
    return syslist


CASCADE_INPUTS = (COMMAND_NAMES + COMMAND_RATE_NAMES + list(SLOW_DISTURBANCE_NAMES)
                  + list(FAST_DISTURBANCE_NAMES))
"""Inputs of :func:`nsv_cascade` (and of every loop a scenario drives)."""
CASCADE_OUTPUTS = (list(STATE_NAMES) + list(MOMENT_NAMES)
                   + [s for base in ("v_omega", "omega_c", "omega_d", "domega_d", "v_M")
                      for s in signal_names(base, 3)]
                   + [s for tag in ("_s", "_f") for base in ("z", "Dhat", "Dhat_raw", "xi", "s")
                      for s in signal_names(f"{base}{tag}", 3)])
"""Outputs of :func:`nsv_cascade`."""


def nsv_cascade(gains="tuned", options=None, vehicle=None, name="nsv_cascade"):
    """The two-loop NSV attitude controller of §4 around the plant (1)-(2).

    attitude loop (28)-(33) → rate saturation → command filter → rate loop
    (34)-(39) → moment saturation → plant.  The controller uses the nominal
    vehicle; the plant is ``vehicle`` (its ε_F, ε_M, inertia scale).  Every
    block is compiled: the loop runs as one compiled right-hand side.

    Parameters
    ----------
    gains : str or CascadeGains
        ``"tuned"`` (default), ``"paper"``, or a :class:`CascadeGains`.
    options : CascadeOptions, optional
        Switching, filters, Δ reading, saturation levels.
    vehicle : Vehicle or WingedCone, optional
        Simulated vehicle (default nominal ``Vehicle()``).  The controller's
        model is ``vehicle.design_model()``.
    name : str
        System name.

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``alpha_d, beta_d, mu_d`` (rad), ``dalpha_d, dbeta_d, dmu_d``
        (rad/s), ``d_s[0..2]`` (rad/s), ``d_f[0..2]`` (N·m).  Outputs the plant
        state ``alpha .. r``, the moments ``l_ctrl, m_ctrl, n_ctrl``, the
        commands ``v_omega[i]``, ``omega_c[i]`` (rate-saturated), ``omega_d[i]``,
        ``domega_d[i]``, ``v_M[i]``, and per loop (tag ``_s``, ``_f``)
        ``z, Dhat, Dhat_raw, xi, s``; then :func:`vehicle_outputs`.  Blocks (:func:`cascade_blocks`)
        ``nsv_plant``, ``tsm_observer_s``, ``dhat_filter_s``,
        ``auxiliary_system_s``, ``tsm_law_s`` (``super_twisting_law_s`` with
        ``options.law="super_twisting"``), ``rate_saturation``,
        ``command_filter``, the same with ``_f``, and ``moment_saturation``.
    """
    syslist = cascade_blocks(gains, options, vehicle)
    outputs = CASCADE_OUTPUTS + vehicle_outputs(syslist)
    return hold_unconnected(control.interconnect(
        syslist, inplist=CASCADE_INPUTS, outlist=outputs, inputs=CASCADE_INPUTS,
        outputs=outputs, name=name, check_unused=False))


def vehicle_outputs(syslist):
    """The signals a loop shows beyond :data:`CASCADE_OUTPUTS`, by the blocks it has: a
    winged-cone plant's translational states, Mach and q̄; the surfaces' commands,
    positions and rates when the loop flies them.

    Parameters
    ----------
    syslist : list of control.InputOutputSystem
        The blocks of the loop.

    Returns
    -------
    list of str
    """
    names = {block.name: block for block in syslist}
    extra = []
    plant = names.get("nsv_plant")
    if plant is not None:
        extra += [s for s in plant.output_labels if s not in STATE_NAMES]
    if "surface_actuators" in names:
        extra += list(SURFACE_COMMAND_NAMES) + list(names["surface_actuators"].output_labels)
    return extra


def plant_block(loop):
    """The block named ``nsv_plant`` in ``loop`` (nested loops searched), or None.

    Parameters
    ----------
    loop : control.InputOutputSystem

    Returns
    -------
    control.InputOutputSystem or None
    """
    if isinstance(loop, control.InterconnectedSystem):
        for sub in loop.syslist:
            found = plant_block(sub)
            if found is not None:
                return found
        return None
    return loop if loop.name == "nsv_plant" else None


def plant_state_values(loop, x0):
    """``{"nsv_plant.<state>": value}`` of the plant state vector ``x0`` (SI), for
    :func:`initial_state`: the attitude and rates, and a winged cone's V, h, γ.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        A loop with a plant block named ``nsv_plant``.
    x0 : array_like
        One value per state of the plant, in its order.

    Returns
    -------
    dict of str to float
    """
    names = list(plant_block(loop).state_labels)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (len(names),):
        raise ValueError(f"x0: {x0.size} values for the plant states {names}")
    return {f"nsv_plant.{name}": value for name, value in zip(names, x0)}
