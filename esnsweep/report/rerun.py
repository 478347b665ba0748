"""The command line that reruns exactly one network of a results folder.

A rerun line names the network's sweep, every task and esn value that differs from that
sweep's, each axis's value, ``grid.replicates=1`` and ``grid.stream_offset`` = the row's
random stream (its only network then draws the same weights), and the seed; its one row has
the same metrics as the row it names, bit for bit (tested). It carries what the results'
record says the sweep was found with: the ``--config-dir`` folders (a user's own sweeps and
tasks) and, for a study no entry point provides, the environment that loads it
(``ESNSWEEP_STUDIES=module:STUDY``, ``PYTHONPATH``). ``esnsweep-best`` prints these lines;
the report's explorer builds them in the browser from :func:`templates`.
"""

from __future__ import annotations

import json
import shlex

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod

ESN_KEYS = ("washout", "sampling", "test", "readout", "recurrent", "dtype",
            "spectral_squarings", "max_redraws")


def _text(v) -> str:
    """A value as a Hydra override writes it (then quoted for the shell by shlex)."""
    from esnsweep.runtime.config import hydra_value

    return hydra_value(v)


def _leaves(prefix: str, values: dict) -> dict:
    """``{dotted.key: value}`` of a nested mapping (a task's source blocks)."""
    out = {}
    for k, v in values.items():
        if isinstance(v, dict):
            out.update(_leaves(f"{prefix}{k}.", v))
        else:
            out[f"{prefix}{k}"] = v
    return out


def sweep_values(sweep_name: str, config_dirs=()):
    """The composed values of ``sweep=<sweep_name>`` (its ``task``, ``esn``, ``grid``,
    ``search``; None if it is not a sweep here or in ``config_dirs``). A sweep that is not
    runnable alone (the data task's, without its data) gives its values as composed."""
    from pathlib import Path
    from types import SimpleNamespace

    from esnsweep.runtime import config

    own = any((Path(d) / "sweep" / f"{sweep_name}.yaml").is_file() for d in config_dirs)
    if not own and sweep_name not in config.available_sweeps():
        return None
    try:
        composed = config.compose([f"sweep={sweep_name}"], config_dirs)
    except config.ConfigError:
        return None
    try:
        return config.validate(composed)
    except config.ConfigError:
        raw = config.plain_config(composed)
        grid = {k: v if isinstance(v, (list, dict)) else [v] for k, v in raw["grid"].items()}
        return SimpleNamespace(task=raw["task"], esn=raw["esn"], grid=grid,
                               search=raw.get("search") or {"name": "none"})


def _matrix_override(row, base) -> str | None:
    """``sparse`` or ``dense`` where the row's stored matrix format is not what
    ``esn.matrix=auto`` (or the sweep's own choice) picks for its size, else None."""
    stored = row.get("reservoir_matrix")  # rows from before sparse reservoirs: none
    if not isinstance(stored, str):
        return None
    chosen = base.esn.get("matrix", "auto") if base is not None else "auto"
    sparse = settings_mod.matrix_width(chosen, int(row["n_units"]),
                                       float(row["connectivity"])) > 0
    return stored if sparse != (stored == "sparse") else None  # e.g. forced, or outgrown


# The columns a rerun line reads from its row.
COLUMNS = ("sweep_name", "task_config", "data_path", "pairing", *ESN_KEYS, "reservoir_matrix",
           *(a.name for a in grid_mod.GRID_AXES), "rng_stream", "seed")
# The per-network values a template leaves open (besides the axes it is given).
PER_NETWORK = ("rng_stream", "seed")


