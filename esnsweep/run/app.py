"""The Hydra application: ``esnsweep [OVERRIDES]``, ``esnsweep -m ...`` and every Hydra flag.

:func:`run_task` is the task function Hydra calls once per job (a single run, or a shard
job of a multirun, in this process or on a cluster node); :func:`execute` does the work of
one validated config. :class:`Checks` runs before Hydra creates a run's folder, so that a
user mistake or a dry run writes nothing. The resolvers named in ``configs/config.yaml``
(``esnsweep_results_dir``, ``esnsweep_help``) are registered on import. Nothing here imports
JAX: a run with worker processes leaves JAX to the workers.
"""

from __future__ import annotations

import logging
import os
import shlex
import sys
import textwrap
from pathlib import Path

import hydra
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from esnsweep.run import config as config_mod
from esnsweep.run import schema  # noqa: F401  (registers the schema in the ConfigStore)
from esnsweep.run import sweep as sweep_mod

log = logging.getLogger("esnsweep")
# The command the user typed (set by esnsweep.run.cli), named in "resume with" messages and
# recorded with the results; shard jobs in other processes find it in the environment.
COMMAND: list[str] | None = None
COMMAND_ENV = "ESNSWEEP_COMMAND"


class Interrupted(Exception):
    """Ctrl-C stopped the run after a chunk; the message says how to resume."""


def _results_dir_resolver(*, _root_) -> str:
    return config_mod.results_dir_of(_root_)


HELP = """esnsweep: JAX-batched hyperparameter sweeps of echo state networks (a Hydra app).

  esnsweep [OVERRIDES]        run one sweep, e.g. esnsweep sweep=motor_primitives/set1
  esnsweep -m OVERRIDES       multirun: sweeps of grid axes (grid.n_units=10,20) become one
                              batched job; other swept keys one batched job per combination;
                              hydra.sweeper.shards=K splits each into K jobs for the launcher
                              (hydra/launcher=submitit_local|submitit_slurm|ray)
  esnsweep sweep=motor_primitives/set3 dry_run=true     networks per size, no compute
  esnsweep --cfg job sweep=motor_primitives/set1        the composed configuration

{sweeps}
{tasks}
{keys}
Results go to results/<sweep>[,<overrides>]/ (one parquet row per network), reports to
reports/<sweep>[,<overrides>]/index.html; run the same command again to resume.

== Flags ==
$FLAGS_HELP

Hydra's own options: esnsweep --hydra-help. The default configuration: esnsweep --cfg job.
"""


def _help_resolver() -> str:
    import dataclasses

    keys = []
    for f in dataclasses.fields(schema.Config):
        if f.name in ("grid", "esn"):
            node = schema.GridConfig if f.name == "grid" else schema.EsnConfig
            keys += [f"{f.name}.{g.name}" for g in dataclasses.fields(node)]
        elif f.name == "task":
            keys.append("task.*")
        else:
            keys.append(f.name)
    def wrapped(title: str, items: list[str]) -> str:
        return textwrap.fill(", ".join(items), width=92, initial_indent=title + " ",
                             subsequent_indent="    ", break_on_hyphens=False)

    return HELP.format(sweeps=wrapped("Sweeps (sweep=NAME):", config_mod.available_sweeps()),
                       tasks=wrapped("Tasks (task=NAME):", config_mod.available_tasks()),
                       keys=wrapped("Keys (KEY=VALUE; configs/config.yaml explains each):", keys))


OmegaConf.register_new_resolver("esnsweep_results_dir", _results_dir_resolver, replace=True)
OmegaConf.register_new_resolver("esnsweep_help", _help_resolver, replace=True)


def _register_sweeper() -> None:
    """Hydra discovers plugins by listing the ``hydra_plugins`` namespace, which an editable
    install (setuptools' import hook) does not expose; registering the class by hand makes
    ``hydra/sweeper=esnsweep`` work however esnsweep was installed."""
    from hydra.core.plugins import Plugins

    from hydra_plugins.esnsweep_sweeper.esnsweep_sweeper import EsnsweepSweeper

    Plugins.instance().register(EsnsweepSweeper)


_register_sweeper()


