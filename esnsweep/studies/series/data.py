"""A user's own series, read from a file (``task.data``): ``.npy``, ``.npz``, ``.csv``,
``.parquet``; every mistake in it is one line naming the file, the place and what is allowed.

Layouts (a *sequence* is a run of steps the reservoir starts afresh on, x = 0):

- ``.npy``: shape (T,) or (T, F): one series of T steps and F columns (named ``0``..``F-1``);
  (S, T, F): S sequences of T steps.
- ``.npz``: arrays ``inputs`` and optionally ``targets`` (regress), ``labels`` (classify:
  one integer per sequence), and the file's own test part ``test_inputs``,
  ``test_targets``, ``test_labels``. Each of them (T,) / (T, F) for one series or
  (S, T, F) for S sequences of one length; sequences of different lengths are either
  concatenated, (sum of lengths, F), with ``lengths`` (S,) giving each one's steps, or
  padded, (S, T_max, F), with ``lengths`` saying how many steps of each are data (the rest
  is ignored); ``test_lengths`` for the test arrays. Object arrays (pickles) are refused.
- ``.csv`` / ``.parquet``: one row per step; ``task.input_columns`` and
  ``task.target_columns`` name the columns (inputs default to every numeric column not
  otherwise used), ``task.sequence_column`` groups the rows into sequences (in the order
  each value first appears), ``task.label_column`` gives each sequence's label (one value
  per sequence).

The file's SHA-256 identifies the data: it is part of the results' identity and of every
row (``data_sha256``).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import os
from pathlib import Path

import numpy as np

from esnsweep.runtime.checks import ConfigError

FORMATS = (".npy", ".npz", ".csv", ".parquet")
NPZ_ARRAYS = ("inputs", "targets", "labels", "lengths", "test_inputs", "test_targets",
              "test_labels", "test_lengths")


class DataError(ConfigError):
    """A problem of the data itself (one line naming the file and the place)."""


@dataclasses.dataclass(frozen=True)
class Dataset:
    """Sequences as lists of (T_s, K) inputs and (T_s, L) targets (None: none given),
    ``labels`` (S,) integers or None; the ``test_`` ones the file's own test part (None:
    split by the task). ``info``: a source's facts (``lyapunov_time``, ``memory``,
    ``classes``, ``redraws``)."""

    inputs: list
    targets: list | None
    labels: np.ndarray | None
    test_inputs: list | None = None
    test_targets: list | None = None
    test_labels: np.ndarray | None = None
    input_names: tuple = ()
    target_names: tuple = ()
    sha256: str | None = None
    path: str | None = None
    info: dict = dataclasses.field(default_factory=dict)


def sha256_of(path: str) -> str:
    """The file's SHA-256, cached by its size and modification time."""
    st = os.stat(path)
    return _sha256(os.path.realpath(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _sha256(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _where(path) -> str:
    return f"task.data={str(path)!r}"


def check_file(path: str) -> Path:
    """The file of ``task.data``, readable and of a known format (DataError otherwise)."""
    p = Path(os.path.expanduser(str(path)))
    if p.suffix.lower() not in FORMATS:
        raise DataError(f"{_where(path)} has the extension {p.suffix or '(none)'!r}; allowed: "
                        f"{', '.join(FORMATS)}")
    if not p.exists():
        raise DataError(f"{_where(path)}: no such file (from {os.getcwd()})")
    if not p.is_file():
        raise DataError(f"{_where(path)} is a folder; give a file ({', '.join(FORMATS)})")
    if not os.access(p, os.R_OK):
        raise DataError(f"{_where(path)} cannot be read (permission denied)")
    if p.stat().st_size == 0:
        raise DataError(f"{_where(path)} is empty")
    return p


def _finite(path, name: str, a: np.ndarray) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        what = "NaN" if np.isnan(a[index]) else "infinite"
        place = ", ".join(map(str, index))
        raise DataError(f"{_where(path)}: {name}[{place}] is {what}; allowed: finite numbers "
                        f"(drop or fill the missing steps first)")


def _numeric(path, name: str, a: np.ndarray) -> np.ndarray:
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number)
                                 or np.issubdtype(a.dtype, np.bool_)):
        raise DataError(f"{_where(path)}: {name} holds {a.dtype} values; allowed: numbers")
    return a.astype(np.float64)


def _sequences(path, name: str, a: np.ndarray, lengths: np.ndarray | None) -> list:
    """A (T,), (T, F), (S, T, F) array (with optional lengths) as a list of (T_s, F)."""
    a = _numeric(path, name, a)
    if lengths is not None:
        lengths = _integers(path, "lengths" if not name.startswith("test_") else "test_lengths",
                            lengths)
        if lengths.ndim != 1 or (lengths < 1).any():
            raise DataError(f"{_where(path)}: lengths must be positive integers, one per "
                            f"sequence (got shape {lengths.shape})")
        if a.ndim in (1, 2):
            flat = a.reshape(len(a), -1)
            if lengths.sum() != len(flat):
                raise DataError(f"{_where(path)}: {name} has {len(flat)} steps but its lengths "
                                f"add up to {int(lengths.sum())}; allowed: concatenated "
                                f"sequences whose lengths sum to the steps")
            seqs = np.split(flat, np.cumsum(lengths)[:-1])
        elif a.ndim == 3:
            if len(lengths) != a.shape[0] or (lengths > a.shape[1]).any():
                raise DataError(f"{_where(path)}: {name} has shape {a.shape} but lengths "
                                f"{lengths.tolist()[:5]}...; allowed: one length per sequence, "
                                f"each at most {a.shape[1]}")
            seqs = [a[i, : lengths[i]] for i in range(a.shape[0])]
        else:
            raise DataError(f"{_where(path)}: {name} has shape {a.shape}; allowed: (T,), (T, F) "
                            f"or (S, T, F)")
    elif a.ndim == 1:
        seqs = [a[:, None]]
    elif a.ndim == 2:
        seqs = [a]
    elif a.ndim == 3:
        seqs = list(a)
    else:
        raise DataError(f"{_where(path)}: {name} has shape {a.shape}; allowed: (T,) or (T, F) "
                        f"for one series, (S, T, F) for S sequences")
    for i, s in enumerate(seqs):
        if len(s) == 0 or s.shape[1] == 0:
            raise DataError(f"{_where(path)}: {name} sequence {i} is empty")
        _finite(path, name if len(seqs) == 1 else f"{name} sequence {i} step", s)
    return [np.ascontiguousarray(s) for s in seqs]


def _integers(path, name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == object or not np.issubdtype(a.dtype, np.number):
        raise DataError(f"{_where(path)}: {name} holds {a.dtype} values; allowed: integers")
    if not np.issubdtype(a.dtype, np.integer):
        if not np.all(np.isfinite(a)) or not np.all(a == np.round(a)):
            bad = int(np.flatnonzero(~np.isfinite(a) | (a != np.round(a)))[0])
            raise DataError(f"{_where(path)}: {name}[{bad}] = {float(a.reshape(-1)[bad]):g} is "
                            f"not an integer; allowed: integer labels 0, 1, ...")
    return a.astype(np.int64).reshape(-1)


def _labels(path, name: str, a: np.ndarray, count: int) -> np.ndarray:
    labels = _integers(path, name, a)
    if len(labels) != count:
        raise DataError(f"{_where(path)}: {name} has {len(labels)} values for {count} "
                        f"sequences; allowed: one label per sequence")
    if (labels < 0).any():
        raise DataError(f"{_where(path)}: {name}[{int(np.flatnonzero(labels < 0)[0])}] is "
                        f"negative; allowed: labels 0, 1, ...")
    return labels


def _same_lengths(path, a: list, b: list, names: tuple[str, str]) -> None:
    if len(a) != len(b):
        raise DataError(f"{_where(path)}: {names[0]} has {len(a)} sequences and {names[1]} "
                        f"{len(b)}; allowed: the same sequences")
    for i, (x, y) in enumerate(zip(a, b)):
        if len(x) != len(y):
            which = "" if len(a) == 1 else f" (sequence {i})"
            raise DataError(f"{_where(path)}: {names[0]} has {len(x)} steps and {names[1]} "
                            f"{len(y)}{which}; allowed: one target row per input step")


def _column_names(count: int) -> tuple:
    return tuple(str(i) for i in range(count))


def _pick(path, names: tuple, wanted, key: str) -> list[int]:
    """Indices of the columns ``wanted`` among ``names`` (one line for an unknown one)."""
    out = []
    for w in wanted:
        w = str(w)
        if w not in names:
            close = [n for n in names if n.lower() == w.lower()] or \
                difflib.get_close_matches(w, names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise DataError(f"{_where(path)}: {key} names {w!r}, which is not a column{hint} "
                            f"(columns: {', '.join(names[:20])}{', ...' if len(names) > 20 else ''})")
        out.append(names.index(w))
    return out


def _columns(path, task: dict, names: tuple, exclude=()) -> tuple[list[int], list[int]]:
    """(input, target) column indices of an array or table with columns ``names``."""
    targets = _pick(path, names, task.get("target_columns") or [], "task.target_columns")
    if task.get("input_columns"):
        inputs = _pick(path, names, task["input_columns"], "task.input_columns")
    else:
        inputs = [i for i, n in enumerate(names) if i not in targets and n not in exclude]
    both = sorted(set(inputs) & set(targets))
    if both:
        raise DataError(f"{_where(path)}: column {names[both[0]]!r} is both an input and a "
                        f"target; allowed: disjoint task.input_columns and task.target_columns")
    if not inputs:
        raise DataError(f"{_where(path)}: no input column is left (columns: {', '.join(names)})")
    return inputs, targets


def _split_columns(path, task, seqs: list, names: tuple):
    inputs, targets = _columns(path, task, names)
    return ([s[:, inputs] for s in seqs], [s[:, targets] for s in seqs] if targets else None,
            tuple(names[i] for i in inputs), tuple(names[i] for i in targets))


def read_npy(path, task: dict) -> Dataset:
    try:
        a = np.load(path, allow_pickle=False)
    except ValueError as e:
        raise DataError(f"{_where(path)} cannot be read as .npy ({_reason(e)}); allowed: a "
                        f"numeric array saved by numpy.save") from None
    if a.size == 0:
        raise DataError(f"{_where(path)} holds an empty array {a.shape}")
    seqs = _sequences(path, "the array", a, None)
    inputs, targets, in_names, out_names = _split_columns(path, task, seqs,
                                                          _column_names(seqs[0].shape[1]))
    return Dataset(inputs, targets, None, input_names=in_names, target_names=out_names)


def _reason(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    reason = text[0] if text else type(e).__name__
    if "allow_pickle" in reason or "Object arrays" in reason:
        return "it holds an object array (a pickle); save numeric arrays, ragged sequences " \
               "as a (total, F) array with lengths"
    return reason


def read_npz(path, task: dict) -> Dataset:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError) as e:
        raise DataError(f"{_where(path)} cannot be read as .npz ({_reason(e)})") from None
    unknown = sorted(set(arrays) - set(NPZ_ARRAYS))
    if unknown:
        close = difflib.get_close_matches(unknown[0], NPZ_ARRAYS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise DataError(f"{_where(path)} holds an array {unknown[0]!r}{hint} (arrays read: "
                        f"{', '.join(NPZ_ARRAYS)})")
    if "inputs" not in arrays:
        raise DataError(f"{_where(path)} has no array 'inputs' (arrays: "
                        f"{', '.join(arrays) or 'none'}); allowed: {', '.join(NPZ_ARRAYS)}")
    parts = {}
    for prefix in ("", "test_"):
        if f"{prefix}inputs" not in arrays:
            if any(k.startswith(prefix) and prefix for k in arrays):
                raise DataError(f"{_where(path)} has test arrays but no 'test_inputs'")
            continue
        lengths = arrays.get(f"{prefix}lengths")
        x = _sequences(path, f"{prefix}inputs", arrays[f"{prefix}inputs"], lengths)
        y = (_sequences(path, f"{prefix}targets", arrays[f"{prefix}targets"], lengths)
             if f"{prefix}targets" in arrays else None)
        if y is not None:
            _same_lengths(path, x, y, (f"{prefix}inputs", f"{prefix}targets"))
        labels = (_labels(path, f"{prefix}labels", arrays[f"{prefix}labels"], len(x))
                  if f"{prefix}labels" in arrays else None)
        parts[prefix] = (x, y, labels)
    x, y, labels = parts[""]
    tx, ty, tl = parts.get("test_", (None, None, None))
    if tx is not None:
        if tx[0].shape[1] != x[0].shape[1]:
            raise DataError(f"{_where(path)}: test_inputs has {tx[0].shape[1]} columns and "
                            f"inputs {x[0].shape[1]}; allowed: the same columns")
        if (y is None) != (ty is None) or (labels is None) != (tl is None):
            raise DataError(f"{_where(path)}: the test arrays must match the training ones "
                            f"(targets with test_targets, labels with test_labels)")
    in_names = _column_names(x[0].shape[1])
    out_names = _column_names(y[0].shape[1]) if y is not None else ()
    if task.get("input_columns") or task.get("target_columns"):
        raise DataError(f"{_where(path)}: task.input_columns / task.target_columns choose columns "
                        f"of .npy, .csv and .parquet files; a .npz file names its arrays "
                        f"(inputs, targets)")
    return Dataset(x, y, labels, tx, ty, tl, in_names, out_names)


def read_table(path, task: dict) -> Dataset:
    import pandas as pd
    from pandas.api.types import is_numeric_dtype

    try:
        df = (pd.read_csv(path) if str(path).lower().endswith(".csv")
              else pd.read_parquet(path))
    except Exception as e:  # pandas and pyarrow raise many kinds; one line, its reason
        raise DataError(f"{_where(path)} cannot be read as a table ({_reason(e)})") from None
    if len(df) == 0 or len(df.columns) == 0:
        raise DataError(f"{_where(path)} holds no rows")
    names = tuple(str(c) for c in df.columns)
    df.columns = names
    special = [task.get("sequence_column"), task.get("label_column")]
    for key, col in zip(("task.sequence_column", "task.label_column"), special):
        if col is not None:
            _pick(path, names, [col], key)
    exclude = [c for c in special if c is not None]
    inputs, targets = _columns(path, task, names, exclude)
    if not task.get("input_columns"):  # the default: every numeric column left
        inputs = [i for i in inputs if is_numeric_dtype(df[names[i]].dtype)]
        if not inputs:
            raise DataError(f"{_where(path)}: no numeric column is left for the inputs "
                            f"(columns: {', '.join(names)})")
    for i in inputs + targets:
        col = df[names[i]]
        if not is_numeric_dtype(col.dtype) or col.dtype == bool:
            bad = pd.to_numeric(col, errors="coerce").isna() & col.notna()
            row = int(np.flatnonzero(bad.to_numpy())[0]) if bad.any() else 0
            raise DataError(f"{_where(path)}: column {names[i]!r} is not numeric (row {row}: "
                            f"{col.iloc[row]!r}); allowed: numbers")
    groups = [np.arange(len(df))]
    if task.get("sequence_column"):
        key = df[task["sequence_column"]]
        order = pd.unique(key)
        groups = [np.flatnonzero((key == v).to_numpy()) for v in order]
    x = [df.iloc[g, inputs].to_numpy(np.float64) for g in groups]
    y = [df.iloc[g, targets].to_numpy(np.float64) for g in groups] if targets else None
    for i, s in enumerate(x):
        _finite(path, f"column {names[inputs[0]]}.." if len(x) == 1 else f"sequence {i} row", s)
    for i, s in enumerate(y or []):
        _finite(path, "targets" if len(y) == 1 else f"sequence {i} targets row", s)
    labels = None
    if task.get("label_column"):
        col = df[task["label_column"]]
        per = []
        for i, g in enumerate(groups):
            values = pd.unique(col.iloc[g])
            if len(values) != 1:
                raise DataError(f"{_where(path)}: sequence {i} has labels "
                                f"{list(values[:3])}; allowed: one label per sequence")
            per.append(values[0])
        labels = _labels(path, f"column {task['label_column']}", np.asarray(per), len(groups))
    return Dataset(x, y, labels, input_names=tuple(names[i] for i in inputs),
                   target_names=tuple(names[i] for i in targets))


def read(path: str, task: dict) -> Dataset:
    """The dataset of ``task.data`` (one-line DataError for any problem)."""
    p = check_file(path)
    reader = {".npy": read_npy, ".npz": read_npz}.get(p.suffix.lower(), read_table)
    ds = reader(p, task)
    return dataclasses.replace(ds, sha256=sha256_of(str(p)), path=str(p.resolve()))
