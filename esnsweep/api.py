"""The Python API for notebooks and scripts: the same engine, folders and checks as the
command line.

``esnsweep.run(sweep="motor_primitives/set2", overrides=["grid.replicates=5"])`` runs (or
resumes) a sweep, a design or a search exactly as ``esnsweep sweep=... grid.replicates=5``
would -- the same results folder, resume, provenance and report -- and returns its rows.
``esnsweep.evaluate(table, task="motor_primitives")`` scores an arbitrary table of
hyperparameter rows in one batched engine job in this process and returns their rows, written
nowhere: the building block of :mod:`esnsweep.runtime.search`. A user mistake raises
:class:`esnsweep.ConfigError` with the command line's one-line message.
"""

from __future__ import annotations

import dataclasses
import shlex

import numpy as np
import pandas as pd

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod
from esnsweep.runtime import config as config_mod
from esnsweep.runtime import jobs, studies
from esnsweep.runtime.checks import ConfigError, number_list, range_text


def _override(key: str, value) -> str:
    return f"{key}={config_mod.hydra_value(value)}"


def _flat_overrides(prefix: str, values: dict) -> list[str]:
    """``prefix.key=value`` for each entry, nested mappings as dotted keys (task.mso.count)."""
    out = []
    for k, v in values.items():
        if isinstance(v, dict):
            out += _flat_overrides(f"{prefix}.{k}", v)
        else:
            out.append(_override(f"{prefix}.{k}", v))
    return out


def _config(overrides: list[str]) -> config_mod.SweepConfig:
    return config_mod.validate(config_mod.compose(overrides))


KNOWN_COLUMNS = (*grid_mod.AXES, "network_id", "replicate", "design_point", "rng_stream")


def _check_columns(t: pd.DataFrame, overrides) -> None:
    """Refuse a column that misspells an axis (other columns, e.g. a results table's
    metrics, are ignored) and an override of an axis the table also gives."""
    import difflib

    for col in map(str, t.columns):
        if any(k in col for k in KNOWN_COLUMNS):  # an axis or a name built on one
            continue
        close = difflib.get_close_matches(col, KNOWN_COLUMNS, n=1, cutoff=0.85)
        if close:
            raise ConfigError(f"table column {col!r} is not an axis; did you mean {close[0]!r}? "
                              f"(columns read: {', '.join(KNOWN_COLUMNS)})")
    for o in overrides:
        key = str(o).lstrip("+~").split("=", 1)[0]
        if key.startswith("grid.") and key[5:] in t.columns:
            raise ConfigError(f"{o} sets an axis the table gives as a column; the table's "
                              f"values would be used: drop the column or the override")


def run(sweep: str | None = None, overrides=(), *, report: bool | None = None):
    """Run ``esnsweep [sweep=SWEEP] OVERRIDES...`` in this process and return the results
    folder's rows (a DataFrame, sorted by ``network_id``); with ``dry_run=true``, the planned
    network table instead (nothing computed). ``report`` overrides the config's ``report``.
    Ctrl-C stops after the current chunk and raises ``esnsweep.execution.Interrupted``;
    the same call resumes."""
    from esnsweep.execution import execute
    from esnsweep.runtime import store

    args = ([f"sweep={sweep}"] if sweep else []) + [str(o) for o in overrides]
    if report is not None:
        args.append(f"report={str(bool(report)).lower()}")
    cfg = _config(args)
    kind = jobs.kind_of(cfg)
    if cfg.dry_run:
        if not kind.planned:
            raise ConfigError(f"dry_run=true of a {kind.name}: its trials are chosen while it "
                              f"runs; esnsweep.run prints the plan with the command line's "
                              f"dry run")
        return grid_mod.build(cfg.grid, cfg.seed)
    kind.check(cfg)
    store.check_folder(cfg.output_dir, cfg.identity(), cfg.overwrite)
    execute(cfg, render=cfg.report, command=shlex.join(["esnsweep", *args]))
    return store.load_results(cfg.output_dir)


