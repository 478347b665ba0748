"""The Hydra application: ``esnsweep [OVERRIDES]``, ``esnsweep -m ...`` and every Hydra flag.

:func:`run_task` is the task function Hydra calls once per job (a single run, or a shard
job of a multirun, in this process or on a cluster node); :func:`execute` does the work of
one validated config. :class:`Checks` runs before Hydra creates a run's folder, so that a
user mistake or a dry run writes nothing. The resolvers named in ``configs/config.yaml``
(``esnsweep_record_dir``, ``esnsweep_help``) are registered on import. Nothing here imports
JAX: a run with worker processes leaves JAX to the workers.
"""

from __future__ import annotations

import logging
import os
import shlex
import sys
from pathlib import Path

import hydra
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from esnsweep.runtime import config as config_mod
from esnsweep.runtime import hydra_setup  # noqa: F401  (schema, resolvers, sweeper plugin)
from esnsweep.runtime import sweep as sweep_mod

log = logging.getLogger("esnsweep")
# The command the user typed (set by esnsweep.cli.main), named in "resume with" messages and
# recorded with the results; shard jobs in other processes find it in the environment.
COMMAND: list[str] | None = None
COMMAND_ENV = "ESNSWEEP_COMMAND"


class Interrupted(Exception):
    """Ctrl-C stopped the run after a chunk; the message says how to resume."""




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
        from esnsweep.runtime import store

        suite = OmegaConf.select(config, "hydra.sweeper.suite")
        if suite:
            name = OmegaConf.select(config, "sweep_name")
            if OmegaConf.select(config, "dry_run"):
                _suite_dry_run(config, list(suite))
            _fail_early(f"sweep={name} is a suite of {len(suite)} sweep lines (hydra.sweeper."
                        f"suite); allowed: run it as a multirun, esnsweep -m sweep={name}")
        try:
            _no_chdir(config)
            cfg = config_mod.validate(config)
            sweep_mod.check_budget(cfg, backend=None if sweep_mod.may_have_accelerator()
                                   else "cpu")
            store.check_folder(cfg.output_dir, cfg.identity(), cfg.overwrite)
        except (config_mod.ConfigError, store.StoreError, MemoryError) as e:
            _fail_early(str(e))
        if cfg.dry_run:
            print(sweep_mod.dry_run_text(cfg))
            raise SystemExit(0)


def _suite_dry_run(config, suite: list[str]) -> None:
    """``esnsweep sweep=<suite> dry_run=true``: the suite's jobs, as ``-m`` would run them."""
    from esnsweep.runtime.plan import plan

    params = dict(OmegaConf.select(config, "hydra.sweeper.params") or {})
    arguments = [f"{k}={v}" for k, v in params.items()]
    arguments += list(OmegaConf.select(config, "hydra.overrides.task") or [])
    try:
        for n, overrides in enumerate(plan(arguments, None, suite)):
            cfg = config_mod.validate(config_mod.compose(overrides), overrides)
            print(f"job {n}: {' '.join(overrides)} -> {cfg.output_dir}")
            print(sweep_mod.dry_run_text(cfg))
    except config_mod.ConfigError as e:
        _fail_early(str(e))
    print(f"(a suite runs as a multirun: esnsweep -m sweep={OmegaConf.select(config, 'sweep_name')})")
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
        sweep_cfg = config_mod.validate(cfg, list(hc.overrides.task))
        command = shlex.join(COMMAND) if COMMAND else None
        return execute(sweep_cfg, render=sweep_cfg.report and not _is_batched_multirun(hc),
                       command=command)
    except Exception as e:
        from esnsweep.cli.main import describe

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
    try:
        if cfg.search["name"] != "none":
            from esnsweep.runtime import search

            summary = search.run(cfg, argv=shlex.split(command)[1:], log=log.info)
        else:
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
        rate = summary["networks_per_s"]
        log.info(f"esnsweep: {shard}{summary['computed']:,} networks in "
                 f"{summary['wall_time_s']:.1f} s ({rate:,.{0 if rate >= 10 else 2}f} net/s) "
                 f"-> {summary['folder']}")
    if "best_value" in summary:
        log.info(f"esnsweep: search {summary['study_name']}: best {cfg.search['objective']} "
                 f"{summary['best_value']:.4g} at "
                 + " ".join(f"grid.{k}={v:.6g}" if isinstance(v, float) else f"grid.{k}={v}"
                            for k, v in summary["best_params"].items())
                 + f"; storage {summary['storage']}")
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
        print(f"esnsweep: rendering the report into {report_dir} ...", file=sys.stderr,
              flush=True)
        return render.render_report(results, report_dir), True
    except (FileNotFoundError, OSError) as e:
        raise config_mod.ConfigError(f"report: {e}") from None


hydra_main = hydra.main(config_path=str(config_mod.CONFIG_DIR), config_name="config",
                        version_base="1.3")(run_task)
