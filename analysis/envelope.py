"""The winged cone over its envelope: trim, linear models, LQR and the §5 manoeuvre per point.

:func:`envelope_designs` trims the nominal winged cone in level flight at each
(Mach, altitude) of a grid (:func:`~nsvctl.analysis.trim.trim_grid`),
linearizes it there and designs the LQR baselines on that model: a design per
point, as a gain-scheduled autopilot would have.  :func:`fly_envelope` flies the
winged-cone scenario at every point with the TSM cascade, designed once at the
reference condition (one compiled batch: a single robust design across the
envelope), and with the LQR baselines designed at each point.
:func:`static_stability` tabulates the static derivatives C_mα and C_nβ about the
c.g. at each trimmed point, which say where the airframe is statically stable.
"""

from dataclasses import dataclass
import math

import numpy as np

from nsvctl import SimulationDiverged
from nsvctl.engine.progress import progress_bar
from nsvctl.studies.scenario import Scenario, winged_cone_scenario
from nsvctl.vehicles.winged_cone import DEFAULT_MACH, WINGED_CONE_MODEL

from .linear import LinearModel, controllability, linearize_trim
from .lqr import BASELINES, design_lqr
from .trim import resolve, trim_grid

__all__ = [
    "GRID_MACHS",
    "GRID_ALTITUDES_KM",
    "STABILITY_MACHS",
    "STABILITY_ALTITUDES_KM",
    "EnvelopeDesign",
    "envelope_designs",
    "fly_envelope",
    "static_stability",
]

GRID_MACHS = (6.0, 8.0, 10.0, 12.0, 15.0)
"""The default grid: Mach 6-15, 25-35 km."""
GRID_ALTITUDES_KM = (25.0, 30.0, 35.0)
"""The altitudes (km) of the default grid."""
#: The static-stability grid: the default grid refined over the tuning envelope
#: (Mach 7-10, 28-33 km, ``examples/tune_wc_*.toml``).
STABILITY_MACHS = (6.0, 7.0, 8.0, 8.29, 9.0, 10.0, 12.0, 15.0)
STABILITY_ALTITUDES_KM = (25.0, 28.0, 30.0, 33.0, 35.0)
"""The altitudes (km) of the static-stability grid."""


@dataclass(frozen=True)
class EnvelopeDesign:
    """The trim, linear model and LQR designs at one grid point.

    Attributes
    ----------
    mach, altitude_km : float
    model : nsvctl.analysis.linear.LinearModel
    designs : dict of str to nsvctl.analysis.lqr.LQRDesign
        Per baseline of :data:`nsvctl.analysis.lqr.BASELINES`.
    """

    mach: float
    altitude_km: float
    model: LinearModel
    designs: dict

    def row(self):
        """The point as a table row: flight condition, trim, open- and closed-loop poles."""
        point = self.model.point
        summary = point.summary()
        out = {
            "mach": self.mach,
            "altitude_km": self.altitude_km,
            "qbar_kPa": point.vehicle.dynamic_pressure / 1e3,
            "alpha_deg": summary["alpha_deg"],
            "elevon_deg": summary["delta_RE_deg"],
            "pitch_moment_MNm": point.moments[1] / 1e6,
            "residual": point.residual,
            "open_loop_max_real": float(np.max(self.model.eigenvalues.real)),
        }
        for name, design in self.designs.items():
            out[f"{name}_slowest_real"] = float(np.max(design.closed_loop_eigenvalues.real))
            out[f"{name}_fastest_abs"] = float(np.max(np.abs(design.closed_loop_eigenvalues)))
        return out


