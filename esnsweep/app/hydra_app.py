"""The Hydra application: ``esnsweep [OVERRIDES]``, ``esnsweep -m ...`` and every Hydra flag.

:func:`run_task` is the task function Hydra calls once per job (a single run, or a shard
job of a multirun, in this process or on a cluster node); :func:`esnsweep.execution.execute`
does the work of one validated config. :class:`Checks` runs before Hydra creates a run's
folder, so that a user mistake or a dry run writes nothing; :func:`describe` is the line and
exit status of every expected way for a command to end. The resolvers named in
``configs/config.yaml`` are registered on import (:mod:`esnsweep.app.resolvers`). Nothing here
imports JAX: a run with worker processes leaves JAX to the workers.
"""

from __future__ import annotations

import shlex
import sys

import hydra
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from esnsweep.app import resolvers  # noqa: F401  (the resolvers configs/config.yaml names)
from esnsweep import execution
from esnsweep.execution import Interrupted, ShardsFailed, execute
from esnsweep.runtime import config as config_mod
from esnsweep.runtime import jobs, resources

PROG = "esnsweep"


def _fail_early(message: str) -> None:
    print(f"esnsweep: error: {message}", file=sys.stderr)
    raise SystemExit(2)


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
            config_mod.no_chdir(config)
            cfg = config_mod.validate(config)
            if cfg.missing_input is None:  # else a dry run with no data to check yet
                jobs.kind_of(cfg).check(cfg, backend=None if resources.may_have_accelerator()
                                        else "cpu")
            store.check_folder(cfg.output_dir, cfg.identity(), cfg.overwrite)
        except (config_mod.ConfigError, store.StoreError, MemoryError) as e:
            _fail_early(str(e))
        if cfg.dry_run:
            print(jobs.kind_of(cfg).describe(cfg))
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
            print(jobs.kind_of(cfg).describe(cfg))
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
        command = shlex.join(execution.COMMAND) if execution.COMMAND else None
        return execute(sweep_cfg, render=sweep_cfg.report and not _is_batched_multirun(hc),
                       command=command)
    except Exception as e:
        outcome = describe(e) if single else None
        if outcome is None:
            raise  # a multirun's sweeper reports its jobs' failures itself
        # Hydra would print "Error executing job with overrides: ..." before our line.
        print(outcome[0], file=sys.stderr)
        raise SystemExit(outcome[1]) from None


def describe(e: BaseException) -> tuple[str, int] | None:
    """The line to print and the exit status for an expected way for a command to end (a
    user mistake: 2; an interrupted run: 130; failed workers or shard jobs: 1); None for a
    bug, which keeps its traceback."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from esnsweep.runtime import store, workers

    if isinstance(e, (config_mod.ConfigError, store.StoreError, MemoryError)):
        return f"{PROG}: error: {e}", 2
    if isinstance(e, Interrupted):
        return f"{PROG}: {e}", 130
    if isinstance(e, (workers.WorkerError, ShardsFailed)):
        return f"{PROG}: error: {e}", 1
    if isinstance(e, (HydraException, OmegaConfBaseException)):
        return f"{PROG}: error: {config_mod.hydra_error_line(e)}", 2
    if isinstance(e, OSError) and e.filename:  # e.g. Hydra cannot create the run folder
        return f"{PROG}: error: cannot write {e.filename!r}: {e.strerror}", 2
    return None


def _main_options() -> dict:
    """``hydra.main``'s options beyond the config: the version base, and on Hydra 1.4, which
    refuses to instantiate a ``_target_`` it was not told to trust (a warning now, an error
    in 1.5), the one target esnsweep's config names (``hydra.callbacks``)."""
    import inspect

    options = config_mod.version_base()
    if "execution_whitelist" in inspect.signature(hydra.main).parameters:
        options["execution_whitelist"] = [f"{Checks.__module__}.{Checks.__qualname__}"]
    return options


hydra_main = hydra.main(config_path=str(config_mod.CONFIG_DIR), config_name="config",
                        **_main_options())(run_task)
