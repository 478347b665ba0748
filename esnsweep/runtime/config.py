"""Compose the Hydra configuration and check every value before any compute.

The keys and their types are the schema of :mod:`esnsweep.runtime.schema` (registered in Hydra's
ConfigStore); the values are ``configs/config.yaml``, ``configs/task/`` and the ``sweep``
group (``sweeps/``, linked as ``configs/sweep``). ``compose(overrides)`` runs Hydra's compose
API on them (the command line is the Hydra application of :mod:`esnsweep.app.hydra_app`).
``validate(cfg)`` returns a :class:`SweepConfig` or raises :class:`ConfigError` whose
message is one line naming the key, the bad value and what is allowed; Hydra's own errors
(unknown key, wrong type, unknown config group option) are turned into such lines by
:func:`hydra_error_line`. The command line turns a ConfigError into that line and exit
status 2.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import re
from pathlib import Path
from typing import Any

from esnsweep.core import grid as grid_mod
from esnsweep.core.settings import cache_dir  # noqa: F401  (esnsweep.runtime.config.cache_dir)
from esnsweep.runtime import schema, studies
from esnsweep.runtime.checks import (ConfigError, boolean, choice, integer, is_int, number, number_list, range_text, writable_dir)

PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # the esnsweep package
REPO_ROOT = PACKAGE_ROOT.parent


def _config_dir() -> Path:
    """The installed copy of ``configs/`` (a wheel ships it as ``esnsweep/_configs``), else
    the checkout's (source tree, editable install)."""
    packaged = PACKAGE_ROOT / "_configs"
    return packaged if (packaged / "config.yaml").is_file() else REPO_ROOT / "configs"


CONFIG_DIR = _config_dir()
SWEEP_DIR = CONFIG_DIR / "sweep"

DTYPES = ("float64", "float32")
READOUTS = ("pinv", "ridge")
PAIRINGS = ("independent", "common")
# Top-level keys whose values change the results (the sweep's identity, see
# SweepConfig.identity); overrides of these name the default folders.
IDENTITY_KEYS = ("seed", "task", "grid", "esn", "search")
# Keys of where a search's study is kept, not of its results.
SEARCH_PLACE_KEYS = ("storage", "study_name")
# Hydra launchers that come with an esnsweep extra.
LAUNCHER_EXTRAS = {"submitit_local": "slurm", "submitit_slurm": "slurm", "ray": "ray",
                   "ray_aws": "ray"}


def available_sweeps() -> list[str]:
    return sorted(
        str(p.relative_to(SWEEP_DIR).with_suffix("")) for p in SWEEP_DIR.rglob("*.yaml")
    )


def available_tasks() -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / "task").glob("*.yaml"))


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
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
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


def _first_line(text: str) -> str:
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    return lines[0] if lines else ""


