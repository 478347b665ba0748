"""Run a validated sweep: grid -> chunks -> engine -> crash-safe parquet parts.

:func:`run` is the entry: with several workers it checks, opens the folder and hands the
shards to worker processes (:mod:`esnsweep.runtime.workers`; this process then never imports JAX),
else it computes in this process (:func:`run_local`, also what each worker runs).
"""

from __future__ import annotations

import contextlib
import functools
import os
import platform
import signal
import subprocess
import sys
import time
from importlib import metadata as importlib_metadata

import pandas as pd

from esnsweep.runtime import config as config_mod
from esnsweep.core import settings as settings_mod
from esnsweep.core import grid as grid_mod
from esnsweep.runtime import store as store_mod
from esnsweep.runtime import studies


def versions() -> dict:
    out = {}
    for pkg in ("esnsweep", "jax", "jaxlib", "numpy", "scipy", "pandas", "pyarrow", "hydra-core"):
        try:
            out[pkg] = importlib_metadata.version(pkg)
        except importlib_metadata.PackageNotFoundError:
            out[pkg] = None
    out["python"] = platform.python_version()
    return out


def git_revision() -> str | None:
    try:
        r = subprocess.run(
            ["git", "-C", str(config_mod.REPO_ROOT), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=5,
        )
        return r.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def device_info() -> dict:
    import jax

    devs = jax.devices()
    return {
        "backend": jax.default_backend(),
        "devices": [str(d) for d in devs],
        "device_kind": devs[0].device_kind if devs else None,
        "host": platform.node(),
    }


def plan_chunks(pending: pd.DataFrame, chunk_size: int, shard_index: int = 0,
                shard_count: int = 1) -> list[pd.DataFrame]:
    """Chunks of at most ``chunk_size`` networks, each within one padded-size bucket.

    Shard ``i`` of ``n`` takes the buckets ``i, i+n, ...`` first and the others after them:
    the parallel workers of a sweep then compile different programs first, and find the
    others in the persistent compilation cache by the time they reach them.
    """
    pads = pending["n_units"].map(settings_mod.padded_size).to_numpy()
    buckets = sorted(set(pads))
    own = buckets[shard_index % max(shard_count, 1) :: max(shard_count, 1)]
    order = own + [b for b in buckets if b not in own]
    chunks = []
    for n_pad in order:
        sub = pending[pads == n_pad]
        chunks += [sub.iloc[i : i + chunk_size] for i in range(0, len(sub), chunk_size)]
    return chunks


def dry_run_text(cfg) -> str:
    if cfg.search["name"] != "none":
        from esnsweep.runtime import search

        return search.plan_text(cfg)
    counts = grid_mod.counts_by_size(cfg.grid, cfg.seed)
    total = grid_mod.n_networks(cfg.grid)
    study = studies.get(cfg.task["name"])
    label = study.label(cfg.task, cfg.esn)
    what = f"task {cfg.task['name']}" + (f", {study.label_key} {label}" if study.label_key else "")
    lines = [f"sweep {cfg.sweep_name}: {what}, pairing {cfg.grid['pairing']}"]
    if study.summary is not None:  # what the task read (the data task: its file and split)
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


class Progress:
    """A one-line progress bar on stderr with networks/s and ETA.

    The rate is measured from the first update on: before it, the programs compile, and
    counting that time would make the first ETA many times too long."""

    def __init__(self, total: int, done: int, enabled: bool, label: str):
        self.total, self.done, self.enabled, self.label = total, done, enabled, label
        self.start_done = done
        self.first: tuple[float, int] | None = None
        self.last = 0.0
        self.open_line = False

    def message(self, text: str) -> None:
        if self.enabled:
            print(f"\r[{self.label}] {text}".ljust(79), file=sys.stderr, flush=True)
            self.open_line = False

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if self.first is None:
            self.first = (now, self.done)
        if not self.enabled or (now - self.last < 0.5 and self.done < self.total):
            return
        self.last = now
        t0, d0 = self.first
        rate = (self.done - d0) / (now - t0) if now > t0 and self.done > d0 else 0.0
        eta = f"{(self.total - self.done) / rate:,.0f}s" if rate > 0 else "--"
        shown = f"{rate:,.0f} net/s" if rate > 0 else "-- net/s"
        end = "" if self.done < self.total else "\n"
        print(f"\r[{self.label}] {self.done:,}/{self.total:,} networks  {shown}  "
              f"ETA {eta}".ljust(79), end=end, file=sys.stderr, flush=True)
        self.open_line = not end

    def close(self) -> None:
        """End a bar left mid-line (an interrupted run), so the next message starts anew."""
        if self.enabled and self.open_line:
            print(file=sys.stderr, flush=True)
            self.open_line = False


class StopAfterChunk:
    """SIGINT handler: the first Ctrl-C asks to stop after the current chunk."""

    def __init__(self):
        self.requested = False
        self._old = None

    def __enter__(self):
        def handler(signum, frame):
            if self.requested:
                raise KeyboardInterrupt
            self.requested = True
            print("\nesnsweep: stopping after the current chunk (Ctrl-C again to abort)",
                  file=sys.stderr, flush=True)

        with contextlib.suppress(ValueError):  # not in the main thread
            self._old = signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def run(cfg: config_mod.SweepConfig, argv: list[str] | None = None, log=print) -> dict:
    """Compute every missing network of ``cfg`` (or its shard) into ``cfg.output_dir``.

    Returns a summary dict (networks computed, wall time, networks/s, folder, interrupted).
    ``overwrite=true`` removes the folder's results first (here, once, before any worker
    starts).
    """
    t_start = time.perf_counter()
    workers = resolve_workers(cfg)
    if workers > 1:
        from esnsweep.runtime import workers as workers_mod

        # The parent only checks, opens the folder and supervises: it never imports JAX
        # (a second before the workers can start) unless an accelerator may be present.
        check_budget(cfg, backend=None if may_have_accelerator() else "cpu")
        store = open_store(cfg, log)
        done = store.scan(log=log)
        costly = studies.get(cfg.task["name"]).derived_note(cfg.task) is not None
        if cfg.workers == "auto" and not visible_gpus() and not costly:
            workers = workers_for(cfg, set().union(*done.values()) if done else set(), workers)
        if workers > 1:
            return workers_mod.run_sharded(cfg, store, workers, t_start, argv, log)
    return run_local(cfg, argv, log)


# A worker process costs about this many seconds before it computes (Python, JAX, the
# programs from the compilation cache); ``workers=auto`` starts another one only for at
# least this much estimated compute per worker.
WORKER_START_S = 2.0


def network_seconds(n_pad: int) -> float:
    """A rough CPU time of one network at padded size ``n_pad`` (this project's roofline:
    0.57 ms at 20 units, 2.1 ms at 52, 6.4 ms at 100, for the papers' phases)."""
    return 0.6e-6 * n_pad * n_pad + 0.3e-3


def workers_for(cfg, done_ids: set, most: int) -> int:
    """Workers worth starting for the networks still to compute: one more per
    ``WORKER_START_S`` of estimated compute, at least 1, at most ``most`` (a study whose
    rows take long beyond the engine, the closed loop of the navigation study, keeps
    ``most``)."""
    table = grid_mod.shard(grid_mod.build(cfg.grid, cfg.seed), cfg.shard_index, cfg.shard_count)
    pending = table[~table["network_id"].isin(done_ids)]
    steps = (cfg.esn["washout"] + cfg.esn["sampling"] + cfg.esn["test"]) / 1400
    pads = pending["n_units"].map(settings_mod.padded_size)
    seconds = float(sum(network_seconds(int(p)) for p in pads)) * max(steps, 0.1)
    return max(1, min(most, int(seconds // WORKER_START_S)))


def run_local(cfg: config_mod.SweepConfig, argv: list[str] | None = None, log=print,
              progress=None) -> dict:
    """Compute the missing networks of ``cfg`` (or its shard) in this process."""
    from esnsweep.core import engine as engine_mod

    t_start = time.perf_counter()
    table = grid_mod.shard(grid_mod.build(cfg.grid, cfg.seed), cfg.shard_index, cfg.shard_count)
    study = studies.get(cfg.task["name"])
    data = study.build(cfg.task, cfg.esn, cfg.seed)
    eng = engine_mod.Engine(cfg, data)
    settings_mod.check_budget(cfg, data)  # too small a budget fails before anything is written
    store = open_store(cfg, log)
    done_parts = store.scan(log=log)
    done_ids = set().union(*done_parts.values()) if done_parts else set()
    pending = table[~table["network_id"].isin(done_ids)]
    if done_ids and len(pending) < len(table):
        log(f"esnsweep: resuming {cfg.sweep_name}: {len(table) - len(pending):,} of "
            f"{len(table):,} networks already done in {cfg.output_dir}")
    chunks = plan_chunks(pending, cfg.chunk_size, cfg.shard_index, cfg.shard_count)
    prov = provenance(cfg, argv)
    if progress is None:
        progress = Progress(len(table), len(table) - len(pending), cfg.progress, cfg.sweep_name)
    computed = 0
    write_s = 0.0
    interrupted = False
    eng.precompile(
        dict.fromkeys(settings_mod.padded_size(int(c["n_units"].iloc[0])) for c in chunks)
    )
    with StopAfterChunk() as stop, contextlib.closing(eng):
        for chunk in chunks:
            if stop.requested:
                interrupted = True
                break
            n_pad = settings_mod.padded_size(int(chunk["n_units"].iloc[0]))
            if eng.settings(n_pad) not in eng._compiled:
                progress.message(f"compiling for reservoirs padded to {n_pad} units ...")
            t0 = time.perf_counter()
            rows = eng.run(chunk, progress=progress)
            note = study.derived_note(cfg.task)
            if note:
                progress.message(f"{note}: {len(rows):,} networks ...")
            rows = study_rows(rows, study, cfg, data)
            t1 = time.perf_counter()
            store.write_part(rows, {**prov, "chunk_wall_time_s": t1 - t0})
            write_s += time.perf_counter() - t1
            computed += len(rows)
        interrupted = interrupted or (stop.requested and computed < len(pending))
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


def provenance(cfg, argv) -> dict:
    """What every part of ``cfg``'s results records of how it was made."""
    return {"identity": cfg.identity(), "config": cfg.raw, "versions": versions(),
            "device": device_info(), "git_revision": git_revision(), "command": argv,
            "environment": studies.rerun_environment(cfg.task["name"])}


def study_rows(rows: pd.DataFrame, study, cfg, data) -> pd.DataFrame:
    """The engine's rows with the study's columns: ``scheme`` (its label, how reports group
    rows) after ``task``, then its constant columns, then those derived from the others."""
    rows.insert(3, "scheme", study.label(cfg.task, cfg.esn))
    for k, v in study.columns(cfg.task, data).items():
        rows[k] = [v] * len(rows) if isinstance(v, list) else v
    return study.derived(rows)


def check_budget(cfg, backend: str | None = None) -> None:
    """Every reservoir size of ``cfg`` fits ``memory_budget_mb`` (MemoryError otherwise),
    and the values that only the task's sequences can judge are allowed (ConfigError)."""
    data = studies.task_data(cfg)
    check_task_values(cfg, data)
    settings_mod.check_budget(cfg, data, backend)


def check_task_values(cfg, data=None) -> None:
    """Values only the task's sequences can judge: an input scaling needs a task with
    inputs; a search's objective must be one of its rows' metrics."""
    data = data if data is not None else studies.task_data(cfg)
    if data.n_inputs == 0 and grid_mod.extent(cfg.grid, "input_scaling")[1] > 0:
        raise config_mod.ConfigError(
            f"grid.input_scaling={config_mod.range_text(cfg.grid['input_scaling'])} but task "
            f"{cfg.task['name']} has no input, so it would change nothing; allowed: 0 "
            f"(grid.input_bias adds a constant input)")
    if cfg.search["name"] != "none":
        from esnsweep.runtime import search

        search.check_objective(cfg.search["objective"], search.objective_columns(cfg, data))


def total_networks(cfg) -> int:
    """Networks of the whole sweep: the grid's or design's, or a search's trials x
    replicates."""
    if cfg.search["name"] != "none":
        return cfg.search["trials"] * cfg.grid["replicates"]
    return grid_mod.n_networks(cfg.grid)


def open_store(cfg, log=print) -> store_mod.ResultStore:
    """The results folder of ``cfg``: checked, created or resumed (nothing computed yet)."""
    header = {
        "sweep_name": cfg.sweep_name,
        "total_networks": total_networks(cfg),
        "config": cfg.raw,
        "created_with": versions(),
        # What a rerun line needs beyond the config: the user's config folders
        # (--config-dir) and a study found by no entry point (esnsweep-best reads them).
        "config_dirs": config_mod.user_config_dirs(),
        "overrides": list(cfg.overrides),
        "environment": studies.rerun_environment(cfg.task["name"]),
    }
    return store_mod.ResultStore.open(cfg.output_dir, cfg.identity(), header, cfg.overwrite,
                                      log=log)


@functools.lru_cache(maxsize=None)
def may_have_accelerator() -> bool:
    """Whether JAX might choose a non-CPU backend, judged without importing it."""
    platforms = os.environ.get("JAX_PLATFORMS") or os.environ.get("JAX_PLATFORM_NAME") or ""
    if platforms:
        return platforms.split(",")[0].strip().lower() != "cpu"
    from importlib import util

    if any(True for _ in importlib_metadata.entry_points(group="jax_plugins")):
        return True
    return util.find_spec("jax_plugins") is not None or util.find_spec("libtpu") is not None


def visible_gpus() -> list[str]:
    """The NVIDIA GPUs this process may use (their CUDA_VISIBLE_DEVICES ids), found without
    importing JAX: ``CUDA_VISIBLE_DEVICES`` if set, else ``nvidia-smi -L``."""
    if not may_have_accelerator():
        return []
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        ids = [v.strip() for v in visible.split(",") if v.strip()]
        return [] if ids[:1] == ["-1"] else ids
    try:
        out = subprocess.run(["nvidia-smi", "-L"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return []
    return [str(i) for i, line in enumerate(out.stdout.splitlines()) if line.startswith("GPU ")]


# Cores ``workers=auto`` may use, if set (the sweeper sets it for shard jobs that share one
# machine); else the process's CPU affinity, the SLURM allocation or the Ray task's CPUs.
CPUS_ENV = "ESNSWEEP_CPUS"


def available_cpus() -> int:
    if os.environ.get(CPUS_ENV, "").isdigit():
        return max(1, int(os.environ[CPUS_ENV]))
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:
        n = os.cpu_count() or 1
    slurm = os.environ.get("SLURM_CPUS_PER_TASK", "")
    if slurm.isdigit():
        n = min(n, int(slurm))
    if "ray" in sys.modules:
        with contextlib.suppress(Exception):
            import ray

            if ray.is_initialized():
                cpus = ray.get_runtime_context().get_assigned_resources().get("CPU")
                if cpus:
                    n = min(n, max(1, int(cpus)))
    return max(1, n)


def resolve_workers(cfg) -> int:
    """``workers=auto``: one process per visible GPU; on the CPU backend one per available
    core (at most 8); 1 for other accelerators."""
    if cfg.workers != "auto":
        return int(cfg.workers)
    gpus = visible_gpus()
    if gpus:
        return len(gpus)
    if may_have_accelerator():
        import jax

        if jax.default_backend() != "cpu":
            return 1
    return max(1, min(available_cpus(), 8))
