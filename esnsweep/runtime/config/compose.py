"""Compose the configuration with Hydra's compose API: ``configs/config.yaml`` with the run's
overrides, the folders ``--config-dir`` adds, the grid axes that change kind (a list or a
range replacing one value); and the composed config as plain containers, or back as
override text."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from esnsweep.core import grid as grid_mod
from esnsweep.runtime.checks import ConfigError
from esnsweep.runtime.config.errors import first_line, hydra_error_line
from esnsweep.runtime.config.locations import CONFIG_DIR


def user_config_dirs() -> list[str]:
    """The folders the running Hydra app searches beyond esnsweep's own configs
    (``--config-dir``, ``hydra.searchpath`` on the command line), as absolute paths; none
    outside an app. Results record them, so their rerun lines find the same sweeps."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    out = []
    for src in HydraConfig.get().runtime.config_sources:
        if src.schema == "file" and src.provider in ("command-line",
                                                     "hydra.searchpath in command-line"):
            path = str(Path(src.path).resolve())
            if path not in out:
                out.append(path)
    return out


def version_base() -> dict:
    """The ``version_base`` argument of ``hydra.main`` and ``initialize_config_dir``: Hydra
    1.3's defaults (no change of directory, ...) asked for by name on Hydra 1.3, where
    leaving it out means 1.1's; left out on Hydra 1.4, where they are the defaults and the
    argument is deprecated."""
    from hydra import __version__ as hydra_version

    major, minor = (int(x) for x in hydra_version.split(".")[:2])
    return {} if (major, minor) >= (1, 4) else {"version_base": "1.3"}


def compose(overrides: list[str], config_dirs=()):
    """Compose ``configs/config.yaml`` with command-line overrides (Hydra's compose API),
    searching ``config_dirs`` too (as ``--config-dir`` does).

    Returns a DictConfig that includes the ``hydra`` node (its ``overrides.task`` name the
    default folders); Hydra's errors become a one-line :class:`ConfigError`."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    extra = [f"hydra.searchpath=[{','.join('file://' + str(d) for d in config_dirs)}]"] \
        if config_dirs else []
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), **version_base()):
            return hydra_compose("config", overrides=[*extra, *axis_overrides(overrides)],
                                 return_hydra_config=True)
    except Exception as e:
        raise ConfigError(hydra_error_line(e)) from None
    finally:
        GlobalHydra.instance().clear()


AXIS_KEYS = frozenset(f"grid.{a}" for a in grid_mod.AXES)


def axis_overrides(overrides) -> list[str]:
    """``grid.<axis>=VALUE`` with a mapping (``{low, high}``, a design's range) or a list as
    the value, preceded by ``grid.<axis>=null``: Hydra applies an override by merging it into
    the node there, and OmegaConf cannot merge a mapping into a list nor the reverse; set to
    null first, the node takes the new value whatever its kind (Hydra's override grammar, no
    internals). Other overrides pass unchanged."""
    out = []
    for o in overrides:
        key, eq, value = str(o).partition("=")
        if eq and key in AXIS_KEYS and value.lstrip()[:1] in ("{", "["):
            out.append(f"{key}=null")
        out.append(str(o))
    return out


def no_chdir(config) -> None:
    """Refuse ``hydra.job.chdir=true`` (one line): results and reports are folders relative
    to the directory the command runs in."""
    from omegaconf import OmegaConf

    if OmegaConf.select(config, "hydra.job.chdir"):
        raise ConfigError(
            "hydra.job.chdir=true is not supported: results and reports are folders relative "
            "to the directory the command runs in; give output_dir= or hydra.run.dir= instead")


def plain_config(cfg) -> dict:
    """A composed config without its ``hydra`` node, as plain resolved containers."""
    return plain(plain_node(cfg))


def plain_node(cfg) -> dict:
    """The non-``hydra`` part of a composed config as plain, resolved containers."""
    from omegaconf import DictConfig, OmegaConf

    if not isinstance(cfg, DictConfig):
        return {k: v for k, v in dict(cfg).items() if k != "hydra"}
    try:
        return {k: (OmegaConf.to_container(cfg[k], resolve=True)
                    if OmegaConf.is_config(cfg[k]) else cfg[k])
                for k in cfg if k != "hydra"}
    except Exception as e:
        raise ConfigError(f"config does not resolve: {first_line(str(e))}") from None


def hydra_value(value) -> str:
    """A Python (or NumPy) value in Hydra's override grammar: lists ``[a,b]``, mappings
    ``{k: v}``, strings quoted where the grammar needs it."""
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        value = value.tolist()  # NumPy scalars and arrays
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(hydra_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {hydra_value(v)}" for k, v in value.items()) + "}"
    text = str(value)
    if re.fullmatch(r"[A-Za-z0-9_./~+-]+", text) and text not in ("null", "true", "false"):
        return text
    return "'" + text.replace("\\", "\\\\").replace("'", "\\'") + "'"


def plain(obj: Any) -> Any:
    """``obj`` with tuples as lists, recursively (what JSON and the rows hold)."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    return obj