def hydra_error_line(e: BaseException) -> str:
    """One line for an error Hydra or OmegaConf raised while composing or parsing overrides."""
    text = str(e)
    cause = e.__cause__
    missing = re.search(r"Could not find '([^']+)'", text)
    if missing:
        path = missing.group(1)
        group, _, name = path.rpartition("/")
        if group == "hydra/launcher" and name in LAUNCHER_EXTRAS:
            extra = LAUNCHER_EXTRAS[name]
            return (f"hydra/launcher={name} is not installed; install it with "
                    f"pip install 'esnsweep[{extra}]'")
        if group == "sweep" or group.startswith("sweep/"):
            name = path.removeprefix("sweep/")
            return (f"sweep={name!r} is not a sweep; available: {', '.join(available_sweeps())} "
                    f"(a sweep is a file sweeps/<name>.yaml, or sweep/<name>.yaml in a folder "
                    f"given with --config-dir)")
        options = re.findall(r"^\t(\S+)$", text, flags=re.M)
        options = [o for o in options if not o.startswith("base_")]
        if group == "task":
            options = available_tasks()
        if group:
            return f"{group}={name!r} is not an option of {group}; available: {', '.join(options)}"
        return f"config {name!r} not found; available: {', '.join(options)}"
    if text.startswith("Ambiguous value for argument"):
        arg = re.search(r"argument '([^']+)'", text)
        arg = arg.group(1) if arg else "?"
        key, _, value = arg.partition("=")
        return (f"{arg} is ambiguous: a list is {key}=[{value}], a sweep needs -m/--multirun "
                f"({key}={value} with -m), a string needs quotes")
    unknown = re.search(r"Key '([^']+)' not in '([^']+)'", text + "\n" + str(cause or ""))
    if unknown:
        full_key = getattr(cause, "full_key", None) or ""
        if not full_key:
            fk = re.search(r"full_key: (\S+)", text)
            full_key = fk.group(1) if fk else unknown.group(1)
        where = re.search(r"In '([^']+)'", text)
        if where and where.group(1).startswith("sweep/") and full_key.split(".")[0] == "sweep":
            return (f"{where.group(1)} puts its keys under 'sweep': a sweep file starts with the "
                    f"line '# @package _global_' (its keys, e.g. grid.n_units, are top-level)")
        task = next((n for n, st in studies.load().items()
                     if unknown.group(2) in _dataclass_names(st.schema)), None)
        line = _unknown_key_line(full_key, task) + (f" (set in {where.group(1)})" if where else "")
        if where and where.group(1).startswith("sweep/") and full_key.startswith("task.") \
                and task is not None:
            own = [n for n in available_sweeps() if n.split("/")[0] == task or n == task]
            line += (f"; {where.group(1)} is a sweep of another task: pick a sweep of task "
                     f"{task}" + (f", e.g. sweep={own[0]}" if own else ""))
        return line
    merging = re.search(r"Error merging override (.+)$", _first_line(text))
    if merging and cause is not None:
        override = merging.group(1)
        key, _, value = override.partition("=")
        reason = _first_line(str(cause))
        if "does not support deletion" in reason:
            return f"{override}: {key.lstrip('~')} cannot be deleted; every key is needed"
        return f"{key.lstrip('+~')}={value!r} is not allowed: {reason}"
    if type(e).__name__ == "OverrideParseException":
        return (f"cannot parse the overrides: {_first_line(text)}; overrides are KEY=VALUE "
                f"(see esnsweep --help)")
    line = _first_line(text) or type(e).__name__
    if cause is not None and _first_line(str(cause)):
        line += f": {_first_line(str(cause))}"
    return line


def _schema_keys(path: str) -> list[str] | None:
    """The keys of the config node at ``path`` ('' = root) by the schema, if known."""
    nodes = {"": schema.Config, "grid": schema.GridConfig, "esn": schema.EsnConfig,
             "search": schema.SearchConfig}
    if path in nodes:
        return [f.name for f in dataclasses.fields(nodes[path])]
    return None


def _dataclass_names(node) -> set[str]:
    """The names of a schema dataclass and of the dataclasses nested in it."""
    names = {node.__name__}
    for f in dataclasses.fields(node):
        inner = f.default_factory if f.default_factory is not dataclasses.MISSING else None
        if isinstance(inner, type) and dataclasses.is_dataclass(inner):
            names |= _dataclass_names(inner)
    return names


def _task_keys(task: str, path: str) -> list[str] | None:
    """The keys of the task node at ``path`` (``task`` or ``task.<nested>...``) by the study's
    schema, if known."""
    node = studies.get(task).schema
    for part in path.split(".")[1:]:
        field = next((f for f in dataclasses.fields(node) if f.name == part), None)
        node = None if field is None else field.default_factory
        if not (isinstance(node, type) and dataclasses.is_dataclass(node)):
            return None
    return [f.name for f in dataclasses.fields(node)]


# Keys that became others, with a hint that shows the new spelling.
MOVED_KEYS = {"esn.ridge": "grid.ridge (a swept axis, one value or a list: grid.ridge=1e-6)"}


def _unknown_key_line(full_key: str, task: str | None = None) -> str:
    if full_key in MOVED_KEYS:
        return f"{full_key} is now {MOVED_KEYS[full_key]}"
    parent, _, name = full_key.rpartition(".")
    keys = _schema_keys(parent)
    if keys is None and parent.split(".")[0] == "task" and task in studies.load():
        keys = _task_keys(task, parent)
    line = f"{full_key} is not a key"
    if keys:
        close = difflib.get_close_matches(name, keys, n=1)
        hint = f"; did you mean {(parent + '.' if parent else '') + close[0]}?" if close else ""
        where = f"of {parent}" if parent else "at the top level"
        line += f"{hint} (keys {where}: {', '.join(keys)})"
    return line


def _unknown_keys(raw: dict) -> None:
    """Refuse keys that are not in the schema (``+key=...`` appends get past Hydra)."""
    for key in raw:
        if key not in _schema_keys(""):
            raise ConfigError(_unknown_key_line(key))
    for node in ("grid", "esn", "search"):
        if isinstance(raw.get(node), dict):
            for key in raw[node]:
                if key not in _schema_keys(node):
                    raise ConfigError(_unknown_key_line(f"{node}.{key}"))
    task = raw.get("task")
    if isinstance(task, dict) and task.get("name") in studies.load():
        allowed = [f.name for f in dataclasses.fields(studies.get(task["name"]).schema)]
        for key in task:
            if key not in allowed:
                raise ConfigError(_unknown_key_line(f"task.{key}", task["name"]))


