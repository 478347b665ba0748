"""Robot navigation (SCIENCE.md §C3-C8): an input-driven ESN learns the scripted teacher's
wheel commands from the simulated robot's camera (8 x 6 HSV) off-line, from two
demonstration logs of a simulated arena (:mod:`.arena`, :mod:`.demonstrations`); the
off-line table of Fig. 4 against an ESN without recurrence, a perceptron and an MPL
approximation (:mod:`.offline`), and the closed-loop validation (:mod:`.online`)."""

from __future__ import annotations

import json
from dataclasses import dataclass

from omegaconf import MISSING

from esnsweep.runtime.checks import ConfigError, choice, integer
from esnsweep.runtime.studies import Study


@dataclass
class NavigationTask:
    name: str = "navigation"
    inputs: str = MISSING
    train_log: int = MISSING
    presentations: int = MISSING
    evaluation: str = MISSING
    tries: int = MISSING
    repeats: int = MISSING


def check(t: dict, esn: dict, grid: dict) -> None:
    choice("task.inputs", t["inputs"], ("img", "x"))
    if t["train_log"] not in (1, 2) or isinstance(t["train_log"], bool):
        raise ConfigError(f"task.train_log={t['train_log']!r} must be 1 or 2 (tested on the other)")
    integer("task.presentations", t["presentations"], low=1)
    choice("task.evaluation", t["evaluation"], ("offline", "online"))
    for k in ("tries", "repeats"):
        integer(f"task.{k}", t[k], low=1)


def build(task: dict, esn: dict, seed: int):
    from esnsweep.studies.navigation.task import build as build_task

    return build_task(task, esn, seed)


def sections(df, out, cache, options):
    from esnsweep.studies.navigation.report import sections as navigation_sections

    return navigation_sections(df, out, cache, options)


def expectations(df, report_dir=None):
    from esnsweep.studies.navigation.report import expectations as navigation_expectations

    return navigation_expectations(df)


def derived(rows):
    """On-line (``task.evaluation=online``): every trained network's closed-loop tries."""
    task = json.loads(rows["task_config"].iloc[0])
    if task["evaluation"] != "online":
        return rows
    from esnsweep.studies.navigation.online import closed_loop_columns

    return closed_loop_columns(rows, task)


STUDY = Study(name="navigation", schema=NavigationTask, build=build, check=check,
              # The ESN and the ESN without recurrences side by side (Figs. 4 and 5).
              label=lambda task, esn: "esn" if esn["recurrent"] else "esn-norec",
              label_key="esn.recurrent", derived=derived, own_phases=True,
              derived_note=lambda task: ("closed-loop tries on the simulated robot"
                                         if task["evaluation"] == "online" else None),
              sections=sections, expectations=expectations)
