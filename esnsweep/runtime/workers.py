"""Local worker processes: one sweep (or shard) computed by several processes into one folder.

XLA:CPU runs these many small per-network programs on one core, and two threads executing
programs concurrently deadlock in XLA, so processes are what uses every core (on a machine
with several GPUs: one process per GPU, each seeing its own). A job of shard ``i/K`` run by
``W`` workers gives worker ``j`` the shard ``i + K*j`` of ``K*W`` -- exactly the networks of
shard ``i``, and bit-identical rows, since a network's result depends only on its own
parameters.

The workers (``python -m esnsweep.runtime.worker``) are started once and kept for every job of a
multirun in this process (:func:`keep`), so JAX is imported and programs are compiled once.
They read one JSON job per line on stdin and answer JSON lines on their stdout:
``{"progress": N}`` (networks computed so far in this job), ``{"message": text}`` (a stage
worth saying, shown on the parent's bar) and ``{"done": code, "error": message, "summary":
{...}}``. The parent never imports JAX.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

from esnsweep.core import grid as grid_mod
from esnsweep.runtime import resources, studies
from esnsweep.runtime import store as store_mod
from esnsweep.runtime.progress import Progress, StopAfterChunk

# Exit codes a worker reports for a job: 0 done, 2 a user mistake (one-line error), 130
# stopped by Ctrl-C after a chunk.
USER_ERROR, INTERRUPTED = 2, 130


class WorkerError(RuntimeError):
    """A worker process died or failed; the message is one line."""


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

    def run(self, cfg, progress, stop) -> list[dict]:
        """Run ``cfg`` (its shard) across the workers; returns their summaries."""
        n = len(self.workers)
        base = {**cfg.raw, "output_dir": str(cfg.output_dir), "overwrite": False, "workers": 1,
                "progress": False, "report": False}
        for j, w in enumerate(self.workers):
            shard = f"{cfg.shard_index + cfg.shard_count * j}/{cfg.shard_count * n}"
            w.send({"config": {**base, "shard": shard}})
        counts, done = [0] * n, [None] * n
        asked = False
        while any(d is None for d in done):
            if stop.requested and not asked:
                asked = True
                for w in self.workers:
                    with contextlib.suppress(ProcessLookupError):
                        w.proc.send_signal(signal.SIGINT)
            for j, w in enumerate(self.workers):
                for msg in w.messages():
                    if "progress" in msg:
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
            time.sleep(0.1)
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


def run_sharded(cfg, store, done: dict, n_workers: int, t_start: float, argv=None,
                log=print) -> dict:
    """Compute ``cfg`` (its shard) with ``n_workers`` worker processes writing into
    ``store``'s folder (``done``: its scan, part name -> network ids); a summary as
    :func:`esnsweep.runtime.sweep.run_local` gives."""
    table_total = grid_mod.n_networks(cfg.grid)
    mine = len(range(cfg.shard_index, table_total, cfg.shard_count))
    # A scan for shard i/n may list parts of a coarser split, with other shards' ids too.
    done_before = (sum(map(len, done.values())) if cfg.shard_count == 1 else
                   sum(1 for ids in done.values() for i in ids
                       if i % cfg.shard_count == cfg.shard_index))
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
        with StopAfterChunk() as stop:
            summaries = pool.run(cfg, progress, stop)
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