def envelope_designs(
    machs=GRID_MACHS, altitudes_km=GRID_ALTITUDES_KM, *, vehicle=None, options=None
):
    """Trim, linearize and design the LQR baselines at every grid point.

    Parameters
    ----------
    machs, altitudes_km : sequence of float
    vehicle : nsvctl.WingedCone, optional
        Everything but the flight condition (default ``WingedCone()``).
    options : nsvctl.CascadeOptions, optional
        Default the winged cone's (:attr:`~nsvctl.vehicles.winged_cone.WingedConeModel.options`).

    Returns
    -------
    list of EnvelopeDesign
    """
    options = WINGED_CONE_MODEL.options if options is None else options
    grid = trim_grid(
        machs, altitudes_km, vehicle=vehicle, actuation=options.actuation, options=options
    )
    out = []
    for (mach, altitude), point in grid.items():
        system = linearize_trim(point, options=options)
        model = LinearModel(
            point, system, np.linalg.eigvals(system.A), controllability(system, options)
        )
        designs = {
            name: design_lqr(b.weights, model=model, options=options)
            for name, b in BASELINES.items()
        }
        out.append(EnvelopeDesign(mach, altitude, model, designs))
    return out


def fly_envelope(
    machs=GRID_MACHS,
    altitudes_km=GRID_ALTITUDES_KM,
    *,
    scenario=None,
    options=None,
    controllers=("tsm",) + tuple(BASELINES),
    t_skip=5.0,
    progress=False,
):
    """Fly a winged-cone scenario at every grid point with TSM and the LQR baselines.

    The TSM cascade is designed once, at the reference condition (Mach 8.29,
    30 km: its model is the light model fitted there), and flies every point
    (one compiled loop, the point's vehicle in its parameters); each LQR
    baseline is designed at the point it flies
    (:func:`nsvctl.analysis.lqr.winged_cone_model`).  The moment command limits
    scale with the dynamic pressure (the surfaces' authority does): ``options``'
    levels hold at the reference condition.

    Parameters
    ----------
    machs, altitudes_km : sequence of float
    scenario : nsvctl.studies.scenario.Scenario, optional
        A winged-cone scenario (default :func:`nsvctl.studies.scenario.winged_cone_scenario`);
        its flight condition is replaced by each grid point.
    options : nsvctl.CascadeOptions, optional
        Default the winged cone's; its moment limits are those of the reference
        condition.
    controllers : sequence of str
        ``"tsm"`` and keys of :data:`nsvctl.analysis.lqr.BASELINES`.
    t_skip : float
    progress : bool

    Returns
    -------
    list of dict
        Per point and controller: ``mach``, ``altitude_km``, ``controller`` and
        the metrics of :func:`nsvctl.analysis.compare.run_metrics`, or
        ``finite = False`` and ``t_diverged``.
    """
    from .compare import run_metrics, simulate_controller

    scenario = (
        winged_cone_scenario() if scenario is None else resolve("scenario", scenario, Scenario)
    )
    if not {"mach", "altitude_km"} <= set(scenario.model.scenario_fields):
        raise ValueError(
            f"scenario: vehicle_model={scenario.vehicle_model!r} has no flight "
            "condition to move over an envelope (Scenario.mach, altitude_km): "
            "fly the winged cone (vehicle_model='winged-cone')"
        )
    options = scenario.model.options if options is None else options
    points = [(float(m), float(h)) for m in machs for h in altitudes_km]
    rows = []
    bar = progress_bar(len(points) * len(controllers), progress, "envelope", "run")
    reference = scenario.replace(mach=None, altitude_km=None).vehicle.dynamic_pressure
    for mach, altitude in points:
        for name in controllers:
            design = (
                dict(design_mach=DEFAULT_MACH, design_altitude_km=30.0) if name == "tsm" else {}
            )
            case = scenario.replace(mach=mach, altitude_km=altitude, **design)
            scale = case.vehicle.dynamic_pressure / reference
            point_options = options.replace(
                moment_upper=tuple(scale * v for v in options.moment_upper),
                moment_lower=tuple(scale * v for v in options.moment_lower),
            )
            row = {"mach": mach, "altitude_km": altitude, "controller": name}
            try:
                response = simulate_controller(name, case, point_options)
            except SimulationDiverged as exc:
                rows.append({**row, "finite": False, "t_diverged": exc.t})
            else:
                rows.append(
                    {
                        **row,
                        "t_diverged": float("nan"),
                        **run_metrics(
                            response,
                            point_options.moment_limits,
                            t_skip=t_skip,
                            actuators=case.vehicle.actuators,
                        ),
                    }
                )
            bar.update(1)
    bar.close()
    return rows


