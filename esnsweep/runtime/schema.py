"""The configuration schema: dataclasses registered in Hydra's ConfigStore.

The dataclasses give every key and its type; the YAML files in ``configs/`` and ``sweeps/``
give the values (Hydra's "structured config schema" pattern: ``configs/config.yaml`` starts
its defaults list with ``esnsweep_schema``, each ``configs/task/<name>.yaml`` with
``base_<name>``). OmegaConf then refuses unknown keys (typos, ``+key=...`` appends) and
values of the wrong type while composing; :mod:`esnsweep.runtime.config` adds the range checks a
type cannot express and turns every refusal into one line. A task's schema is its study's
(``Study.schema``).

A grid axis is typed ``Any``: it takes a list of values or a single value (a one-value
axis), or for a sampled design a range ``{low, high, log}``, which
:func:`esnsweep.runtime.config.validate` checks and turns into a list or a full range.
"""

from __future__ import annotations

from dataclasses import dataclass, field, make_dataclass
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from esnsweep.core.grid import AXES

# grid.<axis> for every swept axis (esnsweep.core.grid.GRID_AXES: a list or one value),
# the networks per cell and the pairing of their random streams.
GridConfig = make_dataclass(
    "GridConfig", [(a, Any, field(default=MISSING)) for a in AXES]
    + [("replicates", int, field(default=MISSING)), ("pairing", str, field(default=MISSING)),
       ("design", str, field(default="grid")), ("samples", Optional[int], field(default=None)),
       ("stream_offset", int, field(default=0))])


@dataclass
class EsnConfig:
    washout: int = MISSING
    sampling: int = MISSING
    test: int = MISSING
    readout: str = MISSING
    recurrent: bool = MISSING
    dtype: str = MISSING
    spectral_squarings: int = MISSING
    max_redraws: int = MISSING
    matrix: str = MISSING
    ridge_select: str = "none"
    validation_fraction: float = 0.2


SAMPLERS = ("batch_tpe", "tpe", "cmaes", "random", "qmc")
DIRECTIONS = ("minimize", "maximize", "auto")
# Metrics where higher is better: ``search.direction=auto`` maximises them.
HIGHER_IS_BETTER = ("accuracy", "train_accuracy", "memory_capacity", "r2", "valid_steps",
                    "valid_lyapunov_times", "find_successes", "recovered")


def resolve_direction(objective: str, direction: str) -> str:
    """``auto``: maximise a metric where higher is better, else minimise."""
    if direction != "auto":
        return direction
    return "maximize" if objective in HIGHER_IS_BETTER else "minimize"


@dataclass
class SearchConfig:
    """``search``: none (the grid or design is the sweep) or a batched Optuna search
    (:mod:`esnsweep.runtime.search`); the values are ``configs/search/<name>.yaml``'s."""

    name: str = "none"
    trials: int = 2048
    batch: int = 256
    objective: str = "nrmse"
    direction: str = "auto"
    sampler: str = "batch_tpe"
    storage: Optional[str] = None
    study_name: Optional[str] = None


@dataclass
class Config:
    sweep_name: str = MISSING
    seed: int = MISSING
    # The task's own schema comes with its config group option (configs/task/<name>.yaml).
    task: Any = MISSING
    grid: GridConfig = field(default_factory=GridConfig)
    esn: EsnConfig = field(default_factory=EsnConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    output_dir: Optional[str] = None
    overwrite: bool = False
    dry_run: bool = False
    shard: str = "0/1"
    memory_budget_mb: float = MISSING
    # An integer >= 1 or "auto".
    workers: Any = "auto"
    batch_size: Optional[int] = None
    chunk_size: int = MISSING
    progress: bool = True
    report: bool = True
    report_dir: Optional[str] = None


@dataclass
class EsnsweepSweeperConf:
    """``hydra/sweeper=esnsweep``: the batched sweeper (the class Hydra instantiates is the
    plugin's, ``hydra_plugins/esnsweep_sweeper``; its work is :mod:`esnsweep.app.sweeper`)."""

    _target_: str = "hydra_plugins.esnsweep_sweeper.esnsweep_sweeper.EsnsweepSweeper"
    # Shard jobs per batched job, handed to the launcher (shard=i/shards each).
    shards: int = 1
    # Sweeps given in the config instead of the command line, as in Hydra's basic sweeper.
    params: Optional[Dict[str, str]] = None
    # A suite (a sweep file in sweeps/reproduction/): its jobs are the union of these
    # override lines (each expanded like a command line, e.g. "sweep=motor_primitives/set2
    # task.scheme=task_rel,joint_abs"), each crossed with ``params`` and the command line.
    suite: Optional[List[str]] = None


def register() -> None:
    """Store the schema in Hydra's ConfigStore (idempotent; done on import): the root and the
    sweeper's node here, each task's from its study (``task/base_<name>``,
    :mod:`esnsweep.runtime.studies`)."""
    from esnsweep.runtime import studies

    store = ConfigStore.instance()
    store.store(name="esnsweep_schema", node=Config, provider="esnsweep")
    store.store(group="hydra/sweeper", name="esnsweep", node=EsnsweepSweeperConf,
                provider="esnsweep")
    studies.load()


register()
