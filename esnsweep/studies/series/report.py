"""Report sections of the data task, per objective: the best networks' test predictions
against the truth; their free run with its valid time marked; the memory curve; a confusion
matrix. The best networks are rebuilt and run again in NumPy
(:func:`esnsweep.runtime.rebuilding.replay`); the figures are matplotlib alone."""

from __future__ import annotations

import html
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from esnsweep.report.render import html_table, png
from esnsweep.report.source import as_is

# Best networks replayed per scheme, and the test steps their figures show.
BEST = 3
SHOWN_STEPS = 400


def _figure(title: str, name: str, data: str, caption: str) -> str:
    return (f"<h2>{html.escape(title)}</h2><img alt='{html.escape(name)}' "
            f"src='data:image/png;base64,{data}'><p class='cap'>{html.escape(caption)}</p>")


def prediction_figure(runs: list[tuple[str, dict]], names: list[str]):
    """Test predictions (thin) against the targets (thick grey) of each replayed network,
    one row per network, up to three outputs."""
    outputs = min(3, runs[0][1]["test"].shape[1])
    fig, axs = plt.subplots(len(runs), outputs, figsize=(4.6 * outputs, 2.2 * len(runs)),
                            squeeze=False)
    for r, (label, run) in enumerate(runs):
        for j in range(outputs):
            ax = axs[r][j]
            t = run["test_targets"][:SHOWN_STEPS, j]
            ax.plot(t, color="0.6", lw=2.2, label="target")
            ax.plot(run["test"][:SHOWN_STEPS, j], color="C0", lw=0.9, label="prediction")
            ax.set_title(f"{label}: {names[j] if j < len(names) else j}", fontsize=9)
            ax.tick_params(labelsize=8)
    axs[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def free_run_figure(runs: list[tuple[str, dict, int]], names: list[str]):
    """Free-running outputs against the truth; a dashed line at the last valid step."""
    outputs = min(3, runs[0][1]["free_run"].shape[1])
    fig, axs = plt.subplots(len(runs), outputs, figsize=(4.6 * outputs, 2.2 * len(runs)),
                            squeeze=False)
    for r, (label, run, valid) in enumerate(runs):
        for j in range(outputs):
            ax = axs[r][j]
            ax.plot(run["free_truth"][:, j], color="0.6", lw=2.2, label="truth")
            ax.plot(run["free_run"][:, j], color="C3", lw=0.9, label="free run")
            ax.axvline(valid, color="black", ls="--", lw=0.8)
            ax.set_title(f"{label}: {names[j] if j < len(names) else j} (valid {valid} steps)",
                         fontsize=9)
            ax.tick_params(labelsize=8)
    axs[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def memory_figure(df: pd.DataFrame):
    """r^2 per delay: the median over the networks with its quartiles, and the best."""
    curves = np.stack([np.asarray(c, float) for c in df["memory_curve"]])
    best = curves[int(np.nanargmax(df["memory_capacity"].to_numpy()))]
    k = np.arange(1, curves.shape[1] + 1)
    q25, q50, q75 = np.nanquantile(curves, [0.25, 0.5, 0.75], axis=0)
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    ax.fill_between(k, q25, q75, color="0.85", label="quartiles")
    ax.plot(k, q50, color="black", lw=1.2, label="median")
    ax.plot(k, best, color="C0", lw=1.0, label=f"best (MC {np.nansum(best):.1f})")
    ax.set_xlabel("delay k")
    ax.set_ylabel("r² of u(n-k) and y_k(n)")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def confusion_figure(pred: np.ndarray, labels: np.ndarray, classes: list[str], title: str):
    """Counts of (true class, predicted class) on the test sequences."""
    c = len(classes)
    m = np.zeros((c, c), int)
    for t, p in zip(labels, pred):
        m[t, p] += 1
    fig, ax = plt.subplots(figsize=(1.1 * c + 2.4, 1.0 * c + 1.8))
    ax.imshow(m, cmap="Blues")
    for (i, j), v in np.ndenumerate(m):
        ax.text(j, i, str(v), ha="center", va="center", fontsize=9,
                color="white" if v > m.max() / 2 else "black")
    ax.set_xticks(range(c), classes, rotation=45, ha="right", fontsize=9)
    ax.set_yticks(range(c), classes, fontsize=9)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig, m


def sections(df: pd.DataFrame, out: Path, cache: Path, options: dict) -> list[str]:
    from esnsweep.runtime.rebuilding import rebuild, replay

    whole = options.get("whole_rows", as_is)
    parts: list[str] = []
    ok = df[df["status"] == "ok"]
    if ok.empty:
        return parts
    for scheme, sub in ok.groupby("scheme", sort=True):
        task = json.loads(str(sub["task_config"].iloc[0]))
        objective = str(sub["objective"].iloc[0])
        stem = str(scheme).replace("/", "_")
        if objective == "classify":
            row = whole(sub.loc[[sub["accuracy"].idxmax()]]).iloc[0]
            net = rebuild(row)
            run = replay(net)
            classes = (net.data.extra or {}).get("class_names") or [
                str(i) for i in range(net.data.n_classes)]
            title = (f"{scheme}: the best network #{int(row['network_id'])} on the test "
                     f"sequences (accuracy {row['accuracy']:.3f})")
            fig, m = confusion_figure(run["test_pred"], run["test_labels"], classes, title)
            name = f"confusion_{stem}.png"
            parts.append(_figure(title, name, png(fig, out / name),
                                 "rows: the true class, columns: the predicted one (argmax of "
                                 "the outputs); the diagonal holds the correct ones."))
            recall = pd.DataFrame({"class": classes,
                                   "median recall over the ok networks": np.nanmedian(
                                       np.stack([np.asarray(r, float)
                                                 for r in sub["class_recall"]]), axis=0)})
            parts.append(html_table(recall))
            continue
        if "memory_capacity" in sub.columns and sub["memory_capacity"].notna().any():
            title = f"{scheme}: memory curve of {len(sub):,} networks"
            name = f"memory_{stem}.png"
            parts.append(_figure(title, name, png(memory_figure(sub), out / name),
                                 "memory capacity MC = the sum over the delays of r²; "
                                 "MC <= N for i.i.d. input (Jaeger 2001)."))
        best = whole(sub.nsmallest(BEST, "nrmse"))
        runs, names = [], []
        for _, row in best.iterrows():
            net = rebuild(row)
            run = replay(net)
            names = list((net.data.extra or {}).get("target_names") or [])
            runs.append((f"#{int(row['network_id'])} NRMSE {row['nrmse']:.3g}", run,
                         int(row["valid_steps"]) if "valid_steps" in row else 0))
        title = f"{scheme}: the {len(runs)} best networks on the test part"
        name = f"predictions_{stem}.png"
        fig = prediction_figure([(label, run) for label, run, _ in runs], names)
        parts.append(_figure(title, name, png(fig, out / name),
                             f"the first {SHOWN_STEPS} test steps, normalised units "
                             f"(task.normalisation={task.get('normalisation')})."))
        if task.get("free_run"):
            by_valid = sub.sort_values(["valid_steps", "free_run_nrmse"],
                                       ascending=[False, True]).head(BEST)
            by_valid = whole(by_valid)
            free = []
            for _, row in by_valid.iterrows():
                run = replay(rebuild(row))
                lyap = row.get("valid_lyapunov_times")
                extra = f", {lyap:.2f} Lyapunov times" if pd.notna(lyap) else ""
                free.append((f"#{int(row['network_id'])}{extra}", run,
                             int(row["valid_steps"])))
            title = f"{scheme}: free run of the {len(free)} networks valid longest"
            name = f"free_run_{stem}.png"
            parts.append(_figure(title, name, png(free_run_figure(free, names), out / name),
                                 f"closed loop from the end of training, the output fed back "
                                 f"as the next input; dashed: the last step whose error "
                                 f"||y - d|| / RMS ||d|| is within task.valid_threshold="
                                 f"{task.get('valid_threshold')}."))
            stats = sub[["valid_steps", "valid_lyapunov_times", "free_run_nrmse"]].describe()
            parts.append(html_table(stats.reset_index().rename(columns={"index": "statistic"})))
    return parts