def evaluate(table: pd.DataFrame, task="motor_primitives", esn: dict | None = None,
             overrides=(), seed: int = 0, pairing: str = "independent") -> pd.DataFrame:
    """Score every row of ``table`` (one network each) in one batched engine job.

    ``table``: any of the axes' columns (``spectral_radius``, ``n_units``, ...; a missing
    axis takes the config's value, which must then be a single one), and optionally
    ``network_id`` (default 0..n-1), ``replicate`` (0), ``design_point`` (the row's
    position) and ``rng_stream`` (``network_id``; under ``pairing=common`` the replicate).
    A network's key is ``fold_in(fold_in(PRNGKey(seed), pairing), rng_stream)``, so the
    same row gives the same network as in a sweep with that stream. ``task``: a task name
    or a dict of ``task.*`` values with its ``name``; ``esn``: ``esn.*`` values;
    ``overrides``: any further config overrides. Returns the result rows (the sweep's
    columns), in the table's order.
    """
    if not isinstance(table, pd.DataFrame) or len(table) == 0:
        raise ConfigError("evaluate(table): table must be a non-empty pandas DataFrame")
    task = {"name": task} if isinstance(task, str) else dict(task)
    args = [f"task={task.pop('name', 'motor_primitives')}"]
    args += [_override(f"task.{k}", v) for k, v in task.items()]
    args += [_override(f"esn.{k}", v) for k, v in (esn or {}).items()]
    args += [str(o) for o in overrides] + [f"seed={seed}", f"grid.pairing={pairing}",
                                           "report=false"]
    if "ridge" in table.columns and len(table) and float(table["ridge"].max()) > 0:
        # the config's own ridge check sees the table's (each value is checked below)
        args.append(f"grid.ridge={float(table['ridge'].max())!r}")
    cfg = _config(args)
    t = table.reset_index(drop=True).copy()
    _check_columns(t, overrides)
    g = dict(cfg.grid)
    for a in grid_mod.GRID_AXES:
        if a.name not in t:
            values = g[a.name]
            if grid_mod.is_range(values) or len(values) != 1:
                raise ConfigError(f"table has no column {a.name!r} and grid.{a.name} has "
                                  f"several values; add the column or set grid.{a.name}=VALUE")
            t[a.name] = values[0]
        g[a.name] = number_list(f"table column {a.name}", sorted(set(t[a.name].tolist())),
                                low=a.low, low_open=a.low_open, high=a.high,
                                integer=a.integer, what=a.allowed)
        t[a.name] = t[a.name].astype(np.int64 if a.integer else np.float64)
    g["design"], g["samples"] = "grid", None
    if cfg.esn["readout"] == "pinv" and max(g["ridge"]) > 0:
        raise ConfigError(f"table column ridge={range_text(g['ridge'])} with "
                          f"esn.readout=pinv, which ignores it; pass esn={{'readout': 'ridge'}}")
    if cfg.esn["readout"] == "ridge" and min(g["ridge"]) <= 0:
        raise ConfigError("table column ridge has a value <= 0 with esn.readout=ridge; "
                          "allowed: ridge > 0")
    n = len(t)
    if "network_id" not in t:
        t["network_id"] = np.arange(n, dtype=np.int64)
    if t["network_id"].duplicated().any():
        raise ConfigError("table column network_id has duplicate values; each row is one "
                          "network")
    for col, default in (("replicate", 0), ("design_point", np.arange(n))):
        if col not in t:
            t[col] = default
    if "rng_stream" not in t:
        t["rng_stream"] = t["network_id"] if pairing == "independent" else t["replicate"]
    for col in ("network_id", "replicate", "design_point", "rng_stream"):
        t[col] = t[col].astype(np.int64)
    cfg = dataclasses.replace(cfg, grid=g)
    return _evaluate_table(cfg, t)


def _as_sequences(name: str, value):
    """An array-like of one series (T,) / (T, F), several of one length (S, T, F), or a list
    of (T_s, F) arrays of different lengths, as ``(array, lengths or None)`` for a .npz."""
    if isinstance(value, (list, tuple)) and value and all(
            hasattr(v, "__len__") and np.ndim(v) >= 1 for v in value) and np.ndim(value[0]) >= 1 \
            and len({np.shape(v) for v in value}) > 1:
        seqs = [np.asarray(v, dtype=np.float64) for v in value]
        seqs = [s[:, None] if s.ndim == 1 else s for s in seqs]
        if len({s.shape[1:] for s in seqs}) != 1 or seqs[0].ndim != 2:
            raise ConfigError(f"sweep({name}=...): the sequences must all be (T_s, F) arrays "
                              f"with the same F; got shapes {[s.shape for s in seqs][:4]}")
        return np.concatenate(seqs), np.array([len(s) for s in seqs])
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"sweep({name}=...): not an array of numbers") from None
    return a, None


def data_file(inputs=None, targets=None, labels=None, test_inputs=None, test_targets=None,
              test_labels=None) -> str:
    """Arrays saved as a content-addressed ``.npz`` in esnsweep's cache (``data/<sha>.npz``
    under ``$ESNSWEEP_CACHE_DIR`` or ``~/.cache/esnsweep``), its path: what ``task.data``
    then names, so the rows rebuild from it and carry its SHA-256."""
    import io

    arrays = {}
    for prefix, x, y, lab in (("", inputs, targets, labels),
                              ("test_", test_inputs, test_targets, test_labels)):
        if x is None:
            if y is not None or lab is not None:
                raise ConfigError(f"sweep({prefix}targets/{prefix}labels=...) needs "
                                  f"{prefix}inputs=...")
            continue
        a, lengths = _as_sequences(f"{prefix}inputs", x)
        arrays[f"{prefix}inputs"] = a
        if lengths is not None:
            arrays[f"{prefix}lengths"] = lengths
        if y is not None:
            arrays[f"{prefix}targets"] = _as_sequences(f"{prefix}targets", y)[0]
        if lab is not None:
            arrays[f"{prefix}labels"] = np.asarray(lab)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return _cached(buf.getvalue(), ".npz")


