"""Where esnsweep's configuration files are: ``configs/`` (its ``config.yaml``, the ``task``
and ``search`` groups) and the ``sweep`` group (``sweeps/``, linked as ``configs/sweep``)."""

from __future__ import annotations

from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the esnsweep package
REPO_ROOT = PACKAGE_ROOT.parent


def _config_dir() -> Path:
    """The installed copy of ``configs/`` (a wheel ships it as ``esnsweep/_configs``), else
    the checkout's (source tree, editable install)."""
    packaged = PACKAGE_ROOT / "_configs"
    return packaged if (packaged / "config.yaml").is_file() else REPO_ROOT / "configs"


CONFIG_DIR = _config_dir()
SWEEP_DIR = CONFIG_DIR / "sweep"


def available_sweeps() -> list[str]:
    return sorted(
        str(p.relative_to(SWEEP_DIR).with_suffix("")) for p in SWEEP_DIR.rglob("*.yaml")
    )


def available_tasks() -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / "task").glob("*.yaml"))