def rerun_line(row, base=None, config_dirs=(), environment=None, open_axes=()) -> str:
    """The ``esnsweep ...`` command that computes exactly the network of ``row``, with the
    ``--config-dir`` folders and the environment its sweep was run with.

    ``open_axes``: grid axes written as ``grid.<axis>=@<axis>@`` placeholders, and then
    the random stream and seed as ``@rng_stream@`` and ``@seed@`` too (a template, see
    :func:`templates`); none: every value filled in."""
    task = json.loads(row["task_config"])
    if task.get("data") and isinstance(row.get("data_path"), str):
        task = {**task, "data": row["data_path"]}  # the file by its absolute path
    args = [token for d in config_dirs for token in ("--config-dir", str(d))]
    if base is not None:
        args.append(f"sweep={row['sweep_name']}")
        if task["name"] != base.task["name"]:
            args.append(f"task={task['name']}")
    else:  # no sweep file to start from: every value spelled out, on no sweep's defaults
        args += ["~sweep", f"task={task['name']}", f"sweep_name={row['sweep_name']}"]
    own = _leaves("", {k: v for k, v in task.items() if k != "name"})
    theirs = {} if base is None or task["name"] != base.task["name"] else _leaves("", base.task)
    for k, v in own.items():
        if k not in theirs or theirs[k] != v:
            args.append(f"task.{k}={_text(v)}")
    from esnsweep.runtime import studies

    own_phases = task["name"] in studies.load() and studies.get(task["name"]).own_phases
    for k in ESN_KEYS:
        if own_phases and k in ("washout", "sampling", "test"):
            continue  # the task's own phases (its rows record them), no esn.* value
        v = row[k].item() if hasattr(row[k], "item") else row[k]
        if base is None or base.esn.get(k) != v:
            args.append(f"esn.{k}={_text(v)}")
    matrix = _matrix_override(row, base)
    if matrix is not None:
        args.append(f"esn.matrix={matrix}")
    for a in grid_mod.GRID_AXES:
        if a.name in open_axes:
            args.append(f"grid.{a.name}=@{a.name}@")
            continue
        v = row[a.name].item() if hasattr(row[a.name], "item") else row[a.name]
        v = int(v) if a.integer else float(v)
        if base is None or base.grid[a.name] != [v]:
            args.append(f"grid.{a.name}={_text(v)}")
    stream, seed = ((f"@{k}@" for k in PER_NETWORK) if open_axes
                    else (int(row["rng_stream"]), int(row["seed"])))
    args += ["grid.replicates=1", f"grid.pairing={row['pairing']}",
             f"grid.stream_offset={stream}", f"seed={seed}"]
    if base is not None and base.search["name"] != "none":
        args.append("search=none")
    env = [f"{k}={shlex.quote(str(v))}" for k, v in (environment or {}).items()]
    return " ".join([*env, shlex.join(["esnsweep", *args])])


def sweep_bases(sweep_names, config_dirs=(), environment=None) -> dict:
    """``{sweep name: sweep_values(...)}`` for the sweeps a results folder was run with:
    loads the study its environment names, and reads only the ``config_dirs`` that exist."""
    from pathlib import Path

    from esnsweep.runtime import studies

    studies.load_from(environment or {})
    found = [d for d in config_dirs if Path(d).is_dir()]
    return {name: sweep_values(name, found) for name in sweep_names}


def templates(df, open_axes, config_dirs=(), environment=None) -> tuple[list[str], list[int]]:
    """Rerun templates for every row of ``df``: (the distinct templates, each row's index
    into them). A template is :func:`rerun_line` with ``open_axes``, ``@rng_stream@`` and
    ``@seed@`` left open; filling them with a row's values (floats as Python's ``repr``
    writes them, or any spelling of the same double) gives that row's rerun line. Rows
    share a template when everything else a line names is the same, so a whole study needs
    a handful, each sweep composed once."""
    bases = sweep_bases(df["sweep_name"].unique(), config_dirs, environment)
    keys = [c for c in ("sweep_name", "task_config", "data_path", "pairing", *ESN_KEYS,
                        "reservoir_matrix", "n_units", "connectivity",
                        *(a.name for a in grid_mod.GRID_AXES if a.name not in open_axes))
            if c in df.columns]
    groups = df.groupby(keys, sort=False, dropna=False).ngroup().to_numpy()
    firsts = {}
    for i, g in enumerate(groups.tolist()):
        firsts.setdefault(g, i)
    lines, where, of_group = [], {}, {}
    for g, i in firsts.items():
        row = df.iloc[i]
        line = rerun_line(row, bases[row["sweep_name"]], config_dirs, environment, open_axes)
        of_group[g] = where.setdefault(line, len(where))
        if of_group[g] == len(lines):
            lines.append(line)
    return lines, [of_group[g] for g in groups.tolist()]
