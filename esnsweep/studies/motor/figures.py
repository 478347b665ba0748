"""Target vs reproduced trajectories (the paper's Figs. 4 and 7). Matplotlib + NumPy only."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter


def trajectory_figure(target: np.ndarray, reproduced: np.ndarray, outputs: np.ndarray,
                      teacher: np.ndarray, title: str):
    """Left: task-space paths (px). Right: free-run outputs against the teacher (coding space).

    ``target``/``reproduced``: (T, 2); ``outputs``/``teacher``: (T, L).
    """
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.5, 3.4), gridspec_kw={"width_ratios": [1, 1.4]})
    a.plot(target[:, 0], target[:, 1], color="0.6", lw=3, label="target")
    ok = np.all(np.isfinite(reproduced), axis=1)
    a.plot(reproduced[ok, 0], reproduced[ok, 1], color="black", lw=1, label="reproduced")
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("x (px)")
    a.set_ylabel("y (px)")
    a.legend(fontsize=7, loc="upper right")
    t = np.arange(outputs.shape[0])
    for i in range(outputs.shape[1]):
        b.plot(t, teacher[:, i], color=f"C{i}", lw=2.5, alpha=0.35)
        b.plot(t, outputs[:, i], color=f"C{i}", lw=0.9, label=f"output {i}")
    b.set_xlabel("free-run step")
    b.set_ylabel("coding space")
    b.legend(fontsize=7, ncol=outputs.shape[1], loc="upper right")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def generalisation_figure(summary):
    """E_shape (% of width) against displacement magnitude, one panel per scheme.

    ``summary``: columns scheme, group, magnitude, median_pct, p90_pct, max_pct.
    """
    schemes = list(dict.fromkeys(summary["scheme"]))
    fig, axs = plt.subplots(1, len(schemes), figsize=(4.2 * len(schemes), 3.2), squeeze=False)
    styles = {"best": dict(color="black", marker="s"),
              "below-median sample": dict(color="C0", marker="o"),
              "kinematic floor": dict(color="0.5", marker="", ls="--")}
    for ax, scheme in zip(axs[0], schemes):
        sub = summary[summary["scheme"] == scheme]
        for group, g in sub.groupby("group"):
            st = styles.get(group, {})
            ax.plot(g["magnitude"], g["median_pct"], label=f"{group} (median)", **st)
            if group == "below-median sample":
                ax.fill_between(g["magnitude"], g["median_pct"], g["p90_pct"], color="C0",
                                alpha=0.2, label="sample 50-90 %")
        values = sub[["median_pct", "p90_pct"]].to_numpy().ravel()
        values = values[np.isfinite(values) & (values > 0)]
        if values.size and values.max() / values.min() > 30:
            # Several decades: a log axis, labelled at 1, 2 and 5 of every decade.
            ax.set_yscale("log")
            ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.yaxis.set_minor_formatter(NullFormatter())
        else:
            ax.set_ylim(bottom=0)  # within one decade: a linear axis from 0
        ax.set_xlabel("displacement m (rad)")
        ax.set_ylabel("E_shape (% of width)")
        ax.set_title(scheme, fontsize=10)
        ax.legend(fontsize=7.5)
    fig.tight_layout()
    return fig