def _fail_early(message: str) -> None:
    print(f"esnsweep: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _no_chdir(config) -> None:
    if OmegaConf.select(config, "hydra.job.chdir"):
        raise config_mod.ConfigError(
            "hydra.job.chdir=true is not supported: results and reports are folders relative "
            "to the directory the command runs in; give output_dir= or hydra.run.dir= instead")


class Checks(Callback):
    """Hydra creates a run's folder and writes ``.hydra/`` before it calls the task, so the
    checks that must leave nothing behind (config values, memory budget, a folder holding
    another sweep) and the dry run happen here, in ``on_run_start``. Hydra turns a
    callback's exceptions into warnings, so a refusal ends the command with SystemExit."""

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        from esnsweep.core import settings
        from esnsweep.run import store

        try:
            _no_chdir(config)
            cfg = config_mod.validate(config, results_dir=OmegaConf.select(config,
                                                                           "hydra.run.dir"))
            if cfg.task.get("evaluation") != "online":  # the on-line study is no grid
                settings.check_budget(cfg, backend=None if sweep_mod.may_have_accelerator()
                                      else "cpu")
                store.check_folder(cfg.output_dir, cfg.identity(), cfg.overwrite)
        except (config_mod.ConfigError, store.StoreError, MemoryError) as e:
            _fail_early(str(e))
        if cfg.dry_run:
            print(sweep_mod.dry_run_text(cfg))
            raise SystemExit(0)


def _is_batched_multirun(hc) -> bool:
    """A shard job of esnsweep's sweeper (which renders the report after the last shard)."""
    from hydra.types import RunMode

    target = str(OmegaConf.select(hc, "sweeper._target_") or "")
    return hc.mode == RunMode.MULTIRUN and target.endswith(".EsnsweepSweeper")


def run_task(cfg: DictConfig) -> dict:
    """Hydra's task function: validate ``cfg`` and run it (see :func:`execute`)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hc = HydraConfig.get()
    single = hc.mode != RunMode.MULTIRUN
    try:
        sweep_cfg = config_mod.validate(cfg, list(hc.overrides.task),
                                        results_dir=hc.run.dir if single else None)
        command = shlex.join(COMMAND) if COMMAND else None
        return execute(sweep_cfg, render=sweep_cfg.report and not _is_batched_multirun(hc),
                       command=command)
    except Exception as e:
        from esnsweep.run.cli import describe

        outcome = describe(e) if single else None
        if outcome is None:
            raise  # a multirun's sweeper reports its jobs' failures itself
        # Hydra would print "Error executing job with overrides: ..." before our line.
        print(outcome[0], file=sys.stderr)
        raise SystemExit(outcome[1]) from None


def execute(cfg: config_mod.SweepConfig, render: bool = True, command: str | None = None) -> dict:
    """Compute every missing network of ``cfg`` into its results folder and, if ``render``,
    write its report. Returns the sweep summary; raises :class:`Interrupted` after Ctrl-C."""
    command = command or os.environ.get(COMMAND_ENV) or shlex.join(["esnsweep", *cfg.overrides])
    if cfg.dry_run:
        print(sweep_mod.dry_run_text(cfg))
        return {"computed": 0, "dry_run": True, "folder": str(cfg.output_dir)}
    if cfg.task["name"] == "navigation" and cfg.task["evaluation"] == "online":
        return _online(cfg, render)
    try:
        summary = sweep_mod.run(cfg, argv=shlex.split(command)[1:])
    except KeyboardInterrupt:
        raise Interrupted(f"aborted; completed parts in {cfg.output_dir} are intact. Resume "
                          f"with the same command: {command}") from None
    if summary["interrupted"]:
        raise Interrupted(f"interrupted after {summary['computed']:,} networks; completed "
                          f"parts are in {summary['folder']}. Resume with the same command: "
                          f"{command}")
    shard = f"shard {cfg.shard_index}/{cfg.shard_count}: " if cfg.shard_count > 1 else ""
    if summary["computed"] == 0:
        log.info(f"esnsweep: {shard}{summary['folder']} is complete; nothing to compute")
    else:
        log.info(f"esnsweep: {shard}{summary['computed']:,} networks in "
                 f"{summary['wall_time_s']:.1f} s ({summary['networks_per_s']:,.0f} net/s) "
                 f"-> {summary['folder']}")
    if render:
        out, fresh = render_report([cfg.output_dir], cfg.report_dir)
        summary["report"] = str(out)
        log.info(f"esnsweep: report -> {out}" + ("" if fresh else " (up to date)"))
    return summary


def render_report(folders: list, report_dir) -> tuple[Path, bool]:
    """Render the report of ``folders`` unless ``report_dir`` holds it already for exactly
    these results; returns its page and whether it was rendered now."""
    from esnsweep.report import render

    results = folders[0] if len(folders) == 1 else folders
    try:
        if render.is_current(results, report_dir):
            return Path(report_dir) / "index.html", False
        return render.render_report(results, report_dir), True
    except (FileNotFoundError, OSError) as e:
        raise config_mod.ConfigError(f"report: {e}") from None


def _online(cfg, render: bool) -> dict:
    """``sweep=navigation/online``: the closed-loop study (not a grid of networks)."""
    from esnsweep.studies.navigation import online
    from esnsweep.run import store

    out = cfg.output_dir
    if out.exists() and any(p for p in out.iterdir() if p.name != ".hydra") and not cfg.overwrite:
        raise store.StoreError(f"output_dir={str(out)!r} is not empty; use another output_dir "
                               f"or overwrite=true")
    t = cfg.task
    results = online.run_study(out, t["controllers"], t["tries"], t["repeats"])
    print((out / "online.md").read_text(), end="")
    log.info(f"esnsweep: {len(results):,} tries -> {out / 'online.parquet'}")
    summary = {"computed": len(results), "folder": str(out)}
    if render:
        report = online.render(cfg.report_dir, results, cfg.sweep_name)
        log.info(f"esnsweep: report -> {report}")
        summary["report"] = str(report)
    return summary


hydra_main = hydra.main(config_path=str(config_mod.CONFIG_DIR), config_name="config",
                        version_base="1.3")(run_task)
