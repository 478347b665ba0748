"""Report sections of the sine warm-up and perturbation-recovery sweeps (SCIENCE.md §C1-C2).

Tables and checks are pandas/NumPy; the Fig. 7-like figure is matplotlib. The replay of one
network (``replay``) rebuilds it, so it is the only part that imports JAX (lazily).
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from esnsweep.report.expectations import Expectation, wilson

PAPER_FEEDBACK, PAPER_NOISE = 0.01, 1e-5  # SCIENCE.md §C1 defaults


def warmup_table(df: pd.DataFrame) -> pd.DataFrame:
    g = df.groupby(["feedback_range", "noise_level"])["test_mse"]
    return pd.DataFrame({"networks": g.size(), "mean_test_mse": g.mean(),
                         "median_test_mse": g.median(), "max_test_mse": g.max()}).reset_index()


def recovery_table(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (fb, nl), g in df.groupby(["feedback_range", "noise_level"]):
        k, n = int(g["recovered"].sum()), len(g)
        lo, hi = wilson(k, n)
        noise = g["recovery_steps_noise"].where(g["recovery_steps_noise"] >= 0)
        jump = g["recovery_steps_jump"].where(g["recovery_steps_jump"] >= 0)
        rows.append({"feedback_range": fb, "noise_level": nl, "networks": n, "recovered": k,
                     "ci95_low": lo, "ci95_high": hi, "median_test_mse": g["test_mse"].median(),
                     "median_steps_after_noise": noise.median(),
                     "median_steps_after_jump": jump.median(),
                     "jump_faster_fraction": float((jump < noise).mean())})
    return pd.DataFrame(rows)


def _paper_cell(df):
    cell = df[np.isclose(df["feedback_range"], PAPER_FEEDBACK) & np.isclose(df["noise_level"], PAPER_NOISE)]
    return cell if len(cell) else None


def expectations(df: pd.DataFrame) -> list[Expectation]:
    out = []
    cell = _paper_cell(df)
    if "recovered" not in df.columns:
        groups = df.groupby(["feedback_range", "noise_level"])["test_mse"].mean()
        best = groups.idxmin()
        if cell is not None:
            m = cell["test_mse"].mean()
            out.append(Expectation(
                "E-C1", "warm-up: mean test MSE over the networks < 1e-7 (paper's setting: "
                "feedback U[-0.01, 0.01], training noise 1e-5)",
                f"mean {m:.2e}, median {cell['test_mse'].median():.2e} over {len(cell)} networks; "
                f"best cell feedback {best[0]:g}, noise {best[1]:g}: mean {groups.min():.2e}",
                bool(m < 1e-7)))
        else:
            out.append(Expectation(
                "E-C1", "warm-up: mean test MSE < 1e-7 in some cell",
                f"best cell feedback {best[0]:g}, noise {best[1]:g}: mean {groups.min():.2e}",
                bool(groups.min() < 1e-7)))
        return out
    table = recovery_table(df)
    with_fb = table[table["feedback_range"] > 0]
    if len(with_fb):
        top = with_fb.sort_values("recovered").iloc[-1]
        lo, hi = wilson(96, 100)
        overlap = not (top["ci95_high"] < lo or top["ci95_low"] > hi)
        out.append(Expectation(
            "E-C2a", "recovery: about 96/100 networks recover (binomial 95 % CIs overlap)",
            "; ".join(f"feedback {r.feedback_range:g}, noise {r.noise_level:g}: "
                      f"{r.recovered}/{r.networks} [{r.ci95_low:.2f}, {r.ci95_high:.2f}]"
                      for r in with_fb.itertuples()), bool(overlap)))
        faster = with_fb["median_steps_after_jump"] < with_fb["median_steps_after_noise"]
        out.append(Expectation(
            "E-C2b", "recovery from the half-phase jump is faster than from the noise burst",
            "; ".join(f"feedback {r.feedback_range:g}, noise {r.noise_level:g}: median "
                      f"{r.median_steps_after_jump:.0f} vs {r.median_steps_after_noise:.0f} steps"
                      for r in with_fb.itertuples()), bool(faster.all())))
    return out


def replay(row):
    """Outputs, teacher and inputs of one network over its whole free run (NumPy)."""
    from esnsweep.runtime.rebuilding import free_run, rebuild

    net = rebuild(row)
    ys = free_run(net)
    start = net.washout + net.sampling + 1
    return ys[:, 0], net.teacher[start : start + net.test, 0], net.inputs[start : start + net.test, 0], start


def recovery_figure(y, d, u, start, test, noise_steps, clean_steps, title):
    """Fig. 7 of the paper: output vs teacher through the noise burst and the phase jump."""
    n = np.arange(start, start + len(y))
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 4.2), sharex=True,
                               gridspec_kw={"height_ratios": [1, 2]})
    a.plot(n, u, color="0.4", lw=0.7)
    a.set_ylabel("input u(n)")
    b.plot(n, d, color="0.6", lw=2.5, label="teacher d(n)")
    b.plot(n, y, color="black", lw=0.8, label="output y(n)")
    b.set_ylim(-1, 1)
    b.set_ylabel("output")
    b.set_xlabel("step n")
    noise0 = start + test
    for ax in (a, b):
        ax.axvspan(noise0, noise0 + noise_steps, color="C3", alpha=0.12)
        ax.axvline(noise0 + noise_steps + clean_steps, color="C0", ls="--", lw=0.8)
    b.legend(fontsize=7, loc="lower left")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def sections(df: pd.DataFrame, out: Path, cache: Path, options: dict) -> list[str]:
    """The §C1 table, or the §C2 recovery table and one network's replay (Fig. 7)."""
    from esnsweep.report.render import html_table, png

    parts = []
    if "recovered" not in df.columns:
        parts.append("<h2>Warm-up test MSE by feedback scale and training noise (§C1)</h2>"
                     + html_table(warmup_table(df)))
        return parts
    parts.append("<h2>Perturbation recovery by feedback scale and training noise (§C2)</h2>"
                 "<p class='cap'>recovered = MSE over the second half of the clean segment and"
                 " of the phase-jumped segment both <= max(10 x test MSE, 1e-7); 95 % Wilson "
                 "intervals; steps = until the 20-step running MSE first falls to that level."
                 " The paper: 96/100.</p>" + html_table(recovery_table(df)))
    ok = df[(df["status"] == "ok") & (df["feedback_range"] > 0)]
    if len(ok):
        row = ok.loc[ok["test_mse"].idxmin()] if not ok["recovered"].any() else \
            ok[ok["recovered"]].iloc[0]
        task = json.loads(row["task_config"])
        y, d, u, start = replay(row)
        title = (f"network #{int(row['network_id'])} (feedback {row['feedback_range']:g}, noise "
                 f"{row['noise_level']:g}): recovered={bool(row['recovered'])}")
        fig = recovery_figure(y, d, u, start, int(row["test"]), task["noise_steps"],
                              task["clean_steps"], title)
        name = "recovery.png"
        data = png(fig, out / name)
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{name}' "
                     f"src='data:image/png;base64,{data}'><p class='cap'>Like the paper's Fig. 7: "
                     "red band = noise on the input, dashed line = half-period phase jump.</p>")
    return parts
