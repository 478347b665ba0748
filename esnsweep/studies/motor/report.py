"""Report sections of the motor-primitive study: the best network of each coding replayed on
the arm (the paper's Figs. 4 and 7) and the generalisation to displaced start postures
(§A8). Both rebuild networks, so they import JAX (lazily)."""

from __future__ import annotations

import html
from pathlib import Path

import pandas as pd

from esnsweep.report.render import html_table, png
from esnsweep.report.source import as_is


def trajectory_figures(df: pd.DataFrame, out: Path, whole=as_is) -> list[tuple[str, str, str]]:
    """Best ok network per scheme, rebuilt and replayed on the arm (Figs. 4 and 7);
    ``whole(rows)``: their whole rows (``df`` may hold a few columns)."""
    from esnsweep.runtime.rebuilding import free_run, rebuild
    from esnsweep.studies.motor import reproduce
    from esnsweep.studies.motor.figures import trajectory_figure

    figs = []
    ok = df["status"] == "ok"
    for scheme, nrmse in df.loc[ok, "nrmse"].groupby(df.loc[ok, "scheme"], sort=True):
        row = whole(df.loc[[nrmse.idxmin()]]).iloc[0]
        net = rebuild(row)
        ys = free_run(net)
        start = net.washout + net.sampling + 1
        teacher = net.teacher[start : start + net.test]
        title = (f"best {scheme} network #{int(row['network_id'])}: N={int(row['n_units'])}, "
                 f"spectral radius {row['spectral_radius']:g}, connectivity "
                 f"{row['connectivity']:g}, feedback range {row['feedback_range']:g}, "
                 f"NRMSE {row['nrmse']:.3g}")
        fig = trajectory_figure(reproduce.target_path(net), reproduce.task_space_path(net, ys),
                                ys, teacher, title)
        name = f"trajectory_best_{scheme}.png"
        figs.append((name, title, png(fig, out / name)))
    return figs


def posture_test(df: pd.DataFrame, out: Path, sample: int, cache: Path | None = None,
                 whole=as_is):
    """§A8: E_shape under displaced start postures, as a figure and a table. The replays (the
    report's most expensive part) are cached in ``cache`` (beside the results, keyed by the
    inputs), so a report of the same results is drawn again without them."""
    from esnsweep.studies.motor import generalisation
    from esnsweep.studies.motor.figures import generalisation_figure

    if sample <= 0 or not (df["status"] == "ok").any():
        # No posture test this time: no earlier render's table for the verdicts to read.
        (out / "generalisation.parquet").unlink(missing_ok=True)
        return None
    if cache is not None and cache.is_file():
        res = pd.read_parquet(cache)
    else:
        res = generalisation.study(df, sample, whole=whole)
        if cache is not None:
            from esnsweep.runtime.store import atomic_write

            cache.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(cache, lambda f: res.to_parquet(f))
    summary = generalisation.summary(res)
    res.to_parquet(out / "generalisation.parquet")
    fig = generalisation_figure(summary)
    name = "generalisation.png"
    return name, png(fig, out / name), summary


def sections(df: pd.DataFrame, out: Path, cache: Path, options: dict) -> list[str]:
    """The arm replays and the posture test (``options["generalisation_sample"]`` networks
    per coding below its median; 0 skips it; the replays are cached in ``cache``)."""
    parts = []
    whole = options.get("whole_rows", as_is)
    for name, title, data in trajectory_figures(df, out, whole):
        parts.append(f"<h2>{html.escape(title)}</h2>"
                     f"<img alt='{html.escape(name)}' src='data:image/png;base64,{data}'>"
                     "<p class='cap'>Left: the target figure eight (grey) and the path the arm "
                     "draws from the network's free-running outputs (black), started from the "
                     "trained posture. Right: outputs (thin) against the teacher (thick).</p>")
    sample = int(options.get("generalisation_sample", 100))
    gen = posture_test(df, out, sample, cache / f"generalisation-{options.get('key', 'x')}.parquet",
                       whole)
    if gen is not None:
        name, data, summary = gen
        parts.append("<h2>Generalisation to a changed initial arm posture (§A8)</h2>"
                     f"<img alt='{name}' src='data:image/png;base64,{data}'>"
                     "<p class='cap'>E_shape: mean closest-point distance of the drawn path to "
                     "the target eight after the best translation, in % of the eight's width, "
                     "for start postures displaced by m rad in 8 joint-space directions; "
                     "the kinematic floor is a perfect network of the same coding (the "
                     "teacher's own outputs) replayed from the displaced posture. It is no "
                     "lower bound: the teacher's outputs were made for the trained posture "
                     "and, decoded from another, draw a distorted eight, while a network "
                     "whose free run corrects its course can draw a truer one and fall "
                     "below the floor. Every case is in generalisation.parquet.</p>"
                     + html_table(summary))
    return parts
