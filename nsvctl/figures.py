"""The paper's Figures 1 and 2 for a :class:`nsvctl.study.ScenarioResult`."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["attitude_figure", "moment_figure"]

_ANGLES = (("alpha", "alpha_d", r"$\alpha$"), ("beta", "beta_d", r"$\beta$"),
           ("mu", "mu_d", r"$\mu$"))
_RATES = (("p", "omega_d[0]", "$p$"), ("q", "omega_d[1]", "$q$"), ("r", "omega_d[2]", "$r$"))


def attitude_figure(result):
    """Figure 1: α, β, μ (deg) and p, q, r (deg/s) against their commands.

    The rate commands are the filtered ω_d the rate loop tracks.
    """
    t = result.response.time
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for col, (group, unit) in enumerate(((_ANGLES, "deg"), (_RATES, "deg/s"))):
        for row, (name, cmd, label) in enumerate(group):
            ax = axes[row, col]
            ax.plot(t, np.degrees(result.signal(cmd)), "k--", lw=1.2, label="command")
            ax.plot(t, np.degrees(result.signal(name)), "C0", lw=1.0, label=label)
            ax.set_ylabel(f"{label} ({unit})")
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"Figure 1: attitude tracking ({result.label}, {result.engine} engine)")
    fig.tight_layout()
    return fig


def moment_figure(result):
    """Figure 2: the three control moments (N·m) with the saturation levels."""
    t = result.response.time
    upper, lower = result.options.moment_limits.arrays(3)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, (name, label) in enumerate((("l_ctrl", "roll"), ("m_ctrl", "pitch"),
                                       ("n_ctrl", "yaw"))):
        ax = axes[i]
        ax.plot(t, result.signal(name), "C1", lw=0.8, label=f"{label} moment")
        ax.axhline(upper[i], color="r", ls="--", lw=1, label="saturation")
        ax.axhline(lower[i], color="r", ls="--", lw=1)
        ax.set_ylabel(f"{name} (N·m)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"Figure 2: control moments ({result.label}, {result.engine} engine)")
    fig.tight_layout()
    return fig
