"""The winged cone over its envelope: trim, LQR per point, and the §5 manoeuvre at every point.

Trims the nominal winged cone in level flight at Mach 6-15, 25-35 km, designs the LQR
baselines on the linear model of each point, then flies the winged-cone scenario at every
point with TSM (designed once, at Mach 8.29 / 30 km) and the LQR baselines (designed there).
Prints two Markdown tables (the ones in docs/winged_cone.md).  With ``--cg-aft X`` it prints
instead the trim table of the airframe whose c.g. is X m behind the moment reference point
against the reference-point airframe (docs/winged_cone.md, "The centre of gravity").  With
``--stability`` it prints the static derivatives C_mα and C_nβ about the c.g. over the
envelope for the reference point and each ``--cg-aft`` given (docs/winged_cone.md, "Where
the airframe is statically unstable"; about 5 s).

Run:  python examples/winged_cone_envelope.py [--T 30]
      python examples/winged_cone_envelope.py --cg-aft 4.4668
      python examples/winged_cone_envelope.py --stability --cg-aft 2.0
"""

import argparse

import numpy as np

import nsvctl
from nsvctl import WingedCone
from nsvctl.analysis.envelope import (
    GRID_ALTITUDES_KM,
    GRID_MACHS,
    STABILITY_ALTITUDES_KM,
    envelope_designs,
    fly_envelope,
    static_stability,
)
from nsvctl.analysis.linear import linearize_trim
from nsvctl.analysis.trim import trim_winged_cone
from nsvctl.studies.scenario import winged_cone_scenario


