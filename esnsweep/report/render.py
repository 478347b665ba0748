"""Render a report folder (index.html + PNGs) from a results folder, without re-running it.

The HTML is self-contained: every figure is embedded as a data URI (and also saved as a PNG
beside it), no script or network access is needed to view it.
"""

from __future__ import annotations

import base64
import html
import io
import json
import shlex
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from esnsweep.report import boxplot as bp
from esnsweep.report import explorer
from esnsweep.report import interactions
from esnsweep.report import rerun

# Box-plot panels in the paper's order (every axis of esnsweep.core.grid.AXES).
SWEPT_AXES = ("spectral_radius", "connectivity", "feedback_range", "n_units", "input_scaling",
              "noise_level", "leak_rate", "ridge", "input_bias")
PARAM_COLUMNS = ("network_id", "scheme", *SWEPT_AXES, "replicate", "design_point", "seed",
                 "pairing", "rng_stream")
# What every report reads of every row (esnsweep.report.source): besides these, the headline
# metric and its study's ``report_columns``; whole rows only for the networks it lists.
REPORT_COLUMNS = ("network_id", "sweep_name", "task", "scheme", "task_config", "status",
                  "diverged", "seed", "rng_stream", *SWEPT_AXES)
# The keys that determine a sweep's results (esnsweep.runtime.config.SweepConfig.identity).
IDENTITY_KEYS = ("sweep_name", "seed", "task", "grid", "esn", "search")
METRIC_COLUMNS = ("nrmse", "nrmse_aligned", "nrmse_pooled", "train_nrmse", "test_mse", "mse",
                  "r2", "free_run_nrmse", "valid_steps", "valid_lyapunov_times",
                  "memory_capacity", "accuracy", "train_accuracy",
                  "max_abs_w_out", "saturation_fraction", "fb_stable", "recovered", "status")


def _matrix_link(study, out: Path) -> str:
    """Where the reproduction matrix says which open choices decide these verdicts."""
    if study.reproduction is None:
        return ""
    import os

    from esnsweep.report.matrix import DEFAULT_OUT

    page = DEFAULT_OUT / "index.html"
    what = ("Which of the papers' open choices decide these verdicts: the reproduction "
            "matrix")
    if page.is_file():
        href = html.escape(os.path.relpath(page.resolve(), Path(out).resolve()))
        return f"<p>{what}, <a href='{href}'>{html.escape(str(page))}</a>.</p>"
    return (f"<p>{what} (<code>esnsweep -m sweep=reproduction/{html.escape(study.name)}/"
            f"&lt;choice&gt;</code> for each suite in <code>sweeps/reproduction/"
            f"{html.escape(study.name)}/</code>, then <code>esnsweep-matrix</code>).</p>")


def png(fig, path: Path) -> str:
    """Save ``fig`` as a PNG at ``path``; its base64 text for an inline image."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    plt.close(fig)
    data = buf.getvalue()
    path.write_bytes(data)
    return base64.b64encode(data).decode()


def html_table(df: pd.DataFrame) -> str:
    return df.to_html(index=False, border=0, classes="tbl", float_format=lambda v: f"{v:.4g}",
                      escape=True)


def _commands(runs: list[dict]) -> dict:
    """The commands that computed a results folder, each with its networks and wall time: a
    command's worker processes and shard jobs record runs of their own, which add up."""
    out: dict = {}
    for r in runs:
        if r.get("in_worker"):
            continue  # counted by the command's own record
        command = r.get("command")
        command = (shlex.join(["esnsweep", *command]) if isinstance(command, list)
                   else str(command or "?"))
        env = r.get("environment") or {}
        if env and isinstance(env, dict):
            command = " ".join(f"{k}={shlex.quote(str(v))}" for k, v in env.items()) + " " + command
        slot = out.setdefault(command, {"computed": 0, "wall_time_s": 0.0, "jobs": 0})
        slot["computed"] += int(r.get("computed", 0))
        slot["wall_time_s"] = max(slot["wall_time_s"], float(r.get("wall_time_s", 0.0)))
        slot["jobs"] += 1
    return out


