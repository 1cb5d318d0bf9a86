"""Closed loops: the generic MIMO TSM loop of §3 and the NSV attitude cascade of §4.

Both are built from the same blocks (:mod:`nsvctl.blocks`) by
:func:`tsm_controller_blocks`, joined by signal name with `control.interconnect`.
"""

import numpy as np
import control

from . import blocks
from .blocks import signal_names
from .params import (LoopGains, CascadeOptions, SaturationLimits, DELTA_READINGS,
                     cascade_gains, _check_nonnegative)
from .plant import (Vehicle, nsv_plant, slow_drift, slow_gain, fast_drift, fast_gain,
                    STATE_NAMES, MOMENT_NAMES, SLOW_DISTURBANCE_NAMES, FAST_DISTURBANCE_NAMES)

__all__ = ["tsm_controller_blocks", "tsm_loop", "nsv_cascade", "initial_state",
           "COMMAND_NAMES", "COMMAND_RATE_NAMES", "ATTITUDE", "RATES"]

ATTITUDE = list(STATE_NAMES[:3])
RATES = list(STATE_NAMES[3:])
COMMAND_NAMES = ["alpha_d", "beta_d", "mu_d"]
COMMAND_RATE_NAMES = ["dalpha_d", "dbeta_d", "dmu_d"]


def tsm_controller_blocks(n, gains, F, G, limits, *, phi=0.0, tau_d=0.0, delta="saturation",
                          x_name="x", u_name="u", v_name="v", yd_name="yd", dyd_name="dyd",
                          tag=""):
    """The controller of one TSM loop: TSMDO (9)-(11), D̂ filter, auxiliary system (16), law (21).

    Parameters
    ----------
    n : int
        Loop order.
    gains : LoopGains
        Observer, auxiliary-system and law gains.
    F, G : callable
        The controller's (nominal) model ``F(x)``, ``G(x)``.
    limits : SaturationLimits
        Saturation levels on v (used by the ``"saturation"`` Δ reading).
    phi, tau_d, delta
        Boundary layer of every sign(), D̂ filter time constant (0 = off), and
        the Δ reading of paper note 2.
    x_name, u_name, v_name, yd_name, dyd_name : str or list of str
        Signals the controller reads (state x, applied input u, reference and
        its rate) and the command v it writes.
    tag : str
        Suffix of the internal signal and block names (``z{tag}``,
        ``Dhat{tag}``, ``Dhat_raw{tag}``, ``xi{tag}``, ``s{tag}``), so that two
        loops can live in one interconnection.

    Returns
    -------
    list of control.NonlinearIOSystem
    """
    if not isinstance(gains, LoopGains):
        raise ValueError(f"gains={gains!r}: must be a LoopGains")
    _check_nonnegative("tau_d", tau_d)
    common = dict(phi=phi)
    return [
        blocks.tsm_observer(n, gains.observer, F, G, x_name=x_name, u_name=u_name,
                            z_name=f"z{tag}", dhat_name=f"Dhat_raw{tag}",
                            name=f"tsm_observer{tag}", **common),
        blocks.first_order_filter(n, tau_d, input_name=f"Dhat_raw{tag}",
                                  output_name=f"Dhat{tag}", name=f"dhat_filter{tag}"),
        blocks.auxiliary_system(n, gains.auxiliary, G, delta=delta, limits=limits,
                                x_name=x_name, v_name=v_name, u_name=u_name,
                                xi_name=f"xi{tag}", name=f"auxiliary_system{tag}", **common),
        blocks.tsm_law(n, gains.auxiliary, gains.law, F, G, x_name=x_name, z_name=f"z{tag}",
                       dhat_name=f"Dhat{tag}", xi_name=f"xi{tag}", yd_name=yd_name,
                       dyd_name=dyd_name, v_name=v_name, s_name=f"s{tag}",
                       name=f"tsm_law{tag}", **common),
    ]


def _loop_signals(n, tag, x_name):
    names = signal_names(x_name, n)
    for base in ("z", "Dhat", "Dhat_raw", "xi", "s"):
        names += signal_names(f"{base}{tag}", n)
    return names


def tsm_loop(F, G, n, gains, limits, *, plant_F=None, plant_G=None, phi=0.0, tau_d=0.0,
             delta="saturation", name="tsm_loop"):
    """The closed loop of §3 for ẋ = F(x) + G(x) u + D with input saturation (7).

    Plant (6) → TSMDO (9)-(11) → [D̂ filter] → TSM law (21) with the auxiliary
    system (16) → saturation (7) → plant.

    Parameters
    ----------
    F, G : callable
        The known model, ``F(x) -> (n,)`` and ``G(x) -> (n, n)`` (G invertible).
    n : int
        Order.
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
        Time constant of the D̂ low-pass filter (0 = off).
    delta : {"saturation", "measured"}
        Δu reading of the auxiliary system (paper note 2); in this loop the
        applied u is sat(v), so both readings give the same Δu.
    name : str
        System name.

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``yd[i]``, ``dyd[i]`` (reference and its rate) and ``d[i]``
        (additive disturbance); outputs ``x, u, v, z, Dhat, Dhat_raw, xi, s``
        (each ``[0..n-1]``).  Start it with :func:`initial_state`.

    Examples
    --------
    >>> import numpy as np, nsvctl
    >>> F = lambda x: np.array([-x[0] + x[1] ** 2, -x[1]])
    >>> G = lambda x: np.eye(2)
    >>> loop = nsvctl.tsm_loop(F, G, 2, nsvctl.LoopGains(),
    ...                        nsvctl.SaturationLimits(5.0, -5.0), phi=0.01)
    >>> loop.ninputs, loop.nstates
    (6, 6)
    """
    if delta not in DELTA_READINGS:
        raise ValueError(f"delta={delta!r}: must be one of {DELTA_READINGS}")
    if not isinstance(limits, SaturationLimits):
        raise ValueError(f"limits={limits!r}: must be a SaturationLimits")
    plant = blocks.affine_plant(n, F if plant_F is None else plant_F,
                                G if plant_G is None else plant_G, name="plant")
    syslist = [plant, blocks.saturation(n, limits, input_name="v", output_name="u")]
    syslist += tsm_controller_blocks(n, gains, F, G, limits, phi=phi, tau_d=tau_d, delta=delta)
    inputs = signal_names("yd", n) + signal_names("dyd", n) + signal_names("d", n)
    outputs = _loop_signals(n, "", "x") + signal_names("u", n) + signal_names("v", n)
    return control.interconnect(syslist, inplist=inputs, outlist=outputs, inputs=inputs,
                                outputs=outputs, name=name, check_unused=False)