def table_file(df: pd.DataFrame) -> str:
    """A DataFrame saved as a content-addressed ``.parquet`` in esnsweep's cache (as
    :func:`data_file`): its columns are read by ``task.input_columns``,
    ``task.target_columns``, ``task.sequence_column``, ``task.label_column``."""
    import io

    buf = io.BytesIO()
    df.reset_index(drop=True).to_parquet(buf, index=False)
    return _cached(buf.getvalue(), ".parquet")


def _cached(blob: bytes, suffix: str) -> str:
    """``blob`` as ``data/<sha>.<suffix>`` in esnsweep's cache (written once, atomically)."""
    import hashlib

    from esnsweep.runtime import store

    folder = settings_mod.cache_dir() / "data"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{hashlib.sha256(blob).hexdigest()[:24]}{suffix}"
    if not path.is_file():
        store.atomic_write_bytes(path, blob)
    return str(path)


def sweep(inputs=None, targets=None, *, labels=None, test_inputs=None, test_targets=None,
          test_labels=None, data: str | None = None, source: str | None = None,
          grid: dict | None = None, task: dict | None = None, esn: dict | None = None,
          overrides=(), seed: int = 0, output_dir=None, report: bool = False):
    """Sweep the data task over arrays (or a file, ``data=``, or a benchmark ``source=``)
    and return one row per network as a DataFrame.

    ``inputs`` (T,), (T, F), (S, T, F) or a list of (T_s, F) arrays; ``targets`` likewise
    (regress), ``labels`` one integer per sequence (classify), ``test_*`` a test part of
    your own; none of targets and labels: forecast. ``data``: a file's path, or a DataFrame
    (one row per step; its columns chosen by ``task={"target_columns": [...], ...}``). ``grid``: ``{axis: values}`` and
    ``replicates``, ``pairing``, ``design``, ``samples``; ``task`` / ``esn``: ``task.*`` /
    ``esn.*`` values; ``overrides``: further config overrides, as on the command line. The
    sweep starts from ``sweep=series`` (its axes and ridge readout). With ``output_dir`` it
    is a sweep like the command line's (resumable parquet there, a report with
    ``report=True``); without, it runs in this process and writes nothing but the arrays'
    cache file. Mistakes raise :class:`esnsweep.ConfigError` (one line).
    """
    if sum(x is not None for x in (inputs, data, source)) != 1:
        raise ConfigError("sweep(): give exactly one of inputs=ARRAYS, data=PATH (or a "
                          "DataFrame) and source=NAME")
    if isinstance(data, pd.DataFrame):
        data = table_file(data)
    if inputs is not None:
        data = data_file(inputs, targets, labels, test_inputs, test_targets, test_labels)
    elif any(x is not None for x in (targets, labels, test_inputs, test_targets, test_labels)):
        raise ConfigError("sweep(): targets, labels and test arrays go with inputs=...")
    args = ["sweep=series", f"seed={seed}"]
    args.append(f"task.data={data}" if data is not None else f"task.source={source}")
    args += _flat_overrides("task", task or {})
    args += _flat_overrides("esn", esn or {})
    args += [_override(f"grid.{k}", v) for k, v in (grid or {}).items()]
    args += [str(o) for o in overrides]
    if output_dir is not None:
        return run(None, [*args, f"output_dir={output_dir}"], report=report)
    cfg = _config([*args, "report=false"])
    if not jobs.kind_of(cfg).planned:
        raise ConfigError("sweep() without output_dir runs a grid or a design; a search "
                          "keeps its study in a results folder: give output_dir=...")
    table = grid_mod.build(cfg.grid, cfg.seed)
    return _evaluate_table(cfg, table)


def _evaluate_table(cfg, table: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``table``'s networks, computed in this process in one engine job."""
    from esnsweep.core import engine as engine_mod

    study = studies.get(cfg.task["name"])
    data = study.build(cfg.task, cfg.esn, cfg.seed)
    jobs.GRID.check(cfg, data)
    eng = engine_mod.Engine(cfg, data)
    try:
        rows = eng.run(table[["network_id", *grid_mod.AXES, "replicate", "design_point",
                              "rng_stream"]])
    finally:
        eng.close()
    return studies.study_rows(rows, study, cfg, data)
