"""How two hyperparameters interact, and the metric against each sampled axis.

The box plots pool over every other axis; these views do not:

- :func:`heatmaps`: for every pair of swept axes, the median metric of the networks in each
  cell (an axis with at most ``MAX_LEVELS`` values keeps its values; a continuous one -- a
  design's or a search's -- is cut into ``BINS`` bins, log-spaced where the axis is
  logarithmic), on a log colour scale; a cell's text is its median, blank cells had no
  network;
- :func:`scatter_panels`: the metric of every network against each axis (designs and
  searches), diverged networks at the top in red.

Pure matplotlib + NumPy + pandas (no JAX), like :mod:`esnsweep.report.boxplot`.
"""

from __future__ import annotations

import itertools

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm, Normalize

from esnsweep.report.boxplot import SENTINEL, format_levels

MAX_LEVELS = 12
BINS = 8
# Dots drawn per scatter panel at most: beyond, a seeded uniform sample of the networks (a
# panel of millions of dots costs matplotlib minutes and shows no more than this).
SCATTER_DOTS = 100_000


def is_log_axis(values) -> bool:
    """A positive axis spanning more than two decades is read on a log scale."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return len(v) > 0 and v.min() > 0 and v.max() / v.min() > 100


def _clean(metric: pd.Series) -> np.ndarray:
    """Diverged (non-finite, beyond the sentinel) at the sentinel, as in the box plots."""
    v = metric.to_numpy(dtype=float).copy()
    v[~np.isfinite(v) | (v > SENTINEL)] = SENTINEL
    return v


def levels(values: pd.Series) -> tuple[pd.Series, list[str]]:
    """Each value's cell along one axis and the cells' labels: the values themselves when
    there are few, else ``BINS`` equal bins (log-spaced for a log axis), labelled by their
    centres."""
    distinct = np.sort(values.unique())
    if len(distinct) <= MAX_LEVELS:
        return values.map({v: i for i, v in enumerate(distinct)}), format_levels(distinct)
    lo, hi = float(distinct[0]), float(distinct[-1])
    log = is_log_axis(distinct)
    edges = np.geomspace(lo, hi, BINS + 1) if log else np.linspace(lo, hi, BINS + 1)
    cell = np.clip(np.searchsorted(edges, values.to_numpy(dtype=float), side="right") - 1,
                   0, BINS - 1)
    centres = np.sqrt(edges[:-1] * edges[1:]) if log else (edges[:-1] + edges[1:]) / 2
    return pd.Series(cell, index=values.index), [f"{c:.2g}" for c in centres]


def median_table(df: pd.DataFrame, a: str, b: str, metric: str) -> tuple[np.ndarray, list,
                                                                          list]:
    """Median ``metric`` per (a-cell, b-cell): an array (cells of b, cells of a), NaN where
    no network fell, and the two axes' labels."""
    ca, la = levels(df[a])
    cb, lb = levels(df[b])
    values = pd.Series(_clean(df[metric]), index=df.index)
    med = values.groupby([cb, ca]).median()
    grid = np.full((len(lb), len(la)), np.nan)
    for (j, i), v in med.items():
        grid[int(j), int(i)] = v
    return grid, la, lb


