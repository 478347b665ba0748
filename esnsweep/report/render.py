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

# The paper's box-plot figures: (sweep, scheme) -> figure number (Fig. 9 = Fig. 8's data
# restricted to 5 decades).
PAPER_FIGURES = {
    ("motor_primitives/set1", "task_rel"): 2,
    ("motor_primitives/set2", "task_rel"): 3,
    ("motor_primitives/set2", "joint_rel"): 5,
    ("motor_primitives/set2", "joint_abs"): 6,
    ("motor_primitives/set3", "joint_abs"): 8,
}
SWEPT_AXES = ("spectral_radius", "connectivity", "feedback_range", "n_units", "input_scaling",
              "noise_level")
PARAM_COLUMNS = ("network_id", "scheme", "n_units", "connectivity", "spectral_radius",
                 "feedback_range", "input_scaling", "noise_level", "replicate", "seed",
                 "pairing", "rng_stream")
# The keys that determine a sweep's results (esnsweep.run.config.SweepConfig.identity).
IDENTITY_KEYS = ("sweep_name", "seed", "task", "grid", "esn")
# Expensive report sections cached beside the results (hidden from dataset readers).
CACHE_DIR = ".esnsweep-cache"  # esnsweep.run.store.REPORT_CACHE
METRIC_COLUMNS = ("nrmse", "nrmse_aligned", "nrmse_pooled", "train_nrmse", "test_mse",
                  "max_abs_w_out", "saturation_fraction", "fb_stable", "recovered", "status")


def _load(results) -> tuple[pd.DataFrame, dict]:
    """One results folder, or several (a list) rendered together: each sweep keeps its own
    box plots, and the generalisation test compares the schemes side by side."""
    from esnsweep.run.store import load_results, read_provenance

    paths = list(results) if isinstance(results, (list, tuple)) else [results]
    frames = [load_results(p) for p in paths]
    df = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    return df, read_provenance(paths[0])


def _png(fig, path: Path) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    plt.close(fig)
    data = buf.getvalue()
    path.write_bytes(data)
    return base64.b64encode(data).decode()


def _table(df: pd.DataFrame) -> str:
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
        slot = out.setdefault(command, {"computed": 0, "wall_time_s": 0.0, "jobs": 0})
        slot["computed"] += int(r.get("computed", 0))
        slot["wall_time_s"] = max(slot["wall_time_s"], float(r.get("wall_time_s", 0.0)))
        slot["jobs"] += 1
    return out


