"""The motor study's part of the reproduction matrix (issue 13): the §A11 verdicts of one
reading, judged on the part of the study each expectation is about.

Set 1 (task_rel) answers E-A1..E-A4 and E-A7; set 2 E-A4..E-A7 for task_rel, E-A7 for
joint_rel and joint_abs, E-A8 and E-A12 (the posture test on the reading's own set-2
networks, ``POSTURE_SAMPLE`` below-median networks per scheme) and E-A9; set 3 E-A10 (beside
set 2's joint_abs networks) and E-A7. The error measure is a reading too: the proposal's
networks scored by the pooled or the phase-aligned NRMSE instead of eq. (4)
(docs/science/motor.md §A6).
"""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pandas as pd

from esnsweep.report.matrix import Reproduction, cached, resample_units
# (the package's ``expectations`` attribute is the study's hook function, not this module)
ex = importlib.import_module("esnsweep.studies.motor.expectations")

SETS = {"motor_primitives/set1": "set 1", "motor_primitives/set2": "set 2",
        "motor_primitives/set3": "set 3"}
# Below-median networks per scheme replayed for E-A8 / E-A12 (the report's posture test uses
# 100; 20 keep a reading's replays under a minute) (esnsweep's choice).
POSTURE_SAMPLE = 20
# E-A11: grid cells sampled per set and scheme, whose lowest-NRMSE networks are replayed
# (``THRESHOLDS["probe_networks"]`` each) (esnsweep's choice).
PROBE_CELLS = 25
CELL = [ex.SR, ex.CONN, ex.FB, ex.N]


def _part(rows: pd.DataFrame, name: str, scheme: str | None = None) -> pd.DataFrame:
    sub = rows[rows["sweep_name"] == name]
    return sub if scheme is None else sub[sub["scheme"] == scheme]


def prepare(rows: pd.DataFrame, cache: Path, folders=(), whole=None) -> dict:
    """The posture test (§A8) of the reading's set-2 task_rel and joint_rel networks, and
    E-A11's probes of sampled cells, each cached in ``cache``; ``whole(rows)``: the whole
    rows of the networks replayed (``rows`` holds ``REPRODUCTION.row_columns``)."""
    from esnsweep.studies.motor import generalisation

    set2 = _part(rows, "motor_primitives/set2")
    set2 = set2[set2["scheme"].isin(["task_rel", "joint_rel"])]
    posture = None if set2.empty else cached(
        Path(cache) / "posture.parquet",
        lambda: generalisation.study(set2, sample=POSTURE_SAMPLE, whole=whole))
    return {"posture": posture, "probes": cached(Path(cache) / "probes.parquet",
                                                 lambda: probes(rows, whole=whole))}


def probes(rows: pd.DataFrame, cells: int = PROBE_CELLS, seed: int = 0,
           whole=None) -> pd.DataFrame:
    """E_shape at the original posture of the ``probe_networks`` lowest-NRMSE networks of
    ``cells`` randomly chosen grid cells per set and scheme (a diverged network is not
    replayed and counts as unsuitable). E_shape both ways (path to figure and figure to
    path): one way, an arm that stands still is at distance 0 from the figure."""
    from esnsweep.runtime.rebuilding import free_run, rebuild
    from esnsweep.studies.motor import generalisation

    k = ex.THRESHOLDS["probe_networks"]
    rng = np.random.default_rng(seed)
    out = []
    for (name, scheme), sub in rows.groupby(["sweep_name", "scheme"], sort=True,
                                            observed=True):
        groups = list(sub.groupby(CELL, sort=True))
        for i in rng.choice(len(groups), size=min(cells, len(groups)), replace=False):
            values, g = groups[i]
            best = g.nsmallest(k, "nrmse")
            for _, row in (best if whole is None else whole(best)).iterrows():
                e_shape = np.nan
                if row["status"] == "ok":
                    net = rebuild(row)
                    e = generalisation.evaluate(net, free_run(net), magnitudes=(0.0,),
                                                both_ways=True)
                    e_shape = float(e["e_shape"].iloc[0])
                out.append({"sweep_name": name, "scheme": scheme, "cell": int(i),
                            "network_id": int(row["network_id"]), "e_shape": e_shape,
                            "status": row["status"]})
    return pd.DataFrame(out)


