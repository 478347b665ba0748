"""Run a validated sweep: grid -> chunks -> engine -> crash-safe parquet parts -> report."""

from __future__ import annotations

import contextlib
import functools
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from importlib import metadata as importlib_metadata

import pandas as pd

from esnsweep import config as config_mod
from esnsweep import settings as settings_mod
from esnsweep import grid as grid_mod
from esnsweep import store as store_mod


def versions() -> dict:
    out = {}
    for pkg in ("esnsweep", "jax", "jaxlib", "numpy", "pandas", "pyarrow", "hydra-core"):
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
    counts = grid_mod.counts_by_size(cfg.grid)
    total = grid_mod.n_networks(cfg.grid)
    lines = [f"sweep {cfg.sweep_name}: scheme {cfg.task['scheme']}, pairing {cfg.grid['pairing']}"]
    lines += [f"  n_units={n:>4}: {c:>7,} networks" for n, c in counts.items()]
    lines.append(f"  total: {total:,} networks")
    if cfg.shard_count > 1:
        mine = (total - cfg.shard_index + cfg.shard_count - 1) // cfg.shard_count
        lines.append(f"  shard {cfg.shard_index}/{cfg.shard_count}: {mine:,} networks")
    return "\n".join(lines)


class Progress:
    """A one-line progress bar on stderr with networks/s and ETA."""

    def __init__(self, total: int, done: int, enabled: bool, label: str):
        self.total, self.done, self.enabled, self.label = total, done, enabled, label
        self.start = time.perf_counter()
        self.start_done = done
        self.last = 0.0

    def message(self, text: str) -> None:
        if self.enabled:
            print(f"\r[{self.label}] {text}".ljust(79), file=sys.stderr, flush=True)

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if not self.enabled or (now - self.last < 0.5 and self.done < self.total):
            return
        self.last = now
        rate = (self.done - self.start_done) / max(now - self.start, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        print(
            f"\r[{self.label}] {self.done:,}/{self.total:,} networks  {rate:,.0f} net/s  "
            f"ETA {eta:,.0f}s".ljust(79),
            end="" if self.done < self.total else "\n", file=sys.stderr, flush=True,
        )


# Set by the parent for its workers: report progress as ``progress N`` lines on stdout.
WORKER_ENV = "ESNSWEEP_WORKER_PROGRESS"


class WorkerProgress:
    """A worker's progress for its parent: ``progress N`` lines on stdout (N = networks
    computed so far), at most every 0.3 s, so the parent's bar moves within a micro-batch
    instead of a part file."""

    def __init__(self):
        self.done = 0
        self.last = 0.0

    def message(self, text: str) -> None:
        pass

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if now - self.last >= 0.3:
            self.last = now
            print(f"progress {self.done}", flush=True)


class _StopAfterChunk:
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
    """
    t_start = time.perf_counter()
    workers = resolve_workers(cfg)
    if workers > 1 and cfg.shard_count == 1:
        # The parent only checks, opens the folder and supervises: it never imports JAX
        # (a second before the workers can start) unless an accelerator may be present.
        settings_mod.check_budget(cfg, backend=None if _may_have_accelerator() else "cpu")
        store = _open_store(cfg)
        store.scan(log=log)
        return run_workers(cfg, store, workers, t_start)
    from esnsweep import engine as engine_mod

    table = grid_mod.shard(grid_mod.build(cfg.grid), cfg.shard_index, cfg.shard_count)
    eng = engine_mod.Engine(cfg)
    settings_mod.check_budget(cfg, eng.data)  # too small a budget fails before anything is written
    store = _open_store(cfg)
    done_parts = store.scan(log=log)
    done_ids = set().union(*done_parts.values()) if done_parts else set()
    pending = table[~table["network_id"].isin(done_ids)]
    if done_ids:
        log(f"esnsweep: resuming {cfg.sweep_name}: {len(table) - len(pending):,} of "
            f"{len(table):,} networks already done in {cfg.output_dir}")
    chunks = plan_chunks(pending, cfg.chunk_size, cfg.shard_index, cfg.shard_count)
    prov = {
        "identity": cfg.identity(),
        "config": cfg.raw,
        "versions": versions(),
        "device": device_info(),
        "git_revision": git_revision(),
        "command": argv,
    }
    if os.environ.get(WORKER_ENV) == "stdout":
        progress = WorkerProgress()
    else:
        progress = Progress(len(table), len(table) - len(pending), cfg.progress, cfg.sweep_name)
    computed = 0
    write_s = 0.0
    interrupted = False
    eng.precompile(
        dict.fromkeys(settings_mod.padded_size(int(c["n_units"].iloc[0])) for c in chunks)
    )
    with _StopAfterChunk() as stop, contextlib.closing(eng):
        for chunk in chunks:
            if stop.requested:
                interrupted = True
                break
            n_pad = settings_mod.padded_size(int(chunk["n_units"].iloc[0]))
            if eng.settings(n_pad) not in eng._compiled:
                progress.message(f"compiling for reservoirs padded to {n_pad} units ...")
            t0 = time.perf_counter()
            rows = eng.run(chunk, progress=progress)
            t1 = time.perf_counter()
            store.write_part(rows, {**prov, "chunk_wall_time_s": t1 - t0})
            write_s += time.perf_counter() - t1
            computed += len(rows)
        interrupted = interrupted or (stop.requested and computed < len(pending))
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
    if not interrupted:
        def finish(m):
            runs = m.setdefault("runs", [])
            runs.append({**summary, "shard": f"{cfg.shard_index}/{cfg.shard_count}",
                         "device": prov["device"], "finished_unix": time.time()})
            rows_done = sum(p["rows"] for p in m.get("parts", {}).values())
            m["complete"] = rows_done == m.get("total_networks")

        store.update_manifest(finish)
    return summary


def _open_store(cfg) -> store_mod.ResultStore:
    """The results folder of ``cfg``: checked, created or resumed (nothing computed yet)."""
    header = {
        "sweep_name": cfg.sweep_name,
        "total_networks": grid_mod.n_networks(cfg.grid),
        "config": cfg.raw,
        "created_with": versions(),
    }
    return store_mod.ResultStore.open(cfg.output_dir, cfg.identity(), header, cfg.overwrite)


@functools.lru_cache(maxsize=None)
def _may_have_accelerator() -> bool:
    """Whether JAX might choose a non-CPU backend, judged without importing it."""
    platforms = os.environ.get("JAX_PLATFORMS") or os.environ.get("JAX_PLATFORM_NAME") or ""
    if platforms:
        return platforms.split(",")[0].strip().lower() != "cpu"
    from importlib import util

    if any(True for _ in importlib_metadata.entry_points(group="jax_plugins")):
        return True
    return util.find_spec("jax_plugins") is not None or util.find_spec("libtpu") is not None


def resolve_workers(cfg) -> int:
    """``workers=auto``: one process per CPU core on the CPU backend (at most 8), else 1."""
    if cfg.workers != "auto":
        return int(cfg.workers)
    if _may_have_accelerator():
        import jax

        if jax.default_backend() != "cpu":
            return 1
    return max(1, min(os.cpu_count() or 1, 8))


def run_workers(cfg, store, workers: int, t_start: float) -> dict:
    """Run the sweep as ``workers`` shard processes writing into one folder.

    XLA:CPU runs these many small per-network programs mostly on one core, and two threads
    executing programs concurrently deadlock in XLA, so processes (the shard mechanism) are
    what uses every core. Each worker is single-threaded inside.
    """
    env = dict(os.environ)
    total = grid_mod.n_networks(cfg.grid)

    def rows_done() -> int:
        m = store.read_manifest() or {}
        return sum(p["rows"] for p in m.get("parts", {}).values())

    start_done = rows_done()
    progress = Progress(total, start_done, cfg.progress, cfg.sweep_name)
    progress.message(f"{workers} worker processes ...")
    spec = tempfile.NamedTemporaryFile("w", suffix=".json", prefix="esnsweep-worker-", delete=False)
    with spec:
        json.dump({**cfg.raw, "output_dir": str(cfg.output_dir), "overwrite": False,
                   "workers": 1, "progress": False, "report": False}, spec)
    logs = [tempfile.TemporaryFile("w+") for _ in range(workers)]
    try:
        procs = [
            subprocess.Popen(
                [sys.executable, "-m", "esnsweep.worker", spec.name, f"{i}/{workers}"],
                env={**env, "ESNSWEEP_PARENT_PID": str(os.getpid()),
                     WORKER_ENV: "stdout"},
                stdout=subprocess.PIPE, stderr=logs[i],
                # Own session: a terminal's Ctrl-C reaches only this parent, which forwards
                # exactly one SIGINT (a second one would abort the workers mid-chunk).
                start_new_session=True,
            )
            for i in range(workers)
        ]
        for p, f in zip(procs, logs):
            p.log = f
            os.set_blocking(p.stdout.fileno(), False)
        return _supervise(cfg, store, procs, progress, rows_done, start_done, total, t_start,
                          workers)
    finally:
        os.unlink(spec.name)
        for f in logs:
            f.close()


def die_with_parent() -> None:
    """Linux: this worker gets SIGKILL when its parent dies (a killed sweep leaves no
    orphans). Called by the worker itself: a ``preexec_fn`` would fork a JAX process."""
    parent = os.environ.get("ESNSWEEP_PARENT_PID")
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if parent and os.getppid() != int(parent):  # the parent died before prctl took effect
        os._exit(137)


def _worker_counts(procs, counts: list, partial: list) -> None:
    """Latest complete ``progress N`` line of each worker's stdout (non-blocking); an
    incomplete last line waits in ``partial`` for the rest."""
    for i, p in enumerate(procs):
        try:
            data = os.read(p.stdout.fileno(), 1 << 16)
        except (BlockingIOError, OSError, ValueError):
            continue
        *lines, partial[i] = (partial[i] + data.decode(errors="replace")).split("\n")
        for line in lines:
            if line.startswith("progress ") and line.split()[1].isdigit():
                counts[i] = int(line.split()[1])


def _supervise(cfg, store, procs, progress, rows_done, start_done, total, t_start, workers):
    interrupted = False
    counts, partial = [0] * len(procs), [""] * len(procs)
    with _StopAfterChunk() as stop:
        asked = False
        while any(p.poll() is None for p in procs):
            if stop.requested and not asked:
                asked = True
                for p in procs:
                    if p.poll() is None:
                        p.send_signal(signal.SIGINT)
            _worker_counts(procs, counts, partial)
            done = max(rows_done(), min(start_done + sum(counts), total))
            if done > progress.done:
                progress(done - progress.done)
            time.sleep(0.25)
    errors = []
    for p in procs:
        p.log.seek(0)
        err = p.log.read()
        if p.returncode == 130:
            interrupted = True
        elif p.returncode != 0:
            lines = [ln for ln in err.strip().splitlines() if ln.strip()]
            errors.append(lines[-1] if lines else f"worker exited with status {p.returncode}")
    if errors:
        raise store_mod.StoreError(errors[0].removeprefix("esnsweep: error: "))
    done = rows_done()
    progress(done - progress.done)
    wall = time.perf_counter() - t_start
    computed = done - start_done
    # The workers' own timings (from their manifest entries), combined: stage seconds are
    # averaged over the parallel workers, per-size networks summed.
    started = time.time() - wall
    mine = [r for r in (store.read_manifest() or {}).get("runs", [])
            if r.get("finished_unix", 0) >= started and "/" in str(r.get("shard"))
            and str(r.get("shard")).endswith(f"/{workers}")]
    per_size: dict = {}
    for r in mine:
        for k, (n, sec) in r.get("per_size", {}).items():
            slot = per_size.setdefault(k, [0, 0.0])
            slot[0] += n
            slot[1] += sec / workers
    summary = {
        "computed": computed, "wall_time_s": wall,
        "networks_per_s": computed / wall if wall > 0 else 0.0,
        "compile_s": sum(r.get("compile_s", 0.0) for r in mine) / workers,
        "compute_s": sum(r.get("compute_s", 0.0) for r in mine) / workers,
        "write_s": sum(r.get("write_s", 0.0) for r in mine) / workers,
        "per_size": per_size, "folder": str(cfg.output_dir),
        "interrupted": interrupted or stop.requested, "workers": workers,
    }
    if not summary["interrupted"]:
        def finish(m):
            device = next((r["device"] for r in mine if "device" in r), None)
            m.setdefault("runs", []).append({**summary, "shard": f"0/1 ({workers} workers)",
                                             "device": device, "finished_unix": time.time()})
            m["complete"] = sum(p["rows"] for p in m.get("parts", {}).values()) == total

        store.update_manifest(finish)
    return summary
