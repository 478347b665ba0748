"""What a job records about itself: the provenance every part of its results carries
(resolved config, package versions, device, git revision, command, environment) and the
results folder's header, with which the folder is opened."""

from __future__ import annotations

import platform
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



def device_info() -> dict:
    import jax

    devs = jax.devices()
    return {
        "backend": jax.default_backend(),
        "devices": [str(d) for d in devs],
        "device_kind": devs[0].device_kind if devs else None,
        "host": platform.node(),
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
                                      log=log, shard=(cfg.shard_index, cfg.shard_count))
