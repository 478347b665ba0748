"""Local worker processes: one sweep (or shard) computed by several processes into one folder.

XLA:CPU runs these many small per-network programs on one core, and two threads executing
programs concurrently deadlock in XLA, so processes are what uses every core (on a machine
with several GPUs: one process per GPU, each seeing its own).

The parent hands the networks out a piece at a time (:class:`Pieces`) to whichever worker
asks, so the workers finish a job together even where their cores are not equally fast (a
fixed half each left one idle for up to 3 s of a 44 s job here). A network's result depends
only on its own parameters, so the rows are bit-identical whoever computes them; which part
file holds a network is the only thing that varies between runs.

The workers (``python -m esnsweep.runtime.worker``) are started once and kept for every job of a
multirun in this process (:func:`keep`), so JAX is imported and programs are compiled once.
They read one JSON line at a time on stdin -- a job ``{"config": ..., "buckets": [...]}``,
or the answer to their request for work, ``{"piece": [network ids] | null}`` -- and answer
JSON lines on their stdout: ``{"next": true}`` (a request for the next piece),
``{"progress": N}`` (networks computed so far in this job), ``{"message": text}`` (a stage
worth saying, shown on the parent's bar) and ``{"done": code, "error": message, "summary":
{...}}``. The parent never imports JAX.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod
from esnsweep.runtime import resources, studies
from esnsweep.runtime import store as store_mod
from esnsweep.runtime.progress import Progress, StopAfterChunk

# Exit codes a worker reports for a job: 0 done, 2 a user mistake (one-line error), 130
# stopped by Ctrl-C after a chunk.
USER_ERROR, INTERRUPTED = 2, 130


class WorkerError(RuntimeError):
    """A worker process died or failed; the message is one line."""


class Pieces:
    """A job's pending networks, handed out a piece at a time (guided self-scheduling).

    A piece holds networks of one compiled bucket: about ``1 / (2 W)`` of the networks left
    (``W`` workers), at most ``chunk_size`` (a part file's rows) and rounded up to whole
    device calls of its bucket (``batch``: bucket -> networks per call; a call's unused
    slots cost as much as used ones). Pieces so shrink towards the end of the job, and the
    last ones take a device call or two: the workers finish within about that of each
    other, however unequal their speeds.

    Worker ``j`` starts at bucket ``j B / W`` of the ``B`` buckets and goes on through them
    in a circle (:meth:`order`, also the order it compiles them in): on a cold cache the
    workers first compile different programs, and each finds most of the others' already
    saved when it gets there.

    ``pending``: the job's networks left to compute (``network_id``, ``n_units``,
    ``connectivity``), in id order; ``matrix``: ``esn.matrix``.
    """

    def __init__(self, pending, matrix: str, batch: dict, chunk_size: int, n_workers: int,
                 grid: dict | None = None):
        codes, keys = settings_mod.bucket_codes(pending, matrix)
        ids = pending["network_id"].to_numpy(np.int64)
        self.buckets = keys
        self._left = {b: ids[codes == k] for k, b in enumerate(keys)}
        # A piece ends where a harvest's block ends (a ridge ladder is computed once).
        self._changes = {b: np.flatnonzero(np.diff(grid_mod.harvest_blocks(grid, left))) + 1
                         if grid is not None else None for b, left in self._left.items()}
        self._taken = dict.fromkeys(self.buckets, 0)
        self.remaining = len(ids)
        self.batch, self.chunk_size, self.n_workers = batch, int(chunk_size), int(n_workers)

    def order(self, j: int) -> list[tuple[int, int]]:
        """The buckets in the order worker ``j`` takes (and compiles) them."""
        start = (j * len(self.buckets)) // max(self.n_workers, 1)
        return self.buckets[start:] + self.buckets[:start]

    def size(self, bucket) -> int:
        """How many networks of ``bucket`` the next piece takes (before the bucket's end)."""
        unit = max(int(self.batch.get(bucket, 1)), 1)
        share = math.ceil(self.remaining / (2 * self.n_workers))
        return min(self.chunk_size, math.ceil(share / unit) * unit)

    def next(self, j: int) -> list[int] | None:
        """The network ids of worker ``j``'s next piece; None when every one is handed out."""
        for bucket in self.order(j):
            left, at = self._left[bucket], self._taken[bucket]
            if at < len(left):
                stop, changes = at + self.size(bucket), self._changes[bucket]
                if changes is not None:
                    k = np.searchsorted(changes, stop)
                    stop = int(changes[k]) if k < len(changes) else len(left)
                piece = left[at:stop]
                self._taken[bucket] = at + len(piece)
                self.remaining -= len(piece)
                return piece.tolist()
        return None


class _Worker:
    def __init__(self, index: int, env: dict):
        self.index = index
        self.log = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "esnsweep.runtime.worker"],
            env={**os.environ, **env, "ESNSWEEP_PARENT_PID": str(os.getpid())},
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log, text=True,
            # Own session: a terminal's Ctrl-C reaches only the parent, which forwards
            # exactly one SIGINT (a second one would abort the workers mid-chunk).
            start_new_session=True,
        )
        os.set_blocking(self.proc.stdout.fileno(), False)
        self.partial = ""

    def send(self, job: dict) -> None:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()

    def messages(self) -> list[dict]:
        """The complete JSON lines the worker wrote since the last call (non-blocking)."""
        try:
            data = os.read(self.proc.stdout.fileno(), 1 << 16)
        except (BlockingIOError, OSError, ValueError):
            return []
        *lines, self.partial = (self.partial + data.decode(errors="replace")).split("\n")
        out = []
        for line in lines:
            with contextlib.suppress(json.JSONDecodeError):
                msg = json.loads(line)
                if isinstance(msg, dict):
                    out.append(msg)
        return out

    def last_error_line(self) -> str:
        self.log.seek(0)
        lines = [ln for ln in self.log.read().strip().splitlines() if ln.strip()]
        return lines[-1] if lines else ""

    def alive(self) -> bool:
        return self.proc.poll() is None

    def end_input(self) -> None:
        """No more jobs: the worker exits once its current one is done."""
        with contextlib.suppress(OSError, ValueError):
            self.proc.stdin.close()

    def close(self, timeout: float = 10.0) -> None:
        self.end_input()
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