def _cell_table(df: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    g = df.groupby(axes)["nrmse"]
    cells = pd.DataFrame({
        "networks": g.size(),
        "min_nrmse": g.min(),
        "median_nrmse": g.median(),
        "diverged": df.groupby(axes)["diverged"].sum(),
    }).reset_index()
    return cells.sort_values("median_nrmse").head(10)


def _trajectory_figures(df: pd.DataFrame, out: Path) -> list[tuple[str, str, str]]:
    """Best ok network per scheme, rebuilt and replayed on the arm (Figs. 4 and 7)."""
    from esnsweep.studies.motor import reproduce
    from esnsweep.run.rebuilding import rebuild
    from esnsweep.studies.motor.figures import trajectory_figure

    figs = []
    for scheme, sub in df[df["status"] == "ok"].groupby("scheme"):
        row = sub.loc[sub["nrmse"].idxmin()]
        net = rebuild(row)
        ys = reproduce.free_run(net)
        start = net.washout + net.sampling + 1
        teacher = net.teacher[start : start + net.test]
        title = (f"best {scheme} network #{int(row['network_id'])}: N={int(row['n_units'])}, "
                 f"spectral radius {row['spectral_radius']:g}, connectivity "
                 f"{row['connectivity']:g}, feedback range {row['feedback_range']:g}, "
                 f"NRMSE {row['nrmse']:.3g}")
        fig = trajectory_figure(reproduce.target_path(net), reproduce.task_space_path(net, ys),
                                ys, teacher, title)
        name = f"trajectory_best_{scheme}.png"
        figs.append((name, title, _png(fig, out / name)))
    return figs


def inputs_key(results, generalisation_sample: int) -> str:
    """What a report depends on: the results' parts (by checksum), the options and the
    code's version. Unchanged inputs render the same report, so it is not rendered again."""
    import hashlib

    from esnsweep import __version__
    from esnsweep.run.store import read_index
    from esnsweep.run.sweep import git_revision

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


def _generalisation(df: pd.DataFrame, out: Path, sample: int, cache: Path | None = None):
    """§A8: E_shape under displaced start postures, as a figure and a table. The replays (the
    report's most expensive part) are cached in ``cache`` (beside the results, keyed by the
    inputs), so a report of the same results is drawn again without them."""
    from esnsweep.studies.motor import generalisation
    from esnsweep.studies.motor.figures import generalisation_figure

    if sample <= 0 or not (df["status"] == "ok").any():
        return None
    if cache is not None and cache.is_file():
        res = pd.read_parquet(cache)
    else:
        res = generalisation.study(df, sample)
        if cache is not None:
            from esnsweep.run.store import atomic_write

            cache.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(cache, lambda f: res.to_parquet(f))
    summary = generalisation.summary(res)
    res.to_parquet(out / "generalisation.parquet")
    fig = generalisation_figure(summary)
    name = "generalisation.png"
    return name, _png(fig, out / name), summary


def _navigation_logs():
    from esnsweep.run import tasks

    return {f"log{k}": v for k, v in tasks.navigation_logs().items()}


def _navigation_sections(df: pd.DataFrame, out: Path) -> list[str]:
    """The demonstration logs (arena paths, Fig. 6) and the off-line errors of the sweep."""
    from esnsweep.studies.navigation import demonstrations

    parts = []
    cfg = json.loads(df["task_config"].iloc[0])
    g = df.groupby([a for a in SWEPT_AXES if df[a].nunique() > 1] or ["task"])
    table = pd.DataFrame({"networks": g.size(), "train_mse": g["train_mse"].mean(),
                          "train_mse_sd": g["train_mse"].std(), "test_mse": g["test_mse"].mean(),
                          "test_mse_sd": g["test_mse"].std()}).reset_index()
    parts.append(f"<h2>Off-line errors: inputs {html.escape(str(cfg['inputs']))}, trained on log "
                 f"{cfg['train_log']} x {cfg['presentations']}, tested on log "
                 f"{3 - cfg['train_log']} (mean and SD over the networks)</h2>" + _table(table)
                 + "<p class='cap'>The whole table of the paper's Fig. 4 (all learners, both "
                 "directions): <code>python -m esnsweep.studies.navigation.offline</code>.</p>")
    for path in demonstrations.figures(_navigation_logs(), out):
        data = base64.b64encode(path.read_bytes()).decode()
        parts.append(f"<h2>{html.escape(path.stem.replace('_', ' '))}</h2>"
                     f"<img alt='{path.name}' src='data:image/png;base64,{data}'>")
    return parts


def _navigation_checks():
    from esnsweep.studies.navigation import demonstrations
    from esnsweep.report.expectations import Expectation

    out = []
    for name, log in _navigation_logs().items():
        h = demonstrations.target_histogram(log)
        share = h[3:5].sum() / max(h.sum(), 1)
        out.append(Expectation(
            "E-C8", f"{name}: the demonstrations mostly show the target centred (Fig. 6)",
            f"{share:.0%} of visible steps in the two central of 8 bins; histogram {h.tolist()}",
            bool(share > 0.5)))
    return out


def _sine_sections(df: pd.DataFrame, out: Path) -> list[str]:
    from esnsweep.report import sine

    parts = []
    if "recovered" not in df.columns:
        parts.append("<h2>Warm-up test MSE by feedback scale and training noise (§C1)</h2>"
                     + _table(sine.warmup_table(df)))
        return parts
    parts.append("<h2>Perturbation recovery by feedback scale and training noise (§C2)</h2>"
                 "<p class='cap'>recovered = MSE over the second half of the clean segment and"
                 " of the phase-jumped segment both <= max(10 x test MSE, 1e-7); 95 % Wilson "
                 "intervals; steps = until the 20-step running MSE first falls to that level."
                 " The paper: 96/100.</p>" + _table(sine.recovery_table(df)))
    ok = df[(df["status"] == "ok") & (df["feedback_range"] > 0)]
    if len(ok):
        row = ok.loc[ok["test_mse"].idxmin()] if not ok["recovered"].any() else \
            ok[ok["recovered"]].iloc[0]
        task = json.loads(row["task_config"])
        y, d, u, start = sine.replay(row)
        title = (f"network #{int(row['network_id'])} (feedback {row['feedback_range']:g}, noise "
                 f"{row['noise_level']:g}): recovered={bool(row['recovered'])}")
        fig = sine.recovery_figure(y, d, u, start, int(row["test"]), task["noise_steps"],
                                   task["clean_steps"], title)
        name = "recovery.png"
        data = _png(fig, out / name)
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{name}' "
                     f"src='data:image/png;base64,{data}'><p class='cap'>Like the paper's Fig. 7: "
                     "red band = noise on the input, dashed line = half-period phase jump.</p>")
    return parts


