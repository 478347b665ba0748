"""Check every value of a composed config before any compute: :func:`validate` returns a
:class:`SweepConfig` or raises :class:`ConfigError` whose message is one line naming the
key, the bad value and what is allowed. Each node has its check (the run's name and seed,
the grid, the search, the ESN, the shard, the folders, the resources); the task's values
are its study's ``check``."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod
from esnsweep.runtime import schema, studies
from esnsweep.runtime.checks import (ConfigError, MissingInput, boolean, choice, integer,
                                     is_int, is_number, number, number_list, range_text,
                                     writable_dir)
from esnsweep.runtime.config.compose import plain, plain_node
from esnsweep.runtime.config.errors import first_line, unknown_keys
from esnsweep.runtime.config.naming import SEARCH_PLACE_KEYS, default_folder, folder_suffix

DTYPES = ("float64", "float32")
READOUTS = ("pinv", "ridge")
RIDGE_SELECTS = ("none", "validation")
PAIRINGS = ("independent", "common")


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
    # A dry run of a template whose input is not given yet: what a run still needs.
    missing_input: str | None = None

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
    raw = plain(plain_node(cfg))
    unknown_keys(raw)
    name, seed = check_name_and_seed(raw)
    t = dict(raw["task"])
    choice("task.name", t.get("name"), tuple(studies.names()))
    search = check_search(dict(raw.get("search") or {"name": "none"}))
    g = check_grid(dict(raw["grid"]), searched=search["name"] != "none")
    try:
        e = check_esn(dict(raw["esn"]), g, t)
        missing = None
    except MissingInput as err:  # a dry run of a template still shows its grid
        if not boolean("dry_run", raw.get("dry_run")):
            raise
        e, missing = dict(raw["esn"]), str(err)
    si, sn = check_shard(raw.get("shard"), search)
    overwrite = boolean("overwrite", raw.get("overwrite"))
    if overwrite and sn > 1:
        raise ConfigError(f"overwrite=true with shard={raw.get('shard')!r} would remove the "
                          f"other shards' results; start afresh once without shard=, or with "
                          f"-m and hydra.sweeper.shards={sn}")
    report = boolean("report", raw.get("report"))
    output_dir, report_dir = check_folders(raw, name, folder_suffix(cfg, overrides, raw), report)
    budget, batch, chunk, workers = check_resources(raw)
    raw["grid"] = g
    raw["search"] = search
    return SweepConfig(
        raw=raw, sweep_name=name, seed=seed, task=t, grid=g, esn=e, search=search,
        output_dir=output_dir, report_dir=report_dir, overwrite=overwrite,
        dry_run=boolean("dry_run", raw.get("dry_run")), shard_index=si, shard_count=sn,
        memory_budget_mb=budget, workers=workers, batch_size=batch, chunk_size=chunk,
        progress=boolean("progress", raw.get("progress")), report=report,
        overrides=tuple(overrides), missing_input=missing,
    )


def check_name_and_seed(raw: dict) -> tuple[str, int]:
    name = raw.get("sweep_name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"sweep_name={name!r} must be a non-empty string")
    seed = raw.get("seed")
    if not is_int(seed) or not 0 <= seed < 2**31:
        raise ConfigError(f"seed={seed!r} must be an integer in [0, 2^31)")
    return name, int(seed)


def check_esn(e: dict, g: dict, t: dict) -> dict:
    """The ESN node against the checked grid and the task (whose study checks its own
    values with the phases): phases, readout and its ridge, dtype, spectral settings."""
    study = studies.get(t["name"])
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
    choice("esn.matrix", e["matrix"], settings_mod.MATRIX_FORMATS)
    choice("esn.ridge_select", e["ridge_select"], RIDGE_SELECTS)
    fraction = e["validation_fraction"]
    if not is_number(fraction) or not 0 < fraction < 1:
        raise ConfigError(f"esn.validation_fraction={fraction!r}; allowed: a number in (0, 1), "
                          f"e.g. 0.2")
    if e["ridge_select"] == "validation":
        if e["readout"] != "ridge":
            raise ConfigError(f"esn.ridge_select=validation with esn.readout={e['readout']}; "
                              f"allowed: esn.readout=ridge")
        if t["name"] != "series":
            raise ConfigError(f"esn.ridge_select=validation with task={t['name']}; allowed: "
                              f"task=series (a data task's regression)")
    return e


def check_shard(shard, search: dict) -> tuple[int, int]:
    """``shard='i/n'`` as ``(i, n)`` with ``0 <= i < n``; a search runs unsharded."""
    if search["name"] != "none" and str(shard) != "0/1":
        raise ConfigError(f"shard={str(shard)!r} with search={search['name']}: a search's rounds "
                          f"follow each other in one process; run it without shard=")
    try:
        si, sn = (int(x) for x in str(shard).split("/"))
    except ValueError:
        si, sn = -1, 0
    if not 0 <= si < sn:
        raise ConfigError(f"shard={shard!r} must be 'i/n' with 0 <= i < n, e.g. shard=0/4")
    return si, sn


def check_folders(raw: dict, name: str, suffix: str, report: bool) -> tuple[Path, Path]:
    """``(output_dir, report_dir)``: the given folders, else the defaults named by the sweep
    and its variant; each must be writable (the report's only if a report is written)."""
    out = raw.get("output_dir")
    if out is not None and not isinstance(out, str):
        raise ConfigError(f"output_dir={out!r} must be a path or null")
    output_dir = Path(out) if out else default_folder("results", name, suffix)
    writable_dir("output_dir", output_dir)
    rep = raw.get("report_dir")
    if rep is not None and not isinstance(rep, str):
        raise ConfigError(f"report_dir={rep!r} must be a path or null")
    report_dir = Path(rep) if rep else default_folder("reports", name, suffix)
    if report:
        writable_dir("report_dir", report_dir)
    return output_dir, report_dir


def check_resources(raw: dict) -> tuple[float, int | None, int, int | str]:
    """``(memory_budget_mb, batch_size, chunk_size, workers)``: how the job may use the
    machine (none of these changes a result)."""
    budget = number("memory_budget_mb", raw.get("memory_budget_mb"), low=0, low_open=True,
                    what="a number of MiB > 0")
    batch = raw.get("batch_size")
    if batch is not None:
        batch = integer("batch_size", batch, low=1)
    chunk = integer("chunk_size", raw.get("chunk_size"), low=1)
    workers = raw.get("workers")
    if workers != "auto":
        workers = integer("workers", workers, low=1, what="or auto")
    return budget, batch, chunk, workers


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
    if sr["storage"] is not None and "://" not in sr["storage"]:
        if Path(sr["storage"]).is_dir():
            raise ConfigError(f"search.storage={sr['storage']!r} is a folder; allowed: a "
                              f"journal file's path (e.g. study.journal), a database URL "
                              f"(e.g. sqlite:///study.db), or null for the default")
    elif sr["storage"] is not None:
        from sqlalchemy.engine import make_url

        try:
            make_url(sr["storage"]).get_dialect()
        except Exception as e:
            raise ConfigError(f"search.storage={sr['storage']!r} is not a database URL Optuna "
                              f"can open ({first_line(str(e))}); e.g. sqlite:///study.db, "
                              f"postgresql://user@host/db, a journal file's path, or null "
                              f"for the default") from None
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
