"""The NSV attitude cascade of §4: the two TSM loops around a vehicle's plant.

The loops of :mod:`nsvctl.blocks.loops` around the plant a vehicle gives, joined by signal
name with `control.interconnect`.
"""

import numpy as np
import control

from ..blocks import paper
from ..blocks.paper import signal_names
from ..blocks.params import CascadeOptions, cascade_gains
from ..blocks.loops import tsm_controller_blocks
from .effectors import plant_side
from .nsv import (
    Vehicle,
    controller_model,
    STATE_NAMES,
    MOMENT_NAMES,
    SLOW_DISTURBANCE_NAMES,
    FAST_DISTURBANCE_NAMES,
)
from .protocol import FlownVehicle
from .winged_cone import SURFACE_COMMAND_NAMES
from ..engine.simulate import hold_unconnected

__all__ = [
    "nsv_cascade",
    "cascade_blocks",
    "CASCADE_INPUTS",
    "CASCADE_OUTPUTS",
    "vehicle_outputs",
    "plant_block",
    "plant_state_values",
    "COMMAND_NAMES",
    "COMMAND_RATE_NAMES",
    "ATTITUDE",
    "RATES",
]

ATTITUDE = list(STATE_NAMES[:3])
"""The slow loop's states: the attitude angles alpha, beta, mu."""
RATES = list(STATE_NAMES[3:])
"""The fast loop's states: the angular rates p, q, r."""
COMMAND_NAMES = ["alpha_d", "beta_d", "mu_d"]
"""The attitude commands, inputs of a cascade."""
COMMAND_RATE_NAMES = ["dalpha_d", "dbeta_d", "dmu_d"]
"""The time derivatives of the attitude commands, inputs of a cascade."""


def cascade_blocks(gains="tuned", options=None, vehicle=None):
    """The blocks of the §4 cascade (see :func:`nsv_cascade`), not yet connected.

    Their parameters carry the gains, options and vehicle; a batch of cases
    reads each case's parameter vector from them (:mod:`nsvctl.engine.batch`).

    Parameters
    ----------
    gains : str or CascadeGains
        ``"tuned"`` (default) or ``"paper"``.
    options : CascadeOptions, optional
    vehicle : nsvctl.vehicles.protocol.FlownVehicle, optional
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
    if not isinstance(vehicle, FlownVehicle):
        raise ValueError(
            f"vehicle={vehicle!r}: must be a Vehicle, a WingedCone or another "
            "FlownVehicle (nsvctl.vehicles.protocol)"
        )
    F_s, G_s, F_f, G_f = controller_model(vehicle.design_model())
    common = dict(phi=options.phi, tau_d=options.tau_d, law=options.law)
    rate_limits, moment_limits = options.rate_limits, options.moment_limits
    syslist, fast_delta = plant_side(vehicle, options, command="v_M")
    syslist += tsm_controller_blocks(
        3,
        F_s,
        G_s,
        gains.slow,
        rate_limits,
        delta=options.delta,
        delta_parameter=True,
        x=ATTITUDE,
        u=RATES,
        v="v_omega",
        yd=COMMAND_NAMES,
        dyd=COMMAND_RATE_NAMES,
        tag="_s",
        **common,
    )
    syslist += [
        paper.saturation(
            3, rate_limits, inputs="v_omega", outputs="omega_c", name="rate_saturation"
        ),
        paper.first_order_filter(
            3,
            options.tau_c,
            rate=True,
            inputs="omega_c",
            outputs={"y": "omega_d", "dy": "domega_d"},
            name="command_filter",
        ),
    ]
    syslist += tsm_controller_blocks(
        3,
        F_f,
        G_f,
        gains.fast,
        moment_limits,
        delta=fast_delta,
        x=RATES,
        u=list(MOMENT_NAMES),
        v="v_M",
        yd="omega_d",
        dyd="domega_d",
        tag="_f",
        **common,
    )
    return syslist


CASCADE_INPUTS = (
    COMMAND_NAMES + COMMAND_RATE_NAMES + list(SLOW_DISTURBANCE_NAMES) + list(FAST_DISTURBANCE_NAMES)
)
"""Inputs of :func:`nsv_cascade` (and of every loop a scenario drives)."""
CASCADE_OUTPUTS = (
    list(STATE_NAMES)
    + list(MOMENT_NAMES)
    + [
        s
        for base in ("v_omega", "omega_c", "omega_d", "domega_d", "v_M")
        for s in signal_names(base, 3)
    ]
    + [
        s
        for tag in ("_s", "_f")
        for base in ("z", "Dhat", "Dhat_raw", "xi", "s")
        for s in signal_names(f"{base}{tag}", 3)
    ]
)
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
    vehicle : nsvctl.vehicles.protocol.FlownVehicle, optional
        Simulated vehicle (default nominal ``Vehicle()``; a :class:`~nsvctl.WingedCone`, or
        any vehicle of the protocol).  The controller's model is ``vehicle.design_model()``.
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
    return hold_unconnected(
        control.interconnect(
            syslist,
            inplist=CASCADE_INPUTS,
            outlist=outputs,
            inputs=CASCADE_INPUTS,
            outputs=outputs,
            name=name,
            check_unused=False,
        )
    )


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
