"""Batched Optuna search (``search=optuna``): each round proposes ``search.batch`` trials
(``batch_tpe``, esnsweep's TPE proposing a round at once, or one of Optuna's samplers asked
trial by trial), evaluates all of them (x ``grid.replicates`` networks) as one batched
engine job, writes their rows and tells the values back.

The space is the grid's axes: an axis given as a range ``{low, high, log}`` is a float
distribution (integers for ``n_units``), a list of several values a categorical one; a
one-value axis stays fixed. The study lives in an Optuna storage: ``search.storage`` (a
journal file's path or any database URL Optuna accepts) or, by default, Optuna's journal
``optuna.journal`` in the results folder's record, written a round at a time
(``optuna-dashboard results/<folder>.esnsweep/optuna.journal`` opens it; the results folder
itself holds only parquet parts). Every trial is ``replicates`` rows of the results'
parquet dataset: ``trial_number`` (= ``design_point``), network ids ``trial * replicates +
replicate``, random streams as a design's (``network_id``, or the replicate under
``pairing=common``).

A trial's value is the median over its replicates of ``search.objective`` (any numeric
column of the rows), where a network that did not end ``ok`` (diverged, degenerate) counts
as the worst value: +inf when minimising, -inf when maximising. A trial whose median network
is such a one gets that infinite value; Optuna keeps it COMPLETE and ranks it last, so the
sampler learns to avoid the region.

Resume: a round's trials are stored (RUNNING, with their parameters) before their networks are
computed, and its rows written (one parquet part) before its trials are told. Run again,
the same command loads the study; trials left RUNNING by a killed run are told from their
rows where the round was written, else evaluated first with their stored parameters. So no
trial is evaluated twice and none is lost; with ``batch_tpe`` and the default journal the
rerun writes the very rows of an uninterrupted search.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod
from esnsweep.runtime import provenance, studies
from esnsweep.runtime.checks import ConfigError
from esnsweep.runtime.progress import Progress, StopAfterChunk


def storage_path(cfg) -> Path:
    """The default storage of a search: the Optuna journal ``optuna.journal`` in the
    results' record, or ``optuna.sqlite3`` there where an earlier esnsweep began the study
    in SQLite (and no journal exists yet), so that study resumes where it is."""
    from esnsweep.runtime import store

    record = store.record_dir(Path(cfg.output_dir).resolve())
    journal, sqlite = record / store.SEARCH_STORAGE, record / store.LEGACY_SEARCH_STORAGE
    return sqlite if sqlite.exists() and not journal.exists() else journal


def storage_url(cfg) -> str:
    """Where the study is kept: ``search.storage`` as given (a database URL, or the path of
    a journal file), else the default's path (a journal) or ``sqlite:///`` URL."""
    if cfg.search["storage"]:
        return cfg.search["storage"]
    path = storage_path(cfg)
    return f"sqlite:///{path}" if path.suffix == ".sqlite3" else str(path)


def study_name(cfg) -> str:
    return cfg.search["study_name"] or f"esnsweep-{cfg.sweep_name}-{cfg.identity()}"


def space(g: dict) -> tuple[dict, dict]:
    """``(distributions, fixed)``: Optuna distributions of the sampled axes, values of the
    fixed ones."""
    from optuna.distributions import (CategoricalDistribution, FloatDistribution,
                                      IntDistribution)

    dists, fixed = {}, {}
    for a in grid_mod.GRID_AXES:
        v = g[a.name]
        if grid_mod.is_range(v):
            kind = IntDistribution if a.integer else FloatDistribution
            cast = int if a.integer else float
            dists[a.name] = kind(cast(v["low"]), cast(v["high"]), log=bool(v["log"]))
        elif len(v) > 1:
            dists[a.name] = CategoricalDistribution(list(v))
        else:
            fixed[a.name] = v[0]
    return dists, fixed