# -- default folders -----------------------------------------------------------------------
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
                with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
                    cfg = hydra_compose(config_name, overrides=list(keep))
                gh.clear()
            _BASES[key] = _plain_node(cfg)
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


def _suffix(cfg, overrides: list[str], raw: dict) -> str:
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
    raw = _plain_node(cfg)
    if "sweep_name" not in raw:  # e.g. --cfg hydra --resolve: only Hydra's node is there
        return "results/<sweep_name>[,<overrides>]"
    overrides = list(OmegaConf.select(cfg, "hydra.overrides.task") or [])
    return str(default_folder("results", str(raw["sweep_name"]), _suffix(cfg, overrides, raw)))


def plain_config(cfg) -> dict:
    """A composed config without its ``hydra`` node, as plain resolved containers."""
    return _plain(_plain_node(cfg))


def _plain_node(cfg) -> dict:
    """The non-``hydra`` part of a composed config as plain, resolved containers."""
    from omegaconf import DictConfig, OmegaConf

    if not isinstance(cfg, DictConfig):
        return {k: v for k, v in dict(cfg).items() if k != "hydra"}
    try:
        return {k: (OmegaConf.to_container(cfg[k], resolve=True)
                    if OmegaConf.is_config(cfg[k]) else cfg[k])
                for k in cfg if k != "hydra"}
    except Exception as e:
        raise ConfigError(f"config does not resolve: {_first_line(str(e))}") from None


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """The validated configuration. ``raw`` is the resolved config as plain containers."""

    raw: dict
    sweep_name: str
    seed: int
    task: dict
    grid: dict
    esn: dict
    search: dict
    output_dir: Path
    report_dir: Path
    overwrite: bool
    dry_run: bool
    shard_index: int
    shard_count: int
    memory_budget_mb: float
    workers: int | str
    batch_size: int | None
    chunk_size: int
    progress: bool
    report: bool
    # The overrides the run was composed with (Hydra's task overrides).
    overrides: tuple = ()

    def identity(self) -> str:
        """Hash of everything that determines the results (not where or how they run)."""
        keep = {k: self.raw[k] for k in ("sweep_name", "seed", "task", "grid", "esn")}
        keep["task"] = studies.get(self.raw["task"]["name"]).identity_task(dict(keep["task"]))
        if self.search["name"] != "none":  # without a search, the identity sweeps had
            keep["search"] = {k: v for k, v in self.raw["search"].items()
                              if k not in SEARCH_PLACE_KEYS}
        blob = json.dumps(keep, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def validate(cfg, overrides: list[str] | None = None) -> SweepConfig:
    """Check every key of a composed config (a DictConfig, with or without its ``hydra``
    node, or a plain dict).

    ``overrides``: the run's overrides (default: the config's ``hydra.overrides.task``);
    they name the default folders: ``output_dir``, else ``results/<sweep_name>[,<variant>]``
    (a single run's ``hydra.run.dir`` is where Hydra keeps its record, never the results).
    """
    from omegaconf import OmegaConf

    if overrides is None:
        overrides = list(OmegaConf.select(cfg, "hydra.overrides.task") or []) \
            if OmegaConf.is_config(cfg) else []
    raw = _plain(_plain_node(cfg))
    _unknown_keys(raw)
    suffix = _suffix(cfg, overrides, raw)

    name = raw.get("sweep_name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"sweep_name={name!r} must be a non-empty string")
    seed = raw.get("seed")
    if not is_int(seed) or not 0 <= seed < 2**31:
        raise ConfigError(f"seed={seed!r} must be an integer in [0, 2^31)")

    t = dict(raw["task"])
    choice("task.name", t.get("name"), tuple(studies.names()))
    study = studies.get(t["name"])

    search = check_search(dict(raw.get("search") or {"name": "none"}))
    g = check_grid(dict(raw["grid"]), searched=search["name"] != "none")
    shard_text = str(raw.get("shard"))
    if search["name"] != "none" and shard_text != "0/1":
        raise ConfigError(f"shard={shard_text!r} with search={search['name']}: a search's rounds "
                          f"follow each other in one process; run it without shard=")

    e = dict(raw["esn"])
    integer("esn.washout", e["washout"], low=0)
    sampling = integer("esn.sampling", e["sampling"], low=1)
    integer("esn.test", e["test"], low=1)
    largest = int(grid_mod.extent(g, "n_units")[1])
    if not study.own_phases and sampling < largest:
        raise ConfigError(
            f"esn.sampling={sampling} is shorter than the largest reservoir "
            f"(grid.n_units up to {largest}); the readout needs sampling >= n_units"
        )
    study.check(t, e, g)
    choice("esn.readout", e["readout"], READOUTS)
    boolean("esn.recurrent", e["recurrent"])
    low, high = grid_mod.extent(g, "ridge")
    if e["readout"] == "ridge" and low <= 0:
        raise ConfigError(f"grid.ridge value {low:g} with esn.readout=ridge; allowed: ridge > 0 "
                          f"(e.g. grid.ridge=1e-6), or esn.readout=pinv")
    if e["readout"] == "pinv" and high > 0:
        raise ConfigError(f"grid.ridge={range_text(g['ridge'])} is set but esn.readout=pinv "
                          f"ignores it; use esn.readout=ridge")
    choice("esn.dtype", e["dtype"], DTYPES)
    integer("esn.spectral_squarings", e["spectral_squarings"], low=8, what="accuracy ~ 2^-m")
    integer("esn.max_redraws", e["max_redraws"], low=0)

    shard = raw.get("shard")
    try:
        si, sn = (int(x) for x in str(shard).split("/"))
    except ValueError:
        si, sn = -1, 0
    if not 0 <= si < sn:
        raise ConfigError(f"shard={shard!r} must be 'i/n' with 0 <= i < n, e.g. shard=0/4")
    overwrite = boolean("overwrite", raw.get("overwrite"))
    if overwrite and sn > 1:
        raise ConfigError(f"overwrite=true with shard={shard!r} would remove the other shards' "
                          f"results; start afresh once without shard=, or with -m and "
                          f"hydra.sweeper.shards={sn}")

    out = raw.get("output_dir")
    if out is not None and not isinstance(out, str):
        raise ConfigError(f"output_dir={out!r} must be a path or null")
    if out:
        output_dir = Path(out)
    else:
        output_dir = default_folder("results", name, suffix)
    writable_dir("output_dir", output_dir)
    rep = raw.get("report_dir")
    if rep is not None and not isinstance(rep, str):
        raise ConfigError(f"report_dir={rep!r} must be a path or null")
    report_dir = Path(rep) if rep else default_folder("reports", name, suffix)
    report = boolean("report", raw.get("report"))
    if report:
        writable_dir("report_dir", report_dir)

    budget = number("memory_budget_mb", raw.get("memory_budget_mb"), low=0, low_open=True,
                     what="a number of MiB > 0")
    batch = raw.get("batch_size")
    if batch is not None:
        batch = integer("batch_size", batch, low=1)
    chunk = integer("chunk_size", raw.get("chunk_size"), low=1)
    workers = raw.get("workers")
    if workers != "auto":
        workers = integer("workers", workers, low=1, what="or auto")

    raw["grid"] = g
    raw["search"] = search
    return SweepConfig(
        raw=raw,
        sweep_name=name,
        seed=int(seed),
        task=t,
        grid=g,
        esn=e,
        search=search,
        output_dir=output_dir,
        report_dir=report_dir,
        overwrite=overwrite,
        dry_run=boolean("dry_run", raw.get("dry_run")),
        shard_index=si,
        shard_count=sn,
        memory_budget_mb=budget,
        workers=workers,
        batch_size=batch,
        chunk_size=chunk,
        progress=boolean("progress", raw.get("progress")),
        report=report,
        overrides=tuple(overrides),
    )


def check_search(sr: dict) -> dict:
    """The search node checked: ``none``, or an Optuna search's sizes, objective, sampler."""

    name = choice("search.name", sr.get("name"), ("none", "optuna"))
    defaults = dataclasses.asdict(schema.SearchConfig())
    sr = {**defaults, **sr}
    if name == "none":
        changed = sorted(k for k in defaults if k != "name" and sr[k] != defaults[k])
        if changed:
            raise ConfigError(f"search.{changed[0]}={sr[changed[0]]!r} is set but no search "
                              f"runs; add search=optuna")
        return sr
    integer("search.trials", sr["trials"], low=1)
    integer("search.batch", sr["batch"], low=1, what="trials per round")
    if not isinstance(sr["objective"], str) or not sr["objective"]:
        raise ConfigError(f"search.objective={sr['objective']!r} must be a metric column name")
    choice("search.direction", sr["direction"], schema.DIRECTIONS)
    sr["direction"] = schema.resolve_direction(sr["objective"], sr["direction"])
    choice("search.sampler", sr["sampler"], schema.SAMPLERS)
    for key in ("storage", "study_name"):
        if sr[key] is not None and (not isinstance(sr[key], str) or not sr[key]):
            raise ConfigError(f"search.{key}={sr[key]!r} must be a string or null")
    if sr["storage"] is not None:
        from sqlalchemy.engine import make_url

        try:
            make_url(sr["storage"]).get_dialect()
        except Exception as e:
            raise ConfigError(f"search.storage={sr['storage']!r} is not a database URL Optuna "
                              f"can open ({_first_line(str(e))}); e.g. sqlite:///study.db, "
                              f"postgresql://user@host/db, or null for the default") from None
    needed = ["optuna"] + (["cmaes"] if sr["sampler"] == "cmaes" else [])
    from importlib.util import find_spec

    for module in needed:
        if find_spec(module) is None:
            raise ConfigError(f"search=optuna (sampler {sr['sampler']}) needs {module}; install "
                              f"it with pip install 'esnsweep[search]'")
    return sr


def check_grid(g: dict, searched: bool = False) -> dict:
    """The grid node checked and normalised: every axis a list of values, or for a sampled
    design (``grid.design`` other than ``grid``) or a search possibly a range ``{low, high,
    log}``."""
    design = choice("grid.design", g.get("design", "grid"), grid_mod.DESIGNS)
    if searched and design != "grid":
        raise ConfigError(f"grid.design={design} with search=optuna: a search picks its own "
                          f"points from the axes' ranges; use one or the other")
    samples = g.get("samples")
    if design == "grid" and samples is not None:
        raise ConfigError(f"grid.samples={samples!r} is set but grid.design=grid takes every "
                          f"combination; use grid.design=sobol, lhs or random")
    if design != "grid":
        if samples is None:
            raise ConfigError(f"grid.design={design} needs grid.samples, the number of points "
                              f"to draw (e.g. grid.samples=4096)")
        samples = integer("grid.samples", samples, low=1, what=f"points of grid.design={design}")
    sampled = False
    for axis in grid_mod.GRID_AXES:
        key, v = f"grid.{axis.name}", g[axis.name]
        if isinstance(v, dict):
            if design == "grid" and not searched:
                raise ConfigError(
                    f"{key}={range_text(v)} is a range, which only a sampled design draws "
                    f"from; add grid.design=sobol grid.samples=N, or give a list of values")
            g[axis.name] = _axis_range(key, v, axis)
            sampled = True
            continue
        if not isinstance(v, (list, tuple)):  # one value: a one-value axis
            v = [v]
        g[axis.name] = number_list(key, v, low=axis.low, low_open=axis.low_open,
                                   high=axis.high, integer=axis.integer, what=axis.allowed)
        sampled = sampled or len(v) > 1
    if (design != "grid" or searched) and not sampled:
        what = "search=optuna" if searched else f"grid.design={design}"
        raise ConfigError(f"{what} has nothing to sample; give at least one axis "
                          f"as a range, e.g. grid.spectral_radius='{{low: 0.1, high: 1.5}}'")
    g["design"], g["samples"] = design, samples
    g["replicates"] = integer("grid.replicates", g["replicates"], low=1)
    choice("grid.pairing", g["pairing"], PAIRINGS)
    g["stream_offset"] = integer("grid.stream_offset", g.get("stream_offset", 0), low=0)
    return g


def _axis_range(key: str, v: dict, axis) -> dict:
    """A range ``{low, high, log}`` of one axis, inside the axis's allowed values."""
    extra = sorted(set(v) - {"low", "high", "log"})
    if extra or "low" not in v or "high" not in v:
        raise ConfigError(f"{key}={range_text(v)} must be a range {{low: L, high: H}} with an "
                          f"optional log: true" + (f"; unknown keys {extra}" if extra else ""))
    low, high = number_list(key, [v["low"], v["high"]], low=axis.low, low_open=axis.low_open,
                            high=axis.high, integer=axis.integer, what=axis.allowed,
                            unique=False)
    log = boolean(f"{key}.log", v.get("log", False))
    if not low < high:
        raise ConfigError(f"{key} range low={low:g} is not below high={high:g}; allowed: "
                          f"low < high (one value: give {key}={low:g})")
    if log and low <= 0:
        raise ConfigError(f"{key} range low={low:g} with log: true; allowed: low > 0")
    return {"low": low, "high": high, "log": log}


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


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj
