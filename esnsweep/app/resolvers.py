"""The resolvers esnsweep's Hydra config names, registered on import:
``esnsweep_record_dir`` (the default ``hydra.run.dir``: the results folder's record) and
``esnsweep_help`` (the application's ``--help``). The config's schema, the task schemas and
the sweeper's config node are the runtime's (:mod:`esnsweep.runtime.schema`)."""

from __future__ import annotations

import textwrap

from omegaconf import OmegaConf

from esnsweep.runtime import config, schema


def _record_dir_resolver(*, _root_) -> str:
    from esnsweep.runtime.store import record_dir

    results = config.results_dir_of(_root_)
    return results if results.startswith("results/<") else str(record_dir(results))


HELP = """esnsweep: JAX-batched hyperparameter sweeps of echo state networks (a Hydra app).

  esnsweep [OVERRIDES]        run one sweep, e.g. esnsweep sweep=NAME grid.replicates=5
  esnsweep -m OVERRIDES       multirun: sweeps of grid axes (grid.n_units=10,20) become one
                              batched job; other swept keys one batched job per combination;
                              hydra.sweeper.shards=K splits each into K jobs for the launcher
                              (hydra/launcher=submitit_local|submitit_slurm|ray)
  esnsweep sweep=NAME dry_run=true        networks per size, no compute
  esnsweep --cfg job sweep=NAME           the composed configuration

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

    return HELP.format(sweeps=wrapped("Sweeps (sweep=NAME):", config.available_sweeps()),
                       tasks=wrapped("Tasks (task=NAME):", config.available_tasks()),
                       keys=wrapped("Keys (KEY=VALUE; configs/config.yaml explains each):", keys))


def _register(name: str, resolver) -> None:
    """OmegaConf 2.4 registers resolvers with ``register_resolver`` and deprecates
    ``register_new_resolver``; in 2.3 ``register_resolver`` is the legacy API, which takes no
    ``replace`` and resolves differently."""
    from omegaconf.version import __version__ as omegaconf_version

    major, minor = (int(x) for x in omegaconf_version.split(".")[:2])
    register = OmegaConf.register_resolver if (major, minor) >= (2, 4) \
        else OmegaConf.register_new_resolver
    register(name, resolver, replace=True)


_register("esnsweep_record_dir", _record_dir_resolver)
_register("esnsweep_help", _help_resolver)