def nsv_cascade(gains="tuned", options=None, vehicle=None, name="nsv_cascade"):
    """The two-loop NSV attitude controller of §4 around the plant (1)-(2).

    attitude loop (28)-(33) → rate saturation → command filter → rate loop
    (34)-(39) → moment saturation → plant.  The controller uses the nominal
    vehicle; the plant is ``vehicle`` (its ε_F, ε_M, inertia scale).

    Parameters
    ----------
    gains : str or CascadeGains
        ``"tuned"`` (default), ``"paper"``, or a :class:`CascadeGains`.
    options : CascadeOptions, optional
        Switching, filters, Δ reading, saturation levels.
    vehicle : Vehicle, optional
        Simulated vehicle (default nominal).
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
        ``z, Dhat, Dhat_raw, xi, s``.
    """
    gains = cascade_gains(gains)
    options = CascadeOptions() if options is None else options
    if not isinstance(options, CascadeOptions):
        raise ValueError(f"options={options!r}: must be a CascadeOptions")
    vehicle = Vehicle() if vehicle is None else vehicle
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle={vehicle!r}: must be a Vehicle")
    c = vehicle.nominal.constants()
    common = dict(phi=options.phi, tau_d=options.tau_d)
    rate_limits, moment_limits = options.rate_limits, options.moment_limits
    moments = list(MOMENT_NAMES)
    syslist = [nsv_plant(vehicle, name="nsv_plant")]
    syslist += tsm_controller_blocks(
        3, gains.slow, lambda O: slow_drift(O, c), slow_gain, rate_limits,
        delta=options.delta, x_name=ATTITUDE, u_name=RATES, v_name="v_omega",
        yd_name=COMMAND_NAMES, dyd_name=COMMAND_RATE_NAMES, tag="_s", **common)
    syslist += [
        blocks.saturation(3, rate_limits, input_name="v_omega", output_name="omega_c",
                          name="rate_saturation"),
        blocks.first_order_filter(3, options.tau_c, input_name="omega_c", output_name="omega_d",
                                  rate_name="domega_d", name="command_filter"),
    ]
    G_f = fast_gain(c)
    syslist += tsm_controller_blocks(
        3, gains.fast, lambda w: fast_drift(w, c), lambda w: G_f, moment_limits,
        delta="saturation", x_name=RATES, u_name=moments, v_name="v_M",
        yd_name="omega_d", dyd_name="domega_d", tag="_f", **common)
    syslist.append(blocks.saturation(3, moment_limits, input_name="v_M", output_name=moments,
                                     name="moment_saturation"))
    inputs = (COMMAND_NAMES + COMMAND_RATE_NAMES + list(SLOW_DISTURBANCE_NAMES)
              + list(FAST_DISTURBANCE_NAMES))
    outputs = (list(STATE_NAMES) + moments
               + [s for base in ("v_omega", "omega_c", "omega_d", "domega_d", "v_M")
                  for s in signal_names(base, 3)])
    for tag in ("_s", "_f"):
        for base in ("z", "Dhat", "Dhat_raw", "xi", "s"):
            outputs += signal_names(f"{base}{tag}", 3)
    return control.interconnect(syslist, inplist=inputs, outlist=outputs, inputs=inputs,
                                outputs=outputs, name=name, check_unused=False)


def initial_state(loop, values=None, **named):
    """Initial state vector of an interconnected loop, by state name.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        A loop from :func:`tsm_loop` or :func:`nsv_cascade` (or any).
    values : dict, optional
        ``{state label or its signal name: value}``.  A signal name such as
        ``"z[0]"`` sets the state of whichever block owns it, e.g.
        ``"tsm_observer.z[0]"``.
    **named
        More values, for names that are valid Python identifiers.

    Returns
    -------
    ndarray
        Zero except where a value was given.
    """
    values = {**(values or {}), **named}
    labels = list(loop.state_labels)
    owners = []  # (block name, state name) per state of the interconnection
    for sys in getattr(loop, "syslist", [loop]):
        owners += [(sys.name, lab) for lab in sys.state_labels]
    x0 = np.zeros(len(labels))
    for key, value in values.items():
        hits = [i for i, (block, state) in enumerate(owners)
                if key in (state, f"{block}.{state}", labels[i])]
        if len(hits) != 1:
            raise ValueError(f"initial_state: {key!r} matches {len(hits)} states of {loop.name!r} "
                             f"(states: {labels})")
        x0[hits[0]] = value
    return x0
