"""The checkable expectations of SCIENCE.md §A11, measured on a results table.

Each check applies only when the table can answer it (the scheme and the swept axes it
needs are present) and returns the expectation, the measured figures and whether the data
reproduce it. Statistics are on log10(nrmse) with diverged values at the 1e30 sentinel.
Thresholds where the paper gives none (a "small" effect = medians within a factor 2;
"constant" = within a factor 2) are stated in the measured text.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from esnsweep.report.expectations import SENTINEL, Expectation

def _log(df: pd.DataFrame) -> pd.Series:
    v = df["nrmse"].to_numpy(dtype=float)
    v = np.where(np.abs(v) <= SENTINEL, v, SENTINEL)
    return pd.Series(np.log10(np.maximum(v, 1e-300)), index=df.index)


def _by(df, axis):
    g = _log(df).groupby(df[axis])
    return g.median(), g.quantile(0.25), g.quantile(0.75), g.min()


def _fmt(levels) -> str:
    return ", ".join(f"{k:g}: {10 ** v:.3g}" for k, v in levels.items())


def check(df: pd.DataFrame) -> list[Expectation]:
    out: list[Expectation] = []
    for scheme, sub in df.groupby("scheme"):
        out += _check_scheme(scheme, sub)
    return out


def _varied(df, axis) -> bool:
    return axis in df.columns and df[axis].nunique() > 1


def _check_scheme(scheme: str, df: pd.DataFrame) -> list[Expectation]:
    res: list[Expectation] = []
    logs = _log(df)
    best = df.loc[logs.idxmin()]
    sr = "spectral_radius"
    if scheme == "task_rel":
        overlap = []
        for axis in (sr, "connectivity", "feedback_range"):
            if _varied(df, axis):
                _, q1, q3, _ = _by(df, axis)
                overlap.append((axis, q1.max() <= q3.min()))
        if overlap:
            res.append(Expectation(
                "E-A1", "task_rel: the IQRs of all levels of each factor overlap",
                "; ".join(f"{a}: {'overlap' if ok else 'do not overlap'}" for a, ok in overlap),
                all(ok for _, ok in overlap)))
        for eid, axis, what in (("E-A2", "connectivity", "connectivity has no systematic effect"),
                                ("E-A3", "feedback_range", "the feedback range has a small effect"),
                                ("E-A6", "n_units", "the reservoir size has no general effect")):
            if _varied(df, axis):
                med, *_ = _by(df, axis)
                ratio = 10 ** (med.max() - med.min())
                res.append(Expectation(eid, f"task_rel: {what} (medians within a factor 2)",
                                       f"medians {_fmt(med)}; max/min = {ratio:.3g}", ratio <= 2))
        if _varied(df, sr) and 0.9 in set(df[sr]):
            med, *_ = _by(df, sr)
            smaller = med[med.index < 0.9]
            ok = best[sr] == 0.9 and (len(smaller) == 0 or med[0.9] > smaller.min())
            res.append(Expectation(
                "E-A4", "task_rel: the global minimum lies at spectral radius 0.9 although its "
                "median is worse than at smaller radii",
                f"best network at {best[sr]:g} (NRMSE {best['nrmse']:.3g}); median at 0.9 = "
                f"{10 ** med[0.9]:.3g}, best median below 0.9 = "
                f"{10 ** smaller.min() if len(smaller) else float('nan'):.3g}", bool(ok)))
        if _varied(df, "feedback_range") and df["feedback_range"].max() >= 0.99:
            r = best["feedback_range"]
            res.append(Expectation(
                "E-A5", "task_rel: the best networks sit at feedback range 1.0 or 1e-15",
                f"best network at feedback range {r:g}", r in (1.0, 1e-15)))
    if _varied(df, sr) and df[sr].max() > 0.9 and 0.9 in set(df[sr]):
        _, q1, q3, _ = _by(df, sr)
        iqr = q3 - q1
        above = iqr[iqr.index > 0.9].max()
        res.append(Expectation(
            "E-A7", f"{scheme}: spectral radius > 0.9 widens the error distribution (IQR)",
            f"IQR (decades) at 0.9 = {iqr[0.9]:.2f}, above 0.9 = {above:.2f}", above > iqr[0.9]))
    if scheme == "joint_abs" and _varied(df, sr):
        _, _, _, mins = _by(df, sr)
        slope = np.polyfit(mins.index.to_numpy(float), mins.to_numpy(), 1)[0]
        res.append(Expectation(
            "E-A9", "joint_abs: the minimum error decreases with the spectral radius",
            f"minima by radius {_fmt(mins)}; slope {slope:.2f} decades per unit radius",
            slope < 0))
        if _varied(df, "n_units"):
            res.append(Expectation(
                "E-A9/A10", "joint_abs: the best network is found at the largest reservoir "
                "size swept (N = 20 in set 2, N = 100 in set 3)",
                f"best network: N = {int(best['n_units'])}, radius {best[sr]:g}, feedback "
                f"{best['feedback_range']:g}, NRMSE {best['nrmse']:.3g}",
                int(best["n_units"]) == int(df["n_units"].max())))
    return res
