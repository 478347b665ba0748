"""Run a validated grid or design: grid -> chunks -> engine -> crash-safe parquet parts.

:func:`run` is the entry: with several workers it checks, opens the folder and hands the
shards to worker processes (:mod:`esnsweep.runtime.workers`; this process then never imports JAX),
else it computes in this process (:func:`run_local`, also what each worker runs).
:mod:`esnsweep.runtime.jobs` hands a grid or design here, a search to
:mod:`esnsweep.runtime.search`.
"""

from __future__ import annotations

import contextlib
import os
import time

import pandas as pd

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod
from esnsweep.core import taskdata
from esnsweep.runtime import config as config_mod
from esnsweep.runtime import provenance, resources, studies
from esnsweep.runtime.progress import Progress, StopAfterChunk


def plan_chunks(pending: pd.DataFrame, chunk_size: int, shard_index: int = 0,
                shard_count: int = 1, matrix: str = "auto",
                grid: dict | None = None) -> list[pd.DataFrame]:
    """Chunks of at most ``chunk_size`` networks, each within one compiled bucket (padded
    size and matrix format, ``settings.buckets``); with the sweep's ``grid``, ending where a
    harvest's block ends (``grid.harvest_blocks``: a ridge ladder is not split, so its
    harvest runs once; such a chunk may be a block longer).

    Shard ``i`` of ``n`` takes the buckets ``i, i+n, ...`` first and the others after them:
    the shard jobs of a sweep on one machine then compile different programs first, and
    find the others in the persistent compilation cache by the time they reach them.
    """
    codes, buckets = settings_mod.bucket_codes(pending, matrix)
    own = list(range(len(buckets)))[shard_index % max(shard_count, 1) :: max(shard_count, 1)]
    order = own + [k for k in range(len(buckets)) if k not in own]
    chunks = []
    for k in order:
        sub = pending[codes == k]
        if grid is None:
            ends = list(range(chunk_size, len(sub), chunk_size)) + [len(sub)]
        else:
            ends = grid_mod.block_ends(grid_mod.harvest_blocks(grid, sub["network_id"]),
                                       chunk_size)
        chunks += [sub.iloc[a:b] for a, b in zip([0, *ends[:-1]], ends) if b > a]
    return chunks


def _claimed(claim, cfg):
    """The pieces a worker's parent hands out (``claim``, :func:`run_local`), as rows of
    ``cfg``'s grid (a full grid builds just their rows: each worker of a million-network job
    holds its pieces, not the table); the first is asked for here, each next one by the loop
    that computes them."""
    table = position = None
    if cfg.grid["design"] != "grid":  # a sampled design: drawn once per job
        table = grid_mod.build(cfg.grid, cfg.seed)
        position = pd.Index(table["network_id"].to_numpy())
    claim.ask()
    while (ids := claim.take()) is not None:
        yield (grid_mod.grid_rows(cfg.grid, ids) if table is None
               else table.iloc[position.get_indexer(ids)])