def static_stability(
    cg_afts=(0.0, 2.0),
    machs=STABILITY_MACHS,
    altitudes_km=STABILITY_ALTITUDES_KM,
    *,
    vehicle=None,
    step_deg=0.05,
):
    """The static derivatives C_mα and C_nβ about the c.g. at each level-flight trim.

    At each (c.g. offset, Mach, altitude) the winged cone is trimmed with its surfaces
    (:func:`~nsvctl.analysis.trim.trim_winged_cone`) and α, then β, is moved by
    ±``step_deg`` with the surfaces and rates held: the change of the pitching moment
    about the c.g. (I_yy q̇ at zero rates, the c.g. transfer included) gives
    C_mα = ∂M/∂α / (q̄ S c̄), that of the yawing moment C_nβ = ∂N/∂β / (q̄ S b), per
    radian (central differences).  C_mα < 0 is static stability in pitch, C_nβ > 0
    directional (weathercock) stability.

    Parameters
    ----------
    cg_afts : sequence of float
        C.g. offsets behind the moment reference point (m).
    machs, altitudes_km : sequence of float
    vehicle : nsvctl.WingedCone, optional
        Everything but the flight condition and c.g. (default ``WingedCone()``).
    step_deg : float
        Half-width of the central differences (deg, > 0).

    Returns
    -------
    list of dict
        ``cg_aft``, ``mach``, ``altitude_km``, ``alpha_deg`` and ``surfaces_deg``
        (the trim), ``Cm_alpha``, ``Cn_beta`` (per rad), ``pitch_stable`` and
        ``directionally_stable`` (bool), ``trim_error`` (None; where no trim exists
        within the surfaces' limits, its message, the derivatives NaN and the flags None).
    """
    from nsvctl import WingedCone, winged_cone_plant
    from .trim import trim_winged_cone

    base = resolve("vehicle", vehicle, WingedCone)
    if not step_deg > 0:
        raise ValueError(f"step_deg={step_deg!r}: must be > 0")
    step = np.radians(step_deg)
    rows = []
    for cg_aft in cg_afts:
        for mach in machs:
            for altitude in altitudes_km:
                v = base.replace(
                    mach=float(mach), altitude=1e3 * float(altitude), cg_aft=float(cg_aft)
                )
                row = {"cg_aft": float(cg_aft), "mach": float(mach), "altitude_km": float(altitude)}
                try:
                    point = trim_winged_cone(v)
                except ValueError as exc:  # no trim within the surfaces' limits
                    rows.append(
                        {
                            **row,
                            "alpha_deg": math.nan,
                            "Cm_alpha": math.nan,
                            "Cn_beta": math.nan,
                            "pitch_stable": None,
                            "directionally_stable": None,
                            "trim_error": str(exc),
                        }
                    )
                    continue
                plant, x, u = winged_cone_plant(v), point.plant_state, point.inputs

                def slope(i, j):
                    up, down = x.copy(), x.copy()
                    up[i] += step
                    down[i] -= step
                    return (plant.dynamics(0.0, up, u)[j] - plant.dynamics(0.0, down, u)[j]) / (
                        2 * step
                    )

                qS = v.dynamic_pressure * v.S
                cm_alpha = slope(0, 4) * v.Iyy / (qS * v.cbar)
                cn_beta = slope(1, 5) * v.Izz / (qS * v.b)
                rows.append(
                    {
                        **row,
                        "alpha_deg": float(np.degrees(point.state[0])),
                        "surfaces_deg": np.degrees(point.surfaces).tolist(),
                        "Cm_alpha": float(cm_alpha),
                        "Cn_beta": float(cn_beta),
                        "pitch_stable": bool(cm_alpha < 0),
                        "directionally_stable": bool(cn_beta > 0),
                        "trim_error": None,
                    }
                )
    return rows