def make_sampler(cfg):
    """The configured Optuna sampler, seeded by ``seed`` (``batch_tpe`` is not one: it is
    :mod:`esnsweep.runtime.batch_tpe`, called by ``run``). TPE uses the constant liar
    (trials asked but not yet told count as bad), so the trials of one round spread out;
    CMA-ES makes one generation per round (population = batch)."""
    import warnings

    import optuna

    # QMCSampler is marked experimental; the warning would print Optuna's source path.
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    name, seed, batch = cfg.search["sampler"], cfg.seed, cfg.search["batch"]
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, constant_liar=True)
    if name == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, popsize=batch)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    return optuna.samplers.QMCSampler(seed=seed, qmc_type="sobol", scramble=True)


def total_networks(cfg) -> int:
    """Networks of a search: its trials x replicates."""
    return cfg.search["trials"] * cfg.grid["replicates"]


def check_objective(objective: str, columns) -> None:
    if objective not in columns:
        numeric = ", ".join(columns)
        raise ConfigError(f"search.objective={objective!r} is not a metric of this task's rows; "
                          f"allowed: {numeric}")


def objective_columns(cfg, data) -> list[str]:
    """The numeric per-network columns a search can optimise for ``cfg``'s task."""
    from esnsweep.core.rows import SCALAR_METRICS, SEQUENCE_METRICS
    from esnsweep.core.taskdata import SequenceData

    if isinstance(data, SequenceData):
        if data.objective == "classify":
            return ["accuracy", "train_accuracy", "max_abs_w_out", "saturation_fraction",
                    "readout_rank"]
        extra = data.extra or {}
        out = ["nrmse", "mse", "r2", "train_nrmse", "max_abs_w_out", "saturation_fraction",
               "readout_rank"]
        if data.free_run:
            out += ["free_run_nrmse", "valid_steps"]
            if data.lyapunov_time:
                out.append("valid_lyapunov_times")
        if extra.get("memory"):
            out.append("memory_capacity")
        assert set(out) <= set(SEQUENCE_METRICS)
        return out
    fixed = list(SCALAR_METRICS)
    fixed += [f"mse_{name}" for name, *_ in data.windows]
    fixed += [f"recovery_steps_{name}" for name, *_ in data.recoveries]
    return fixed


def trial_values(rows: pd.DataFrame, objective: str, direction: str) -> pd.Series:
    """Median over each trial's replicates, non-ok networks counting as the worst value."""
    worst = math.inf if direction == "minimize" else -math.inf
    v = rows[objective].astype(float).where(rows["status"] == "ok", worst)
    v = v.where(np.isfinite(v) | np.isinf(v), worst)  # NaN -> worst
    return v.groupby(rows["trial_number"]).median()


def trial_table(trials: list[tuple[int, dict]], fixed: dict, replicates: int,
                pairing: str) -> pd.DataFrame:
    """The network table of ``trials`` ``[(number, params), ...]``: ``replicates`` networks
    per trial, ids ``number * replicates + replicate``, sorted by size for the engine."""
    points = pd.DataFrame([{**fixed, **params, "design_point": n} for n, params in trials])
    for a in grid_mod.GRID_AXES:
        points[a.name] = points[a.name].astype(np.int64 if a.integer else np.float64)
    points = points.sort_values(["n_units", "design_point"], kind="stable")
    table = grid_mod.expand(points, replicates, pairing)
    table["network_id"] = table["design_point"] * replicates + table["replicate"]
    if pairing == "independent":
        table["rng_stream"] = table["network_id"]
    return table


def _delete_study(cfg) -> None:
    import optuna

    from esnsweep.runtime import store

    if cfg.search["storage"] is None:
        record = store.record_dir(Path(cfg.output_dir).resolve())
        for path in (record / store.SEARCH_STORAGE, record / store.LEGACY_SEARCH_STORAGE,
                     Path(cfg.output_dir) / "_optuna.sqlite3"):
            for suffix in ("", "-wal", "-shm", ".lock"):
                with contextlib.suppress(FileNotFoundError):
                    Path(f"{path}{suffix}").unlink()
        return
    with contextlib.suppress(KeyError):
        optuna.delete_study(study_name=study_name(cfg), storage=open_storage(cfg))