def heatmaps(df: pd.DataFrame, axes: list[str], metric: str = "nrmse", *, title: str = "",
             log: bool = True):
    """One heat map per pair of ``axes`` (a figure), or None for fewer than two axes; on a
    log colour scale, or (``log=False``, a metric where higher is better) a linear one."""
    pairs = list(itertools.combinations(axes, 2))
    if not pairs:
        return None
    cols = min(3, len(pairs))
    rows = -(-len(pairs) // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(5.4 * cols, 4.8 * rows), squeeze=False,
                            layout="constrained")
    tables = [median_table(df, a, b, metric) for a, b in pairs]
    finite = np.concatenate([t[0][np.isfinite(t[0])].ravel() for t in tables])
    positive = finite[(finite > 0) & (finite < SENTINEL)]
    if log:
        lo = positive.min() if len(positive) else 1e-3
        hi = max(positive.max() if len(positive) else 1.0, lo * 10)
        norm = LogNorm(vmin=lo, vmax=hi)
    else:
        real = finite[finite < SENTINEL]
        lo, hi = (float(real.min()), float(real.max())) if len(real) else (0.0, 1.0)
        hi = hi if hi > lo else lo + 1.0
        norm = Normalize(vmin=lo, vmax=hi)
    for k, ((a, b), (grid, la, lb)) in enumerate(zip(pairs, tables)):
        ax = axs[k // cols][k % cols]
        shown = np.where(np.isfinite(grid), np.clip(grid, lo, hi), np.nan)
        im = ax.imshow(shown, origin="lower", aspect="auto", norm=norm,
                       cmap="viridis_r" if log else "viridis")
        ax.set_xticks(range(len(la)), la, rotation=45, ha="right", fontsize=9)
        ax.set_yticks(range(len(lb)), lb, fontsize=9)
        ax.set_xlabel(a, fontsize=11)
        ax.set_ylabel(b, fontsize=11)
        if grid.size <= 144:
            for (j, i), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    text = "div" if v >= SENTINEL else f"{v:.2g}"
                    dark = v > np.sqrt(lo * hi) if log else v < (lo + hi) / 2
                    ax.text(i, j, text, ha="center", va="center", fontsize=7,
                            color="white" if dark else "black")
    for k in range(len(pairs), rows * cols):
        axs[k // cols][k % cols].axis("off")
    fig.colorbar(im, ax=axs, shrink=0.8, label=f"median {metric}")
    if title:
        fig.suptitle(title, fontsize=13)
    return fig


def scatter_panels(df: pd.DataFrame, axes: list[str], metric: str = "nrmse", *,
                   title: str = "", log: bool = True):
    """``metric`` (log y, or linear with ``log=False``) of every network against each of
    ``axes`` (log x for a log axis); diverged networks in red at the top edge. None
    without axes. Of more than ``SCATTER_DOTS`` networks, a seeded sample of that many."""
    if not axes:
        return None
    cols = min(3, len(axes))
    rows = -(-len(axes) // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(5.0 * cols, 3.8 * rows), squeeze=False)
    diverged = int((_clean(df[metric]) >= SENTINEL).sum())  # of every network
    if len(df) > SCATTER_DOTS:
        df = df.iloc[np.sort(np.random.default_rng(0).choice(len(df), SCATTER_DOTS,
                                                             replace=False))]
    y = _clean(df[metric])
    ok = y < SENTINEL
    positive = y[ok & (y > 0)] if log else y[ok]
    lo = positive.min() / 2 if len(positive) else 1e-3
    hi = positive.max() * 2 if len(positive) else 1.0
    if not log:
        lo, hi = (float(positive.min()), float(positive.max())) if len(positive) else (0, 1)
        pad = 0.06 * (hi - lo) if hi > lo else 0.1
        lo, hi = lo - pad, hi + pad
    for k, a in enumerate(axes):
        ax = axs[k // cols][k % cols]
        x = df[a].to_numpy(dtype=float)
        ax.scatter(x[ok], np.clip(y[ok], lo, hi), s=7, alpha=0.5, color="C0", lw=0)
        if diverged:
            ax.scatter(x[~ok], np.full((~ok).sum(), hi), s=8, marker="^", color="firebrick",
                       label=f"diverged ({diverged})")
            ax.legend(fontsize=8, loc="lower right")
        if log:
            ax.set_yscale("log")
            ax.set_ylim(lo, hi * 1.5)
        else:
            ax.set_ylim(lo, hi + 0.05 * (hi - lo))
        if is_log_axis(x):
            ax.set_xscale("log")
        ax.set_xlabel(a, fontsize=11)
        ax.set_ylabel(metric, fontsize=11)
        ax.grid(which="major", color="0.92", lw=0.6)
    for k in range(len(axes), rows * cols):
        axs[k // cols][k % cols].axis("off")
    if title:
        fig.suptitle(title, fontsize=13)
    fig.tight_layout()
    return fig