class Pool:
    """``n`` worker processes; ``envs[i]`` is added to worker ``i``'s environment."""

    def __init__(self, envs: list[dict]):
        self.envs = envs
        self.workers = [_Worker(i, env) for i, env in enumerate(envs)]

    def alive(self) -> bool:
        return all(w.alive() for w in self.workers)

    def close(self, kill: bool = False) -> None:
        for w in self.workers:  # all told first, so they exit together
            w.end_input()
        for w in self.workers:
            w.close(0.0 if kill else 10.0)

    def run(self, cfg, pieces: Pieces, progress, stop) -> list[dict]:
        """Compute ``pieces`` of ``cfg`` (its shard) with the workers, each writing its own
        parts as a writer of ``cfg``'s shard; returns their summaries."""
        n = len(self.workers)
        base = {**cfg.raw, "output_dir": str(cfg.output_dir), "overwrite": False, "workers": 1,
                "progress": False, "report": False,
                "shard": f"{cfg.shard_index}/{cfg.shard_count}"}
        for j, w in enumerate(self.workers):
            w.send({"config": base, "buckets": pieces.order(j)})
        counts, done = [0] * n, [None] * n
        asked = False
        streams = {w.proc.stdout.fileno(): j for j, w in enumerate(self.workers)}
        while any(d is None for d in done):
            if stop.requested and not asked:
                asked = True
                for w in self.workers:
                    with contextlib.suppress(ProcessLookupError):
                        w.proc.send_signal(signal.SIGINT)
            for j, w in enumerate(self.workers):
                for msg in w.messages():
                    if "next" in msg:  # answered at once: the worker waits for it
                        with contextlib.suppress(OSError, ValueError):  # died: seen below
                            w.send({"piece": None if stop.requested else pieces.next(j)})
                    elif "progress" in msg:
                        counts[j] = int(msg["progress"])
                    elif "message" in msg:
                        progress.message(str(msg["message"]))
                    elif "done" in msg:
                        done[j] = msg
                        counts[j] = int((msg.get("summary") or {}).get("computed", counts[j]))
                if done[j] is None and not w.alive():
                    code = w.proc.returncode
                    why = f"signal {-code}" if code < 0 else f"status {code}"
                    last = w.last_error_line()
                    raise WorkerError(f"worker {j} of {n} exited with {why}" +
                                      (f" ({last})" if last else "") +
                                      f"; completed parts in {cfg.output_dir} are intact, run "
                                      "the same command again to resume")
            total = sum(counts)
            if total > progress.done - progress.start_done:
                progress(total - (progress.done - progress.start_done))
            live = [fd for fd, j in streams.items() if done[j] is None]
            if live:  # wakes for the next line from any worker, else after 0.1 s
                with contextlib.suppress(OSError, ValueError):
                    select.select(live, [], [], 0.1)
        for msg in done:
            if msg["done"] == USER_ERROR:
                raise store_mod.StoreError(msg.get("error") or "a worker refused the job")
            if msg["done"] not in (0, INTERRUPTED):
                raise WorkerError(msg.get("error") or f"a worker failed ({msg['done']})")
        return [dict(msg.get("summary") or {}, interrupted=msg["done"] == INTERRUPTED)
                for msg in done]


def worker_envs(n: int) -> list[dict]:
    """Each worker's extra environment: one GPU each where there are GPUs."""
    gpus = resources.visible_gpus()
    if len(gpus) >= n:
        return [{"CUDA_VISIBLE_DEVICES": gpus[i]} for i in range(n)]
    return [{} for _ in range(n)]


_shared: Pool | None = None
_keep = False


@contextlib.contextmanager
def keep():
    """Keep one pool of workers for every job run inside (the jobs of a multirun launched in
    this process), closed at the end (killed if the block raised: a user mistake found after
    :func:`prestart` need not wait for workers still importing JAX)."""
    global _keep
    old, _keep = _keep, True
    failed = True
    try:
        yield
        failed = False
    finally:
        _keep = old
        if not _keep:
            close_shared(kill=failed)