def open_storage(cfg):
    """The search's Optuna storage: an RDB storage for a database URL (``scheme://...``), else
    a ``JournalStorage`` on the file (Optuna's journal: one appended line per operation under
    a lock file, safe for several writers on one file system). The journal is the default:
    kept in the results folder's record, whose one writer is the search, it is written a
    round at a time (:mod:`esnsweep.runtime.journal`: ``storage.round()``); a journal named
    by ``search.storage`` may be shared and is written one operation at a time. A SQLite file
    left by an earlier esnsweep is opened in WAL mode with ``synchronous=NORMAL`` (a commit is
    then not an fsync; nothing committed is lost to a kill, and the parquet parts are the
    truth anyway). ``benchmarks/search.py`` prints each storage's time.
    """
    import optuna

    url = storage_url(cfg)
    if "://" not in url:
        from optuna.storages.journal import JournalFileBackend

        from esnsweep.runtime.journal import RoundJournal

        Path(url).parent.mkdir(parents=True, exist_ok=True)
        if cfg.search["storage"] is None:
            return RoundJournal(url)
        return optuna.storages.JournalStorage(JournalFileBackend(url))
    if cfg.search["storage"] is not None:
        return optuna.storages.RDBStorage(url)
    import sqlite3

    from sqlalchemy import event

    with contextlib.closing(sqlite3.connect(storage_path(cfg))) as con:
        con.execute("pragma journal_mode=WAL")  # persists in the file
    storage = optuna.storages.RDBStorage(url)
    event.listen(storage.engine, "connect",
                 lambda con, _: con.execute("pragma synchronous=NORMAL"))
    storage.engine.dispose()  # reconnect with the pragma
    return storage


def together(storage):
    """A block whose writes to ``storage`` are made in one append at its end (the default
    journal), else one by one as the storage makes them."""
    from esnsweep.runtime.journal import RoundJournal

    return storage.round() if isinstance(storage, RoundJournal) else contextlib.nullcontext()


