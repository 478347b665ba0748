"""The default folders of a run: ``results/<sweep_name>`` and ``reports/<sweep_name>``, or
``<sweep_name>,<variant>`` where the run overrides a key that changes its results (the
variant lists those overrides; a name too long ends in a digest)."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

from esnsweep.runtime import studies
from esnsweep.runtime.config.compose import plain_node, version_base
from esnsweep.runtime.config.locations import CONFIG_DIR

# Top-level keys whose values change the results (the sweep's identity, see
# SweepConfig.identity); overrides of these name the default folders.
IDENTITY_KEYS = ("seed", "task", "grid", "esn", "search")
# Keys of where a search's study is kept, not of its results.
SEARCH_PLACE_KEYS = ("storage", "study_name")


def _number_text(v) -> str:
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return str(int(v))
    return repr(v) if isinstance(v, float) else str(v)


def _value_text(v) -> str:
    if isinstance(v, (list, tuple)):
        return "_".join(_value_text(x) for x in v)
    if isinstance(v, dict):
        return "_".join(f"{k}-{_value_text(x)}" for k, x in sorted(v.items()))
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, float)):
        return _number_text(v)
    return re.sub(r"[^A-Za-z0-9._+-]", "_", str(v))


def _lookup(raw: dict, key: str):
    node: Any = raw
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def variant(overrides: list[str], raw: dict, base: dict | None = None) -> str:
    """The folder suffix of a run: ``key=value`` for each override of a key that changes
    the results (``seed``, ``task``, ``grid.*``, ``esn.*``) to a value other than the
    sweep's own (``base``: the sweep composed without the other overrides; None = list every
    such override), sorted, joined by ``,``; values are the composed ones (a one-value grid
    axis and its list read alike), lists joined by ``_``. Other overrides (where and how it
    runs, ``sweep=``) do not count."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    items = {}
    for text in overrides:
        try:
            o = parser.parse_override(text)
        except Exception:
            continue
        key = o.key_or_group
        if key.split(".")[0].split("/")[0] not in IDENTITY_KEYS or \
                key in {f"search.{k}" for k in SEARCH_PLACE_KEYS}:
            continue
        if o.is_delete():
            items[key] = f"~{key}"
            continue
        value = _lookup(raw, key)
        if base is not None and _canonical(key, value) == _canonical(key, _lookup(base, key)):
            continue  # set to the sweep's own value: the same results, the same folder
        study = studies.load().get(str((raw.get("task") or {}).get("name")))
        shown = study.folder_text(key, value) if study is not None and study.folder_text \
            else None
        if shown is not None:
            items[key] = f"{key}={_value_text(shown)}"
            continue
        if key.startswith("grid.") and isinstance(value, dict):  # a range: low-0.1_high-1.5
            value = "_".join(f"{k}-{_value_text(x)}" for k, x in value.items()
                             if k != "log" or x)
        elif isinstance(value, dict) or value is None:  # a group choice (task=sine)
            value = o.get_value_element_as_str()
        elif key.startswith("grid.") and not isinstance(value, list):
            value = [value]
        items[key] = f"{key}={_value_text(value)}"
    return ",".join(items[k] for k in sorted(items))


def _canonical(key: str, value):
    if key.startswith("grid.") and value is not None and not isinstance(value, (list, dict)):
        value = [value]
    return json.dumps(value, sort_keys=True, default=str)


_BASES: dict = {}


def sweep_base(overrides: list[str], config_name: str = "config") -> dict | None:
    """The run's sweep composed without its other overrides (what ``variant`` compares
    with), through the running Hydra app's config loader (its search path, --config-dir
    included) or, outside an app, through the compose API; None if it cannot be composed."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    keep = tuple(o for o in overrides if o.split("=", 1)[0].lstrip("+") == "sweep")
    gh = GlobalHydra.instance()
    key = (config_name, keep, id(gh.hydra) if gh.is_initialized() else None)
    if key not in _BASES:
        try:
            if gh.is_initialized():
                cfg = hydra_compose(config_name, overrides=list(keep))
            else:
                with initialize_config_dir(config_dir=str(CONFIG_DIR), **version_base()):
                    cfg = hydra_compose(config_name, overrides=list(keep))
                gh.clear()
            _BASES[key] = plain_node(cfg)
        except Exception:
            _BASES[key] = None
    return _BASES[key]


def _config_name(cfg) -> str:
    from omegaconf import OmegaConf

    name = OmegaConf.select(cfg, "hydra.job.config_name") if OmegaConf.is_config(cfg) else None
    if not name:
        from hydra.core.hydra_config import HydraConfig

        name = HydraConfig.get().job.config_name if HydraConfig.initialized() else None
    return str(name or "config")


def folder_suffix(cfg, overrides: list[str], raw: dict) -> str:
    """``variant`` against the sweep's own values (composed only if an identity key is
    overridden)."""
    identity = [o for o in overrides
                if o.lstrip("+~").split("=", 1)[0].split(".")[0] in IDENTITY_KEYS]
    if not identity:
        return ""
    return variant(identity, raw, sweep_base(overrides, _config_name(cfg)))


# A default folder's name (its last component) is at most this long: the overrides beyond
# it become a digest (the folder's record keeps the whole list).
FOLDER_NAME_MAX = 119


def default_folder(root: str, sweep_name: str, suffix: str) -> Path:
    """``root/<sweep_name>`` or ``root/<sweep_name>,<suffix>`` (a sibling, never inside the
    plain sweep's folder: a dataset reader would read a nested folder's parts too). A name
    longer than ``FOLDER_NAME_MAX`` characters keeps its start and ends in ``~`` and a
    10-digit digest of the whole suffix, so it stays unique and readable."""
    if not suffix:
        return Path(root) / sweep_name
    name = f"{sweep_name},{suffix}"
    last = name.rsplit("/", 1)[-1]
    if len(last) > FOLDER_NAME_MAX:
        digest = hashlib.sha256(suffix.encode()).hexdigest()[:10]
        name = name[: len(name) - len(last) + FOLDER_NAME_MAX - 11] + "~" + digest
    return Path(root) / name


def results_dir_of(cfg) -> str:
    """The results folder of a composed config (with its ``hydra`` node): ``output_dir`` or
    the default ``results/<sweep_name>[,<overrides>]``. Its record (the sibling
    ``<folder>.esnsweep``) is the default ``hydra.run.dir`` (resolver ``esnsweep_record_dir``),
    so Hydra's record of a run never lands among the parquet parts."""
    from omegaconf import OmegaConf

    out = OmegaConf.select(cfg, "output_dir")
    if out:
        return str(out)
    raw = plain_node(cfg)
    if "sweep_name" not in raw:  # e.g. --cfg hydra --resolve: only Hydra's node is there
        return "results/<sweep_name>[,<overrides>]"
    overrides = list(OmegaConf.select(cfg, "hydra.overrides.task") or [])
    return str(default_folder("results", str(raw["sweep_name"]), folder_suffix(cfg, overrides, raw)))
