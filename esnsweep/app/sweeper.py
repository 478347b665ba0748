"""esnsweep's Hydra sweeper: a multirun compiled into batched jobs, shards handed to a launcher.

``esnsweep -m grid.spectral_radius=0.5,0.9 grid.n_units=10,20`` is *one* job, the 2 x 2 grid
``grid.spectral_radius=[0.5,0.9] grid.n_units=[10,20]``: sweeps of grid axes (comma lists,
``range(...)``, ``choice(...)``) become list values. Sweeps of any other key (``sweep=``,
``task.scheme=``, ``esn.washout=``, ``seed=``, ...) change the task or a compiled program,
so they give one batched job per combination. Each job is split into
``hydra.sweeper.shards=K`` shard jobs (``shard=i/K``), which the configured launcher runs:
Hydra's basic launcher in this process (one pool of local workers for every job, so JAX
starts once), submitit (local processes or a SLURM job array) or Ray.

Before anything is launched every job is composed and checked (values, memory budget,
results folders), so a mistake writes nothing. After the last shard each group of jobs
gets its report, rendered once here; jobs that differ only in ``task.scheme`` share one
report with the schemes side by side. A failed or killed shard is named with its log, and
the same command again computes only the missing networks.
"""

from __future__ import annotations

import contextlib
import os
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from esnsweep.runtime import config as config_mod
from esnsweep.runtime import jobs as kinds
from esnsweep.runtime import resources
from esnsweep.runtime.plan import GRID_AXIS_KEYS, plan  # noqa: F401  (plan: this module's API)


@dataclass(eq=False)
class Job:
    """One batched job: its overrides, validated config and shard jobs' results."""

    number: int
    overrides: list[str]
    cfg: config_mod.SweepConfig
    returns: list = field(default_factory=list)


def _compose(sweeper, overrides: list[str]) -> config_mod.SweepConfig:
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        composed = sweeper.hydra_context.config_loader.load_sweep_config(
            sweeper.config, config_mod.axis_overrides(overrides))
    except (HydraException, OmegaConfBaseException) as e:
        raise config_mod.ConfigError(config_mod.hydra_error_line(e)) from None
    return config_mod.validate(composed, list(overrides))


def _computes(cfg) -> bool:
    """Whether a job will compute networks in this process's workers: a grid or design, not
    a dry run, and its folder not complete already (a rerun that finds it so starts none)."""
    from esnsweep.runtime import store

    if cfg.dry_run or not kinds.kind_of(cfg).shardable:
        return False
    return bool(cfg.overwrite or not cfg.output_dir.is_dir()
                or not store.read_index(cfg.output_dir).get("complete"))


def _check_shards(jobs: list[Job], shards: int) -> None:
    """The shard count suits every job (also checked for a dry run)."""
    if not isinstance(shards, int) or shards < 1:
        raise config_mod.ConfigError(f"hydra.sweeper.shards={shards!r} must be an integer >= 1")
    for job in jobs:
        kinds.refuse_shards(job.cfg, shards, "hydra.sweeper.shards")


def _check(jobs: list[Job], shards: int) -> None:
    """Everything that must hold before a shard job starts (raises ConfigError/StoreError/
    MemoryError, one line)."""
    from esnsweep.runtime import store

    _check_shards(jobs, shards)
    folders: dict[Path, Job] = {}
    for job in jobs:
        cfg = job.cfg
        if shards > 1 and cfg.shard_count > 1:
            raise config_mod.ConfigError(
                f"shard={cfg.shard_index}/{cfg.shard_count} and hydra.sweeper.shards={shards} "
                f"both split the sweep; give one of them")
        other = folders.setdefault(cfg.output_dir.resolve(), job)
        if other is not job and other.cfg.identity() != cfg.identity():
            raise config_mod.ConfigError(
                f"jobs {other.number} and {job.number} would write different sweeps into "
                f"output_dir={str(cfg.output_dir)!r}; leave output_dir unset (each job then "
                f"gets its own folder) or let it depend on the swept keys, e.g. "
                f"output_dir=results/${{seed}}")
        kinds.kind_of(cfg).check(cfg, backend=None if resources.may_have_accelerator()
                                 else "cpu")
        store.check_folder(cfg.output_dir, cfg.identity(), cfg.overwrite)