def verdicts(rows: pd.DataFrame, extra, rng=None) -> list[tuple[str, object]]:
    extra = extra or {}
    gen, probe = extra.get("posture"), extra.get("probes")
    if gen is not None and rng is not None:
        # The replayed networks of every (scheme, group); the kinematic floor (one reference
        # per scheme) stays as it is.
        gen = resample_units(gen, ["scheme", "group"], "network_id", rng)
    out = []
    for (name, scheme), sub in rows.groupby(["sweep_name", "scheme"], sort=True,
                                            observed=True):
        if name not in SETS:
            continue
        mine = None if probe is None else probe[(probe["sweep_name"] == name)
                                                & (probe["scheme"] == scheme)]
        if mine is not None and rng is not None and len(mine):
            mine = resample_units(mine, [], "cell", rng)
        out.append((f"E-A11 {SETS[name]} {scheme}", ex.e_a11(sub, mine, f"{scheme}: ")))
    for name, where in SETS.items():
        part = _part(rows, name)
        for scheme, sub in part.groupby("scheme"):
            if name.endswith("set3"):
                found = [ex.e_a10(sub, _part(rows, "motor_primitives/set2", scheme)),
                         ex.e_a7(sub, scheme)]
            else:
                found = ex.check_scheme(scheme, sub)
            for e in found:
                if e is None or e.id == "E-A11":  # judged above, with the probes
                    continue
                key = f"{e.id} {where}" + (f" {scheme}" if e.id == "E-A7" else "")
                out.append((key, e))
        if name.endswith("set2") and len(part):
            for e in (ex.e_a8(part, gen), ex.e_a12(part, gen)):
                if e is not None:
                    out.append((f"{e.id} {where}", e))
    return out


def _scored_by(column: str):
    def derive(rows: pd.DataFrame) -> pd.DataFrame:
        return rows.assign(nrmse=rows[column])
    return derive


# What the papers leave open that decides each row (the figures are the page's own, beside it).
NOTES = {
    "E-A1": "Decided by the spectral radius alone: whether its levels' IQRs lie apart.",
    "E-A2": "Decided by connectivity's effect on the medians.",
    "E-A3": "Decided by the regularisation (ridge or state noise 1e-3), which the papers "
            "leave open, acting on the feedback range's effect.",
    "E-A4": "Where the single best network lies: an extreme-value statement (its bootstrap "
            "share says how stable it is).",
    "E-A5": "Decided by how strongly the feedback range acts in a literal implementation "
            "(docs/science/motor.md §A12).",
    "E-A6": "The size of the best network: an extreme-value statistic (its bootstrap share "
            "says how stable it is).",
    "E-A7": "Decided by the IQR above radius 0.9, where the radius grid has one value (1.0) "
            "(esnsweep's choice, §A9).",
    "E-A8": "Depends on the posture test's protocol (§A8, esnsweep's choice) as much as on "
            "the sweep.",
    "E-A9": "Where the best cell lies and how the IQR moves with the radius.",
    "E-A10": "Set 3's errors against set 2's, and where its extremes lie.",
    "E-A11": "Suitable = E_shape (both ways) < 5 % of the width at the original posture, not "
             "diverged (esnsweep's choice); the regulariser decides how many networks are "
             "suitable.",
    "E-A12": "task_rel integrates unit steps, so a displaced start only translates the path, "
             "as long as the best network draws the eight.",
}

REPRODUCTION = Reproduction(
    verdicts=verdicts,
    prepare=prepare,
    derived=(("nrmse=nrmse_pooled", _scored_by("nrmse_pooled")),
             ("nrmse=nrmse_aligned", _scored_by("nrmse_aligned"))),
    notes=NOTES,
    columns=("sweep_name", "scheme", ex.SR, ex.CONN, ex.FB, ex.N, "nrmse", "status"),
    # ... and the derived readings' errors; the replays read whole rows.
    row_columns=("sweep_name", "scheme", ex.SR, ex.CONN, ex.FB, ex.N, "nrmse", "status",
                 "nrmse_pooled", "nrmse_aligned"),
)
