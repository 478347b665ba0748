"""Box plots in the style of the motor-primitive paper (docs/science/motor.md §B), from any
DataFrame.

Anatomy of one box (values on a log10 y-axis, or a linear one for a metric where higher is
better, e.g. accuracy or memory capacity: ``log=False``; statistics on the linear values):

- light-grey box from Q1 to Q3 with a black median line;
- whiskers with end caps at the 5 % and 95 % quantiles (linear interpolation);
- values outside the whiskers but within [Q1 - 2 IQR, Q3 + 2 IQR]: open circles;
- values outside that: open triangles (up above, down below) when inside the axis range,
  otherwise an arrow at the axis edge pointing off-scale;
- the arithmetic mean: a black dot (a black arrow at the edge when off-scale);
- the minimum: a grey square;
- the number of diverged networks (non-finite or > 1e30; on a log axis counted in the
  quantiles and the mean at the 1e30 sentinel, on a linear one left out of them) written
  above the box.

Pure matplotlib + NumPy + pandas: no JAX here, so a notebook can call it on any table.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

SENTINEL = 1e30
FENCE = 2.0
BOX_GREY = "0.82"
MIN_GREY = "0.5"


@dataclass(frozen=True)
class BoxStats:
    """Statistics of one box; ``values`` are the sentinel-substituted linear values."""

    values: np.ndarray
    q05: float
    q25: float
    median: float
    q75: float
    q95: float
    mean: float
    minimum: float
    n_diverged: int

    @property
    def fences(self) -> tuple[float, float]:
        iqr = self.q75 - self.q25
        return self.q25 - FENCE * iqr, self.q75 + FENCE * iqr

    @property
    def outliers(self) -> np.ndarray:
        lo, hi = self.fences
        v = self.values
        return v[((v < self.q05) | (v > self.q95)) & (v >= lo) & (v <= hi)]

    @property
    def extremes(self) -> np.ndarray:
        lo, hi = self.fences
        v = self.values
        return v[(v < lo) | (v > hi)]


def box_stats(values, drop_diverged: bool = False) -> BoxStats:
    """Statistics of one group; non-finite or > 1e30 values count as diverged (1e30, or left
    out of the statistics with ``drop_diverged``)."""
    v = np.asarray(values, dtype=np.float64)
    diverged = ~(np.abs(v) <= SENTINEL)
    if drop_diverged:
        kept = v[~diverged]
        v = kept if kept.size else np.array([np.nan])
        q05, q25, q50, q75, q95 = np.quantile(v, [0.05, 0.25, 0.5, 0.75, 0.95])
        return BoxStats(v, q05, q25, q50, q75, q95, float(np.mean(v)), float(np.min(v)),
                        int(diverged.sum()))
    v = np.where(diverged, SENTINEL, v)
    q05, q25, q50, q75, q95 = np.quantile(v, [0.05, 0.25, 0.5, 0.75, 0.95])
    return BoxStats(v, q05, q25, q50, q75, q95, float(np.mean(v)), float(np.min(v)),
                    int(diverged.sum()))


def _linear_limits(stats: list[BoxStats]) -> tuple[float, float]:
    finite = np.concatenate([s.values[np.isfinite(s.values)] for s in stats] or [np.array([])])
    if finite.size == 0:
        return 0.0, 1.0
    lo, hi = float(finite.min()), float(finite.max())
    pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi) * 0.1, 0.1)
    return lo - pad, hi + pad


def _auto_limits(stats: list[BoxStats], decades: float | None,
                 log: bool = True) -> tuple[float, float]:
    if not log:
        return _linear_limits(stats)
    finite = np.concatenate([s.values[s.values < SENTINEL] for s in stats] or [np.array([])])
    finite = finite[finite > 0]
    if finite.size == 0:
        return 1e-1, 1e1
    lo = 10 ** np.floor(np.log10(finite.min()))
    if decades is not None:
        return lo, lo * 10**decades
    hi = 10 ** np.ceil(np.log10(max(s.q95 for s in stats if s.q95 < SENTINEL) if any(
        s.q95 < SENTINEL for s in stats) else finite.max()))
    hi = max(hi, 10 ** np.ceil(np.log10(finite.max())))
    return lo, max(hi, lo * 10)


# Markers beyond this many are drawn once per 1/DISTINCT of the axis height (a tenth of a
# pixel at the report's size): a box of millions of networks has hundreds of thousands of
# outliers, and matplotlib draws each marker (32 s for the 6.2-million-row folder's PNGs).
DISTINCT = 4000


def _distinct(v: np.ndarray, lo: float, hi: float, log: bool) -> np.ndarray:
    """The positions of the markers of values ``v`` (all within [lo, hi]) that differ on
    the figure: ``v`` itself when few, else one per 1/DISTINCT of the axis."""
    if v.size <= DISTINCT:
        return v
    a, b = (np.log10(lo), np.log10(hi)) if log else (lo, hi)
    step = (b - a) / DISTINCT
    t = a + np.unique(np.round(((np.log10(v) if log else v) - a) / step)) * step
    return 10**t if log else t


def draw_boxes(ax, stats: list[BoxStats], labels: list[str], *, decades: float | None = None,
               ylim: tuple[float, float] | None = None, width: float = 0.6,
               log: bool = True) -> tuple[float, float]:
    """Draw one box per entry of ``stats`` at x = 0..n-1 on ``ax`` (log y, or linear);
    returns ylim."""
    lo, hi = ylim if ylim is not None else _auto_limits(stats, decades, log)
    if log:
        ax.set_yscale("log")
        edge_hi = hi / 10 ** (0.04 * np.log10(hi / lo))
        edge_lo = lo * 10 ** (0.04 * np.log10(hi / lo))
    else:
        edge_hi, edge_lo = hi - 0.04 * (hi - lo), lo + 0.04 * (hi - lo)
    ax.set_ylim(lo, hi)

    def clip(v):
        return float(np.clip(v, lo, hi))

    for x, s in enumerate(stats):
        q25, q75 = clip(s.q25), clip(s.q75)
        ax.add_patch(plt.Rectangle((x - width / 2, q25), width, q75 - q25, facecolor=BOX_GREY,
                                   edgecolor="black", linewidth=0.8, zorder=2))
        if lo <= s.median <= hi:
            ax.plot([x - width / 2, x + width / 2], [s.median] * 2, color="black", lw=1.4, zorder=3)
        for a, b in ((s.q25, s.q05), (s.q75, s.q95)):
            ax.plot([x, x], [clip(a), clip(b)], color="black", lw=0.8, zorder=1)
            if lo <= b <= hi:
                ax.plot([x - width / 4, x + width / 4], [b, b], color="black", lw=0.8, zorder=1)
        out = s.outliers
        out = _distinct(out[(out >= lo) & (out <= hi) & ((out > 0) | (not log))], lo, hi, log)
        ax.scatter(np.full(out.size, x), out, marker="o", facecolors="none", edgecolors="black",
                   s=14, linewidths=0.6, zorder=4)
        ext = s.extremes
        lo_fence, hi_fence = s.fences
        up_in = _distinct(ext[(ext > hi_fence) & (ext <= hi)], lo, hi, log)
        down_in = _distinct(ext[(ext < lo_fence) & (ext >= lo) & ((ext > 0) | (not log))],
                            lo, hi, log)
        ax.scatter(np.full(up_in.size, x), up_in, marker="^", facecolors="none",
                   edgecolors="black", s=18, linewidths=0.6, zorder=4)
        ax.scatter(np.full(down_in.size, x), down_in, marker="v", facecolors="none",
                   edgecolors="black", s=18, linewidths=0.6, zorder=4)
        n_above = int(np.sum(s.values > hi))
        n_below = int(np.sum(s.values < lo))
        if n_above:
            ax.annotate("", xy=(x + 0.18, hi), xytext=(x + 0.18, edge_hi),
                        arrowprops=dict(arrowstyle="->", color="black", lw=0.8), zorder=5)
        if n_below:
            ax.annotate("", xy=(x + 0.18, lo), xytext=(x + 0.18, edge_lo),
                        arrowprops=dict(arrowstyle="->", color="black", lw=0.8), zorder=5)
        if lo <= s.mean <= hi:
            ax.scatter([x], [s.mean], marker="o", color="black", s=16, zorder=6)
        else:
            tip, tail = (hi, edge_hi) if s.mean > hi else (lo, edge_lo)
            ax.annotate("", xy=(x - 0.18, tip), xytext=(x - 0.18, tail),
                        arrowprops=dict(arrowstyle="-|>", color="black", lw=1.0), zorder=6)
        if lo <= s.minimum <= hi:
            ax.scatter([x], [s.minimum], marker="s", color=MIN_GREY, s=18, zorder=6)
        if s.n_diverged:
            ax.text(x, hi, f"{s.n_diverged}÷", ha="center", va="bottom", fontsize=8,
                    color="firebrick", clip_on=False)
    ax.set_xticks(range(len(stats)))
    ax.set_xticklabels(labels, rotation=90 if max((len(t) for t in labels), default=0) > 4 else 0,
                       fontsize=9)
    ax.tick_params(axis="y", labelsize=9)
    ax.set_xlim(-0.7, len(stats) - 0.3)
    ax.grid(axis="y", which="major", color="0.92", lw=0.6, zorder=0)
    return lo, hi


def format_levels(levels) -> list[str]:
    """Tick labels of an axis's levels, all in one notation: plain (0.4, 20) when every level
    reads well so, else every number in compact scientific notation (1e-15, 8e-2, 1e0)."""
    numbers = [v for v in levels if isinstance(v, (float, np.floating))]
    scientific = any(v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e4) for v in numbers)

    def one(v):
        if not isinstance(v, (float, np.floating)):
            return str(v)
        if scientific and v != 0:
            text = np.format_float_scientific(v, trim="-", exp_digits=1)
            return text.replace(".e", "e").replace("e+", "e")
        return f"{v:g}"

    return [one(v) for v in levels]


def boxplot(df: pd.DataFrame, by: str, value: str = "nrmse", *, ax=None,
            decades: float | None = None, ylim=None, title: str | None = None,
            log: bool = True):
    """Box plot of ``df[value]`` for each level of ``df[by]`` (sorted), paper style, on a
    log y-axis (``log=False``: linear, for accuracies, capacities).

    Works on any DataFrame: ``value`` may hold non-finite numbers (counted as diverged).
    Returns the matplotlib Axes.
    """
    if by not in df.columns or value not in df.columns:
        missing = by if by not in df.columns else value
        raise ValueError(f"column {missing!r} is not in the table (columns: {', '.join(df.columns)})")
    if ax is None:
        _, ax = plt.subplots(figsize=(max(3.0, 0.35 * df[by].nunique() + 1.2), 3.2))
    levels = sorted(df[by].unique())
    groups = df.groupby(by)[value]
    stats = [box_stats(groups.get_group(level).to_numpy(), drop_diverged=not log)
             for level in levels]
    draw_boxes(ax, stats, format_levels(levels), decades=decades, ylim=ylim, log=log)
    ax.set_xlabel(by, fontsize=10)
    ax.set_ylabel(value, fontsize=10)
    if title:
        ax.set_title(title, fontsize=10)
    return ax


def boxplot_panels(df: pd.DataFrame, axes: list[str], value: str = "nrmse", *,
                   decades: float | None = None, title: str | None = None,
                   log: bool = True):
    """One panel per axis with more than one value (pooled over the others), shared y range.

    Returns the Figure, or None when no axis has more than one value.
    """
    axes = [a for a in axes if a in df.columns and df[a].nunique() > 1]
    if not axes:
        return None
    all_stats = [box_stats(df[value].to_numpy(), drop_diverged=not log)]
    ylim = _auto_limits(all_stats, decades, log)
    widths = [max(2.2, 0.32 * df[a].nunique() + 0.9) for a in axes]
    fig, axs = plt.subplots(1, len(axes), figsize=(sum(widths) + 0.6, 3.6),
                            gridspec_kw={"width_ratios": widths}, squeeze=False)
    for ax, a in zip(axs[0], axes):
        boxplot(df, a, value, ax=ax, ylim=ylim, log=log)
    for ax in axs[0][1:]:
        ax.set_ylabel("")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
