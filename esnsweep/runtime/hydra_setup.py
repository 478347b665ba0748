"""Everything esnsweep's Hydra config refers to, registered on import: the schema
(:mod:`esnsweep.runtime.schema`, with every study's task schema), the resolvers
``esnsweep_record_dir`` (the default ``hydra.run.dir``: the results folder's record) and ``esnsweep_help`` (the
application's ``--help``), and the batched sweeper plugin (``hydra/sweeper=esnsweep``)."""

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


OmegaConf.register_new_resolver("esnsweep_record_dir", _record_dir_resolver, replace=True)
OmegaConf.register_new_resolver("esnsweep_help", _help_resolver, replace=True)


def _register_sweeper() -> None:
    """Hydra discovers plugins by listing the ``hydra_plugins`` namespace, which an editable
    install (setuptools' import hook) does not expose; registering the class by hand makes
    ``hydra/sweeper=esnsweep`` work however esnsweep was installed."""
    from hydra.core.plugins import Plugins

    from hydra_plugins.esnsweep_sweeper.esnsweep_sweeper import EsnsweepSweeper

    Plugins.instance().register(EsnsweepSweeper)


_register_sweeper()


def _let_axes_change_kind() -> None:
    """``grid.<axis>='{low: 0.1, high: 1.5}'`` replaces the axis's list of values (and a
    list replaces a range). Hydra applies a ``key=value`` override by merging it into the
    node already there, and OmegaConf cannot merge a mapping into a list; for the grid axes
    only, an override whose value is of the other kind first clears the node, so the
    override then sets it. Any other key keeps Hydra's own behaviour."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    from esnsweep.core.grid import AXES

    original = ConfigLoaderImpl._apply_overrides_to_config
    if getattr(original, "_esnsweep", False):
        return
    axis_keys = {f"grid.{a}" for a in AXES}

    def apply(overrides, cfg):
        for o in overrides:
            if o.key_or_group not in axis_keys or o.is_delete() or o.package is not None:
                continue
            value = o.value()
            old = OmegaConf.select(cfg, o.key_or_group, throw_on_missing=False)
            if (isinstance(value, dict) and OmegaConf.is_list(old)) or (
                    isinstance(value, list) and OmegaConf.is_dict(old)):
                OmegaConf.update(cfg, o.key_or_group, None, merge=False)
        return original(overrides, cfg)

    apply._esnsweep = True
    ConfigLoaderImpl._apply_overrides_to_config = staticmethod(apply)


_let_axes_change_kind()
