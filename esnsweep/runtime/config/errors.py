"""Hydra's and OmegaConf's errors as one line each: the key, the bad value and what is
allowed (an unknown key with its nearest spelling and the keys that exist, an unknown
sweep or group option with the available ones, a launcher that is not installed with the
extra that brings it)."""

from __future__ import annotations

import dataclasses
import difflib
import re

from esnsweep.runtime import schema, studies
from esnsweep.runtime.checks import ConfigError
from esnsweep.runtime.config.locations import available_sweeps, available_tasks

# Hydra launchers that come with an esnsweep extra.
LAUNCHER_EXTRAS = {"submitit_local": "slurm", "submitit_slurm": "slurm", "ray": "ray",
                   "ray_aws": "ray"}


def first_line(text: str) -> str:
    """The first non-blank line of ``text``, stripped."""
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
    merging = re.search(r"Error merging override (.+)$", first_line(text))
    if merging and cause is not None:
        override = merging.group(1)
        key, _, value = override.partition("=")
        reason = first_line(str(cause))
        if "does not support deletion" in reason:
            return f"{override}: {key.lstrip('~')} cannot be deleted; every key is needed"
        return f"{key.lstrip('+~')}={value!r} is not allowed: {reason}"
    if type(e).__name__ == "OverrideParseException":
        return (f"cannot parse the overrides: {first_line(text)}; overrides are KEY=VALUE "
                f"(see esnsweep --help)")
    line = first_line(text) or type(e).__name__
    if cause is not None and first_line(str(cause)):
        line += f": {first_line(str(cause))}"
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


def unknown_keys(raw: dict) -> None:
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
