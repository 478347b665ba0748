"""The kinds of job a sweep config asks for, each one class that plans, checks, describes and
runs itself: a grid or a sampled design (:mod:`esnsweep.runtime.sweep`, sharded over worker
processes and shard jobs) and a batched Optuna search (:mod:`esnsweep.runtime.search`, one
process). Every place that used to ask "grid, design or search?" asks :func:`kind_of`."""

from __future__ import annotations

from esnsweep.core import grid as grid_mod
from esnsweep.core import settings as settings_mod
from esnsweep.runtime import studies
from esnsweep.runtime.checks import ConfigError


class Kind:
    """What a job of one kind is. ``shardable``: its networks can be split over processes
    and shard jobs (``shard=i/n``, ``hydra.sweeper.shards``); ``planned``: its network table
    is known before it runs (a dry run lists it)."""

    name = ""
    shardable = True
    planned = True

    def total(self, cfg) -> int:
        raise NotImplementedError

    def describe(self, cfg) -> str:
        raise NotImplementedError

    def run(self, cfg, argv=None, log=print) -> dict:
        raise NotImplementedError

    def check_rows(self, cfg, data) -> None:
        """What only the task's rows can judge for this kind (a search's objective)."""

    def check(self, cfg, data=None, backend: str | None = None) -> None:
        """Everything that must hold before anything is written and that needs the task's
        sequences: the task's values, this kind's, every reservoir size in the memory
        budget (ConfigError or MemoryError, one line)."""
        data = data if data is not None else studies.task_data(cfg)
        studies.check_task(cfg, data)
        self.check_rows(cfg, data)
        settings_mod.check_budget(cfg, data, backend)


class Grid(Kind):
    """The full grid or a sampled design (Sobol', Latin hypercube, random)."""

    name = "grid"

    def total(self, cfg) -> int:
        return grid_mod.n_networks(cfg.grid)

    def describe(self, cfg) -> str:
        from esnsweep.runtime import sweep

        return sweep.describe(cfg)

    def run(self, cfg, argv=None, log=print) -> dict:
        from esnsweep.runtime import sweep

        return sweep.run(cfg, argv=argv, log=log)


class Search(Kind):
    """A batched Optuna search: its rounds follow each other in one process."""

    name = "search"
    shardable = False
    planned = False

    def total(self, cfg) -> int:
        from esnsweep.runtime import search

        return search.total_networks(cfg)

    def describe(self, cfg) -> str:
        from esnsweep.runtime import search

        return search.plan_text(cfg)

    def run(self, cfg, argv=None, log=print) -> dict:
        from esnsweep.runtime import search

        return search.run(cfg, argv=argv, log=log)

    def check_rows(self, cfg, data) -> None:
        from esnsweep.runtime import search

        search.check_objective(cfg.search["objective"], search.objective_columns(cfg, data))


GRID, SEARCH = Grid(), Search()


def kind_of(cfg) -> Kind:
    """The kind of job ``cfg`` (a validated SweepConfig) is."""
    return SEARCH if cfg.search["name"] != "none" else GRID


def refuse_shards(cfg, shards: int, where: str) -> None:
    """A kind that runs in one process refuses to be split (one line naming ``where``)."""
    kind = kind_of(cfg)
    if shards > 1 and not kind.shardable:
        raise ConfigError(f"{where}={shards} with search={cfg.search['name']}: a search's "
                          f"rounds follow each other in one process; leave it at 1")
