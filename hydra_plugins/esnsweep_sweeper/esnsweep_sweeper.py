"""Hydra's plugin entry for esnsweep's batched sweeper (``hydra/sweeper=esnsweep``).

Hydra finds sweepers in the ``hydra_plugins`` namespace and imports every plugin module of
every installed package whenever any Hydra application starts, so this module stays tiny and
imports nothing of esnsweep until it sweeps: its config node is declared with esnsweep's
schema (:class:`esnsweep.runtime.schema.EsnsweepSweeperConf`), its work is
:mod:`esnsweep.app.sweeper`.
"""

from typing import Any, Dict, List, Optional

from hydra.plugins.sweeper import Sweeper


class EsnsweepSweeper(Sweeper):
    """Compiles a multirun's sweeps of grid axes into one batched job per combination of the
    other swept keys, splits each into ``shards`` shard jobs and hands them to the launcher;
    renders each report once, after the last shard."""

    def __init__(self, shards: int = 1, params: Optional[Dict[str, str]] = None,
                 suite: Optional[List[str]] = None) -> None:
        self.shards = shards
        self.params = dict(params or {})
        self.suite = list(suite or [])
        self.hydra_context: Any = None
        self.config: Any = None
        self.launcher: Any = None

    def setup(self, *, hydra_context: Any, task_function: Any, config: Any) -> None:
        from hydra.core.plugins import Plugins

        self.hydra_context = hydra_context
        self.config = config
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config)

    def sweep(self, arguments: List[str]) -> Any:
        from esnsweep.app import sweeper as multirun

        params = [f"{k}={v}" for k, v in self.params.items()]
        return multirun.sweep(self, params + list(arguments), suite=self.suite)
