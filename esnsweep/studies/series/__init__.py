"""The data task (``task=series``): any time series swept as one batched job -- a user's own
file or arrays, or one of the field's benchmark sources -- for input-driven ESNs, optionally
with output feedback.

``task.data=PATH`` (:mod:`.data`: .npy, .npz, .csv, .parquet) or ``task.source=NAME``
(:mod:`.sources`: mackey_glass, narma, lorenz, henon, mso, memory, waveforms); what is learnt,
the splits and the normalisation are :mod:`.task`'s; the engine runs
:mod:`esnsweep.core.sequences`. A file's SHA-256 (not its path) is part of the results'
identity and of every row, so another file, or the same file changed, is another results
folder; ``rebuild(row)`` refuses a file whose hash differs from the row's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from omegaconf import MISSING

from esnsweep.runtime.checks import (ConfigError, MissingInput, boolean, choice, integer,
                                     number)
from esnsweep.runtime.studies import Study

SOURCES = ("mackey_glass", "narma", "lorenz", "henon", "mso", "memory", "waveforms")
FILE_KEYS = ("input_columns", "target_columns", "sequence_column", "label_column")


@dataclass
class MackeyGlassConfig:
    tau: float = MISSING
    beta: float = MISSING
    gamma: float = MISSING
    power: float = MISSING
    step: float = MISSING
    sample: float = MISSING
    transient: float = MISSING


@dataclass
class NarmaConfig:
    order: int = MISSING
    alpha: float = MISSING
    beta: float = MISSING
    gamma: float = MISSING
    delta: float = MISSING
    input_low: float = MISSING
    input_high: float = MISSING
    blowup: float = MISSING
    max_redraws: int = MISSING


@dataclass
class LorenzConfig:
    sigma: float = MISSING
    rho: float = MISSING
    beta: float = MISSING
    dt: float = MISSING
    substeps: int = MISSING
    transient: int = MISSING
    lyapunov_exponent: float = MISSING


@dataclass
class HenonConfig:
    a: float = MISSING
    b: float = MISSING
    transient: int = MISSING
    lyapunov_exponent: float = MISSING


@dataclass
class MsoConfig:
    frequencies: List[float] = MISSING
    count: int = MISSING


@dataclass
class MemoryConfig:
    max_delay: int = MISSING
    amplitude: float = MISSING


@dataclass
class WaveformsConfig:
    sequences: int = MISSING
    length: int = MISSING
    classes: int = MISSING
    period: List[float] = MISSING
    noise: float = MISSING


@dataclass
class SeriesTask:
    name: str = "series"
    data: Optional[str] = None
    source: Optional[str] = None
    objective: Optional[str] = None
    horizon: int = MISSING
    free_run: int = MISSING
    state: str = MISSING
    washout: int = MISSING
    train: Any = None
    test: Any = None
    shuffle: bool = MISSING
    normalisation: str = MISSING
    input_columns: Optional[List[str]] = None
    target_columns: Optional[List[str]] = None
    sequence_column: Optional[str] = None
    label_column: Optional[str] = None
    valid_threshold: float = MISSING
    lyapunov_time: Optional[float] = None
    readout_bias: bool = MISSING
    length: int = MISSING
    mackey_glass: MackeyGlassConfig = field(default_factory=MackeyGlassConfig)
    narma: NarmaConfig = field(default_factory=NarmaConfig)
    lorenz: LorenzConfig = field(default_factory=LorenzConfig)
    henon: HenonConfig = field(default_factory=HenonConfig)
    mso: MsoConfig = field(default_factory=MsoConfig)
    memory: MemoryConfig = field(default_factory=MemoryConfig)
    waveforms: WaveformsConfig = field(default_factory=WaveformsConfig)


def _positive(key: str, v) -> None:
    number(key, v, low=0, low_open=True, what="a number > 0")


def check(t: dict, esn: dict, grid: dict) -> None:
    """The task's values (the data itself is checked when it is read, before anything is
    written: :func:`esnsweep.studies.series.task.build`)."""
    from esnsweep.core import grid as grid_mod
    from esnsweep.studies.series import data as data_mod

    if bool(t.get("data")) == bool(t.get("source")):
        error = ConfigError if t.get("data") else MissingInput
        raise error("task=series needs exactly one of task.data=PATH (a .npy, .npz, .csv "
                          "or .parquet file) and task.source=NAME (" + ", ".join(SOURCES) + ")"
                          + (f"; both are set (data {t['data']!r}, source {t['source']!r})"
                             if t.get("data") else ""))
    if t.get("source") is not None:
        choice("task.source", t["source"], SOURCES)
        for key in FILE_KEYS:
            if t.get(key) is not None:
                raise ConfigError(f"task.{key}={t[key]!r} chooses columns of a file, but "
                                  f"task.source={t['source']} generates its data; drop it")
    else:
        data_mod.check_file(t["data"])
    if t.get("objective") is not None:
        choice("task.objective", t["objective"], ("forecast", "regress", "classify"))
    integer("task.horizon", t["horizon"], low=1)
    integer("task.free_run", t["free_run"], low=0)
    choice("task.state", t["state"], ("last", "mean"))
    integer("task.washout", t["washout"], low=0)
    boolean("task.shuffle", t["shuffle"])
    choice("task.normalisation", t["normalisation"], ("none", "standard", "minmax"))
    _positive("task.valid_threshold", t["valid_threshold"])
    if t.get("lyapunov_time") is not None:
        _positive("task.lyapunov_time", t["lyapunov_time"])
    boolean("task.readout_bias", t["readout_bias"])
    integer("task.length", t["length"], low=2)
    for key in ("input_columns", "target_columns"):
        if t.get(key) is not None and not isinstance(t[key], list):
            raise ConfigError(f"task.{key}={t[key]!r} must be a list of column names, e.g. "
                              f"task.{key}='[a,b]'")
    source = t.get("source")
    if source == "memory":
        integer("task.memory.max_delay", t["memory"]["max_delay"], low=1)
        _positive("task.memory.amplitude", t["memory"]["amplitude"])
    if source == "narma":
        integer("task.narma.order", t["narma"]["order"], low=1)
    if source == "mackey_glass":
        for k in ("tau", "step", "sample"):
            _positive(f"task.mackey_glass.{k}", t["mackey_glass"][k])
    if source == "lorenz":
        _positive("task.lorenz.dt", t["lorenz"]["dt"])
        integer("task.lorenz.substeps", t["lorenz"]["substeps"], low=1)
    if source == "mso":
        integer("task.mso.count", t["mso"]["count"], low=1)
    if source == "waveforms":
        integer("task.waveforms.sequences", t["waveforms"]["sequences"], low=2)
        integer("task.waveforms.length", t["waveforms"]["length"], low=2)
        integer("task.waveforms.classes", t["waveforms"]["classes"], low=2,
                what="2 to 4 (sine, square, triangle, sawtooth)")
        if t["waveforms"]["classes"] > 4:
            raise ConfigError(f"task.waveforms.classes={t['waveforms']['classes']} is not "
                              f"allowed; allowed: 2 to 4 (sine, square, triangle, sawtooth)")
    if grid_mod.extent(grid, "input_scaling")[1] <= 0:
        raise ConfigError("grid.input_scaling=0 with task=series: the reservoir would never "
                          "see its input; allowed: values > 0 (e.g. grid.input_scaling=1.0)")
    classify = t.get("objective") == "classify" or (source == "waveforms"
                                                     and t.get("objective") is None)
    if classify and grid_mod.extent(grid, "feedback_range")[1] > 0:
        raise ConfigError("grid.feedback_range > 0 with task.objective=classify: a sequence's "
                          "label is no signal to feed back; allowed: grid.feedback_range=0")


def build(task: dict, esn: dict, seed: int):
    from esnsweep.studies.series.task import build as build_task

    return build_task(task, seed)


def identity_task(task: dict) -> dict:
    """What determines the results: the file by its content (SHA-256, not its path), a
    source by its own parameters only (the other sources' blocks are unread)."""
    t = dict(task)
    source = t.get("source")
    for name in SOURCES:
        if name != source:
            t.pop(name, None)
    if t.get("data"):
        from esnsweep.studies.series import data as data_mod

        try:
            t["data_sha256"] = data_mod.sha256_of(str(data_mod.check_file(t["data"])))
        except ConfigError:
            t["data_sha256"] = None
        t.pop("data")
    else:
        for key in FILE_KEYS:
            t.pop(key, None)
    return t


def columns(task: dict, data) -> dict:
    extra = data.extra or {}
    return {"objective": extra.get("objective", data.objective),
            "data_path": extra.get("path"), "data_sha256": extra.get("sha256"),
            "source": task.get("source")}


def headline(task: dict, rows=None) -> tuple[str, str, bool]:
    """The report's metric: (column, title, higher is better), by the rows' objective (a
    file's objective may follow from its labels)."""
    from esnsweep.studies.series import sources

    objective = task.get("objective") or (sources.OBJECTIVES.get(task.get("source") or ""))
    if rows is not None and "objective" in rows.columns and len(rows):
        objective = str(rows["objective"].iloc[0])
    if objective == "classify":
        return "accuracy", "test accuracy", True
    if task.get("source") == "memory":
        return "memory_capacity", "memory capacity", True
    return "nrmse", "test NRMSE", False


def sections(df, out, cache, options):
    from esnsweep.studies.series.report import sections as series_sections

    return series_sections(df, out, cache, options)


def folder_text(key: str, value):
    """A data file in a folder name: its name and the first 8 hex digits of its SHA-256, so
    the same path with other content gets another folder."""
    if key != "task.data" or not value:
        return None
    from pathlib import Path

    from esnsweep.studies.series import data as data_mod

    try:
        digest = data_mod.sha256_of(str(data_mod.check_file(value)))[:8]
    except ConfigError:
        digest = "missing"
    return f"{Path(str(value)).name}@{digest}"


def summary(data) -> str:
    """One line on the data a sweep read: its file (and digest) or source, its sequences,
    columns, objective and split."""
    from esnsweep.core.taskdata import TEST, TRAIN

    extra = data.extra or {}
    where = (f"data {extra.get('path')} (sha256 {str(extra.get('sha256'))[:12]})"
             if extra.get("path") else f"source {extra.get('source')}")
    lengths = extra.get("lengths") or []
    seqs = (f"1 series of {lengths[0]:,} steps" if len(lengths) == 1 else
            f"{len(lengths):,} sequences of {min(lengths):,}-{max(lengths):,} steps")
    ins = ", ".join(extra.get("input_names") or [])
    objective = extra.get("objective", data.objective)
    if data.objective == "classify":
        roles = data.sequence_roles()
        outs = f"{data.n_classes} classes"
        split = f"{int((roles == TRAIN).sum())} train / {int((roles == TEST).sum())} test sequences"
    else:
        outs = ", ".join(extra.get("target_names") or [])
        split = (f"{len(data.rows(TRAIN)):,} train / {len(data.rows(TEST)):,} test steps"
                 + (f", free run {data.free_run}" if data.free_run else ""))
    return f"{where}: {seqs}; inputs {ins} -> {outs} ({objective}); {split}"


STUDY = Study(name="series", schema=SeriesTask, build=build, check=check,
              label=lambda task, esn: task.get("source") or _stem(task.get("data")),
              columns=columns, own_phases=True, metric="nrmse", metric_title="test NRMSE",
              headline=headline, sections=sections, identity_task=identity_task,
              folder_text=folder_text, summary=summary,
              # What its sections plot for every network; the replays read whole rows.
              report_columns=("objective", "accuracy", "class_recall", "memory_capacity",
                              "memory_curve", "nrmse", "valid_steps",
                              "valid_lyapunov_times", "free_run_nrmse"))


def _stem(path) -> str:
    from pathlib import Path

    return Path(str(path)).stem if path else "series"
