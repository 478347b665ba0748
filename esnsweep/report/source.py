"""The rows a report reads: a few columns of every network, whole rows of the few it lists
or replays.

A report of 6 million networks cannot hold their whole rows (about 2.2 kB a row in pandas:
15.7 GB), and needs few of their columns: the grid axes, the headline metric, the status,
what its study's sections and verdicts read (``Study.report_columns``). :class:`Results`
reads those for every row (:func:`esnsweep.runtime.store.read_columns`: text shared, one
column converted at a time), and the whole rows of the networks a table lists or a section
replays from the parts that can hold them (:func:`esnsweep.runtime.store.rows_of`).
Pandas and NumPy only, no JAX.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from esnsweep.runtime import store

# Each row's results folder (its position in the folders given), where several are read.
SOURCE = "results_source"


def as_is(rows: pd.DataFrame) -> pd.DataFrame:
    """A table's rows as they are: ``whole_rows`` where the table holds every column."""
    return rows


class Results:
    """One results folder, or several rendered together (a list)."""

    def __init__(self, results):
        self.paths = [Path(p) for p in (results if isinstance(results, (list, tuple))
                                        else [results])]
        self.files = [store.result_files(p) for p in self.paths]
        self.first = store.first_rows(self.files[0])
        self.columns = store.column_names(self.files[0])

    def table(self, columns=None) -> pd.DataFrame:
        """``columns`` (those the rows have; None: every column) and ``network_id`` of
        every row, sorted by folder and ``network_id``; with several folders, the column
        ``results_source`` says whose each row is."""
        wanted = self.columns if columns is None else [c for c in dict.fromkeys(columns)]
        return store.read_columns(self.files, wanted,
                                  source=SOURCE if len(self.paths) > 1 else None)

    def whole(self, rows: pd.DataFrame, columns=None) -> pd.DataFrame:
        """The whole rows (or ``columns`` and ``network_id``) of the networks of ``rows``
        (rows of :meth:`table`), in their order and with their index."""
        src = rows[SOURCE].to_numpy() if SOURCE in rows.columns else np.zeros(len(rows), int)
        frames, positions = [], []
        for k in np.unique(src):
            at = np.flatnonzero(src == k)
            ids = rows["network_id"].to_numpy()[at]
            got = store.rows_of(self.files[int(k)], ids, columns).set_index(
                "network_id", drop=False)
            missing = sorted(set(ids.tolist()) - set(got.index.tolist()))
            if missing:
                raise store.StoreError(
                    f"{self.paths[int(k)]}: network {missing[0]} is no longer in the folder "
                    "(it changed while the report read it); render the report again")
            frames.append(got.loc[ids])
            positions.append(at)
        if not frames:
            return store.rows_of(self.files[0], [], columns).set_axis(rows.index[:0])
        whole = pd.concat(frames, ignore_index=True)
        whole = whole.iloc[np.argsort(np.concatenate(positions), kind="stable")]
        return whole.set_axis(rows.index)
