"""Assemble the §3 loop by hand from nsvctl blocks with control.interconnect.

Plant ẋ = F(x) + G(x) u + d (a damped pendulum-like 1-state system), TSMDO,
auxiliary system, TSM law and saturation, wired by signal name; then
simulated with nsvctl's fixed-step integrator.  F and G are numba functions,
so the loop runs compiled.  Run: ``python examples/assemble_by_hand.py``.
"""

import numpy as np
import numba
import control
import nsvctl


@numba.njit
def F(x, out):  # known model: ẋ = F(x) + G(x) u + D
    out[0] = -np.sin(x[0])  # in place: nothing allocated per step


@numba.njit
def G(x, out):
    out[0, 0] = 2.0 + np.cos(x[0])


gains = nsvctl.LoopGains.from_values(
    K=20, Lambda=1.0, Gamma=0.5, M=10, W=0.5, theta=0.5, B=3, L=0.5
)
limits = nsvctl.SaturationLimits(upper=1.5, lower=-1.0)

blocks = [
    nsvctl.affine_plant(1, F, G),  # (6): inputs u, d
    nsvctl.saturation(1, limits, inputs="v", outputs="u"),  # (7)
    nsvctl.tsm_observer(1, F, G, gains.observer),  # (9)-(11): Dhat, z
    nsvctl.auxiliary_system(1, G, gains.auxiliary, limits=limits),  # (16): xi, damping
    nsvctl.tsm_law(1, F, G, gains.law),  # (21): v, s
]
loop = control.interconnect(
    blocks,
    inplist=["yd[0]", "dyd[0]", "d[0]"],
    outlist=["x[0]", "u[0]", "Dhat[0]", "s[0]"],
    inputs=["yd", "dyd", "d"],
    outputs=["x", "u", "Dhat", "s"],
)

t = nsvctl.time_grid(10.0, 1e-3)
U = np.vstack([0.5 * np.sin(t), 0.5 * np.cos(t), 0.3 + 0.2 * np.sin(2 * t)])
X0 = nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})
resp = nsvctl.simulate(loop, t, U, X0, method="euler", params={"tsm_law.B": 3.0})

x, u, dhat = resp.outputs[0], resp.outputs[1], resp.outputs[2]
late = t >= 3
print(f"max tracking error after 3 s: {np.max(np.abs(x - U[0])[late]):.4f}")
print(f"max |d - D̂| after 3 s:       {np.max(np.abs(U[2] - dhat)[late]):.4f}")
print(f"u within [{u.min():.3f}, {u.max():.3f}] (limits {limits.lower[0]}, {limits.upper[0]})")
print(f"ran {resp.title.split(':')[0]}")
