"""The sine experiments' part of the reproduction matrix (issue 13): E-C1 on the warm-up's
rows and E-C2a / E-C2b on the recovery's, each judged in the reading's one cell of
feedback scale x training noise (:func:`esnsweep.studies.sine.report.expectations`)."""

from __future__ import annotations

import pandas as pd

from esnsweep.report.matrix import Reproduction
from esnsweep.studies.sine import report


def verdicts(rows: pd.DataFrame, extra=None, rng=None) -> list[tuple[str, object]]:
    out = []
    for name in ("sine/warmup", "sine/recovery"):
        # Without the other sweep's columns (a reading concatenates both).
        part = rows[rows["sweep_name"] == name].dropna(axis=1, how="all")
        if len(part):
            out += [(e.id, e) for e in report.expectations(part)]
    return out


NOTES = {
    "E-C1": "Decided by the feedback scale and the training noise, which sets the floor of the "
            "test error (docs/science/navigation.md §C1, a pilot figure).",
    "E-C2a": "Decided by feedback and noise together: without feedback the echo state property "
             "forgets the burst; with feedback the noise acts on recovery and on whether the "
             "task is learned at all (the LEARNED_MSE condition).",
    "E-C2b": "The recovery times depend on the threshold the reading's test error sets.",
}

REPRODUCTION = Reproduction(verdicts=verdicts, notes=NOTES,
                            row_columns=("status", "test_mse", "recovered",
                                         "recovery_steps_noise", "recovery_steps_jump"))
