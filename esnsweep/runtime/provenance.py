"""What a job records about itself: the provenance every part of its results carries
(resolved config, package versions, device, git revision, command, environment) and the
results folder's header, with which the folder is opened."""

from __future__ import annotations

import os
import platform
import re
import subprocess
from importlib import metadata as importlib_metadata

from esnsweep.runtime import config as config_mod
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



# XLA:CPU's instruction-set tiers, lowest first (the values --xla_cpu_max_isa takes).
ISA_TIERS = ("SSE4_2", "AVX", "AVX2", "AVX512")


def cpu_kind() -> str:
    """The kind of CPU that XLA compiles this process's programs for, as ``machine-ISA``
    (``x86_64-AVX512``, ``x86_64-AVX2``, ``aarch64``): the host's highest tier of
    :data:`ISA_TIERS`, lowered by ``--xla_cpu_max_isa`` in ``XLA_FLAGS``. Results are
    bit-identical between processes of one kind (and the same package versions); XLA and
    OpenBLAS pick other kernels on another, so the last bits differ there
    (docs/reliability.md). Reads ``/proc/cpuinfo``; imports no JAX."""
    machine = platform.machine() or "unknown"
    if machine not in ("x86_64", "AMD64"):
        return machine
    try:
        with open("/proc/cpuinfo") as f:
            flags = set(next((line for line in f if line.startswith("flags")), "").split())
    except OSError:
        return machine
    host = ("AVX512" if "avx512f" in flags else "AVX2" if {"avx2", "fma"} <= flags else
            "AVX" if "avx" in flags else "SSE4_2")
    cap = re.search(r"xla_cpu_max_isa=(\w+)", os.environ.get("XLA_FLAGS", ""))
    if cap and cap.group(1).upper() in ISA_TIERS:
        host = ISA_TIERS[min(ISA_TIERS.index(host), ISA_TIERS.index(cap.group(1).upper()))]
    return f"x86_64-{host}"


def compute_kind() -> str:
    """What a process's results are bit-identical within: :func:`cpu_kind` on the CPU,
    ``backend-device_kind`` (``gpu-NVIDIA H100 80GB HBM3``) on an accelerator. Judged
    without importing JAX where no accelerator can be chosen (a parent that only supervises
    its workers does not load it)."""
    import sys

    from esnsweep.runtime import resources

    if "jax" not in sys.modules and not resources.may_have_accelerator():
        return cpu_kind()
    import jax

    if jax.default_backend() == "cpu":
        return cpu_kind()
    return f"{jax.default_backend()}-{jax.devices()[0].device_kind}"


def device_info() -> dict:
    import jax

    devs = jax.devices()
    return {
        "backend": jax.default_backend(),
        "devices": [str(d) for d in devs],
        "device_kind": devs[0].device_kind if devs else None,
        "host": platform.node(),
        "compute_kind": compute_kind(),
    }



def provenance(cfg, argv) -> dict:
    """What every part of ``cfg``'s results records of how it was made."""
    return {"identity": cfg.identity(), "config": cfg.raw, "versions": versions(),
            "device": device_info(), "git_revision": git_revision(), "command": argv,
            "environment": studies.rerun_environment(cfg.task["name"])}



def open_results(cfg, total: int, log=print) -> store_mod.ResultStore:
    """The results folder of ``cfg`` (``total`` networks in all): checked, created or
    resumed with its header (nothing computed yet)."""
    header = {
        "sweep_name": cfg.sweep_name,
        "total_networks": total,
        "config": cfg.raw,
        "created_with": versions(),
        # What a rerun line needs beyond the config: the user's config folders
        # (--config-dir) and a study found by no entry point (esnsweep-best reads them).
        "config_dirs": config_mod.user_config_dirs(),
        "overrides": list(cfg.overrides),
        "environment": studies.rerun_environment(cfg.task["name"]),
    }
    return store_mod.ResultStore.open(cfg.output_dir, cfg.identity(), header, cfg.overwrite,
                                      log=log, shard=(cfg.shard_index, cfg.shard_count),
                                      compute_kind=compute_kind())
