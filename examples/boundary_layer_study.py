"""How the boundary layer φ of sign() trades accuracy for robustness to the step.

Runs the §5 scenario with the tuned gains for several φ and two steps and prints
the worst tracking error after 5 s, the worst relative observer error of each
loop and the pitch-moment saturation time.  Run: ``python examples/boundary_layer_study.py``.
"""

import nsvctl
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import run_scenario

print(
    "| φ | dt (s) | max α/β/μ error (°) | max RMS(D_s−D̂_s)/peak | max RMS(D_f−D̂_f)/peak "
    "| m_ctrl saturated |"
)
print("|---|---|---|---|---|---|")
for phi in (0.01, 0.003, 0.001, 0.0):
    for dt in (1e-3, 5e-4):
        m = run_scenario(Scenario(dt=dt), "tuned", nsvctl.CascadeOptions(phi=phi)).metrics
        errors = "/".join(f"{m[f'{a}_max_deg']:.4f}" for a in ("alpha", "beta", "mu"))
        ds = max(m[f"D_s[{i}]_rel_err"] for i in range(3))
        df = max(m[f"D_f[{i}]_rel_err"] for i in range(3))
        print(
            f"| {phi} | {dt:g} | {errors} | {100 * ds:.1f} % | {100 * df:.1f} % | "
            f"{100 * m['m_ctrl_sat_fraction']:.1f} % |"
        )
