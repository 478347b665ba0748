"""``esnsweep-best RESULTS [--by AXIS ...] [--top K] [--metric M]``: the best networks of a
results folder (per group if asked), each with the command line that reruns exactly it
(:mod:`esnsweep.report.rerun` says what such a line holds).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from esnsweep.cli.main import console
from esnsweep.core import grid as grid_mod
from esnsweep.report import rerun
from esnsweep.version import __version__


def best(df: pd.DataFrame, metric: str = "nrmse", by=(), top: int = 5,
         maximize: bool = False) -> pd.DataFrame:
    """The ``top`` ok networks with the lowest (``maximize``: highest) ``metric``, per group
    of ``by`` if given."""
    ok = df[df["status"] == "ok"].sort_values(metric, ascending=not maximize, kind="stable")
    if by:
        ok = ok.groupby(list(by), sort=True).head(top)
        return ok.sort_values([*by, metric], ascending=[True] * len(by) + [not maximize],
                              kind="stable")
    return ok.head(top)


# Parts read together by streamed_best: 64 parts of 2,048 rows are some 15 MB of its
# columns, and far fewer passes of pandas than one per part.
PARTS_AT_ONCE = 64


def streamed_best(files: list, metric: str, by, top: int, maximize: bool,
                  axes: list[str]) -> tuple[pd.DataFrame, list[str]]:
    """:func:`best` over a results folder's parts (``files``), ``PARTS_AT_ONCE`` parts at a
    time, with only the columns it ranks by: each block's best ``top`` (per group) are kept
    and ranked again, which gives the folder's best (ties broken by network_id either way).
    Also the ``axes`` with more than one value. Memory: a block's few columns, not the
    folder's rows (every column of 6 million rows is some 16 GB)."""
    from esnsweep.runtime.store import load_results

    ranking = list(dict.fromkeys(["network_id", "status", metric, *by]))
    kept, seen = [], {c: set() for c in axes}
    for k in range(0, len(files), PARTS_AT_ONCE):
        part = load_results(files[k : k + PARTS_AT_ONCE],
                            columns=list(dict.fromkeys([*ranking, *axes])))
        for c in axes:
            if len(seen[c]) < 2:
                seen[c].update(part[c].unique()[:2].tolist())
        kept.append(best(part[ranking], metric, by, top, maximize))
    merged = pd.concat(kept, ignore_index=True).sort_values("network_id", kind="stable")
    return best(merged, metric, by, top, maximize), [c for c in axes if len(seen[c]) > 1]


def main(argv=None) -> int:
    from esnsweep.runtime.store import StoreError, column_names, first_rows, result_files, rows_of

    p = argparse.ArgumentParser(
        prog="esnsweep-best",
        description="The best networks of a results folder, each with the command that "
                    "reruns exactly it.")
    p.add_argument("--version", action="version", version=f"esnsweep-best {__version__}")
    p.add_argument("results", help="a results folder (or part file)")
    p.add_argument("--by", nargs="*", default=[], metavar="AXIS",
                   help="group by these columns (e.g. n_units scheme): the best of each group")
    p.add_argument("--top", type=int, default=5, help="networks per group (default 5)")
    p.add_argument("--metric", default=None,
                   help="column to rank by (default: the task's headline metric, e.g. nrmse; "
                        "accuracy to classify, memory_capacity for the memory task)")
    p.add_argument("--maximize", action="store_true",
                   help="the highest --metric is best (the default for accuracy, "
                        "memory_capacity, r2, valid_steps and the task's own such metric)")
    p.add_argument("--minimize", action="store_true", help="the lowest --metric is best")
    a = p.parse_args(argv)
    try:
        files = result_files(a.results)  # checked once; every pass below reads this list
        names = column_names(files)
        head = first_rows(files)
    except (FileNotFoundError, StoreError) as e:
        print(f"esnsweep-best: error: {e}", file=sys.stderr)
        return 2
    from esnsweep.runtime import studies
    from esnsweep.runtime.schema import HIGHER_IS_BETTER

    if a.metric is None:
        try:
            task = json.loads(str(head["task_config"].iloc[0]))
            a.metric, _, higher = studies.get(task["name"]).headline_of(task, head)
        except (KeyError, ValueError):
            a.metric, higher = "nrmse", False
    else:
        higher = a.metric in HIGHER_IS_BETTER
    if a.maximize and a.minimize:
        print("esnsweep-best: error: --maximize and --minimize: give one", file=sys.stderr)
        return 2
    a.maximize = a.maximize or (higher and not a.minimize)
    for col in [a.metric, *a.by]:
        if col not in names:
            print(f"esnsweep-best: error: {col!r} is not a column of {a.results}; columns: "
                  f"{', '.join(names)}", file=sys.stderr)
            return 2
    if a.top < 1:
        print(f"esnsweep-best: error: --top {a.top}: allowed: an integer >= 1", file=sys.stderr)
        return 2
    try:
        ranked, axes = streamed_best(files, a.metric, a.by, a.top, a.maximize,
                                     [c for c in grid_mod.AXES if c in names])
    except StoreError as e:
        print(f"esnsweep-best: error: {e}", file=sys.stderr)
        return 2
    if ranked.empty:
        print(f"esnsweep-best: no network of {a.results} ended ok", file=sys.stderr)
        return 1
    full = rows_of(files, ranked["network_id"]).set_index("network_id", drop=False)
    rows = full.loc[ranked["network_id"].to_numpy()].reset_index(drop=True)
    from esnsweep.runtime.store import read_header

    header = read_header(a.results if Path(a.results).is_dir() else Path(a.results).parent) or {}
    config_dirs = list(header.get("config_dirs") or [])
    environment = header.get("environment") or {}
    bases = rerun.sweep_bases(rows["sweep_name"].unique(), config_dirs, environment)
    shown = list(dict.fromkeys([*a.by, "network_id", "scheme", *axes, "replicate",
                                a.metric, *(["data_sha256"] if "data_sha256" in rows.columns
                                            and rows["data_sha256"].notna().any() else [])]))
    try:
        for _, row in rows.iterrows():
            print("  ".join(f"{c}={row[c]:.6g}" if isinstance(row[c], float)
                            else f"{c}={row[c]}" for c in shown))
            print("  " + rerun.rerun_line(row, bases[row["sweep_name"]], config_dirs, environment))
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. esnsweep-best ... | head: the reader has what it wanted
        import os

        # Python's recipe: point stdout at devnull so the exit's flush does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


console_main = console(main)

if __name__ == "__main__":
    console_main()
