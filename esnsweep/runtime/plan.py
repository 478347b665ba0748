"""The batched jobs of a multirun: which override lists esnsweep's sweeper composes and runs.

``grid.spectral_radius=0.5,0.9 grid.n_units=10,20`` is *one* job whose grid axes are the
lists ``[0.5,0.9]`` and ``[10,20]``; sweeps of any other key give one job per combination.
A suite (a sweep file in ``sweeps/reproduction/`` with ``hydra.sweeper.suite``) is the union
of its lines' jobs. Used by the sweeper (:mod:`esnsweep.app.sweeper`) and by the
reproduction matrix, which finds each suite's results folders without running anything.
"""

from __future__ import annotations

import itertools
import shlex

from esnsweep.core import grid as grid_mod
from esnsweep.runtime import config as config_mod

GRID_AXIS_KEYS = tuple(f"grid.{a}" for a in grid_mod.AXES)


def plan(arguments: list[str], config_loader=None,
         suite: list[str] | None = None) -> list[list[str]]:
    """The override lists of the batched jobs of a multirun's ``arguments``. A later override
    of a key replaces an earlier one (the command line wins over ``hydra.sweeper.params``).
    With a ``suite`` (``hydra.sweeper.suite`` of a sweep file in ``sweeps/reproduction/``),
    the jobs are the union over its lines, each line's overrides (which name the ``sweep=``
    they run) followed by the ``arguments`` without the suite's own ``sweep=``."""
    if not suite:
        return _expand(arguments, config_loader)
    rest = [a for a in arguments if _override_key(a) != "sweep"]
    jobs: list[list[str]] = []
    for line in suite:
        tokens = shlex.split(str(line))
        if not any(_override_key(t) == "sweep" for t in tokens):
            raise config_mod.ConfigError(
                f"hydra.sweeper.suite line {str(line)!r} names no sweep; allowed: lines that "
                f"name the sweep they run, sweep=NAME followed by overrides")
        for job in _expand(tokens + rest, config_loader):
            if job not in jobs:
                jobs.append(job)
    return jobs


def _override_key(text: str) -> str:
    return text.split("=", 1)[0].lstrip("+~").split("@", 1)[0]


def _expand(arguments: list[str], config_loader=None) -> list[list[str]]:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create(config_loader=config_loader)
    try:
        overrides = parser.parse_overrides(arguments)
    except Exception as e:
        raise config_mod.ConfigError(config_mod.hydra_error_line(e)) from None
    slots: dict[str, list[str]] = {}
    for o in overrides:
        key = o.get_key_element()
        slots.pop(key, None)  # the later override wins, and takes its place in the order
        if not o.is_sweep_override():
            slots[key] = [f"{key}={o.get_value_element_as_str()}"]
            continue
        if o.is_interval_sweep():
            raise config_mod.ConfigError(
                f"{o.input_line}: esnsweep's sweeper takes values, not intervals; give values "
                f"({key}=a,b,c), range(start,stop,step) or choice(a,b,c), or a range "
                f"{key}='{{low: a, high: b}}' with search=optuna or grid.design=sobol")
        values = list(o.sweep_iterator())
        texts = list(o.sweep_string_iterator())
        if o.key_or_group in GRID_AXIS_KEYS and not o.is_delete() \
                and all(not isinstance(v, (list, dict)) for v in values):
            slots[key] = [f"{key}=[{','.join(texts)}]"]  # one batched axis
        else:
            slots[key] = [f"{key}={t}" for t in texts]
    return [list(combo) for combo in itertools.product(*slots.values())]