def render_report(results, out=None, generalisation_sample: int = 100) -> Path:
    """Render the report of ``results`` into ``out`` (default reports/<sweep_name>/).

    ``generalisation_sample``: below-median networks per scheme replayed from displaced
    postures (§A8); 0 skips that section.
    """
    df, prov = _load(results)
    paths = list(results) if isinstance(results, (list, tuple)) else [results]
    key = inputs_key(results, generalisation_sample)
    first = Path(paths[0]) if Path(paths[0]).is_dir() else Path(paths[0]).parent
    cache = first / CACHE_DIR / f"generalisation-{key}.parquet"
    names = list(dict.fromkeys(df["sweep_name"].astype(str)))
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

    is_motor = (df["task"] == "motor_primitives").all()
    value = "nrmse" if is_motor else "test_mse"
    for (name_of_sweep, scheme), sub in df.groupby(["sweep_name", "scheme"], sort=False):
        what = "NRMSE (eq. 4)" if is_motor else "test MSE"
        paper = PAPER_FIGURES.get((name_of_sweep, scheme))
        tag = f" (the paper's Fig. {paper})" if paper else ""
        title = f"{name_of_sweep} — {scheme}: {what} of {len(sub):,} networks{tag}"
        fig = bp.boxplot_panels(sub, axes, value, title=title)
        if fig is not None:
            stem = f"{name_of_sweep.replace('/', '_')}_" if len(names) > 1 else ""
            name = (f"fig{paper}_" if paper else "") + f"{stem}boxplots_{scheme}.png"
            figures.append((name, title, _png(fig, out / name)))
            tag = " (the paper's Fig. 9)" if paper == 8 else ""
            ttl = (f"{name_of_sweep} — {scheme}: lower range (10^5) of the error "
                   f"distributions{tag}")
            fig = bp.boxplot_panels(sub, axes, value, decades=5, title=ttl)
            name = ("fig9_" if paper == 8 else "") + f"{stem}boxplots_{scheme}_range1e5.png"
            figures.append((name, ttl, _png(fig, out / name)))

    trajectories = _trajectory_figures(df, out) if is_motor else []
    gen = _generalisation(df, out, generalisation_sample, cache) if is_motor else None
    is_sine = (df["task"] == "sine").all()
    is_navigation = (df["task"] == "navigation").all()
    from esnsweep.studies.sine.report import check as sine_checks

    sine_parts = (_sine_sections(df, out) if is_sine
                  else _navigation_sections(df, out) if is_navigation else [])
    best = df.sort_values(value).head(10)
    best_cols = [c for c in PARAM_COLUMNS + METRIC_COLUMNS if c in df.columns]
    manifest = prov.get("manifest", {})
    runs = manifest.get("runs", [])
    parts = []
    parts.append(f"<h1>esnsweep report: {html.escape(sweep_name)}</h1>")
    parts.append(f"<p>{total:,} networks, {n_ok:,} ok. Results: "
                 f"<code>{html.escape(', '.join(str(Path(p).resolve()) for p in (results if isinstance(results, (list, tuple)) else [results])))}</code></p>")
    if n_ok == 0:
        parts.append("<p class='warn'><b>Every network diverged or was degenerate</b>; "
                     "the box plots show them at the 1e30 sentinel.</p>")
    parts.append("<h2>Networks by status</h2>" + _table(status_counts))
    if not figures:
        parts.append("<p>No swept axis has more than one value: there is nothing to box-plot.</p>")
    for name, title, data in figures:
        parts.append(f"<h2>{html.escape(title)}</h2>"
                     f"<img alt='{html.escape(name)}' src='data:image/png;base64,{data}'>"
                     f"<p class='cap'>{html.escape(name)}: grey box = inter-quartile range, line ="
                     " median, whiskers = 5 % / 95 % quantiles, open circles = beyond the whiskers"
                     " within 2 IQR, open triangles = beyond 2 IQR, arrows = off-scale, black dot ="
                     " mean, grey square = minimum, red count = diverged networks.</p>")
    parts.append("<h2>Best networks (lowest NRMSE)</h2>" + _table(best[best_cols]))
    for name, title, data in trajectories:
        parts.append(f"<h2>{html.escape(title)}</h2>"
                     f"<img alt='{html.escape(name)}' src='data:image/png;base64,{data}'>"
                     "<p class='cap'>Left: the target figure eight (grey) and the path the arm "
                     "draws from the network's free-running outputs (black), started from the "
                     "trained posture. Right: outputs (thin) against the teacher (thick).</p>")
    if axes:
        parts.append("<h2>Best cells (lowest median NRMSE)</h2>" + _table(_cell_table(df, axes)))
    if gen is not None:
        name, data, summary = gen
        parts.append("<h2>Generalisation to a changed initial arm posture (§A8)</h2>"
                     f"<img alt='{name}' src='data:image/png;base64,{data}'>"
                     "<p class='cap'>E_shape: mean closest-point distance of the drawn path to "
                     "the target eight after the best translation, in % of the eight's width, "
                     "for start postures displaced by m rad in 8 joint-space directions; "
                     "the kinematic floor is a perfect network of the same coding (the "
                     "teacher's own outputs) replayed from the displaced posture. Every case "
                     "is in generalisation.parquet.</p>"
                     + _table(summary))
    parts += sine_parts
    from esnsweep.report import expectations

    checks = (expectations.check(df) if is_motor else sine_checks(df) if is_sine
              else _navigation_checks() if is_navigation else [])
    if checks:
        parts.append("<h2>Expectations from the papers (SCIENCE.md §A11, §C9)</h2>"
                     + _table(expectations.table(checks)))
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
    parts.append("<h2>Provenance</h2>" + _table(prov_df))
    config = {k: v for k, v in (manifest.get("config") or prov.get("config") or {}).items()
              if k in IDENTITY_KEYS}
    parts.append("<h2>Configuration (everything that determines the results)</h2><pre>"
                 + html.escape(json.dumps(config, indent=1)) + "</pre>")
    style = ("body{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em}"
             "img{max-width:100%;border:1px solid #ddd}.tbl{border-collapse:collapse;"
             "font-size:12px}.tbl td,.tbl th{padding:2px 6px;border-bottom:1px solid #eee}"
             ".cap{font-size:12px;color:#555}.warn{color:#a00}pre{font-size:11px;"
             "background:#f6f6f6;padding:6px;overflow:auto}")
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'>"
            f"<title>esnsweep: {html.escape(sweep_name)}</title><style>{style}</style></head>"
            "<body>" + "\n".join(parts) + "</body></html>")
    (out / "index.html").write_text(page, encoding="utf-8")
    (out / ".inputs.json").write_text(json.dumps({"key": key}))
    return out / "index.html"