def describe(cfg) -> str:
    """What a grid or design job would compute (its dry run): the task, networks per size."""
    counts = grid_mod.counts_by_size(cfg.grid, cfg.seed)
    total = grid_mod.n_networks(cfg.grid)
    study = studies.get(cfg.task["name"])
    label = study.label(cfg.task, cfg.esn)
    what = f"task {cfg.task['name']}" + (f", {study.label_key} {label}" if study.label_key else "")
    lines = [f"sweep {cfg.sweep_name}: {what}, pairing {cfg.grid['pairing']}"]
    if cfg.missing_input is not None:  # a template's dry run: the grid, and what it needs
        lines.append(f"  to run it: {cfg.missing_input}")
    elif study.summary is not None:  # what the task read (the data task: its file and split)
        lines.append("  " + study.summary(study.build(cfg.task, cfg.esn, cfg.seed)))
    if len(counts) <= 12:
        lines += [f"  n_units={n:>4}: {c:>7,} networks" for n, c in counts.items()]
    else:  # a design over many sizes: by compiled size
        pads: dict = {}
        for n, c in counts.items():
            pad = settings_mod.padded_size(n)
            lo, hi, k = pads.get(pad, (n, n, 0))
            pads[pad] = (min(lo, n), max(hi, n), k + c)
        lines += [f"  n_units={lo:>4}..{hi:<4} (padded to {p:>4}): {k:>7,} networks"
                  for p, (lo, hi, k) in sorted(pads.items())]
    if cfg.grid["design"] != "grid":
        lines.append(f"  design {cfg.grid['design']}: {cfg.grid['samples']:,} points x "
                     f"{cfg.grid['replicates']} replicates")
    lines.append(f"  total: {total:,} networks")
    if cfg.shard_count > 1:
        mine = (total - cfg.shard_index + cfg.shard_count - 1) // cfg.shard_count
        lines.append(f"  shard {cfg.shard_index}/{cfg.shard_count}: {mine:,} networks")
    return "\n".join(lines)


def run(cfg: config_mod.SweepConfig, argv: list[str] | None = None, log=print) -> dict:
    """Compute every missing network of ``cfg`` (or its shard) into ``cfg.output_dir``.

    Returns a summary dict (networks computed, wall time, networks/s, folder, interrupted).
    ``overwrite=true`` removes the folder's results first (here, once, before any worker
    starts).
    """
    t_start = time.perf_counter()
    if resources.resolve_workers(cfg) > 1:
        from esnsweep.runtime import workers as workers_mod

        # The parent only checks, opens the folder and supervises: it never imports JAX
        # (a second before the workers can start) unless an accelerator may be present.
        data = studies.task_data(cfg)
        studies.check_task(cfg, data)
        settings_mod.check_budget(cfg, data, None if resources.may_have_accelerator() else "cpu")
        store = provenance.open_results(cfg, grid_mod.n_networks(cfg.grid), log)
        done = store.scan(log=log)
        workers = worker_count(cfg, set().union(*done.values()) if done else set(), data)
        if workers > 1:
            return workers_mod.run_sharded(cfg, store, done, workers, t_start, data, argv,
                                               log)
    return run_local(cfg, argv, log)


def worker_count(cfg: config_mod.SweepConfig, done_ids: set = frozenset(), data=None) -> int:
    """Worker processes for ``cfg`` with ``done_ids`` computed: ``resources.resolve_workers``,
    and with ``workers=auto`` on CPU only as many as the compute left is worth
    (``resources.workers_for``; a study whose rows take long beyond the engine keeps them
    all). ``data``: the task's data, whose sequences give a data task's steps per network
    (without it, the ``esn`` phases' steps: an estimate, as for a multirun's first job)."""
    workers = resources.resolve_workers(cfg)
    costly = studies.get(cfg.task["name"]).derived_note(cfg.task) is not None
    if workers > 1 and cfg.workers == "auto" and not resources.visible_gpus() and not costly:
        steps = (data.steps * data.n_sequences if isinstance(data, taskdata.SequenceData)
                 else None)
        workers = resources.workers_for(cfg, done_ids, workers, steps)
    return workers


