"""What a notebook asks of a sweep's results: its best networks and its best grid cells.

``results`` is a results folder (its path) or the DataFrame of its rows
(:func:`esnsweep.load_results`). Neither function imports JAX.

>>> import esnsweep                                   # doctest: +SKIP
>>> esnsweep.best("results/demo", top=3)              # doctest: +SKIP
>>> esnsweep.cells("results/demo", by=["spectral_radius"])   # doctest: +SKIP
"""

from __future__ import annotations

import pandas as pd

from esnsweep.core import grid as grid_mod
from esnsweep.runtime.checks import ConfigError


def _rows(results) -> pd.DataFrame:
    if isinstance(results, pd.DataFrame):
        return results
    from esnsweep.runtime.store import load_results

    return load_results(results)


def swept_axes(results) -> list[str]:
    """The grid axes (:data:`esnsweep.core.grid.AXES`) that take more than one value in
    ``results``, in the grid's order: what tells its cells apart."""
    df = _rows(results)
    return [a for a in grid_mod.AXES if a in df and df[a].nunique(dropna=False) > 1]


def _metric(df: pd.DataFrame, metric: str | None, maximize: bool | None) -> tuple[str, bool]:
    from esnsweep.runtime.schema import HIGHER_IS_BETTER

    if metric is None:
        metric = next((m for m in ("nrmse", "accuracy") if m in df and df[m].notna().any()),
                      "nrmse")
    numeric = [c for c in df.columns if pd.api.types.is_numeric_dtype(df[c])
               and not pd.api.types.is_bool_dtype(df[c])]
    if metric not in numeric:
        raise ConfigError(f"metric={metric!r} is not a numeric column of these results; "
                          f"allowed: {', '.join(numeric)}")
    return metric, (metric in HIGHER_IS_BETTER) if maximize is None else bool(maximize)


def _by(df: pd.DataFrame, by) -> list[str]:
    by = [by] if isinstance(by, str) else list(by or [])
    missing = [c for c in by if c not in df]
    if missing:
        raise ConfigError(f"by={missing[0]!r} is not a column of these results; allowed: "
                          f"{', '.join(df.columns)}")
    return by


def best(results, top: int = 5, by=None, metric: str | None = None,
         maximize: bool | None = None) -> pd.DataFrame:
    """The ``top`` networks with status ``ok`` of least ``metric`` (its greatest where
    higher is better: ``accuracy``, ``r2``, ``memory_capacity``, ...; ``maximize`` says
    otherwise), per group of the columns ``by`` if given, as whole rows (each rebuilds with
    :func:`esnsweep.rebuild`). ``metric`` defaults to ``nrmse`` (``accuracy`` for a
    classification). The same ranking as the ``esnsweep-best`` command."""
    from esnsweep.cli.best import best as ranked

    df = _rows(results)
    metric, maximize = _metric(df, metric, maximize)
    if not isinstance(top, int) or top < 1:
        raise ConfigError(f"top={top!r}; allowed: an integer >= 1")
    return ranked(df, metric, _by(df, by), top, maximize).reset_index(drop=True)


def cells(results, by=None, metric: str | None = None,
          maximize: bool | None = None) -> pd.DataFrame:
    """Per grid cell (the rows equal in ``by``, by default :func:`swept_axes`): how many
    networks and how many ``ok``, and over the ok ones the median, quartiles, IQR and best
    of ``metric``; the best median first. The report's best-cells table as a DataFrame."""
    df = _rows(results)
    metric, maximize = _metric(df, metric, maximize)
    by = _by(df, by) if by is not None else swept_axes(df)
    if not by:
        raise ConfigError("cells(): these results vary in no grid axis; give by=[columns]")
    ok = df["status"] == "ok"
    g = df[ok].groupby(by)[metric]
    table = pd.DataFrame({"networks": df.groupby(by).size(),
                          "ok": ok.groupby([df[c] for c in by]).sum()})
    table["median"] = g.median()
    table["q25"] = g.quantile(0.25)
    table["q75"] = g.quantile(0.75)
    table["iqr"] = table["q75"] - table["q25"]
    table["best"] = g.max() if maximize else g.min()
    table = table.rename(columns={k: f"{k}_{metric}" for k in
                                  ("median", "q25", "q75", "iqr", "best")})
    return table.sort_values(f"median_{metric}", ascending=not maximize,
                             kind="stable").reset_index()