def _label_override(cfg) -> str:
    """``<key>=`` of the config key that labels a study's rows (e.g. ``task.scheme=``), or a
    prefix no override has."""
    from esnsweep.runtime import studies

    key = studies.get(cfg.task["name"]).label_key
    return f"{key}=" if key else "\0"


def _value_of(cfg, key: str) -> str:
    node = cfg.raw
    for part in key.split("."):
        node = node.get(part, "") if isinstance(node, dict) else ""
    return str(node).lower() if isinstance(node, bool) else str(node)


def report_groups(jobs: list[Job]) -> list[tuple[Path, list[Job]]]:
    """Jobs whose results render into one report: those of one sweep that differ only in the
    task key that labels their rows (``task.scheme``: the schemes side by side); every other
    job its own report."""
    groups: dict[tuple, list[Job]] = {}
    for job in jobs:
        label = _label_override(job.cfg)
        rest = tuple(sorted(o for o in job.cfg.overrides
                            if not o.startswith((label, "shard=", "overwrite="))))
        key = (job.cfg.sweep_name, rest, str(job.cfg.report_dir) if
               any(o.startswith("report_dir=") for o in job.cfg.overrides) else None)
        groups.setdefault(key, []).append(job)
    out = []
    seen: dict[Path, tuple] = {}
    for key, members in groups.items():
        cfg = members[0].cfg
        if len(members) == 1 or key[2] is not None:
            folder = cfg.report_dir
        else:
            label = _label_override(cfg)
            values = "+".join(dict.fromkeys(_value_of(m.cfg, label[:-1]) for m in members))
            common = config_mod.variant(
                [o for o in cfg.overrides if not o.startswith(label)], cfg.raw,
                config_mod.sweep_base(list(cfg.overrides)))
            suffix = ",".join(x for x in (common, f"{label}{values}") if x)
            folder = config_mod.default_folder("reports", cfg.sweep_name, suffix)
        if folder.resolve() in seen and seen[folder.resolve()] != key:
            raise config_mod.ConfigError(
                f"report_dir={str(folder)!r} would hold the reports of different sweeps; leave "
                f"report_dir unset or let it depend on the swept keys, e.g. "
                f"report_dir=reports/${{sweep_name}}")
        seen[folder.resolve()] = key
        out.append((folder, members))
    return out


def _dry_run(jobs: list[Job], shards: int, kind: str) -> list:
    print(f"{len(jobs)} batched job(s) x {shards} shard job(s), {kind} launcher")
    for job in jobs:
        print(f"job {job.number}: {' '.join(job.overrides) or '(no overrides)'} -> "
              f"{job.cfg.output_dir}")
        print(kinds.kind_of(job.cfg).describe(job.cfg))
        if shards > 1:
            total = kinds.kind_of(job.cfg).total(job.cfg)
            sizes = [len(range(i, total, shards)) for i in range(shards)]
            each = (f"{sizes[0]:,}" if min(sizes) == max(sizes)
                    else f"{min(sizes):,}-{max(sizes):,}")
            print(f"  {shards} shard jobs of {each} networks each")
    return []


def _launcher_kind(launcher) -> str:
    name = type(launcher).__module__ + "." + type(launcher).__name__
    if name.endswith("basic_launcher.BasicLauncher"):
        return "basic"
    if "submitit" in name:
        return "submitit_local" if name.endswith("LocalLauncher") else "submitit_slurm"
    if "ray" in name:
        return "ray"
    return "other"


def _ask_ray_for_gpus(launcher) -> None:
    """On a Ray cluster with GPUs, each shard job asks for one (unless the user said)."""
    from omegaconf import open_dict

    _start_ray(launcher)
    with contextlib.suppress(Exception):
        import ray

        if ray.cluster_resources().get("GPU", 0) >= 1 and \
                "num_gpus" not in (launcher.ray_cfg.remote or {}):
            with open_dict(launcher.ray_cfg):
                launcher.ray_cfg.remote["num_gpus"] = 1


def sweep(sweeper, arguments: list[str], suite: list[str] | None = None) -> list:
    """The Sweeper's ``sweep``: plan, check, launch, report (see the module docstring).
    The basic launcher's jobs run in this process and share one pool of local workers."""
    from esnsweep.runtime import workers

    with workers.keep():
        return _sweep(sweeper, arguments, suite)