def trim_table(designs):
    lines = [
        "| Mach | h (km) | q̄ (kPa) | α (°) | δ_e (°) | trim pitch moment (MN·m) | "
        "max \\|ẋ\\| | open-loop max Re λ (1/s) | LQR slowest / fastest \\|λ\\| (1/s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for d in designs:
        r = d.row()
        lines.append(
            f"| {r['mach']:g} | {r['altitude_km']:g} | {r['qbar_kPa']:.1f} | "
            f"{r['alpha_deg']:.2f} | {r['elevon_deg']:.2f} | "
            f"{r['pitch_moment_MNm']:.3f} | {r['residual']:.1e} | "
            f"{r['open_loop_max_real']:+.3f} | {r['lqr_slowest_real']:.4f} / "
            f"{r['lqr_fastest_abs']:.1f} |"
        )
    return "\n".join(lines)


def flight_table(rows):
    lines = [
        "| Mach | h (km) | controller | RMS α/β/μ error after 5 s (°) | surface RMS (°) | "
        "at rate limit (%) | surface rate RMS (°/s) | outside fits (%) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        head = f"| {r['mach']:g} | {r['altitude_km']:g} | {r['controller']} |"
        if not r["finite"]:
            lines.append(f"{head} diverged at t = {r['t_diverged']:.2f} s | | | | |")
            continue
        errors = " / ".join(f"{r[f'{a}_rms_deg']:.3f}" for a in ("alpha", "beta", "mu"))
        lines.append(
            f"{head} {errors} | {r['surface_rms_deg']:.1f} | "
            f"{100 * r['rate_limit_fraction']:.0f} | "
            f"{r['surface_rate_rms_degps']:.0f} | {100 * r['envelope_fraction']:.1f} |"
        )
    return "\n".join(lines)


def cg_trim_table(cg_aft):
    """Trim and open-loop poles over the grid, moments about the reference point / about a c.g.
    ``cg_aft`` m behind it; the pitch poles are those of the (α, q) block of the linear model
    (at β = μ = 0 the longitudinal and lateral motions decouple)."""
    lines = [
        "| Mach | h (km) | transfer at the reference-point trim (MN·m) | α (°) | δ_e (°) | "
        "δ_e change (°) | pitch poles (1/s) | max Re λ, all modes (1/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for mach in GRID_MACHS:
        for h in GRID_ALTITUDES_KM:
            stable = WingedCone(mach=mach, altitude=1e3 * h)
            unstable = stable.replace(cg_aft=cg_aft)
            ref = trim_winged_cone(stable)
            dx = nsvctl.winged_cone_plant(unstable).dynamics(0.0, ref.plant_state, ref.inputs)
            head = f"| {mach:g} | {h:g} | {dx[4] * stable.Iyy / 1e6:+.2f} |"
            try:
                point = trim_winged_cone(unstable)
            except ValueError as exc:
                lines.append(
                    f"{head} {np.degrees(ref.state[0]):.2f} / – | "
                    f"{np.degrees(ref.surfaces[0]):.2f} / – | – | no trim: "
                    f"{str(exc).split(': ', 1)[1]} | |"
                )
                continue
            poles = []
            for p in (ref, point):
                A = linearize_trim(p).A
                poles.append(
                    (
                        np.linalg.eigvals(A[np.ix_([0, 4], [0, 4])]),
                        np.max(np.linalg.eigvals(A).real),
                    )
                )
            fmt = lambda v: " ".join(
                f"{z.real:+.2f}" + (f"±{abs(z.imag):.2f}j" if z.imag > 0 else "")
                for z in v
                if z.imag >= 0
            )
            lines.append(
                f"{head} {np.degrees(ref.state[0]):.2f} / "
                f"{np.degrees(point.state[0]):.2f} | {np.degrees(ref.surfaces[0]):.2f} / "
                f"{np.degrees(point.surfaces[0]):.2f} | "
                f"{np.degrees(point.surfaces[0] - ref.surfaces[0]):+.2f} | "
                f"{fmt(poles[0][0])} / {fmt(poles[1][0])} | "
                f"{poles[0][1]:+.2f} / {poles[1][1]:+.2f} |"
            )
    return "\n".join(lines)


def stability_table(cg_aft):
    """C_mα / C_nβ (10⁻³ per rad) about a c.g. ``cg_aft`` m aft: Mach down, altitude across;
    a cell is marked P where the airframe is pitch-unstable (C_mα > 0), D where it is
    directionally unstable (C_nβ < 0)."""
    rows = static_stability(cg_afts=(cg_aft,))
    lines = [
        "| Mach | " + " | ".join(f"{h:g} km" for h in STABILITY_ALTITUDES_KM) + " |",
        "|---|" + "---|" * len(STABILITY_ALTITUDES_KM),
    ]
    for mach in dict.fromkeys(r["mach"] for r in rows):
        cells = []
        for r in (r for r in rows if r["mach"] == mach):
            if r["trim_error"] is not None:
                cells.append("no trim")
                continue
            marks = ("" if r["pitch_stable"] else "P") + ("" if r["directionally_stable"] else "D")
            cells.append(
                f"{1e3 * r['Cm_alpha']:+.1f} / {1e3 * r['Cn_beta']:+.1f}"
                + (f" {marks}" if marks else "")
            )
        lines.append(f"| {mach:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--T", type=float, default=30.0, help="horizon (s)")
    parser.add_argument(
        "--cg-aft",
        type=float,
        default=None,
        metavar="METRES",
        help="print the trim table with the c.g. this far aft instead",
    )
    parser.add_argument(
        "--stability",
        action="store_true",
        help="print C_mα and C_nβ over the envelope (reference point and --cg-aft) instead",
    )
    args = parser.parse_args()
    if args.stability:
        for cg_aft in dict.fromkeys((0.0, 2.0 if args.cg_aft is None else args.cg_aft)):
            print(f"c.g. {cg_aft:g} m aft of the reference point:\n{stability_table(cg_aft)}\n")
        return
    if args.cg_aft is not None:
        print(cg_trim_table(args.cg_aft))
        return
    designs = envelope_designs()
    print(trim_table(designs), "\n")
    rows = fly_envelope(scenario=winged_cone_scenario(T=args.T), progress=True)
    print(flight_table(rows))
    finite = [r for r in rows if r["finite"]]
    for name in ("tsm", "lqr", "lqr_aw"):
        mine = [r for r in finite if r["controller"] == name]
        total = sum(r["controller"] == name for r in rows)
        if mine:
            print(
                f"{name}: {len(mine)}/{total} finished; median RMS α error "
                f"{np.median([r['alpha_rms_deg'] for r in mine]):.3f}°"
            )


if __name__ == "__main__":
    main()
