"""Report sections of the navigation off-line sweep: its errors, the demonstration logs
(arena paths, Fig. 6) and the check of E-C8."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import pandas as pd

from esnsweep.core.grid import AXES
from esnsweep.report.expectations import Expectation
from esnsweep.report.render import html_table


def _logs() -> dict:
    from esnsweep.studies.navigation.task import navigation_logs

    return {f"log{k}": v for k, v in navigation_logs().items()}


def sections(df: pd.DataFrame, out: Path, cache: Path, options: dict) -> list[str]:
    """The off-line errors of the sweep and the demonstration logs' figures."""
    from esnsweep.studies.navigation import demonstrations

    parts = []
    cfg = json.loads(df["task_config"].iloc[0])
    g = df.groupby([a for a in AXES if df[a].nunique() > 1] or ["task"])
    table = pd.DataFrame({"networks": g.size(), "train_mse": g["train_mse"].mean(),
                          "train_mse_sd": g["train_mse"].std(), "test_mse": g["test_mse"].mean(),
                          "test_mse_sd": g["test_mse"].std()}).reset_index()
    parts.append(f"<h2>Off-line errors: inputs {html.escape(str(cfg['inputs']))}, trained on log "
                 f"{cfg['train_log']} x {cfg['presentations']}, tested on log "
                 f"{3 - cfg['train_log']} (mean and SD over the networks)</h2>"
                 + html_table(table)
                 + "<p class='cap'>The whole table of the paper's Fig. 4 (all learners, both "
                 "directions): <code>python -m esnsweep.studies.navigation.offline</code>.</p>")
    for path in demonstrations.figures(_logs(), out):
        data = base64.b64encode(path.read_bytes()).decode()
        parts.append(f"<h2>{html.escape(path.stem.replace('_', ' '))}</h2>"
                     f"<img alt='{path.name}' src='data:image/png;base64,{data}'>")
    return parts


def expectations(df: pd.DataFrame) -> list[Expectation]:
    from esnsweep.studies.navigation import demonstrations

    out = []
    for name, log in _logs().items():
        h = demonstrations.target_histogram(log)
        share = h[3:5].sum() / max(h.sum(), 1)
        out.append(Expectation(
            "E-C8", f"{name}: the demonstrations mostly show the target centred (Fig. 6)",
            f"{share:.0%} of visible steps in the two central of 8 bins; histogram {h.tolist()}",
            bool(share > 0.5)))
    return out
