"""A local worker process (``python -m esnsweep.runtime.worker``), started by
:mod:`esnsweep.runtime.workers`.

Reads one job per line on stdin -- ``{"config": <validated, resolved config with its
shard>, "buckets": <the order to compile them in>}`` -- and computes the pieces of it its
parent hands out: it asks with ``{"next": true}`` on its original stdout and reads
``{"piece": [network ids] | null}`` on stdin. It also writes ``{"progress": N}`` at most
every 0.3 s and, at the end, ``{"done": code, "error": ..., "summary": ...}``. Anything else
printed goes to stderr, which the parent keeps as this worker's log. Jobs of one multirun
reuse this process, its JAX runtime and its compiled programs.
"""

import json
import os
import signal
import sys
import time

# Running this module (python -m esnsweep.runtime.worker) runs the package's __init__ first:
# its process set-up (XLA and OpenBLAS threads, float64) precedes any numpy or JAX import.


class _Progress:
    """The parent's bar moves within a micro-batch instead of a part file."""

    def __init__(self, out):
        self.out, self.done, self.last = out, 0, 0.0

    def message(self, text: str) -> None:
        self.out.write(json.dumps({"message": text}) + "\n")
        self.out.flush()

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if now - self.last >= 0.3:
            self.last = now
            self.out.write(json.dumps({"progress": self.done}) + "\n")
            self.out.flush()


class _Claim:
    """The pieces of a job, asked of the parent (``esnsweep.runtime.sweep.run_local``)."""

    def __init__(self, out, buckets):
        self.out, self.buckets, self.asked = out, buckets, False

    def ask(self) -> None:
        self.out.write('{"next": true}\n')
        self.out.flush()
        self.asked = True

    def take(self) -> list[int] | None:
        if not self.asked:
            return None
        self.asked = False
        line = sys.stdin.readline()
        return json.loads(line).get("piece") if line.strip() else None


def die_with_parent() -> None:
    """Linux: this worker gets SIGKILL when its parent dies (a killed sweep leaves no
    orphans). Done by the worker itself: a ``preexec_fn`` would fork a JAX process."""
    parent = os.environ.get("ESNSWEEP_PARENT_PID")
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if parent and os.getppid() != int(parent):  # the parent died before prctl took effect
        os._exit(137)


def run_job(job: dict, out) -> dict:
    from esnsweep.runtime import config, store, sweep

    try:
        cfg = config.validate(job["config"])
        summary = sweep.run_local(cfg, log=lambda *_: None, progress=_Progress(out),
                                  claim=_Claim(out, job.get("buckets") or []))
    except (config.ConfigError, store.StoreError, MemoryError) as e:
        return {"done": 2, "error": str(e)}
    return {"done": 130 if summary["interrupted"] else 0, "summary": summary}


def main() -> int:
    die_with_parent()
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # stray prints (libraries) go to the log, not into the protocol
    sys.stdout = sys.stderr
    # Between jobs a Ctrl-C means nothing here (the parent decides); during a job it asks
    # to stop after the current chunk (esnsweep.runtime.progress.StopAfterChunk).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # What a job needs, JAX among it, loads before the first job comes: the parent starts
    # its workers early (workers.prestart) and composes the jobs meanwhile.
    from esnsweep.core import engine  # noqa: F401
    from esnsweep.runtime import sweep  # noqa: F401

    while line := sys.stdin.readline():
        job = json.loads(line) if line.strip() else {}
        if "config" in job:  # not a piece a failed job had asked for
            out.write(json.dumps(run_job(job, out), default=str) + "\n")
            out.flush()
    return 0


if __name__ == "__main__":
    code = main()
    # Every job's parts, index and log are written and synced by now; the interpreter's own
    # teardown (JAX's runtime, its threads) only kept the parent waiting, about a second.
    sys.stderr.flush()
    os._exit(code)