def run_local(cfg: config_mod.SweepConfig, argv: list[str] | None = None, log=print,
              progress=None, claim=None) -> dict:
    """Compute the missing networks of ``cfg`` (or its shard) in this process.

    ``claim`` (a worker of :mod:`esnsweep.runtime.workers`): the parent decides what is
    pending and hands it out a piece at a time, so this process does not scan the folder.
    ``claim.buckets`` is the order to compile in, ``claim.ask()`` requests the next piece
    and ``claim.take()`` waits for its network ids (None: no more, or none was asked for:
    after a Ctrl-C). The next piece is asked for as soon as a piece's programs have run, so
    it arrives while the rows are written.
    """
    from esnsweep.core import engine as engine_mod

    t_start = time.perf_counter()
    study = studies.get(cfg.task["name"])
    data = study.build(cfg.task, cfg.esn, cfg.seed)
    eng = engine_mod.Engine(cfg, data)
    settings_mod.check_budget(cfg, data)  # too small a budget fails before anything is written
    store = provenance.open_results(cfg, grid_mod.n_networks(cfg.grid), log)
    if claim is not None:
        pending, buckets = None, [tuple(b) for b in claim.buckets]
        chunks = _claimed(claim, cfg)
    else:
        table = grid_mod.build_shard(cfg.grid, cfg.seed, cfg.shard_index, cfg.shard_count)
        done_parts = store.scan(log=log)
        done_ids = set().union(*done_parts.values()) if done_parts else set()
        pending = table[~table["network_id"].isin(done_ids)]
        if done_ids and 0 < len(pending) < len(table):  # all done: the caller says "complete"
            log(f"esnsweep: resuming {cfg.sweep_name}: {len(table) - len(pending):,} of "
                f"{len(table):,} networks already done in {cfg.output_dir}")
        chunks = plan_chunks(pending, cfg.chunk_size, cfg.shard_index, cfg.shard_count,
                             cfg.esn["matrix"], cfg.grid)
        buckets = list(dict.fromkeys(eng.buckets(c.iloc[:1])[0] for c in chunks))
    prov = provenance.provenance(cfg, argv)
    if progress is None:  # a worker passes its own, reporting to its parent
        progress = Progress(len(table), len(table) - len(pending), cfg.progress, cfg.sweep_name)
    computed = 0
    write_s = 0.0
    interrupted = False
    eng.precompile(buckets)
    with StopAfterChunk() as stop, contextlib.closing(eng):
        for chunk in chunks:
            if stop.requested:
                interrupted = True
                break
            n_pad, width = eng.buckets(chunk.iloc[:1])[0]
            if eng.settings(n_pad, width) not in eng._compiled:
                kind = f", sparse rows of {width}" if width else ""
                # A first run on a machine compiles; later ones load the program from the
                # compilation cache (JAX_COMPILATION_CACHE_DIR), which cannot be told apart here.
                cache = os.environ.get("JAX_COMPILATION_CACHE_DIR")
                where = f"; compiled once per machine into {cache}" if cache else ""
                progress.message(f"preparing the program for reservoirs padded to {n_pad} "
                                 f"units{kind}{where} ...")
            t0 = time.perf_counter()
            rows = eng.run(chunk, progress=progress)
            if claim is not None and not stop.requested:
                claim.ask()
            note = study.derived_note(cfg.task)
            if note:
                progress.message(f"{note}: {len(rows):,} networks ...")
            rows = studies.study_rows(rows, study, cfg, data)
            t1 = time.perf_counter()
            store.write_part(rows, {**prov, "chunk_wall_time_s": t1 - t0})
            write_s += time.perf_counter() - t1
            computed += len(rows)
        # A worker stops asking once told to stop; the parent knows what is left.
        interrupted = interrupted or (stop.requested and (pending is None or
                                                          computed < len(pending)))
    if hasattr(progress, "close"):
        progress.close()
    wall = time.perf_counter() - t_start
    summary = {
        "computed": computed,
        "wall_time_s": wall,
        "networks_per_s": computed / wall if wall > 0 else 0.0,
        "compile_s": eng.timings.compile_s,
        "compute_s": eng.timings.compute_s,
        "write_s": write_s,
        "per_size": {str(k): v for k, v in sorted(eng.timings.per_size.items())},
        "folder": str(cfg.output_dir),
        "interrupted": interrupted,
    }
    if computed:
        store.record_run({**summary, "shard": f"{cfg.shard_index}/{cfg.shard_count}",
                          "device": prov["device"], "command": argv, "pid": os.getpid(),
                          "environment": prov["environment"],
                          "in_worker": bool(os.environ.get("ESNSWEEP_PARENT_PID")),
                          "finished_unix": time.time()})
    return summary