def _sweep(sweeper, arguments: list[str], suite: list[str] | None) -> list:
    from omegaconf import OmegaConf

    from esnsweep import execution
    from esnsweep.runtime import store, studies, workers
    from esnsweep.runtime import sweep as sweep_mod

    shards = sweeper.shards
    kind = _launcher_kind(sweeper.launcher)
    jobs = []
    for n, overrides in enumerate(plan(arguments, sweeper.hydra_context.config_loader, suite)):
        jobs.append(Job(n, overrides, _compose(sweeper, overrides)))
        if n == 0 and kind == "basic" and _computes(jobs[0].cfg):
            workers.prestart(sweep_mod.worker_count(jobs[0].cfg))
    if any(job.cfg.dry_run for job in jobs):
        _check_shards(jobs, shards)
        for job in jobs:
            if job.cfg.missing_input is None:  # else a template with no data to check yet
                kinds.kind_of(job.cfg).check_rows(job.cfg, studies.task_data(job.cfg))
        return _dry_run(jobs, shards, kind)
    config_mod.no_chdir(sweeper.config)
    _check(jobs, shards)
    if kind in ("submitit_local", "submitit_slurm"):
        _submitit_executor(sweeper.launcher)  # refuses (one line) before anything is written
    groups = report_groups(jobs)
    for job in jobs:
        if job.cfg.overwrite and job.cfg.output_dir.is_dir():
            store.clear_folder(job.cfg.output_dir)  # once here, not by every shard
    sweep_dir = Path(str(sweeper.config.hydra.sweep.dir))
    sweep_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(sweeper.config, sweep_dir / "multirun.yaml")

    # Remote jobs may start in another working directory (a Ray worker does): they get the
    # folders as absolute paths.
    # Their progress bars would only fill log files (or Ray's driver output).
    where = [] if kind == "basic" else [f"hydra.sweep.dir={_quoted(sweep_dir.resolve())}",
                                        "progress=false"]
    shard_jobs = [(job, [*config_mod.axis_overrides(job.overrides),
                         *([f"shard={i}/{shards}"] if shards > 1 else []),
                         *(["overwrite=false"] if job.cfg.overwrite else []),
                         *([] if kind == "basic" else
                           [f"output_dir={_quoted(job.cfg.output_dir.resolve())}"]), *where])
                  for job in jobs for i in range(shards)]
    if execution.COMMAND:  # recorded with the results by shard jobs in other processes
        os.environ.setdefault(execution.COMMAND_ENV, shlex.join(execution.COMMAND))
    t0 = time.perf_counter()
    print(f"esnsweep: {len(jobs)} batched job(s), {len(shard_jobs)} shard job(s) "
          f"({kind} launcher); Hydra's records in {sweep_dir}", flush=True)
    failures: list[str] = []
    if kind == "basic":
        # One job at a time, in this process, sharing one pool of workers (sweep()).
        for k, (job, overrides) in enumerate(shard_jobs):
            (ret,) = sweeper.launcher.launch([overrides], initial_job_idx=k)
            job.returns.append(ret)
            error = _job_error(ret)
            if isinstance(error, (config_mod.ConfigError, store.StoreError, MemoryError,
                                  execution.Interrupted)):
                raise error
            if error is not None:
                failures.append(f"shard job {k} ({' '.join(overrides)}) failed: "
                                f"{_one_line(error)} (log: {_job_dir(ret)})")
    else:
        if kind == "submitit_local" and resources.CPUS_ENV not in os.environ:
            # Every shard job runs at once on this machine: share its cores.
            os.environ[resources.CPUS_ENV] = str(max(1, resources.available_cpus()
                                                     // len(shard_jobs)))
        if kind == "ray":
            _ask_ray_for_gpus(sweeper.launcher)
        launch = {"submitit_local": _launch_submitit, "submitit_slurm": _launch_submitit,
                  "ray": _launch_ray}.get(kind, _launch_other)
        for (job, overrides), (ret, error) in zip(shard_jobs,
                                                  launch(sweeper.launcher,
                                                         [o for _, o in shard_jobs])):
            job.returns.append(ret)
            error = error or (_one_line(_job_error(ret)) + f" (log: {_job_dir(ret)})"
                              if _job_error(ret) is not None else None)
            if error is not None:
                shard = next((o for o in overrides if o.startswith("shard=")), "")
                failures.append(f"{job.cfg.output_dir}: shard job {shard or '0/1'} failed: "
                                f"{error}")
    incomplete = _report_missing(jobs, shards, failures)
    for job in jobs if kind != "basic" else []:  # the basic launcher's jobs said it already
        if job not in incomplete:
            print(f"esnsweep: {_computed_line(job, shards, time.perf_counter() - t0)}",
                  flush=True)
    for folder, members in groups:
        if any(m in incomplete for m in members) or not members[0].cfg.report:
            continue
        out, fresh = execution.render_report([m.cfg.output_dir for m in members], folder)
        print(f"esnsweep: report -> {out}" + ("" if fresh else " (up to date)"), flush=True)
    for line in failures:
        print(f"esnsweep: {line}", file=sys.stderr)
    if failures or incomplete:
        missing = sum(n for n in incomplete.values())
        raise execution.ShardsFailed(f"{missing:,} networks are missing; completed parts are intact, "
                           f"run the same command again to compute only those")
    return [[r for job in jobs for r in job.returns]]


def _computed_line(job: Job, shards: int, wall: float) -> str:
    """What a job's shard jobs did, from their own summaries: networks computed now (per
    shard job when they differ) and those found done."""
    from esnsweep.runtime import store

    computed = [int((_summary(r) or {}).get("computed", 0)) for r in job.returns]
    total = kinds.kind_of(job.cfg).total(job.cfg)
    have = store.read_index(job.cfg.output_dir)["rows"]
    now = sum(computed)
    jobs = f"{len(job.returns)} shard job{'s' if len(job.returns) != 1 else ''}"
    if now == 0:
        return (f"{job.cfg.output_dir} is complete ({have:,} networks); nothing to compute "
                f"({jobs})")
    each = "" if len(set(computed)) == 1 else f": {' + '.join(f'{c:,}' for c in computed)}"
    found = f", {total - now:,} found done" if total > now else ""
    return (f"{now:,} networks computed in {wall:.1f} s by {jobs}{each}{found} -> "
            f"{job.cfg.output_dir}")


def _summary(ret) -> dict | None:
    """A shard job's summary (what the task function returned), if it completed."""
    from hydra.core.utils import JobStatus

    if ret is None or ret.status != JobStatus.COMPLETED:
        return None
    value = ret.return_value
    return value if isinstance(value, dict) else None


def _quoted(path) -> str:
    """A path as a quoted value of Hydra's override grammar (folder names hold , and =)."""
    return "'" + str(path).replace("'", "\\'") + "'"


def _launch_other(launcher, job_overrides):
    """Any other launcher: all shard jobs in one call; a failure fails the call."""
    try:
        return [(r, None) for r in launcher.launch(job_overrides, initial_job_idx=0)]
    except Exception as e:
        return [(None, f"{type(e).__name__}: {_one_line(e)}")] * len(job_overrides)


def _submitit_executor(launcher):
    """The submitit executor of hydra-submitit-launcher 1.2's ``BaseSubmititLauncher.launch``
    (its folder, parameters and partition), or a one-line ConfigError (no SLURM here, a
    parameter submitit refuses)."""
    import submitit
    from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
    from omegaconf import OmegaConf

    params, kind = launcher.params, launcher._EXECUTOR
    init_keys = {"max_num_timeout", "submitit_folder"}
    try:
        executor = submitit.AutoExecutor(
            cluster=kind, folder=params["submitit_folder"],
            **{f"{kind}_{k}": v for k, v in params.items() if k == "max_num_timeout"})
        base = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(**{k if k in base else f"{kind}_{k}": v
                                      for k, v in params.items() if k not in init_keys})
    except Exception as e:
        raise config_mod.ConfigError(f"hydra/launcher=submitit_{kind} cannot submit jobs here: "
                                     f"{_one_line(e)}") from None
    return executor


def _launch_submitit(launcher, job_overrides):
    """As hydra-submitit-launcher 1.2's ``BaseSubmititLauncher.launch`` (one job array), but
    waiting for every job and keeping each one's failure and log apart: the plugin's own
    ``launch`` raises at the first failed job while the others still run."""
    from hydra.core.singleton import Singleton

    kind = launcher._EXECUTOR
    executor = _submitit_executor(launcher)
    Path(str(launcher.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
    args = [(list(o), "hydra.sweep.dir", i, f"job_id_for_{i}", Singleton.get_state())
            for i, o in enumerate(job_overrides)]
    jobs = executor.map_array(launcher, *zip(*args))
    print(f"esnsweep: submitted {len(jobs)} {kind} job(s): "
          f"{', '.join(str(j.job_id) for j in jobs)}", flush=True)
    out = []
    for j in jobs:
        try:
            out.append((j.results()[0], None))
        except Exception as e:  # killed, timed out, failed: its log says why
            out.append((None, f"job {j.job_id}: {type(e).__name__} (log: {j.paths.stderr})"))
    return out


def _start_ray(launcher) -> None:
    """Start a local Ray cluster, or connect to ``hydra.launcher.ray.init.address``."""
    from hydra_plugins.hydra_ray_launcher._launcher_util import start_ray

    from omegaconf import open_dict

    init = launcher.ray_cfg.init
    if init.get("address") is None:
        import ray

        if not ray.is_initialized():  # a cluster of its own, kept local (esnsweep.app.ray_local)
            from esnsweep.app import ray_local

            with open_dict(init):
                # As the plugin does for a local cluster (its small default object store);
                # Ray refuses this key when it connects to an existing cluster.
                init.setdefault("object_store_memory", 78643200)
                for line in ray_local.prepare(init):
                    print(line, file=sys.stderr, flush=True)
    try:
        start_ray(init)
    except Exception as e:
        raise config_mod.ConfigError(f"hydra/launcher=ray cannot start or reach Ray: "
                                     f"{_one_line(e)}") from None


def _launch_ray(launcher, job_overrides):
    """As hydra-ray-launcher 1.2's ``launch`` (one Ray task per job), but waiting for every
    task and keeping each one's failure apart."""
    import ray
    from hydra.core.singleton import Singleton
    from hydra.core.utils import setup_globals
    from hydra_plugins.hydra_ray_launcher._launcher_util import launch_job_on_ray
    from omegaconf import open_dict

    setup_globals()
    _start_ray(launcher)
    Path(str(launcher.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
    tasks = []
    for i, overrides in enumerate(job_overrides):
        cfg = launcher.hydra_context.config_loader.load_sweep_config(launcher.config,
                                                                     list(overrides))
        with open_dict(cfg):
            cfg.hydra.job.id = f"job_id_for_{i}"
            cfg.hydra.job.num = i
        tasks.append(launch_job_on_ray(launcher.hydra_context, launcher.ray_cfg.remote, cfg,
                                       launcher.task_function, Singleton.get_state()))
    out = []
    for i, task in enumerate(tasks):
        try:
            out.append((ray.get(task), None))
        except Exception as e:
            out.append((None, f"Ray task {i}: {type(e).__name__}: {_one_line(e)}"))
    return out


def _job_error(ret):
    from hydra.core.utils import JobStatus

    if ret is None or ret.status == JobStatus.COMPLETED:
        return None
    return ret._return_value


def _one_line(e) -> str:
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    return lines[0] if lines else type(e).__name__


def _job_dir(ret) -> str:
    from omegaconf import OmegaConf

    out = OmegaConf.select(ret.hydra_cfg, "hydra.runtime.output_dir") if ret.hydra_cfg else None
    return f"{out}/.hydra/esnsweep.log" if out else "?"


def _report_missing(jobs: list[Job], shards: int, failures: list[str]) -> dict:
    """Jobs whose results are incomplete -> missing networks; one line per missing shard."""
    from esnsweep.runtime import store

    incomplete = {}
    for job in jobs:
        cfg = job.cfg
        index = store.read_index(cfg.output_dir) if cfg.output_dir.is_dir() else {"rows": 0}
        total = len(range(cfg.shard_index, kinds.kind_of(cfg).total(cfg), cfg.shard_count))
        if index["rows"] >= total:
            continue
        incomplete[job] = total - index["rows"]
        done = _ids(cfg.output_dir, index)
        for i in range(shards):
            want = len(range(i, kinds.kind_of(cfg).total(cfg), shards))
            have = sum(1 for n in done if n % shards == i)
            if have < want:
                failures.append(f"{cfg.output_dir}: shard {i}/{shards} is missing "
                                f"{want - have:,} networks")
    return incomplete


def _ids(folder: Path, index: dict) -> list[int]:
    import pyarrow.parquet as pq

    out: list[int] = []
    for name in index.get("parts", {}):
        out += pq.read_table(folder / name, columns=["network_id"]).column("network_id").to_pylist()
    return out