def _groups(df: pd.DataFrame, keys: list[str], columns: list[str]):
    """``(key values, rows)`` per group of ``keys`` in the order they first appear, the rows
    holding only ``columns``: a group of millions of rows copies a few columns, not the
    table (a group that is the whole table copies none)."""
    lean = df[list(dict.fromkeys(columns))]
    groups = df.groupby(keys, sort=False).indices
    for group, at in sorted(groups.items(), key=lambda item: item[1][0]):
        yield group, (lean if len(at) == len(df) else lean.iloc[at])


def _cell_table(df: pd.DataFrame, axes: list[str], metric: str,
                higher: bool = False) -> pd.DataFrame:
    g = df.groupby(axes)[metric]
    best = "max" if higher else "min"
    cells = pd.DataFrame({
        "networks": g.size(),
        f"{best}_{metric}": g.max() if higher else g.min(),
        f"median_{metric}": g.median(),
        "diverged": df.groupby(axes)["diverged"].sum(),
    }).reset_index()
    return cells.sort_values(f"median_{metric}", ascending=not higher).head(10)


def inputs_key(results, generalisation_sample: int) -> str:
    """What a report depends on: the results' parts (by checksum), the options and the
    code's version. Unchanged inputs render the same report, so it is not rendered again."""
    import hashlib

    from esnsweep.version import __version__
    from esnsweep.runtime.store import read_index
    from esnsweep.runtime.provenance import git_revision

    paths = list(results) if isinstance(results, (list, tuple)) else [results]
    parts = []
    for p in paths:
        p = Path(p)
        index = read_index(p) if p.is_dir() else {"parts": {p.name: {"size": p.stat().st_size}}}
        parts.append(sorted((n, e.get("sha256") or e.get("size")) for n, e in
                            index["parts"].items()))
    blob = json.dumps({"parts": parts, "sample": generalisation_sample, "version": __version__,
                       "git": git_revision()}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def is_current(results, out, generalisation_sample: int = 100) -> bool:
    """Whether ``out`` already holds the report of exactly these inputs."""
    stamp = Path(out) / ".inputs.json"
    try:
        return (Path(out) / "index.html").is_file() and json.loads(stamp.read_text()).get(
            "key") == inputs_key(results, generalisation_sample)
    except (OSError, ValueError):
        return False


def render_report(results, out=None, generalisation_sample: int = 100) -> Path:
    """Render the report of ``results`` into ``out`` (default reports/<sweep_name>/).

    ``generalisation_sample``: below-median networks per scheme replayed from displaced
    postures (§A8); 0 skips that section.
    """
    from esnsweep.report.expectations import table as expectation_table
    from esnsweep.runtime import studies

    from esnsweep.report.source import Results
    from esnsweep.runtime.store import read_provenance

    source = Results(results)
    paths = source.paths
    prov = read_provenance(paths[0])
    key = inputs_key(results, generalisation_sample)
    first = paths[0] if paths[0].is_dir() else paths[0].parent
    study = studies.get(str(source.first["task"].iloc[0]))
    value, metric_title, higher = study.headline_of(
        json.loads(str(source.first["task_config"].iloc[0])), source.first)
    df = source.table(None if study.report_columns is None else
                      [*REPORT_COLUMNS, value, *study.report_columns])
    names = [str(n) for n in df["sweep_name"].unique()]  # in order of appearance
    sweep_name = names[0] if len(names) == 1 else " + ".join(names)
    if out is None:
        out = Path("reports") / ("+".join(n.replace("/", "_") for n in names)
                                 if len(names) > 1 else sweep_name)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    axes = [a for a in SWEPT_AXES if df[a].nunique() > 1]
    figures: list[tuple[str, str, str]] = []
    total = len(df)
    status_counts = df["status"].value_counts().rename_axis("status").reset_index(name="networks")
    n_ok = int((df["status"] == "ok").sum())

    log = not higher  # an error on a log scale; accuracies and capacities on a linear one
    word = "highest" if higher else "lowest"
    identity = (prov.get("manifest", {}).get("config") or prov.get("config") or {})
    # A sampled design's or a search's axes are continuous: scatter plots and binned heat
    # maps instead of a box per value.
    sampled = (identity.get("grid", {}).get("design", "grid") != "grid"
               or identity.get("search", {}).get("name", "none") != "none")
    for (name_of_sweep, scheme), sub in _groups(df, ["sweep_name", "scheme"],
                                                [*axes, value]):
        stem = f"{name_of_sweep.replace('/', '_')}_" if len(names) > 1 else ""
        label = f"{name_of_sweep} — {scheme}"
        if sampled:
            title = f"{label}: {metric_title} of {len(sub):,} networks against each axis"
            if len(sub) > interactions.SCATTER_DOTS:
                title += f" (a seeded sample of {interactions.SCATTER_DOTS:,} dots)"
            fig = interactions.scatter_panels(sub, axes, value, title=title, log=log)
            if fig is not None:
                name = f"{stem}scatter_{scheme}.png"
                figures.append((name, title, png(fig, out / name), "scatter"))
        title = (f"{label}: median {metric_title} over every pair of axes "
                 f"(the other axes pooled)")
        fig = interactions.heatmaps(sub, axes, value, title=title, log=log)
        if fig is not None:
            name = f"{stem}heatmaps_{scheme}.png"
            figures.append((name, title, png(fig, out / name), "heatmap"))
        if sampled:
            continue
        paper = study.figures.get((name_of_sweep, scheme))
        tag = f" (the paper's Fig. {paper})" if paper else ""
        title = f"{name_of_sweep} — {scheme}: {metric_title} of {len(sub):,} networks{tag}"
        fig = bp.boxplot_panels(sub, axes, value, title=title, log=log)
        if fig is not None:
            name = (f"fig{paper}_" if paper else "") + f"{stem}boxplots_{scheme}.png"
            figures.append((name, title, png(fig, out / name), "box"))
            if not log:
                continue
            lower = study.figures.get((name_of_sweep, scheme, "range1e5"))
            tag = f" (the paper's Fig. {lower})" if lower else ""
            ttl = (f"{name_of_sweep} — {scheme}: lower range (10^5) of the error "
                   f"distributions{tag}")
            fig = bp.boxplot_panels(sub, axes, value, decades=5, title=ttl)
            name = (f"fig{lower}_" if lower else "") + f"{stem}boxplots_{scheme}_range1e5.png"
            figures.append((name, ttl, png(fig, out / name), "box"))

    ranked = df[value].sort_values(ascending=not higher, kind="stable", na_position="last")
    best = source.whole(df.loc[ranked.index[:10]])
    best_cols = [c for c in PARAM_COLUMNS + METRIC_COLUMNS if c in best.columns]
    manifest = prov.get("manifest", {})
    runs = manifest.get("runs", [])
    parts = []
    parts.append(f"<h1>esnsweep report: {html.escape(sweep_name)}</h1>")
    parts.append(f"<p>{total:,} networks, {n_ok:,} ok. Results: "
                 f"<code>{html.escape(', '.join(str(Path(p).resolve()) for p in paths))}"
                 "</code></p>")
    parts.append("<p><a href='explorer.html'><b>Open the explorer</b></a>: brush ranges of "
                 "the axes and the metric, and see which networks remain, their box plots "
                 "and the command that reruns each.</p>")
    if n_ok == 0:
        parts.append("<p class='warn'><b>Every network diverged or was degenerate</b>; "
                     "the box plots show them at the 1e30 sentinel.</p>")
    parts.append("<h2>Networks by status</h2>" + html_table(status_counts))
    if not figures:
        parts.append("<p>No swept axis has more than one value: there is nothing to box-plot.</p>")
    captions = {
        "box": "grey box = inter-quartile range, line = median, whiskers = 5 % / 95 % "
               "quantiles, open circles = beyond the whiskers within 2 IQR, open triangles = "
               "beyond 2 IQR, arrows = off-scale, black dot = mean, grey square = minimum, red "
               "count = diverged networks.",
        "heatmap": "each cell: the median over the networks with those two values (the other "
                   "axes pooled); an axis with many values is cut into "
                   f"{interactions.BINS} bins (log-spaced on a log axis) labelled by their "
                   "centres; 'div' = the median network diverged, blank = no network.",
        "scatter": "one dot per network (beyond "
                   f"{interactions.SCATTER_DOTS:,}, a seeded sample of that many); red "
                   "triangles at the top = diverged networks (their count: of every network).",
    }
    for name, title, data, kind in figures:
        parts.append(f"<h2>{html.escape(title)}</h2>"
                     f"<img alt='{html.escape(name)}' src='data:image/png;base64,{data}'>"
                     f"<p class='cap'>{html.escape(name)}: {captions[kind]}</p>")
    parts.append(f"<h2>Best networks ({word} {html.escape(metric_title)})</h2>"
                 "<div class='wide'>" + html_table(best[best_cols]) + "</div>")
    if axes and not sampled:
        parts.append(f"<h2>Best cells ({word} median {html.escape(metric_title)})</h2>"
                     + html_table(_cell_table(df, axes, value, higher)))
    if study.sections is not None:
        from esnsweep.runtime.store import cache_dir_of

        parts += study.sections(df, out, cache_dir_of(first),
                                {"generalisation_sample": generalisation_sample, "key": key,
                                 "whole_rows": source.whole})
    # The papers' claims are about grid cells: a design's or search's values are no levels;
    # and about the papers' own sweeps: the study says which rows those are.
    judged, why_not = (study.applies(df) if study.expectations is not None and not sampled
                       else (df.iloc[:0], None))
    checks = study.expectations(judged, out) if len(judged) else []
    if sampled and study.expectations is not None:
        parts.append("<p>The papers' expectations are judged on full grids only (their claims "
                     "compare grid cells); this is a sampled design or a search.</p>")
    if why_not:
        parts.append(f"<h2>Expectations from the papers</h2><p>{html.escape(why_not)}</p>")
    if checks:
        parts.append("<h2>Expectations from the papers: verdicts</h2>"
                     + html_table(expectation_table(checks)) + _matrix_link(study, out))
    prov_rows = {
        "device": json.dumps(prov.get("device")),
        "versions": json.dumps(prov.get("versions")),
        "git revision": prov.get("git_revision"),
        "identity": prov.get("identity"),
    }
    for i, (command, r) in enumerate(_commands(runs).items()):
        prov_rows[f"command {i + 1}"] = (f"{command}: {r['computed']:,} networks in "
                                         f"{r['wall_time_s']:.1f} s ({r['jobs']} job(s))")
    prov_df = pd.DataFrame({"item": list(prov_rows), "value": [str(v) for v in prov_rows.values()]})
    parts.append("<h2>Provenance</h2>" + html_table(prov_df))
    config = {k: v for k, v in (manifest.get("config") or prov.get("config") or {}).items()
              if k in IDENTITY_KEYS}
    parts.append("<h2>Configuration (everything that determines the results)</h2><pre>"
                 + html.escape(json.dumps(config, indent=1)) + "</pre>")
    style = ("body{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em}"
             "img{max-width:100%;border:1px solid #ddd}.tbl{border-collapse:collapse;"
             "font-size:12px}.tbl td,.tbl th{padding:2px 6px;border-bottom:1px solid #eee}"
             ".wide{overflow-x:auto;max-width:100%}"
             ".cap{font-size:12px;color:#555}.warn{color:#a00}pre{font-size:11px;"
             "background:#f6f6f6;padding:6px;overflow:auto}")
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'>"
            f"<title>esnsweep: {html.escape(sweep_name)}</title><style>{style}</style></head>"
            "<body>" + "\n".join(parts) + "</body></html>")
    from esnsweep.runtime.store import read_header

    header = read_header(first) or {}
    shown = explorer.sample(df)
    missing = [c for c in rerun.COLUMNS if c not in shown.columns]
    if missing:
        shown = pd.concat([shown, source.whole(shown, missing)[[c for c in missing if c in
                                                                   source.columns]]], axis=1)
    explorer.write(out, explorer.payload(
        shown, value, metric_title, higher, axes, list(header.get("config_dirs") or []),
        header.get("environment") or {}, sweep_name, total=len(df),
        of_all=explorer.summary(df, value)))
    (out / "index.html").write_text(page, encoding="utf-8")
    (out / ".inputs.json").write_text(json.dumps({"key": key}))
    return out / "index.html"
