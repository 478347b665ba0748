"""The machine a job runs on: accelerators and CPU cores it may use, judged without importing
JAX, and how many local worker processes a job is worth."""

from __future__ import annotations

import contextlib
import functools
import os
import subprocess
import sys
from importlib import metadata as importlib_metadata

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod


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


# A worker process costs about this many seconds before it computes (Python, JAX, the
# programs from the compilation cache); ``workers=auto`` starts another one only for at
# least this much estimated compute per worker.
WORKER_START_S = 2.0


def network_seconds(n_pad: int) -> float:
    """A rough CPU time of one network at padded size ``n_pad`` (this project's roofline:
    0.57 ms at 20 units, 2.1 ms at 52, 6.4 ms at 100, for the papers' phases)."""
    return 0.6e-6 * n_pad * n_pad + 0.3e-3



def workers_for(cfg, done_ids: set, most: int, steps: int | None = None) -> int:
    """Workers worth starting for the networks still to compute: one more per
    ``WORKER_START_S`` of estimated compute, at least 1, at most ``most`` (a study whose
    rows take long beyond the engine, the closed loop of the navigation study, keeps
    ``most``). ``steps``: the reservoir steps one network runs (a data task's steps times
    its sequences); None: the ``esn`` phases (washout + sampling + test)."""
    table = grid_mod.build_shard(cfg.grid, cfg.seed, cfg.shard_index, cfg.shard_count)
    pending = table[~table["network_id"].isin(done_ids)]
    if steps is None:
        steps = cfg.esn["washout"] + cfg.esn["sampling"] + cfg.esn["test"]
    steps = steps / 1400
    pads = pending["n_units"].map(settings_mod.padded_size)
    seconds = float(sum(network_seconds(int(p)) for p in pads)) * max(steps, 0.1)
    return max(1, min(most, int(seconds // WORKER_START_S)))
