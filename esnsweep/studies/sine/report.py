"""Report sections of the sine warm-up and perturbation-recovery sweeps (docs/science/navigation.md
§C1-C2).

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

from esnsweep.report.expectations import Clauses, Expectation, wilson
from esnsweep.report.source import as_is

PAPER_FEEDBACK, PAPER_NOISE = 0.01, 1e-5  # docs/science/navigation.md §C1 defaults
# E-C2: a network "recovers" only if it learned the task first: its test MSE at most this
# (the 0.5 sin^7 target has variance 0.05; 1e-4 is an NRMSE of about 4 %) (esnsweep's choice).
LEARNED_MSE = 1e-4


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


def _cell(df):
    """The cell judged: the table's only (feedback, noise) cell (a reading of the
    reproduction matrix), else the paper's; None when the table lacks it."""
    cells = df[["feedback_range", "noise_level"]].drop_duplicates()
    if len(cells) == 1:
        return df, float(cells.iloc[0, 0]), float(cells.iloc[0, 1])
    cell = df[np.isclose(df["feedback_range"], PAPER_FEEDBACK)
              & np.isclose(df["noise_level"], PAPER_NOISE)]
    return (cell if len(cell) else None), PAPER_FEEDBACK, PAPER_NOISE


def expectations(df: pd.DataFrame) -> list[Expectation]:
    """E-C1 (warm-up rows) or E-C2a / E-C2b (recovery rows), judged in the cell of
    :func:`_cell`."""
    out = []
    cell, fb, nl = _cell(df)
    where = f"feedback U[-{fb:g}, {fb:g}], training noise {nl:g}"
    if "recovered" not in df.columns:
        c = Clauses()
        if cell is None:
            c.add("mean test MSE < 1e-7", None, f"the paper's cell ({where}) is not in this sweep")
        else:
            m = cell["test_mse"].mean()
            groups = df.groupby(["feedback_range", "noise_level"])["test_mse"].mean()
            best = groups.idxmin()
            c.add("mean test MSE < 1e-7", m < 1e-7,
                  f"mean {m:.2e}, median {cell['test_mse'].median():.2e} over {len(cell)} "
                  f"networks; best cell of the table feedback {best[0]:g}, noise {best[1]:g}: "
                  f"mean {groups.min():.2e}", m)
        out.append(c.expectation("E-C1", f"warm-up: mean test MSE over the networks < 1e-7 "
                                 f"({where})"))
        return out
    # E-C2 in the judged cell; a network counts as recovered only if it learned the task
    # first (test MSE below LEARNED_MSE) and came back within 10x of its own test error.
    c = Clauses()
    if cell is None:
        c.add("about 96/100 recover", None, f"the paper's cell ({where}) is not in this sweep")
        out.append(c.expectation("E-C2a", "recovery: about 96/100 networks recover"))
        return out
    learned = cell["test_mse"] <= LEARNED_MSE
    ok = cell["recovered"].astype(bool) & learned
    k, n = int(ok.sum()), len(cell)
    lo, hi = wilson(k, n)
    plo, phi = wilson(96, 100)
    c.add("about 96/100 recover (binomial 95 % CIs overlap)", not (hi < plo or lo > phi),
          f"{k}/{n} learned (test MSE <= {LEARNED_MSE:g}: {int(learned.sum())}) and recovered "
          f"[{lo:.2f}, {hi:.2f}] vs the paper's 96/100 [{plo:.2f}, {phi:.2f}]", k / n)
    out.append(c.expectation("E-C2a", f"recovery: about 96/100 networks recover ({where})"))
    c = Clauses()
    noise = cell["recovery_steps_noise"].where(ok & (cell["recovery_steps_noise"] >= 0))
    jump = cell["recovery_steps_jump"].where(ok & (cell["recovery_steps_jump"] >= 0))
    if noise.notna().any() and jump.notna().any():
        c.add("jump recovery faster", jump.median() < noise.median(),
              f"median {jump.median():.0f} steps after the jump vs {noise.median():.0f} after "
              f"the noise burst ({k} recovered networks)", jump.median() / noise.median())
    else:
        c.add("jump recovery faster", None, "no network of the judged cell recovered")
    out.append(c.expectation("E-C2b", f"recovery from the half-phase jump is faster than from "
                             f"the noise burst ({where})"))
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
        at = ok["test_mse"].idxmin() if not ok["recovered"].any() else \
            ok.index[ok["recovered"].to_numpy(bool)][0]
        row = options.get("whole_rows", as_is)(ok.loc[[at]]).iloc[0]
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
