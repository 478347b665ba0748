"""The report's explorer: one self-contained HTML page (``explorer.html``) to brush the
networks of a results folder interactively.

Parallel coordinates over the swept axes, the scheme or sweep where several are rendered
together, the status and the metric; dragging along an axis brushes a range of it. The
count of selected networks (by status), a box plot of the metric per level of each axis
(box = quartiles, whiskers = 5 % / 95 % quantiles, as in the report's figures) and a table
of the best selected networks, each with the command line that reruns exactly it, follow
the brushes. The page embeds its data and its one library, Plotly's JavaScript bundle (the
``plotly`` package ships it: no CDN, no network), so it opens from ``file://``.

A page of more than ``DRAWN_LINES`` networks draws the lines of a seeded sample of them
(the selection, counts, box plots and table are of all of them). A results folder of more
than ``MAX_ROWS`` networks is shown as a uniform sample of that
many (seeded, so the same page each time), and the page says so; its counts are then the
sample's.

Data, per network: the axes' values (each column as levels and codes when it has few
distinct values), the metric, status, network id, random stream and seed, and an index
into a handful of rerun templates (:func:`esnsweep.report.rerun.templates`) that the page
fills in. About 40 bytes a network: the 61,740 networks of the motor-primitive study make a
page of a few MB beside Plotly's 4.8 MB.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import pandas as pd

from esnsweep.core import grid as grid_mod
from esnsweep.report import interactions, rerun

MAX_ROWS = 200_000
# Parallel-coordinate lines drawn at most: a seeded sample of the page's rows beyond this
# (drawing costs per line: 61,740 lines took 7.7 s to draw and 24 s a brush in headless
# Chromium's software WebGL); the counts, box plots and table use every row of the page.
DRAWN_LINES = 5_000
TABLE_ROWS = 25
# A column with at most this many distinct values is stored as levels and codes.
MAX_CODED = 4096
SCRIPT = Path(__file__).with_name("explorer.js")


def _column(values: pd.Series) -> dict:
    """One column as JSON: ``{levels, codes}`` when it has few distinct values, else
    ``{values}``. Floats keep every digit (JSON writes Python's repr): the rerun lines the
    page builds from them name the exact doubles."""
    if values.dtype.kind in "fc":
        values = values.astype(float)
    elif values.dtype.kind in "iub":
        values = values.astype(np.int64)
    else:
        values = values.astype(str)
    codes, levels = pd.factorize(values, sort=True)
    if len(levels) <= MAX_CODED:
        return {"levels": [_plain(v) for v in levels], "codes": codes.tolist()}
    return {"values": [_plain(v) for v in values]}


def _plain(v):
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if np.isfinite(v) else None  # JSON has no NaN; the page reads null as NaN
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def sample(df: pd.DataFrame) -> pd.DataFrame:
    """The rows a page shows: all of them, or a seeded uniform sample of ``MAX_ROWS``."""
    return df.sample(MAX_ROWS, random_state=0).sort_index() if len(df) > MAX_ROWS else df


def summary(df: pd.DataFrame, value: str) -> dict:
    """What a sampled page says of every network: the count per status and the metric's
    quantiles over the ok ones."""
    ok = df.loc[df["status"] == "ok", value].to_numpy(dtype=float)
    ok = ok[np.isfinite(ok)]
    quantiles = dict(zip(("min", "5 %", "median", "95 %", "max"),
                         (np.quantile(ok, [0, 0.05, 0.5, 0.95, 1]).tolist() if len(ok)
                          else [None] * 5)))
    return {"networks": len(df), "status": {str(k): int(v) for k, v in
                                            df["status"].value_counts().items()},
            "metric": quantiles}


def payload(df: pd.DataFrame, value: str, metric_title: str, higher: bool, axes: list[str],
            config_dirs=(), environment=None, title: str = "", total: int | None = None,
            of_all: dict | None = None) -> dict:
    """The page's data for the rows of ``df`` (see the module docstring); ``total`` and
    ``of_all`` (:func:`summary`): those of every network of the results, where ``df`` is
    :func:`sample` of them already. ``df`` needs the axes, the metric, ``status`` and the
    columns of ``esnsweep.report.rerun.COLUMNS``."""
    total = len(df) if total is None else total
    of_all = summary(df, value) if of_all is None else of_all
    shown = sample(df).reset_index(drop=True)
    axes = [a for a in axes if a in shown.columns]
    groups = [c for c in ("sweep_name", "scheme") if c in shown.columns
              and shown[c].nunique() > 1]
    dims = [{"key": c, "label": c, "kind": "category"} for c in groups]
    for a in axes:
        log = interactions.is_log_axis(shown[a])
        dims.append({"key": a, "label": f"{a} (log)" if log else a, "kind": "axis",
                     "log": bool(log), "integer": grid_mod.AXIS[a].integer})
    if shown["status"].nunique() > 1:
        dims.append({"key": "status", "label": "status", "kind": "category"})
    dims.append({"key": value, "label": f"{metric_title} (log)" if not higher
                 else metric_title, "kind": "metric"})
    lines, template = rerun.templates(shown, axes, config_dirs, environment)
    cols = list(dict.fromkeys(["network_id", *groups, *axes, value, "status", "rng_stream",
                               "seed"]))
    columns = {c: _column(shown[c]) for c in cols}
    columns["template"] = {"values": template}
    boxes = []
    for a in axes:
        cells, labels = interactions.levels(shown[a])
        boxes.append({"key": a, "label": f"{metric_title} by {a}", "labels": labels,
                      "codes": [int(c) for c in cells]})
    drawn = None
    if len(shown) > DRAWN_LINES:
        rng = np.random.default_rng(0)
        drawn = np.sort(rng.choice(len(shown), DRAWN_LINES, replace=False)).tolist()
    return {
        "title": title, "rows": len(shown), "total": total, "drawn": drawn, "summary": of_all,
        "metric": {"column": value, "title": metric_title, "higher": bool(higher),
                   "log": not higher},
        "dims": dims, "columns": columns, "boxes": boxes, "templates": lines,
        "integer": [*(a.name for a in grid_mod.GRID_AXES if a.integer), *rerun.PER_NETWORK],
        "table_rows": TABLE_ROWS,
        "table_columns": list(dict.fromkeys(["network_id", *groups, *axes, value])),
    }


def _script_json(data: dict) -> str:
    """JSON that is safe inside a <script> element."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def write(out: Path, data: dict) -> Path:
    """Write ``explorer.html`` into ``out`` from :func:`payload`'s data."""
    import plotly.offline

    note = ""
    if data["total"] > data["rows"]:
        note = (f"<p class='warn'>{data['total']:,} networks: this page shows a uniform "
                f"random sample of {data['rows']:,} of them (seeded; the counts below are "
                "the sample's). The report's figures and tables use every network.</p>")
        of_all = data.get("summary") or {}
        if of_all:
            status = ", ".join(f"{k} {v:,}" for k, v in of_all["status"].items())
            metric = ", ".join(f"{k} {v:.4g}" for k, v in of_all["metric"].items()
                               if v is not None)
            note += (f"<p id='summary'><b>All {of_all['networks']:,} networks</b>: {status}. "
                     f"{html.escape(data['metric']['title'])} of the ok ones: "
                     f"{metric or 'none'}.</p>")
    if data.get("drawn"):
        note += (f"<p class='help'>The plot draws {len(data['drawn']):,} of the "
                 f"{data['rows']:,} networks' lines (a seeded sample: drawing costs per "
                 "line); a brush selects among all of them, and the count, the box plots "
                 "and the table are of all of them.</p>")
    boxes = "".join(f"<div class='box' id='box-{html.escape(b['key'])}'></div>"
                    for b in data["boxes"])
    style = ("body{font-family:sans-serif;margin:1em auto;padding:0 1em;max-width:1400px}"
             "#parcoords{width:100%;height:440px}.boxes{display:grid;"
             "grid-template-columns:repeat(auto-fill,minmax(420px,1fr));gap:8px}"
             ".wide{overflow-x:auto}table{border-collapse:collapse;font-size:12px}"
             "td,th{padding:2px 6px;border-bottom:1px solid #eee;text-align:left;"
             "vertical-align:top}code{font-size:11px;white-space:pre-wrap;overflow-wrap:anywhere}"
             ".warn{color:#a00}.help{color:#555;font-size:13px}#count{font-weight:bold}")
    page = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<title>esnsweep explorer: {html.escape(data['title'])}</title>"
        f"<style>{style}</style>"
        f"<script>{plotly.offline.get_plotlyjs()}</script></head><body>"
        f"<h1>Explorer: {html.escape(data['title'])}</h1>{note}"
        "<p class='help'>Drag along an axis to select a range of it (several ranges per axis "
        "are allowed; click a range to remove it, drag an axis's title to reorder). The "
        "count, the box plots and the table follow the selection. <a href='index.html'>"
        "Back to the report</a>.</p>"
        "<div id='parcoords'></div><p id='count'></p>"
        f"<h2>{html.escape(data['metric']['title'])} of the selected networks</h2>"
        "<p class='help'>Per level of each axis: box = inter-quartile range, line = "
        "median, whiskers = 5 % / 95 % quantiles, dashed = mean; ok networks only.</p>"
        f"<div class='boxes'>{boxes}</div>"
        "<h2 id='best-title'></h2><div class='wide'><table id='best'></table></div>"
        f"<script type='application/json' id='esnsweep-data'>{_script_json(data)}</script>"
        f"<script>{SCRIPT.read_text(encoding='utf-8')}</script></body></html>")
    path = Path(out) / "explorer.html"
    tmp = path.with_suffix(".html.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(path)  # a reader never sees half a page
    return path