def prestart(n: int) -> None:
    """Start a kept pool of ``n`` workers now, if ``n > 1``: they import JAX while this
    process composes and checks the rest of a multirun (about half a second here)."""
    if _keep and n > 1:
        acquire(n)


def close_shared(kill: bool = False) -> None:
    global _shared
    if _shared is not None:
        _shared.close(kill)
        _shared = None


def acquire(n: int) -> Pool:
    global _shared
    envs = worker_envs(n)
    if _shared is not None and (_shared.envs != envs or not _shared.alive()):
        close_shared()
    if _shared is None:
        _shared = Pool(envs)
    return _shared


def plan_pieces(cfg, data, done_ids: set, n_workers: int) -> Pieces:
    """The :class:`Pieces` of ``cfg``'s shard without the networks ``done_ids``; ``data``: the
    task's sequences (they size each bucket's device call, as the workers' engine does)."""
    table = grid_mod.build_shard(cfg.grid, cfg.seed, cfg.shard_index, cfg.shard_count)
    pending = table[~table["network_id"].isin(done_ids)] if done_ids else table
    backend = None if resources.may_have_accelerator() else "cpu"
    features = grid_mod.features(cfg.grid)
    batch = {}
    for n_pad, width in settings_mod.bucket_codes(pending, cfg.esn["matrix"])[1]:
        s = settings_mod.settings_for(cfg.esn, data, n_pad, **features, row_width=width)
        micro, calls = settings_mod.batch_shape(s, cfg.memory_budget_mb * 2**20,
                                                cfg.batch_size, backend)
        # a device call's unit is a harvest: its ridge values' rows
        batch[(n_pad, width)] = micro * calls * max(grid_mod.ladder_slots(cfg.grid,
                                                                         cfg.esn["readout"]), 1)
    return Pieces(pending, cfg.esn["matrix"], batch, cfg.chunk_size, n_workers, cfg.grid)


def run_sharded(cfg, store, done: dict, n_workers: int, t_start: float, data, argv=None,
                log=print) -> dict:
    """Compute ``cfg`` (its shard) with ``n_workers`` worker processes writing into
    ``store``'s folder (``done``: its scan, part name -> network ids; ``data``: the task's
    sequences); a summary as :func:`esnsweep.runtime.sweep.run_local` gives."""
    table_total = grid_mod.n_networks(cfg.grid)
    mine = len(range(cfg.shard_index, table_total, cfg.shard_count))
    # A scan for shard i/n may list parts of a coarser split, with other shards' ids too.
    done_ids = {i for ids in done.values() for i in ids
                if cfg.shard_count == 1 or i % cfg.shard_count == cfg.shard_index}
    done_before = len(done_ids)
    if 0 < done_before < mine:
        log(f"esnsweep: resuming {cfg.sweep_name}: {done_before:,} of {mine:,} networks "
            f"already done in {cfg.output_dir}")
    if done_before >= mine:  # nothing to compute: no worker needs to start
        return {"computed": 0, "wall_time_s": time.perf_counter() - t_start,
                "networks_per_s": 0.0, "compile_s": 0.0, "compute_s": 0.0, "write_s": 0.0,
                "per_size": {}, "folder": str(cfg.output_dir), "interrupted": False,
                "workers": 0}
    progress = Progress(mine, done_before, cfg.progress, cfg.sweep_name)
    progress.message(f"{n_workers} worker processes ...")
    pool = acquire(n_workers)
    try:
        pieces = plan_pieces(cfg, data, done_ids, n_workers)  # while new workers import JAX
        with StopAfterChunk() as stop:
            summaries = pool.run(cfg, pieces, progress, stop)
    except BaseException:
        progress.close()
        close_shared()  # a failed or interrupted pool is not reused
        raise
    finally:
        if not _keep:
            close_shared()
    if progress.done < mine and not any(s["interrupted"] for s in summaries):
        progress(mine - progress.done)
    progress.close()
    wall = time.perf_counter() - t_start
    computed = sum(int(s.get("computed", 0)) for s in summaries)
    # Stage seconds are averaged over the parallel workers, per-size networks summed.
    per_size: dict = {}
    for s in summaries:
        for k, (n, sec) in (s.get("per_size") or {}).items():
            slot = per_size.setdefault(k, [0, 0.0])
            slot[0] += n
            slot[1] += sec / n_workers
    summary = {
        "computed": computed, "wall_time_s": wall,
        "networks_per_s": computed / wall if wall > 0 else 0.0,
        **{k: sum(float(s.get(k, 0.0)) for s in summaries) / n_workers
           for k in ("compile_s", "compute_s", "write_s")},
        "per_size": per_size, "folder": str(cfg.output_dir),
        "interrupted": any(s["interrupted"] for s in summaries), "workers": n_workers,
    }
    if computed and not summary["interrupted"]:
        store.record_run({**summary, "shard": f"{cfg.shard_index}/{cfg.shard_count} "
                                              f"({n_workers} workers)",
                          "command": argv, "finished_unix": time.time(),
                          "environment": studies.rerun_environment(cfg.task["name"])})
    return summary