class Stages:
    """Seconds spent per stage of a search (``with stages("engine"): ...``), summed."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    @contextlib.contextmanager
    def __call__(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0


class OptunaAsks:
    """An Optuna sampler (``make_sampler``) asked one trial at a time against an in-memory
    mirror of the stored study: its sampler sees the same trials, and asking through the
    SQL storage cost ~40-60 ms a trial here."""

    def __init__(self, cfg, dists: dict, done: list):
        import optuna

        self.dists = dists
        self.study = optuna.create_study(direction=cfg.search["direction"],
                                         sampler=make_sampler(cfg))
        self.study.add_trials(done)
        self.asked: list = []

    def ask(self, k: int, first: int) -> list[dict]:
        self.asked = [self.study.ask(self.dists) for _ in range(k)]
        return [dict(t.params) for t in self.asked]

    def tell(self, told: list[tuple[int, dict, float]], resumed: int) -> None:
        """``told``: the round's ``(number, params, value)``, first the ``resumed`` trials a
        killed run had asked, then those ``ask`` gave, in its order."""
        from optuna.trial import create_trial

        for _, params, value in told[:resumed]:
            self.study.add_trial(create_trial(params=params, distributions=self.dists,
                                              value=value))
        for t, (_, _, value) in zip(self.asked, told[resumed:]):
            self.study.tell(t, value)


class BatchTPE:
    """esnsweep's batched TPE (:mod:`esnsweep.runtime.batch_tpe`): a round at once from the
    completed trials, its random numbers from ``(seed, its first trial's number)``."""

    def __init__(self, cfg, dists: dict, done: list):
        from esnsweep.runtime import batch_tpe

        self.propose, self.space = batch_tpe.propose, batch_tpe.Space(dists)
        self.seed, self.minimize = cfg.seed, cfg.search["direction"] == "minimize"
        self.numbers, self.x, self.y = np.empty(0, dtype=np.int64), None, np.empty(0)
        self.tell([(t.number, t.params, float(t.value)) for t in done], 0)

    def ask(self, k: int, first: int) -> list[dict]:
        if not k:
            return []
        rng = np.random.default_rng([self.seed, first])
        return self.space.decode(self.propose(self.space, self.x, self.y, k, rng,
                                              self.minimize))

    def tell(self, told: list[tuple[int, dict, float]], resumed: int) -> None:
        """Add the round's ``(number, params, value)`` to the history, kept in trial order."""
        x = self.space.encode([p for _, p, _ in told])
        numbers = np.concatenate([self.numbers, [n for n, *_ in told]]).astype(np.int64)
        order = np.argsort(numbers, kind="stable")
        self.numbers = numbers[order]
        self.x = (x if self.x is None else np.vstack([self.x, x]))[order]
        self.y = np.concatenate([self.y, [v for *_, v in told]])[order]


def run(cfg, argv: list[str] | None = None, log=print, progress=None) -> dict:
    """Run (or resume) the search of ``cfg`` into ``cfg.output_dir``; a summary dict like a
    sweep's (networks computed, wall time, interrupted) plus the best trial and the seconds
    spent per stage (``stage_s``: engine, storage, sampler, rows, setup).

    A round's trials come from ``BatchTPE`` or ``OptunaAsks``; they are written to the
    storage as RUNNING with their parameters before their networks are computed, and told
    there after the round's part is written: each all at once in the default journal.
    """
    import optuna
    from optuna.trial import TrialState, create_trial

    from esnsweep.core import engine as engine_mod
    from esnsweep.runtime.store import load_results

    t_start = time.perf_counter()
    stages = Stages()
    s = cfg.search
    study_def = studies.get(cfg.task["name"])
    with stages("setup"):
        data = study_def.build(cfg.task, cfg.esn, cfg.seed)
        check_objective(s["objective"], objective_columns(cfg, data))
        settings_mod.check_budget(cfg, data)
        if cfg.overwrite:
            _delete_study(cfg)
        store = provenance.open_results(cfg, total_networks(cfg), log)
        done_parts = store.scan(log=log)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
    with stages("storage"):
        storage = open_storage(cfg)
        name = study_name(cfg)
        optuna.create_study(study_name=name, storage=storage, direction=s["direction"],
                            load_if_exists=True)
        sid = storage.get_study_id_from_name(name)
    dists, fixed = space(cfg.grid)
    replicates, trials = cfg.grid["replicates"], s["trials"]
    with stages("setup"):
        written = (load_results(cfg.output_dir) if done_parts else pd.DataFrame())
        written_values = (trial_values(written, s["objective"], s["direction"])
                          if len(written) else pd.Series(dtype=float))

    ids: dict[int, int] = {}  # trial number -> the storage's trial id

    def tell(number: int, value: float) -> None:
        tid = ids.pop(number, None)
        if tid is None:
            tid = storage.get_trial_id_from_study_id_trial_number(sid, number)
        storage.set_trial_state_values(tid, TrialState.COMPLETE, [value])

    # Trials a killed run asked: told from their rows if its round was written, else redone.
    pending = []
    with stages("storage"), together(storage):
        for t in storage.get_all_trials(sid, deepcopy=False, states=(TrialState.RUNNING,)):
            if t.number in written_values.index:
                tell(t.number, float(written_values[t.number]))
            else:
                pending.append((t.number, dict(t.params)))
    with stages("storage"):
        every = storage.get_all_trials(sid, deepcopy=False)
        done = [t for t in every if t.state == TrialState.COMPLETE]
        number = len(every)  # the next trial's
    with stages("sampler"):
        sampler = (BatchTPE(cfg, dists, done) if s["sampler"] == "batch_tpe"
                   else OptunaAsks(cfg, dists, done))
    finished = len(done)
    if (finished or pending) and finished < trials:
        log(f"esnsweep: resuming the search {name}: {finished:,} of {trials:,} "
            f"trials done" + (f", {len(pending)} to finish" if pending else ""))
    with stages("setup"):
        eng = engine_mod.Engine(cfg, data)
        prov = {**provenance.provenance(cfg, argv),
                "search": {"storage": storage_url(cfg), "study_name": name}}
    total = trials * replicates
    if progress is None:
        progress = Progress(total, min(finished, trials) * replicates, cfg.progress,
                                      cfg.sweep_name)
    computed, rounds, interrupted = 0, 0, False
    with StopAfterChunk() as stop, contextlib.closing(eng):
        while finished + len(pending) < trials or pending:
            if stop.requested:
                interrupted = True
                break
            k = max(0, min(s["batch"] - len(pending), trials - finished - len(pending)))
            with stages("sampler"):
                asked = sampler.ask(k, number)
            number += k
            stored = []
            with stages("storage"), together(storage):
                for params in asked:
                    template = create_trial(state=TrialState.RUNNING, params=params,
                                            distributions=dists)
                    tid = storage.create_new_trial(sid, template_trial=template)
                    n = storage.get_trial_number_from_id(tid)
                    ids[n] = tid
                    stored.append((n, params))
            batch = pending + stored
            with stages("rows"):
                table = trial_table(batch, fixed, replicates, cfg.grid["pairing"])
            t0 = time.perf_counter()
            with stages("engine"):
                rows = eng.run(table, progress=progress)
            with stages("rows"):
                rows = studies.study_rows(rows, study_def, cfg, data)
                rows.insert(rows.columns.get_loc("design_point") + 1, "trial_number",
                            rows["design_point"])
                store.write_part(rows, {**prov, "chunk_wall_time_s": time.perf_counter() - t0,
                                        "round": rounds})
                values = trial_values(rows, s["objective"], s["direction"])
            with stages("storage"), together(storage):
                for n, _ in batch:
                    tell(n, float(values[n]))
            with stages("sampler"):
                sampler.tell([(n, p, float(values[n])) for n, p in batch], len(pending))
            computed += len(rows)
            finished += len(batch)
            pending = []
            rounds += 1
        interrupted = interrupted or stop.requested and finished < trials
    if hasattr(progress, "close"):
        progress.close()
    with stages("storage"):
        study = optuna.load_study(study_name=name, storage=storage)
        best = {}
        with contextlib.suppress(ValueError):  # no completed trial yet
            best = {"best_value": study.best_value, "best_params": study.best_params}
    wall = time.perf_counter() - t_start
    summary = {"computed": computed, "wall_time_s": wall,
               "networks_per_s": computed / wall if wall > 0 else 0.0,
               "compile_s": eng.timings.compile_s, "compute_s": eng.timings.compute_s,
               "rounds": rounds, "folder": str(cfg.output_dir), "interrupted": interrupted,
               "storage": storage_url(cfg), "study_name": name, **best,
               "stage_s": dict(stages.seconds)}
    if computed:
        store.record_run({**summary, "shard": "0/1", "device": prov["device"],
                          "command": argv, "pid": os.getpid(), "in_worker": False,
                          "finished_unix": time.time()})
    return summary


def plan_text(cfg) -> str:
    """The dry run of a search: its space and size."""
    dists, fixed = space(cfg.grid)
    s, r = cfg.search, cfg.grid["replicates"]
    lines = [f"search {cfg.sweep_name}: optuna {s['sampler']}, {s['direction']} the median "
             f"{s['objective']} over {r} replicate(s)",
             f"  {s['trials']:,} trials in rounds of {min(s['batch'], s['trials']):,}: "
             f"{s['trials'] * r:,} networks, {-(-s['trials'] // s['batch'])} batched "
             f"engine job(s)"]
    for name, d in dists.items():
        if hasattr(d, "choices"):
            lines.append(f"  {name}: one of {', '.join(f'{c:g}' for c in d.choices)}")
        else:
            lines.append(f"  {name}: {d.low:g} .. {d.high:g}" + (" (log)" if d.log else ""))
    lines += [f"  {name} = {v:g} (fixed)" for name, v in fixed.items()
              if v != grid_mod.DEFAULTS.get(name)]
    lines.append(f"  storage {storage_url(cfg)}, study {study_name(cfg)}")
    return "\n".join(lines)
